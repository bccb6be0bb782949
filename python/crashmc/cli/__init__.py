"""The ``crashmc`` command line (also ``python -m crashmc``): demo, solve, mc, sweep,
find-pdof, nhtsa, reconstruct, figure and cases.

Exit codes:

* 0: success, also a partial result (one method gives numbers, the other says in words why it
  gives none), and when the reader of stdout goes away (``| head``);
* 2: bad input: a case file, an argument or an output folder, and with ``--strict`` an
  implausible input;
* 3: an internal failure (a bug);
* 4: the run finished but gave no valid result (every method's status, or every sample's,
  leaves the outputs undefined, a sweep with no valid angle, no force direction that
  satisfies the evidence): stderr says which status and what to check;
* 5: a reconstruction finished but is flagged (evidence in conflict with the model or the
  prior, or a sampler problem): the report says which item pulls;
* 130: interrupted.

Global options, before or after the subcommand: ``--json`` prints machine-readable output
(each JSON object carries a ``warnings`` list); ``--units us|si|metric`` picks the units of
printed tables and figures (JSON says which); ``--strict`` refuses an input outside the range
real vehicles and crashes take (a :class:`crashmc.PlausibilityWarning`, printed as
``crashmc: warning: ...`` without it) with exit 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from typing import Optional

import crashmc
from crashmc.cli import options, report
from crashmc.cli.commands import (
    DEMO_CASE,
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_NO_RESULT,
    EXIT_OK,
    MAX_POINTS,
    cmd_cases,
    cmd_demo,
    cmd_figure,
    cmd_find_pdof,
    cmd_mc,
    cmd_solve,
    cmd_sweep,
    load_case,
    shipped_cases,
)
from crashmc.errors import InputError, PlausibilityWarning
from crashmc.units import SYSTEMS

__all__ = [
    "DEMO_CASE",
    "EXIT_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_NO_RESULT",
    "EXIT_OK",
    "build_parser",
    "load_case",
    "main",
    "shipped_cases",
]


def _points(text: str) -> int:
    """A sweep's number of angles: a whole number as :func:`options.count` reads it, from 2 to
    :data:`MAX_POINTS`."""
    try:
        value = options.count(text)
    except argparse.ArgumentTypeError:
        value = 0
    if not 2 <= value <= MAX_POINTS:
        raise argparse.ArgumentTypeError(f"must be a whole number from 2 to {MAX_POINTS:,}, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    def common(defaults: bool) -> argparse.ArgumentParser:
        # The subcommands' copy leaves an option unset unless given there, so that one given
        # before the subcommand is kept (argparse would otherwise reset it to the default).
        c = argparse.ArgumentParser(add_help=False)
        c.add_argument(
            "--units",
            choices=SYSTEMS,
            default="us" if defaults else argparse.SUPPRESS,
            help="units of printed tables and figures (default: us)",
        )
        c.add_argument(
            "--json", action="store_true", default=False if defaults else argparse.SUPPRESS, help="machine-readable output"
        )
        c.add_argument(
            "--strict",
            action="store_true",
            default=False if defaults else argparse.SUPPRESS,
            help="refuse an input outside the range real vehicles and crashes take (exit 2) instead of warning",
        )
        return c

    shared = common(False)
    p = argparse.ArgumentParser(
        prog="crashmc",
        description="Impact-phase reconstruction of two-vehicle collisions (docs/model.md).",
        parents=[common(True)],
    )
    p.add_argument("--version", action="version", version=f"crashmc {crashmc.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    case_help = "case file (TOML) or the name of a shipped case (crashmc cases lists them)"

    def mc_options(sp):
        options.add_run_options(
            sp,
            samples="number of samples",
            samples_default="the case's [mc] samples, else 1e5",
            seed="the case's [mc] seed, else 0",
            runs="the samples",
            checkpoint="group of sample blocks",
            out="the report (summary.json, summary.csv, histograms)",
            report=True,
        )

    d = sub.add_parser(
        "demo", parents=[shared], help="the physics check and the Monte Carlo study of the shipped illustrative case"
    )
    mc_options(d)
    d.set_defaults(func=cmd_demo)
    s = sub.add_parser("solve", parents=[shared], help="both methods, side by side, with the per-vehicle report")
    s.add_argument("case", help=case_help)
    s.add_argument("--out", help="folder for the figures: scene, crush profiles, stiffness (PNG and SVG)")
    s.add_argument("--force", action="store_true", help="replace existing figures in --out")
    s.set_defaults(func=cmd_solve)
    m = sub.add_parser("mc", parents=[shared], help="Monte Carlo study of a case's uncertainty")
    m.add_argument("case", help=case_help)
    mc_options(m)
    m.set_defaults(func=cmd_mc)
    w = sub.add_parser("sweep", parents=[shared], help="every output as theta_e (or theta) goes 0-360 deg (§9)")
    w.add_argument("case", help=case_help)
    w.add_argument("--over", choices=("theta_e", "theta"), default="theta_e", help="the swept angle (default theta_e)")
    w.add_argument(
        "--points",
        type=_points,
        default=361,
        help=f"number of evenly spaced angles over 0-360 deg, both ends included, e.g. 721 or 1e4 (2 to {MAX_POINTS:,}; "
        "default 361)",
    )
    w.add_argument("--out", help="folder for the sweep figure (PNG and SVG)")
    w.add_argument("--force", action="store_true", help="replace an existing figure in --out")
    w.set_defaults(func=cmd_sweep)
    f = sub.add_parser("find-pdof", parents=[shared], help="force directions that satisfy scene evidence (§9)")
    f.add_argument("case", help=case_help)
    f.add_argument(
        "--speed-ratio",
        type=float,
        metavar="RATIO",
        help="|v2| / |v1|, the ratio of the pre-impact speeds (> 0; warned above 20)",
    )
    for name, what in (
        ("heading-after1", "vehicle 1's post-impact direction of travel"),
        ("heading-after2", "vehicle 2's post-impact direction of travel"),
        ("closing-heading", "the heading of the closing velocity"),
        ("separation-heading", "the heading of the separation velocity"),
    ):
        f.add_argument(
            f"--{name}", type=float, metavar="DEG", help=f"{what}, deg CCW from vehicle 1's heading (warned beyond one turn)"
        )
    f.set_defaults(func=cmd_find_pdof)
    from crashmc.cli.nhtsa import add_parser as add_nhtsa

    add_nhtsa(sub, shared)
    from crashmc.cli.reconstruct import add_parser as add_reconstruct

    add_reconstruct(sub, shared)
    g = sub.add_parser(
        "figure", parents=[shared], help="figures without a case: the §8 energy partition of the published example"
    )
    g.add_argument("name", choices=("partition",), help="the figure: partition, the §8 energy partition of the published example")
    g.add_argument("--out", required=True, help="folder for the figure (PNG and SVG)")
    g.add_argument("--force", action="store_true", help="replace an existing figure in --out")
    g.set_defaults(func=cmd_figure)
    c = sub.add_parser("cases", parents=[shared], help="list the shipped case files")
    c.set_defaults(func=cmd_cases)
    return p


def main(argv: Optional[list[str]] = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for usage errors, 0 for --help/--version
        return int(exc.code or 0)
    try:
        with warnings.catch_warnings():
            report.watch_warnings(strict=bool(getattr(args, "strict", False)))
            code = args.func(args)
        sys.stdout.flush()
        return code
    except PlausibilityWarning as exc:  # --strict: the warning filter raised it
        print(f"crashmc: error: {exc} (--strict)", file=sys.stderr)
        return EXIT_INPUT
    except InputError as exc:
        print(f"crashmc: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("crashmc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader of stdout went away (crashmc solve … | head): not a failure of ours;
        # point stdout at /dev/null so the interpreter's final flush does not complain
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the exit code must tell an internal failure apart
        print(f"crashmc: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
