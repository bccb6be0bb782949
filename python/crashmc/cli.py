"""The ``crashmc`` command line: demo, solve, mc, sweep and find-pdof on case files.

Exit codes: 0 success, 2 bad input (case file, arguments, output folder), 3 internal failure,
130 interrupted. ``--json`` prints machine-readable output; ``--units us|si`` picks the units
of printed tables (JSON always carries its units).
"""

from __future__ import annotations

import argparse
import csv
import importlib.resources
import io
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Optional

import numpy as np

import crashmc
from crashmc import units, workflow
from crashmc.case import Case, CaseError, load, loads
from crashmc.errors import InputError

EXIT_OK, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 2, 3, 130

# printed quantities: field -> (label, kind)
FIELDS = {
    "v1": ("pre-impact speed, vehicle 1", "speed"), "v2": ("pre-impact speed, vehicle 2", "speed"),
    "v1x_after": ("post-impact Vx, vehicle 1", "speed"), "v1y_after": ("post-impact Vy, vehicle 1", "speed"),
    "v2x_after": ("post-impact Vx, vehicle 2", "speed"), "v2y_after": ("post-impact Vy, vehicle 2", "speed"),
    "omega1_after": ("post-impact yaw rate 1", "yaw_rate"), "omega2_after": ("post-impact yaw rate 2", "yaw_rate"),
    "delta_v1": ("delta-V, vehicle 1", "speed"), "delta_v2": ("delta-V, vehicle 2", "speed"),
    "energy_loss": ("energy dissipated", "energy"), "energy": ("crush energy, both vehicles", "energy"),
    "energy1": ("crush energy, vehicle 1", "energy"), "energy2": ("crush energy, vehicle 2", "energy"),
    "bes1": ("BES, vehicle 1", "speed"), "bes2": ("BES, vehicle 2", "speed"),
    "pdof_x": ("impulse direction PDOF_x", "angle"),
    "closing_speed_before": ("closing speed on impulse line", "speed"),
    "closing_speed_after": ("separating speed on impulse line", "speed"),
    "closing_vx": ("closing velocity x", "speed"), "closing_vy": ("closing velocity y", "speed"),
    "separation_vx": ("separation velocity x", "speed"), "separation_vy": ("separation velocity y", "speed"),
}
SOLVE_ROWS = ("v1", "v2", "v1x_after", "v1y_after", "v2x_after", "v2y_after", "omega1_after", "omega2_after",
              "delta_v1", "delta_v2", "energy_loss", "pdof_x", "closing_speed_before", "closing_vx", "closing_vy")
DEMO_CASE = "illustrative_crash3"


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


def _show(value: float, kind: str, system: str) -> tuple[float, str]:
    v, label = units.to_display(value, kind, system)
    return float(v), label


def _fmt(x: float) -> str:
    return f"{x:12.3f}" if math.isfinite(x) and abs(x) < 1e7 else f"{x:12.5g}"


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _emit_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, default=_json_default, allow_nan=True))


# ---- subcommands ------------------------------------------------------------------------------

def cmd_solve(args) -> int:
    case = load_case(args.case)
    out = workflow.solve(case)
    mom, en = out.get("momentum"), out.get("energy")
    if args.out and en is not None:
        d = _out_folder(args.out, "scene.png", args.force)
        g = workflow.geometry(case) if not workflow.has_crush(case) else workflow.energy_geometry(case)[0]
        dims = [(v.values.get("width", 1.8), v.values.get("a", 2.0), v.values.get("b", 2.5)) for v in case.vehicles]
        prof = [(v.crush["depths"], v.crush["positions"], v.crush["face"]) if v.crush else None for v in case.vehicles]
        for p in _figures(d, {"scene": lambda pl: pl.scene(g, en, dims=dims, profiles=prof, system=args.units)}, case=case.source):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    system = args.units
    rows = []
    for f in SOLVE_ROWS:
        label, kind = FIELDS[f]
        m = None if mom is None else (case.need(f"vehicle{f[1]}.v") if f in ("v1", "v2") else getattr(mom, f, None))
        e = None if en is None else getattr(en, f, None)
        if f == "energy_loss" and e is None and en is not None:
            e = getattr(en, "energy", None)
        rows.append((f, label, kind, m, e))
    if args.json:
        unit = {f: units.KINDS[k][0 if system == "si" else 1] for f, _, k, _, _ in rows}
        _emit_json({"case": case.source, "title": case.title, "units": unit, "crashmc": crashmc.__version__,
                    "momentum": None if mom is None else {f: _show(m, k, system)[0] for f, _, k, m, _ in rows if m is not None},
                    "energy": None if en is None else {f: _show(e, k, system)[0] for f, _, k, _, e in rows if e is not None},
                    "status": {"momentum": None if mom is None else crashmc.Status(int(mom.status)).name.lower(),
                               "energy": None if en is None else crashmc.Status(int(en.status)).name.lower()},
                    "energy_from_momentum": bool(out.get("energy_from_momentum"))})
        return EXIT_OK
    print(f"{case.title or case.source}")
    src = " (fed the momentum result, MODEL.md §5)" if out.get("energy_from_momentum") else ""
    print(f"{'quantity':34s} {'unit':>7s} {'momentum':>12s} {'energy':>12s} {'difference':>12s}")
    worst = 0.0
    for f, label, kind, m, e in rows:
        ms = _fmt(_show(m, kind, system)[0]) if m is not None else f"{'-':>12s}"
        es = _fmt(_show(e, kind, system)[0]) if e is not None else f"{'-':>12s}"
        diff = ""
        if m is not None and e is not None and math.isfinite(m) and math.isfinite(e):
            d = abs(m - e) / max(abs(m), abs(e), 1e-12)
            worst = max(worst, d)
            diff = f"{d:12.1e}"
        print(f"{label:34s} {_show(0.0, kind, system)[1]:>7s} {ms} {es} {diff:>12s}")
    st = ", ".join(f"{k} {crashmc.Status(int(r.status)).name}" for k, r in (("momentum", mom), ("energy", en)) if r is not None)
    print(f"status: {st}" + (f"; largest relative difference between the methods {worst:.1e}" if mom is not None and en is not None else "") + src)
    return EXIT_OK


def _mc_kwargs(args) -> dict:
    kw: dict[str, Any] = dict(threads=args.threads, progress=args.progress, checkpoint=args.checkpoint)
    if args.engine == "dask":
        if not args.scheduler:
            raise InputError("--scheduler", "is required with --engine dask", show_value=False)
        from dask.distributed import Client

        kw["engine"] = Client(args.scheduler)
    return kw


def _mc_summary(result, system: str) -> dict:
    rows = {}
    for r in result.summary():
        label, kind = FIELDS.get(r["output"], (r["output"], "dimensionless"))
        factor_unit = _show(1.0, kind, system)
        conv = lambda x: _show(x, kind, system)[0]  # noqa: E731
        rows[r["output"]] = dict(label=label, unit=factor_unit[1], count=r["count"], mean=conv(r["mean"]), std=conv(r["std"]),
                                 p5=conv(r["p5"]), p50=conv(r["p50"]), p95=conv(r["p95"]))
    return rows


def _print_mc(case: Case, result, system: str, seconds: Optional[float] = None) -> None:
    rate = f", {result.n / seconds / 1e6:.1f} M samples/s" if seconds else ""
    print(f"{case.title or case.source}: {result.n:,} samples, seed {result.seed}, model {result.model}{rate}"
          + ("" if result.complete else "  [INCOMPLETE: interrupted]"))
    print("status: " + ", ".join(f"{k} {v:,}" for k, v in result.status_counts.items() if v))
    print(f"{'quantity':34s} {'unit':>7s} {'p5':>12s} {'p50':>12s} {'p95':>12s} {'mean':>12s}")
    for row in _mc_summary(result, system).values():
        print(f"{row['label']:34s} {row['unit']:>7s} {_fmt(row['p5'])} {_fmt(row['p50'])} {_fmt(row['p95'])} {_fmt(row['mean'])}")


def _out_folder(out_dir: str, marker: str, force: bool) -> Path:
    """The report folder, created if needed; refuses one that already holds ``marker``
    unless ``force`` (a report is never overwritten silently)."""
    d = Path(out_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", f"cannot be created ({exc.strerror})", str(d)) from None
    if (d / marker).exists() and not force:
        raise InputError("--out", f"already holds a report ({marker}); use --force to replace it", str(d))
    if not os.access(d, os.W_OK):
        raise InputError("--out", "is not writable", str(d))
    return d


def _atomic_write(path: Path, text: str) -> None:
    """Write a temporary file beside ``path``, then rename: never a half-written report."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a report is meant to be shared
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError("--out", f"is not writable ({exc.strerror})", str(path.parent)) from None


def _figures(d: Path, make: dict, **provenance) -> list[Path]:
    """Render each figure (PNG and SVG); without matplotlib, say so and skip them."""
    try:
        from crashmc import plots
    except ImportError:  # pragma: no cover - plots itself imports matplotlib lazily
        return []
    try:
        plots._plt()
    except ImportError:
        print("crashmc: figures skipped: install matplotlib (pip install 'crashmc[plot]')", file=sys.stderr)
        return []
    paths = []
    for name, build in make.items():
        paths += plots.save(build(plots), d, name, version=crashmc.__version__, **provenance)
    return paths


def _report(case: Case, result, system: str, out_dir: Optional[str], force: bool) -> list[Path]:
    """summary.json, summary.csv and the ΔV/speed histograms, each recording the crashmc
    version, the case, the seed and the sample count."""
    if out_dir is None:
        return []
    d = _out_folder(out_dir, "summary.json", force)
    stats = _mc_summary(result, system)
    payload = dict(crashmc=crashmc.__version__, case=case.source, title=case.title, seed=result.seed, samples=result.n,
                   samples_requested=result.n_requested, complete=result.complete, model=result.model,
                   status_counts=result.status_counts, units=system, statistics=stats)
    before = set(d.iterdir())
    try:
        return _write_report(d, case, result, system, stats, payload)
    except BaseException:
        # A failed report leaves no files of its own behind (each file is atomic, and the
        # summary.json marker comes last, so a folder without it never looks complete).
        for p in set(d.iterdir()) - before:
            p.unlink(missing_ok=True)
        raise


def _write_report(d: Path, case: Case, result, system: str, stats: dict, payload: dict) -> list[Path]:
    buf = io.StringIO()
    buf.write(f"# crashmc {crashmc.__version__}, case {case.source}, seed {result.seed}, {result.n} samples, units {system}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["output", "label", "unit", "count", "mean", "std", "p5", "p50", "p95"])
    for k, v in stats.items():
        w.writerow([k, v["label"], v["unit"], v["count"], *(repr(v[c]) for c in ("mean", "std", "p5", "p50", "p95"))])
    _atomic_write(d / "summary.csv", buf.getvalue())
    figs = _figures(d, {"mc_histograms": lambda p: p.mc_histograms(result, system=system)},
                    case=case.source, seed=result.seed, samples=result.n)
    _atomic_write(d / "summary.json", json.dumps(payload, indent=2, default=_json_default))
    return [d / "summary.json", d / "summary.csv", *figs]


def _run_mc(args, case: Case) -> int:
    import time

    t0 = time.perf_counter()
    result = workflow.run_mc(case, samples=args.samples, seed=args.seed, **_mc_kwargs(args))
    dt = time.perf_counter() - t0
    paths = _report(case, result, args.units, args.out, args.force)
    if args.json:
        _emit_json(dict(result.to_dict(), case=case.source, crashmc=crashmc.__version__, units=args.units,
                        statistics=_mc_summary(result, args.units), report=[str(p) for p in paths]))
    else:
        _print_mc(case, result, args.units, dt)
        for p in paths:
            print(f"wrote {p}")
    return EXIT_OK if result.complete else EXIT_INTERRUPTED


def cmd_mc(args) -> int:
    return _run_mc(args, load_case(args.case))


def _fresh_folder(base: str) -> str:
    """``base``, or ``base-2``, ``base-3``, … : the first that holds no report yet."""
    k, candidate = 1, Path(base)
    while (candidate / "summary.json").exists():
        k += 1
        candidate = Path(f"{base}-{k}")
    return str(candidate)


def cmd_demo(args) -> int:
    case = load_case(DEMO_CASE)
    if args.out is None:
        args.out = _fresh_folder("crashmc-demo")
    if not args.json:
        print("crashmc demo: the shipped ILLUSTRATIVE crash3 study (made-up vehicles and uncertainties, not a real collision)")
    return _run_mc(args, case)


def cmd_sweep(args) -> int:
    case = load_case(args.case)
    grid, r = workflow.sweep(case, points=args.points)
    if args.out:
        d = _out_folder(args.out, "sweep.png", args.force)
        for p in _figures(d, {"sweep": lambda pl: pl.sweep(grid, r, theta_e=case.collision.get("theta_e"), system=args.units)},
                          case=case.source):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    cols = ("delta_v1", "delta_v2", "v1", "v2", "closing_speed_before", "closing_speed_after")
    system = args.units
    if args.json:
        _emit_json({"case": case.source, "units": {c: _show(0, FIELDS[c][1], system)[1] for c in cols} | {"theta_e": "deg"},
                    "theta_e": np.degrees(grid), **{c: units.to_display(getattr(r, c), FIELDS[c][1], system)[0] for c in cols},
                    "status": [crashmc.Status(int(s)).name.lower() for s in r.status]})
        return EXIT_OK
    unit = _show(0, "speed", system)[1]
    print(f"{case.title or case.source}: outputs as theta_e sweeps 0-360 deg (speeds in {unit})")
    print(f"{'theta_e':>8s} " + " ".join(f"{c:>20s}" for c in cols) + "  status")
    for k, te in enumerate(grid):
        vals = " ".join(f"{float(units.to_display(getattr(r, c)[k], FIELDS[c][1], system)[0]):20.3f}" for c in cols)
        print(f"{math.degrees(te):8.1f} {vals}  {crashmc.Status(int(r.status[k])).name.lower()}")
    return EXIT_OK


def cmd_find_pdof(args) -> int:
    case = load_case(args.case)
    evidence = {k: getattr(args, k) for k in ("heading_after1", "heading_after2", "closing_heading", "separation_heading")
                if getattr(args, k) is not None}
    evidence = {k: math.radians(v) for k, v in evidence.items()}
    if args.speed_ratio is not None:
        evidence["speed_ratio"] = args.speed_ratio
    if len(evidence) != 1:
        raise InputError("evidence", "give exactly one of --speed-ratio, --heading-after1, --heading-after2, "
                                     "--closing-heading, --separation-heading", show_value=False)
    roots = workflow.find_pdof(case, **evidence)
    r = roots.result
    system = args.units
    rows = []
    for k, te in enumerate(roots.theta_e):
        rows.append(dict(theta_e_deg=math.degrees(te), pdof_cw_deg=units.theta_e_to_pdof_cw_deg(te), clock=units.theta_e_to_clock(te),
                         v1=_show(r.v1[k], "speed", system)[0], v2=_show(r.v2[k], "speed", system)[0],
                         delta_v1=_show(r.delta_v1[k], "speed", system)[0], delta_v2=_show(r.delta_v2[k], "speed", system)[0],
                         status=crashmc.Status(int(r.status[k])).name.lower()))
    if args.json:
        _emit_json({"case": case.source, "evidence": {k: (v if k == "speed_ratio" else math.degrees(v)) for k, v in evidence.items()},
                    "units": {"speed": _show(0, "speed", system)[1], "angles": "deg"}, "roots": rows})
        return EXIT_OK
    print(f"{case.title or case.source}: {len(rows)} force direction(s) satisfy the evidence")
    unit = _show(0, "speed", system)[1]
    print(f"{'theta_e deg':>12s} {'PDOF cw':>9s} {'clock':>6s} {'v1 ' + unit:>11s} {'v2 ' + unit:>11s} {'dV1 ' + unit:>11s} {'dV2 ' + unit:>11s}  status")
    for row in rows:
        print(f"{row['theta_e_deg']:12.3f} {row['pdof_cw_deg']:9.1f} {row['clock']:6.2f} {row['v1']:11.3f} {row['v2']:11.3f} "
              f"{row['delta_v1']:11.3f} {row['delta_v2']:11.3f}  {row['status']}")
    return EXIT_OK


def cmd_cases(args) -> int:
    names = shipped_cases()
    if args.json:
        _emit_json(names)
    else:
        for n in names:
            print(f"{n:24s} {load_case(n).title}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--units", choices=("us", "si"), default="us", help="units of printed tables (default: us)")
    common.add_argument("--json", action="store_true", help="machine-readable output")
    p = argparse.ArgumentParser(prog="crashmc", description="Impact-phase reconstruction of two-vehicle collisions (MODEL.md).",
                                parents=[common])
    p.add_argument("--version", action="version", version=f"crashmc {crashmc.__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def mc_options(sp, samples_default=None):
        sp.add_argument("--samples", type=int, default=samples_default, help="number of samples (default: the case's [mc] samples)")
        sp.add_argument("--seed", type=int, default=None, help="random seed (default: the case's [mc] seed)")
        sp.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
        sp.add_argument("--engine", choices=("local", "dask"), default="local")
        sp.add_argument("--scheduler", help="Dask scheduler address, with --engine dask")
        sp.add_argument("--checkpoint", help="checkpoint file: resume from it, update it after every call")
        sp.add_argument("--progress", action="store_true", help="show a progress bar")
        sp.add_argument("--out", help="folder for the report (summary.json)")
        sp.add_argument("--force", action="store_true", help="replace an existing report in --out")

    d = sub.add_parser("demo", parents=[common], help="the Monte Carlo study of the shipped illustrative case")
    mc_options(d)
    d.set_defaults(func=cmd_demo)
    s = sub.add_parser("solve", parents=[common], help="both methods, side by side")
    s.add_argument("case")
    s.add_argument("--out", help="folder for the scene diagram (PNG and SVG)")
    s.add_argument("--force", action="store_true", help="replace an existing figure in --out")
    s.set_defaults(func=cmd_solve)
    m = sub.add_parser("mc", parents=[common], help="Monte Carlo study of a case's uncertainty")
    m.add_argument("case")
    mc_options(m)
    m.set_defaults(func=cmd_mc)
    w = sub.add_parser("sweep", parents=[common], help="every output as theta_e goes 0-360 deg (MODEL.md §9)")
    w.add_argument("case")
    w.add_argument("--points", type=int, default=37)
    w.add_argument("--out", help="folder for the sweep figure (PNG and SVG)")
    w.add_argument("--force", action="store_true", help="replace an existing figure in --out")
    w.set_defaults(func=cmd_sweep)
    f = sub.add_parser("find-pdof", parents=[common], help="force directions that satisfy scene evidence (MODEL.md §9)")
    f.add_argument("case")
    f.add_argument("--speed-ratio", type=float, help="|v2| / |v1|")
    for name in ("heading-after1", "heading-after2", "closing-heading", "separation-heading"):
        f.add_argument(f"--{name}", type=float, metavar="DEG")
    f.set_defaults(func=cmd_find_pdof)
    c = sub.add_parser("cases", parents=[common], help="list the shipped case files")
    c.set_defaults(func=cmd_cases)
    return p


def main(argv: Optional[list[str]] = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for usage errors, 0 for --help/--version
        return int(exc.code or 0)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"crashmc: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("crashmc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the exit code must tell an internal failure apart
        print(f"crashmc: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
