"""The ``crashmc`` subcommands: each loads its case, runs the calculation through
:mod:`crashmc.workflow` and hands the result to :mod:`crashmc.cli.report`."""

from __future__ import annotations

import importlib.resources
import math
import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

import numpy as np

import crashmc
from crashmc import units, workflow
from crashmc.case import Case, CaseError, load, loads
from crashmc.cli import report
from crashmc.cli.options import dask_scheduler
from crashmc.cli.report import FIELDS, SOLVE_ROWS, emit_json, fmt, show, status_name, unit
from crashmc.errors import InputError, PlausibilityWarning

EXIT_OK, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 2, 3, 130
#: the run finished but gave no valid result (every sample invalid, a status with no numbers)
EXIT_NO_RESULT = 4
#: a reconstruction finished but its checks flag it (evidence in conflict with the model or prior)
EXIT_FLAGGED = 5
DEMO_CASE = "illustrative_crash3"
#: a Monte Carlo run expected to take longer than this asks first (``--yes`` skips it)
CONFIRM_SECONDS = 60.0
#: the most angles a sweep takes (--points): finer than any table or figure can use
MAX_POINTS = 1_000_000


def _cases_dir():
    return importlib.resources.files("crashmc") / "cases"


def shipped_cases() -> list[str]:
    return sorted(p.name[:-5] for p in _cases_dir().iterdir() if p.name.endswith(".toml"))


def load_case(name: str) -> Case:
    """A case file path, or the name of a shipped case (``crashmc cases`` lists them)."""
    if Path(name).exists() or name.endswith(".toml") and os.sep in name:
        return load(name)
    key = name[:-5] if name.endswith(".toml") else name
    if key in shipped_cases():
        return loads((_cases_dir() / f"{key}.toml").read_text(), f"{key}.toml")
    raise CaseError(name, "file", f"does not exist and is not a shipped case ({', '.join(shipped_cases())})")


# ---- solve ------------------------------------------------------------------------------------

#: the rows of the energy method's outputs that its speed recovery determines (§4)
SPEED_ROWS = tuple(f for f in SOLVE_ROWS if f in crashmc._core.SPEED_OUTPUTS)


def _solve_rows(case: Case, out: dict) -> list[tuple[str, str, str, Any, Any]]:
    """(field, label, kind, momentum value, energy value) per printed row; speeds that the
    energy method does not determine (ILL_CONDITIONED, SINGULAR_HEADING) are not given."""
    mom, en = out.get("momentum"), out.get("energy")
    undetermined = en is not None and int(en.status) in (crashmc.Status.ILL_CONDITIONED, crashmc.Status.SINGULAR_HEADING)
    rows = []
    for f in SOLVE_ROWS:
        label, kind = FIELDS[f]
        m = None if mom is None else (case.need(f"vehicle{f[1]}.v") if f in ("v1", "v2") else getattr(mom, f, None))
        e = None if en is None or (undetermined and f in SPEED_ROWS) else getattr(en, f, None)
        rows.append((f, label, kind, None if m is None else float(m), None if e is None else float(e)))
    if en is not None:
        rows.append(
            ("speed_amplification", FIELDS["speed_amplification"][0], "dimensionless", None, float(en.speed_amplification))
        )
    return rows


def _relative(m: float, e: float) -> float:
    return abs(m - e) / max(abs(m), abs(e), 1e-12)


def _differences(rows) -> dict[str, float]:
    """Per row with both values finite: |momentum - energy| relative to the larger of the two,
    and to no less than 1 % of the largest value of its kind in the table (a value near zero,
    as a separating speed of 1e-16 m/s, is not compared with itself); an angle's difference
    is wrapped to ±180 deg first."""
    both = [(f, k, m, e) for f, _, k, m, e in rows if m is not None and e is not None and math.isfinite(m) and math.isfinite(e)]
    largest: dict[str, float] = {}
    for _, k, m, e in both:
        largest[k] = max(largest.get(k, 0.0), abs(m), abs(e))
    out = {}
    for f, k, m, e in both:
        d = abs(math.remainder(m - e, 2 * math.pi)) if k == "angle" else abs(m - e)
        out[f] = d / max(abs(m), abs(e), 0.01 * largest[k], 1e-300)
    return out


def _percent(rel: float) -> str:
    pct = 100.0 * rel
    return "0" if pct == 0 else f"{pct:.2f}" if pct >= 0.01 else f"{pct:.1e}"


def _no_result_message(reasons: dict[str, str]) -> None:
    for m, why in reasons.items():
        print(f"crashmc: no result from the {m} method: {why}", file=sys.stderr)


def cmd_solve(args) -> int:
    case = load_case(args.case)
    out = workflow.solve(case)
    mom, en = out.get("momentum"), out.get("energy")
    system = args.units
    reasons = report.no_result(case, out)
    nothing = all(out.get(k) is None or k in reasons for k in ("momentum", "energy"))
    paths = _solve_figures(args, case, out) if args.out and not nothing else []
    rows = _solve_rows(case, out)
    notes = report.status_notes(case, out, system)
    vehicles = report.vehicle_report(case, out, system)
    diffs = {} if reasons else _differences(rows)  # a column without a result is compared with nothing
    worst = max(diffs.values(), default=None)
    code = EXIT_NO_RESULT if nothing else EXIT_OK
    if args.json:
        emit_json(
            {
                "case": case.source,
                "title": case.title,
                "crashmc": crashmc.__version__,
                "units_system": system,
                "units": {f: unit(k, system) for f, _, k, _, _ in rows},
                "momentum": None if mom is None else {f: show(m, k, system) for f, _, k, m, _ in rows if m is not None},
                "energy": None if en is None else {f: show(e, k, system) for f, _, k, _, e in rows if e is not None},
                "status": {
                    "momentum": None if mom is None else status_name(mom),
                    "energy": None if en is None else status_name(en),
                },
                "no_result": reasons,
                "energy_from_momentum": bool(out.get("energy_from_momentum")),
                "largest_relative_difference": worst if out.get("energy_from_momentum") else None,
                "vehicles": report.vehicles_json(vehicles, system),
                "m_eff": None if en is None else show(en.m_eff, "mass", system),
                "notes": notes,
                "figures": [str(p) for p in paths],
            }
        )
        if nothing:
            _no_result_message(reasons)
        return code
    print(f"{case.title or case.source}")
    st = ", ".join(f"{k} {crashmc.Status(int(r.status)).name}" for k, r in (("momentum", mom), ("energy", en)) if r is not None)
    if nothing:
        # a table of undefined numbers would read as an answer: the status and why, instead
        print(f"status: {st}: no result")
        for n in notes[len(reasons) :]:
            print(f"note: {n}")
        _no_result_message(reasons)
        return code
    if out.get("energy_from_momentum"):
        print(
            "energy method fed the momentum result (docs/model.md §5): its energy loss, theta_e = PDOF_x + 90 deg and its "
            "separation velocity"
        )
    print(f"{'quantity':34s} {'unit':>7s} {'momentum':>12s} {'energy':>12s} {'diff %':>9s}")
    for f, label, kind, m, e in rows:
        ms = fmt(show(m, kind, system)) if m is not None else fmt(None)
        es = fmt(show(e, kind, system)) if e is not None else fmt(None)
        diff = _percent(diffs[f]) if f in diffs else ""
        print(f"{label:34s} {unit(kind, system):>7s} {ms} {es} {diff:>9s}")
    if out.get("energy_from_momentum") and worst is not None:
        st += f"; largest difference between the methods {_percent(worst)} %"
    elif worst is not None:
        st += (
            "; each method ran from its own inputs (not fed): the differences measure how far the momentum "
            "method's inputs and the energy method's evidence agree"
        )
    print(f"status: {st}")
    for n in notes:
        print(f"note: {n}")
    if "energy" not in reasons:  # the per-vehicle report is the energy method's
        report.print_vehicles(vehicles, en, system)
    for p in paths:
        print(f"wrote {p}")
    return code


def _solve_figures(args, case: Case, out: dict) -> list:
    en, mom = out.get("energy"), out.get("momentum")
    if en is None and mom is None:
        return []
    d = report.out_folder(args.out, "scene.png", args.force)
    g = workflow.geometry(case)
    dims = [(v.values.get("width", 1.8), v.values.get("a", 2.0), v.values.get("b", 2.5)) for v in case.vehicles]
    prof = [(v.crush["depths"], v.crush["positions"], v.crush["face"]) if v.crush else None for v in case.vehicles]
    result = en if en is not None and crashmc.is_valid(en.status) else mom
    speeds = (case.need("vehicle1.v"), case.need("vehicle2.v")) if result is mom else None
    make: dict[str, Callable[..., Any]] = {
        "scene": lambda pl: pl.scene(
            g, result, dims=dims, profiles=prof, system=args.units, theta_n=case.collision.get("theta_n"), speeds=speeds
        )
    }
    crush = out.get("crush")
    if crush is not None:
        for i in (1, 2):
            v = case.vehicles[i - 1]
            point = workflow.explicit_point(case, i)
            make[f"crush_profile{i}"] = lambda pl, i=i, v=v, point=point: pl.crush_profile(
                v.crush["depths"],
                v.crush["positions"],
                v.crush["face"],
                width=v.values["width"],
                a=v.values["a"],
                b=v.values["b"],
                alpha=float(getattr(crush, f"alpha{i}")),
                centroid=(float(getattr(crush, f"x{i}")), float(getattr(crush, f"y{i}"))),
                contact=point,
                system=args.units,
                title=f"vehicle {i}: crush profile",
            )
            s = v.stiffness
            A, B = workflow.stiffness_ab(case, i)
            make[f"stiffness{i}"] = lambda pl, i=i, s=s, A=A, B=B: pl.stiffness(
                kind="barrier" if "b0" in s else "energy_line" if "d0" in s else "ab",
                A=A,
                B=B,
                mass=s.get("test_mass"),
                width=s.get("test_width"),
                b0=s.get("b0"),
                b1=s.get("b1"),
                d0=s.get("d0"),
                d1=s.get("d1"),
                system=args.units,
                title=f"vehicle {i}: stiffness",
            )
    return report.figures(d, make, case=case.source)


# ---- Monte Carlo ----------------------------------------------------------------------------------


def _mc_kwargs(args) -> dict:
    return dict(threads=args.threads, **run_kwargs(args))


def run_kwargs(args) -> dict:
    """progress, checkpoint and client (a Dask client with --scheduler) of mc.run and
    infer.run from the command line; warns when --threads asks for more threads than cores."""
    scheduler = dask_scheduler(args)
    _check_threads(getattr(args, "threads", None), scheduler)
    kw: dict[str, Any] = dict(progress=args.progress, checkpoint=args.checkpoint)
    if scheduler is not None:
        from dask.distributed import Client

        kw["client"] = Client(scheduler)
    return kw


def _check_threads(threads: Optional[int], scheduler: Optional[str]) -> None:
    cores = os.cpu_count()
    if threads is None or cores is None or scheduler is not None or threads <= cores:
        return
    report.warn(
        f"--threads {threads} is more than the {cores} cores of this machine: the extra threads only take turns on "
        "the same cores, and the run is slower than with one thread per core; leave --threads out to use every core"
    )


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _confirm_long_run(args, case: Case) -> None:
    """Times a short pilot of the study and, when the whole would take longer than
    CONFIRM_SECONDS, says how long and asks (or, without a terminal, refuses unless --yes)."""
    from crashmc.mc.plan import MAX_SAMPLES

    n = args.samples if args.samples is not None else case.mc.get("samples", 100_000)
    pilot = 1 << 16
    if n <= 4 * pilot or n > MAX_SAMPLES or args.yes or args.checkpoint:
        return  # (a sample count out of range is refused by the study itself)
    t0 = time.perf_counter()
    workflow.run_mc(case, samples=pilot, seed=0, threads=args.threads)
    rate = pilot / max(time.perf_counter() - t0, 1e-9)
    estimate = n / rate
    if estimate <= CONFIRM_SECONDS:
        return
    msg = f"{n:,} samples would take about {_duration(estimate)} at {rate / 1e6:.1f} M samples/s"
    if sys.stdin is not None and sys.stdin.isatty() and not args.json:
        answer = input(f"crashmc: {msg}. Run it? [y/N] ")
        if answer.strip().lower() in ("y", "yes"):
            return
        raise KeyboardInterrupt
    raise InputError("--samples", f"{msg}; pass --yes to run it (or --checkpoint FILE to run it in resumable parts)", n)


def _run_mc(args, case: Case) -> int:
    kwargs = _mc_kwargs(args)
    _confirm_long_run(args, case)
    t0 = time.perf_counter()
    result = workflow.run_mc(case, samples=args.samples, seed=args.seed, **kwargs)
    dt = time.perf_counter() - t0
    why = _mc_no_result(case, result)
    paths = report.mc_report(case, result, args.units, args.out, args.force) if why is None else []
    if args.json:
        emit_json(
            dict(
                result.to_dict(),
                case=case.source,
                crashmc=crashmc.__version__,
                units=args.units,
                statistics=report.mc_summary(result, args.units),
                no_result=why,
                report=[str(p) for p in paths],
            )
        )
    else:
        report.print_mc(case, result, args.units, dt, table=why is None)
        for p in paths:
            print(f"wrote {p}")
    if not result.complete:
        return EXIT_INTERRUPTED
    if why is not None:
        print(f"crashmc: no result: {why}" + ("; no report written" if args.out else ""), file=sys.stderr)
        return EXIT_NO_RESULT
    return EXIT_OK


def _mc_no_result(case: Case, result) -> Optional[str]:
    """None when some sample gives a valid result; otherwise the statuses and, in words, what
    the most frequent one means (naming the vehicle when the nominal case shows it)."""
    if not result.complete or any(row["count"] for row in result.summary()):
        return None
    counts = sorted(((c, k) for k, c in result.status_counts.items() if c), reverse=True)
    if not counts:
        return None
    top = counts[0][1]
    why = report.NO_RESULT_WORDS.get(top, top.replace("_", " "))
    try:
        nominal = report.no_result(case, workflow.solve(case))
    except InputError:
        nominal = {}
    for reason in nominal.values():
        if reason.startswith(f"status {top}:"):
            why = reason.split(": ", 1)[1] + " (at the case's nominal values too)"
    spread = ", ".join(f"{k} {c:,}" for c, k in counts)
    return f"none of the {result.n:,} samples has a valid result ({spread}): {top}: {why}"


def cmd_mc(args) -> int:
    return _run_mc(args, load_case(args.case))


def _fresh_folder(base: str) -> str:
    """``base``, or ``base-2``, ``base-3``, … : the first that holds no report yet."""
    k, candidate = 1, Path(base)
    while (candidate / "summary.json").exists():
        k += 1
        candidate = Path(f"{base}-{k}")
    return str(candidate)


def _physics_check(system: str) -> bool:
    """The published table 4-1/4-2 through its case file, both methods side by side (§5,
    §11): the demo's first output, a check that the installed build computes the physics."""
    case = load_case("published_4_1")
    out = workflow.solve(case)
    mom, en = out["momentum"], out["energy"]
    worst = max(
        _relative(float(getattr(mom, f)), float(getattr(en, f)))
        for f in ("v1x_after", "v1y_after", "v2x_after", "v2y_after", "delta_v1", "delta_v2", "energy_loss")
    )
    worst = max(worst, _relative(case.need("vehicle1.v"), float(en.v1)), _relative(case.need("vehicle2.v"), float(en.v2)))
    print(
        f"physics check, published table 4-1/4-2 (docs/model.md §11): delta-V {show(mom.delta_v1, 'speed', system):.3f} / "
        f"{show(mom.delta_v2, 'speed', system):.3f} {unit('speed', system)} (published 22.860 / 26.126 mph); the energy "
        f"method fed the result recovers {show(en.v1, 'speed', system):.3f} / {show(en.v2, 'speed', system):.3f} "
        f"{unit('speed', system)}; largest difference between the methods {worst:.1e}"
    )
    return bool(mom.status == en.status == crashmc.Status.OK and worst < 1e-9)


def cmd_demo(args) -> int:
    case = load_case(DEMO_CASE)
    if args.out is None:
        args.out = _fresh_folder("crashmc-demo")
    if not args.json:
        if not _physics_check(args.units):
            print("crashmc: the physics check failed: this build does not reproduce the published table", file=sys.stderr)
            return EXIT_INTERNAL
        print("crashmc demo: the shipped ILLUSTRATIVE crash3 study (made-up vehicles and uncertainties, not a real collision)")
    return _run_mc(args, case)


# ---- sweeps and the force direction (§9) -----------------------------------------------------------


def cmd_sweep(args) -> int:
    case = load_case(args.case)
    grid, r = workflow.sweep(case, points=args.points, over=args.over)
    _, _, source = workflow.energy_source(case)
    system = args.units
    name = "theta_e" if args.over == "theta_e" else "theta"
    if args.out:
        d = report.out_folder(args.out, f"sweep_{name}.png", args.force)
        marker, theta_e = case.collision.get(name), case.collision.get("theta_e")
        for p in report.figures(
            d,
            {f"sweep_{name}": lambda pl: pl.sweep(grid, r, theta_e=theta_e, system=system, over=args.over, marker=marker)},
            case=case.source,
        ):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    cols = ("delta_v1", "delta_v2", "v1", "v2", "closing_speed_before", "closing_speed_after", "speed_amplification")
    statuses = [crashmc.Status(int(s)).name.lower() for s in np.atleast_1d(r.status)]
    valid = [report.has_result(s) for s in np.atleast_1d(r.status)]
    why = None
    if not any(valid):
        counts = {k: statuses.count(k) for k in dict.fromkeys(statuses)}
        top = max(counts, key=counts.__getitem__)
        why = (
            f"no {name} of the {len(statuses):,} in 0-360 deg gives a valid result "
            f"({', '.join(f'{k} {c:,}' for k, c in counts.items())}): {top}: {report.NO_RESULT_WORDS.get(top, top)}"
        )
    if args.json:
        emit_json(
            {
                "case": case.source,
                "over": name,
                "energy_from": source,
                "units": {c: unit(FIELDS[c][1], system) for c in cols} | {name: "deg"},
                name: np.degrees(grid),
                **{c: units.to_display(getattr(r, c), FIELDS[c][1], system)[0] for c in cols},
                "status": statuses,
                "no_result": why,
            }
        )
    if why is not None:
        print(f"crashmc: no result: {why}", file=sys.stderr)
        return EXIT_NO_RESULT
    if args.json:
        return EXIT_OK
    print(
        f"{case.title or case.source}: outputs as {name} sweeps 0-360 deg (speeds in {unit('speed', system)}; energy from {source})"
    )
    print(f"{name:>8s} " + " ".join(f"{c:>20s}" for c in cols) + "  status")
    for k, te in enumerate(grid):
        vals = " ".join(f"{show(getattr(r, c)[k], FIELDS[c][1], system):20.3f}" for c in cols)
        print(f"{math.degrees(te):8.1f} {vals}  {crashmc.Status(int(r.status[k])).name.lower()}")
    return EXIT_OK


#: find-pdof's heading options (deg CCW from vehicle 1's heading)
HEADING_OPTIONS = ("heading_after1", "heading_after2", "closing_heading", "separation_heading")
#: a --speed-ratio above this is warned about: one vehicle would be nearly at rest
SPEED_RATIO_PLAUSIBLE = 20.0


def _check_find_pdof_options(args) -> None:
    """find-pdof's evidence as the user typed it: a heading must be finite and is warned about
    beyond one turn (±360 deg); --speed-ratio must be finite and > 0 and is warned about above
    :data:`SPEED_RATIO_PLAUSIBLE` (both as :class:`crashmc.PlausibilityWarning`)."""
    for k in HEADING_OPTIONS:
        v = getattr(args, k, None)
        if v is None:
            continue
        option = "--" + k.replace("_", "-")
        if not math.isfinite(v):
            raise InputError(option, "must be finite (deg CCW from vehicle 1's heading)", v)
        if abs(v) > 360.0:
            wrapped = math.remainder(v, 360.0)
            warnings.warn(
                PlausibilityWarning(
                    option,
                    f"{v:g} deg",
                    f"is outside one turn [-360, 360 deg]: a direction in deg CCW from vehicle 1's heading, read as "
                    f"{wrapped:g} deg (a value in other units, or a typing error?)",
                ),
                stacklevel=2,
            )
    r = getattr(args, "speed_ratio", None)
    if r is None:
        return
    if not (math.isfinite(r) and r > 0):
        raise InputError(
            "--speed-ratio",
            "must be finite and > 0 (|v2| / |v1|; a vehicle at rest is a known speed: give it as vehicle1.v or vehicle2.v "
            "in the case and run crashmc solve)",
            r,
        )
    if r > SPEED_RATIO_PLAUSIBLE:
        warnings.warn(
            PlausibilityWarning(
                "--speed-ratio",
                f"{r:g}",
                f"is above {SPEED_RATIO_PLAUSIBLE:g}: vehicle 2 would move over {SPEED_RATIO_PLAUSIBLE:g} times as fast as "
                f"vehicle 1, which would be nearly at rest (the ratio is |v2| / |v1|; for |v1| / |v2| = {r:g} give "
                f"{1 / r:.3g})",
            ),
            stacklevel=2,
        )


def cmd_find_pdof(args) -> int:
    _check_find_pdof_options(args)
    case = load_case(args.case)
    evidence = {k: getattr(args, k) for k in HEADING_OPTIONS if getattr(args, k) is not None}
    evidence = {k: math.radians(v) for k, v in evidence.items()}
    if args.speed_ratio is not None:
        evidence["speed_ratio"] = args.speed_ratio
    if len(evidence) != 1:
        raise InputError(
            "evidence",
            "must be exactly one of --speed-ratio, --heading-after1, --heading-after2, --closing-heading, "
            f"--separation-heading (given: {len(evidence)})",
            show_value=False,
        )
    roots = workflow.find_pdof(case, **evidence)
    _, _, source = workflow.energy_source(case)
    r = roots.result
    system = args.units
    rows = []
    for k, te in enumerate(roots.theta_e):
        rows.append(
            dict(
                theta_e_deg=math.degrees(te),
                pdof_cw_deg=units.theta_e_to_pdof_cw_deg(te),
                clock=units.theta_e_to_clock(te),
                v1=show(r.v1[k], "speed", system),
                v2=show(r.v2[k], "speed", system),
                delta_v1=show(r.delta_v1[k], "speed", system),
                delta_v2=show(r.delta_v2[k], "speed", system),
                status=crashmc.Status(int(r.status[k])).name.lower(),
            )
        )
    if args.json:
        emit_json(
            {
                "case": case.source,
                "evidence": {k: (v if k == "speed_ratio" else math.degrees(v)) for k, v in evidence.items()},
                "energy_from": source,
                "units": {"speed": unit("speed", system), "angles": "deg"},
                "roots": rows,
            }
        )
    if not rows:
        print(
            "crashmc: no result: no force direction theta_e in 0-360 deg gives this evidence with the case's inputs: "
            "check the evidence's value and sign convention (deg CCW from vehicle 1's heading), and the case",
            file=sys.stderr,
        )
        return EXIT_NO_RESULT
    if args.json:
        return EXIT_OK
    print(f"{case.title or case.source}: {len(rows)} force direction(s) satisfy the evidence (energy from {source})")
    u = unit("speed", system)
    print(
        f"{'theta_e deg':>12s} {'PDOF cw':>9s} {'clock':>6s} {'v1 ' + u:>11s} {'v2 ' + u:>11s} {'dV1 ' + u:>11s} {'dV2 ' + u:>11s}  status"
    )
    for row in rows:
        print(
            f"{row['theta_e_deg']:12.3f} {row['pdof_cw_deg']:9.1f} {row['clock']:6.2f} {row['v1']:11.3f} {row['v2']:11.3f} "
            f"{row['delta_v1']:11.3f} {row['delta_v2']:11.3f}  {row['status']}"
        )
    return EXIT_OK


def cmd_figure(args) -> int:
    """Figures that need no case: the §8 energy partition of the thesis's example."""
    d = report.out_folder(args.out, f"{args.name}.png", args.force)
    for p in report.figures(d, {args.name: lambda pl: pl.energy_partition_thesis_example(system=args.units)}, case="(none)"):
        print(f"wrote {p}")
    return EXIT_OK


def cmd_cases(args) -> int:
    names = shipped_cases()
    if args.json:
        emit_json({"cases": [{"name": n, "title": load_case(n).title} for n in names]})
    else:
        width = max(map(len, names), default=0) + 2
        for n in names:
            print(f"{n:{width}s}{load_case(n).title}")
    return EXIT_OK
