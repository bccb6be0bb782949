"""``crashmc reconstruct CASE``: the posterior pre-impact speeds from the case's [evidence]
(docs/model.md §13, crashmc.infer): prior against posterior, ESS, log evidence, each item's check,
figures."""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Any, Optional

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


def add_parser(subparsers, common_parent: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register ``reconstruct`` on ``subparsers`` (with ``common_parent``'s global options)."""
    from crashmc.cli.options import add_run_options

    p = subparsers.add_parser(
        "reconstruct", parents=[common_parent], help="posterior pre-impact speeds from the case's [evidence] (§13)"
    )
    p.add_argument("case", help="case file (TOML) with an [evidence] section, or a shipped case's name")
    add_run_options(
        p,
        samples="model evaluations to spend",
        samples_default="the case's [mc] samples, else 1e6",
        seed="the case's [mc] seed, else 1",
        runs="the Metropolis sweeps",
        checkpoint="tempering stage (and FILE.fitted or FILE.weighted after every call of the proposals that follow)",
        out="the figures (PNG and SVG)",
        report=False,
    )
    p.add_argument(
        "--precision",
        nargs="+",
        metavar="NAME=SE",
        help="stop once the standard errors of each named quantity's 5/50/95 %% quantiles and mean are at most SE, "
        "a value with its unit as in a case file (e.g. --precision 'v1=0.1 mph' 'v2=0.1 mph'); "
        "at most the samples are spent",
    )
    p.set_defaults(func=cmd_reconstruct)
    return p


def precision_arg(items) -> tuple[Optional[dict], dict]:
    """``--precision NAME=SE ...``: each SE in SI (a quantity with its unit, or a bare number
    for dimensionless quantities, as a case file writes it), and each as written. A value
    for a quantity without a unit kind (a name the reconstruction may not have) is passed on
    as written, for crashmc.infer to refuse by name."""
    from crashmc.case_base import parse_quantity
    from crashmc.cli import report
    from crashmc.errors import InputError
    from crashmc.fields import observable_kind

    if not items:
        return None, {}
    out, written = {}, {}
    for item in items:
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise InputError("--precision", "takes NAME=SE items, e.g. 'v1=0.1 mph'", item)
        written[name] = value
        # an input's kind from its field, an output's or evidence input's by what it is
        kind = observable_kind(name)
        kind = report.kind_of(name) if kind == "dimensionless" else kind
        if kind == "dimensionless":
            try:
                out[name] = float(value)
            except ValueError:
                out[name] = value
            continue
        try:
            out[name] = parse_quantity(value, kind, f"--precision {name}")
        except ValueError as exc:
            raise InputError(f"--precision {name}", str(exc), value, show_value=False) from None
    return out, written


#: An InputError of crashmc.infer about a precision target: ``precision['v1']``.
PRECISION_ARG = re.compile(r"^precision\['(.+)'\]$")


def items_from_case(case) -> list:
    from crashmc import infer
    from crashmc.workflow import crush_inputs, crush_table

    out: list[Any] = []
    for e in case.evidence:
        if e["kind"] == "observe":
            out.append(infer.Observe(e["output"], e["value"], e["sd"], label=e.get("label")))
        elif e["kind"] == "bounds":
            out.append(infer.Bounds(e["output"], e["lo"], e["hi"], label=e.get("label")))
        elif e["kind"] == "crush_energy":
            c1, c2 = crush_inputs(case, 1), crush_inputs(case, 2)
            out.append(
                infer.CrushEnergy(
                    c1["depths1"],
                    c1["positions1"],
                    c2["depths2"],
                    c2["positions2"],
                    {("A1", "B1"): c1[("A1", "B1")], ("A2", "B2"): c2[("A2", "B2")]},
                    face1=crush_table(case, 1)["face"],
                    face2=crush_table(case, 2)["face"],
                    rel_sd=e["rel_sd"],
                    label=e["label"],
                )
            )
        elif e["kind"] == "runout":
            kw = {k: e[k] for k in ("direction", "direction_sd", "speed_sd") if k in e}
            out.append(infer.RunOut(e["vehicle"], distance=e["distance"], drag=e.get("drag"), label=e.get("label"), **kw))
        else:  # the case loader produces no other kind
            raise ValueError(f"evidence of kind {e['kind']!r} has no reconstruction item")
    return out


def displayer(system: str):
    """A quantity's unit label and SI-to-display map in ``system`` (the kinds of the mc report)."""
    from crashmc.cli import report

    def display(name: str):
        kind = report.kind_of(name)
        return report.unit(kind, system), lambda v: report.show(v, kind, system)

    return display


#: An InputError of crashmc.infer about item k: ``evidence[k] (label).field``.
ITEM_ARG = re.compile(r"^evidence\[(\d+)\] \(.*\)(?:\.(\w+))?$")


def _case_key(e: dict) -> str:
    """The key of a parsed [evidence] entry in the case file."""
    if e["kind"] in ("observe", "bounds"):
        return e["output"]
    return "crush_energy" if e["kind"] == "crush_energy" else f"runout{e['vehicle']}"


def _written(v) -> str:
    """A case-file value as the user wrote it (TOML)."""
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_written(x)}" for k, x in v.items()) + " }"
    return json.dumps(v) if isinstance(v, str) else str(v)


def case_error(case, exc, written=None):
    """crashmc.infer's InputError about ``evidence[k] (label).field`` as the case file's field
    (``evidence.runout2.distance``) with the value as written there (its units), and one about
    ``precision['v1']`` as ``--precision v1`` with the value as written (``written``: name ->
    text); other errors unchanged."""
    written = written or {}
    from crashmc.errors import InputError

    p = PRECISION_ARG.match(getattr(exc, "arg", "") or "")
    if p is not None and p.group(1) in written:
        return InputError(f"--precision {p.group(1)}", exc.rule.replace(" (SI units)", ""), written[p.group(1)])
    m = ITEM_ARG.match(getattr(exc, "arg", "") or "")
    if m is None or int(m.group(1)) >= len(case.evidence):
        return exc
    key = _case_key(case.evidence[int(m.group(1))])
    attr = m.group(2)
    path = f"evidence.{key}" + (f".{attr}" if attr and attr != "output" else "")
    try:
        raw = tomllib.loads(case.text).get("evidence", {}).get(key, {})
    except (tomllib.TOMLDecodeError, AttributeError, TypeError):
        raw = {}
    if attr and attr != "output" and isinstance(raw, dict) and attr in raw:
        return InputError(path, exc.rule, _written(raw[attr]))
    return InputError(path, exc.rule, show_value=False)


def load_reconstruction_case(name: str):
    """The case (a path or a shipped case's name); an [evidence] key that names no output or
    input of any model is refused as an unknown output with the closest names (before the
    loader reads its units from the name)."""
    from crashmc.case import CaseError
    from crashmc.cli.commands import load_case
    from crashmc.infer.evidence import known_names, unknown_name_rule

    try:
        return load_case(name)
    except CaseError as exc:
        parts = (exc.path or "").split(".")
        if len(parts) < 2 or parts[0] != "evidence" or parts[1] in ("crush_energy", "runout1", "runout2"):
            raise
        known = sorted(set().union(*(known_names(m) for m in ("crash3", "energy", "momentum"))))
        if parts[1] in known:
            raise
        raise CaseError(
            exc.source, f"evidence.{parts[1]}", unknown_name_rule(parts[1], "crash3, energy or momentum", known), exc.line
        ) from None


def cmd_reconstruct(args) -> int:
    from crashmc import __version__, infer
    from crashmc.cli.commands import EXIT_FLAGGED, EXIT_OK
    from crashmc.errors import InputError
    from crashmc.workflow import mc_inputs

    case = load_reconstruction_case(args.case)
    if not getattr(case, "evidence", None):
        raise InputError("case", "has no [evidence] section: nothing to reconstruct from", args.case)
    model, inputs = mc_inputs(case)
    n = args.samples if args.samples is not None else int(case.mc.get("samples", 10**6))
    seed = args.seed if args.seed is not None else int(case.mc.get("seed", 1))
    from crashmc.cli.commands import run_kwargs
    from crashmc.plausibility import screened

    kw = run_kwargs(args)
    precision, written = precision_arg(getattr(args, "precision", None))
    try:
        # the case's fields were screened by their case-file names when it was loaded
        post = screened(infer.run)(
            model,
            inputs,
            items_from_case(case),
            n=n,
            seed=seed,
            threads=getattr(args, "threads", None),
            warn=False,
            precision=precision,
            **kw,
        )
    except InputError as exc:
        raise case_error(case, exc, written) from None
    system = getattr(args, "units", None) or "us"
    display = displayer(system)
    if getattr(args, "json", False):
        quantities = {}
        for k in post.summary_names():
            unit, conv = display(k)
            quantities[k] = {
                "unit": unit,
                "prior": [conv(v) for v in post.prior_quantile(k, [0.05, 0.5, 0.95])],
                "posterior": [conv(v) for v in post.quantile(k, [0.05, 0.5, 0.95])],
                "mean": conv(post.mean(k)),
                "sd": abs(conv(post.std(k)) - conv(0.0)),
            }
        doc = {
            "case": args.case,
            "model": model,
            "seed": seed,
            "units": system,
            "evaluations": post.evals,
            "engine": post.engine,
            "precision_reached": post.info.get("precision_reached"),
            "ess": post.ess,
            "prior_ess": post.prior_ess,
            "log_evidence": post.log_evidence,
            "log_evidence_se": post.log_evidence_se,
            "ok": post.ok,
            "flagged": post.flagged,
            "flags": post.flags(),
            "pulling_item": post.pulling,
            "tension": None if post.tension is None else post.tension.as_dict(),
            "warnings": post.warnings,
            "quantities": quantities,
            "checks": [
                {
                    "item": c.item,
                    "quantity": c.quantity,
                    "quantile": c.quantile,
                    "prior_quantile": c.prior_quantile,
                    "flagged": c.flagged,
                }
                for c in post.checks
            ],
        }
        from crashmc.cli import report

        report.emit_json(doc)
    else:
        print(f"{case.title or args.case}")
        print(post.format(display))
    if args.out:
        from crashmc.figures import infer as figures
        from crashmc.figures import save

        for name, fig in (
            ("reconstruction_speeds", figures.speeds(post, display=display)),
            ("reconstruction_corner", figures.corner(post, display=display)),
            ("reconstruction_checks", figures.checks(post)),
        ):
            for path in save(fig, args.out, name, version=__version__, case=args.case, seed=seed, samples=post.evals):
                print(path, file=sys.stderr)
    return EXIT_OK if post.ok else EXIT_FLAGGED
