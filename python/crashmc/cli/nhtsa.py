"""``crashmc nhtsa FILE``: a crash test's summary, measured ΔV, barrier figures and stiffness (§12).

The command line over :mod:`crashmc.nhtsa` (the reader, signals, stiffness, analysis and case
export, which import nothing of :mod:`crashmc.cli`). Registered by :func:`add_parser`;
:func:`cmd_nhtsa` runs it. Options: ``--b0`` (no-damage
speeds of the stiffness table, in mph; repeatable), ``--sill-spacing`` (m), ``--out DIR``
(figures, PNG and SVG), ``--case OUT.toml`` (a case file of the test), and from the common
parent ``--units us|si|metric`` (text, figures and JSON alike) and ``--json``. FILE may also
name a shipped test by number or file name (``10146``, ``v07292.zip``). Every vector is in
crashmc's frame (docs/model.md §1: x right, y forward, the vehicle's axes at contact), named.

``--case`` refuses an existing file unless ``--force`` and a folder that does not exist; every
value of the case file that the test does not measure carries a comment saying what was
assumed. Options outside the range real tests take (``--sill-spacing`` outside 0.5-3 m, a
``--b0`` outside the case files' envelope) and crush depths that contradict the test's own
numbers (negative, deeper than its listed maximum crush) are reported as
:class:`crashmc.PlausibilityWarning`, as ``crashmc: warning: ...`` on the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import warnings
from typing import Optional

import numpy as np

import crashmc
from crashmc import fields, units
from crashmc.cli.report import emit_json
from crashmc.errors import InputError, PlausibilityWarning
from crashmc.figures.nhtsa import crash_test_figures as figures
from crashmc.nhtsa.analysis import analyze, public
from crashmc.nhtsa.case_export import _LD, DISPLAY, _case_target, crush_warning, write_case
from crashmc.nhtsa.reader import CrashTest, read_test
from crashmc.nhtsa.shipped import resolve

__all__ = ["add_parser", "cmd_nhtsa", "write_case", "crush_warning", "figures", "DISPLAY", "SILL_SPACING_PLAUSIBLE"]

#: the plausible lateral spacing of a car's left/right sill accelerometers (m): outside it,
#: --sill-spacing is warned about (a value in mm typed as metres, say)
SILL_SPACING_PLAUSIBLE = (0.5, 3.0)
#: --b0 is refused outside [0, B0_VALID_MPH) mph
B0_VALID_MPH = 30.0


def add_parser(subparsers, common_parent: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register ``nhtsa`` on ``subparsers`` (with ``common_parent``'s --units and --json)."""
    p = subparsers.add_parser(
        "nhtsa", parents=[common_parent], help="an NHTSA crash test: measured ΔV, barrier force, stiffness (§12)"
    )
    p.add_argument("file", help="the test's zip, folder or .EV5 file")
    p.add_argument(
        "--b0",
        type=float,
        action="append",
        default=None,
        help="no-damage speed of the stiffness table, mph (repeatable; default 3, 4, 5; refused outside [0, 30), "
        "warned about outside the case files' plausible range)",
    )
    p.add_argument(
        "--sill-spacing",
        type=float,
        default=None,
        help="lateral spacing of the left/right accelerometer pair, m (default 0.75 x vehicle width; must be > 0, "
        "warned about outside 0.5-3 m or wider than the vehicle)",
    )
    p.add_argument("--out", default=None, help="folder for the figures (PNG and SVG)")
    p.add_argument(
        "--case",
        default=None,
        help="write a case file (TOML) of the test, assumed values commented; its folder must exist, and an "
        "existing file is refused unless --force",
    )
    p.add_argument("--force", action="store_true", default=False, help="replace an existing --case file")
    p.set_defaults(func=cmd_nhtsa)
    return p


def _fmt(v, kind: str, system: str, digits: int = 2) -> str:
    if v is None:
        return "n/a"
    f, label = DISPLAY[system][kind]
    return f"{v / f:.{digits}f} {label}"


def _units_arg(args) -> str:
    system = getattr(args, "units", "si") or "si"
    if system not in DISPLAY:
        raise InputError("--units", f"must be one of {', '.join(DISPLAY)}", system)
    return system


def _print(res: dict, system: str, out=None) -> None:
    out = out or sys.stdout  # the stream of the call, not of the import
    w = lambda s="": print(s, file=out)  # noqa: E731
    w(f"NHTSA test {res['test']} ({res['configuration']}, {res['date']}): {res['title']}")
    w(f"  channels flagged bad: {len(res['flagged'])}; listed without a file: {res['missing']}")
    for v in res["vehicles"]:
        dmg = v["damage"]
        w(
            f"vehicle {v['number']}: {v['year']}, mass {_fmt(v['mass'], 'mass', system, 0)}, speed {_fmt(v['speed'], 'speed', system)}"
            + (f", CDC {dmg['text']} ({dmg['clock']} o'clock, {dmg['face']})" if dmg else "")
        )
        c = v["crush"]
        w(
            f"  crush C1-C6 ({c['comment'] or 'residual'}): "
            + ", ".join("n/a" if d is None else f"{d / DISPLAY[system]['length'][0]:.{_LD[system]}f}" for d in c["depths"])
            + f" {DISPLAY[system]['length'][1]}; width {_fmt(c['width'], 'length', system, _LD[system])}, average {_fmt(c['average'], 'length', system, _LD[system])}"
        )
        d = v["delta_v"]
        w(f"  measured ΔV, CFC 180, {d['frame_text']}:")
        w(
            f"    final {_fmt(d['magnitude'], 'speed', system)} (x right {_fmt(d['x'], 'speed', system)}, "
            f"y forward {_fmt(d['y'], 'speed', system)}), peak {_fmt(d['peak_magnitude'], 'speed', system)} "
            f"at {d['peak_time'] * 1e3:.0f} ms, spread over {len(d['sensors'])} sensors {_fmt(d['spread'], 'speed', system)}"
        )
        for s in d["sensors"]:
            w(
                f"    {s['label']:22s} x right {_fmt(s['x'], 'speed', system):>12s}  "
                f"y forward {_fmt(s['y'], 'speed', system):>12s}"
            )
        if d["frame"] == "ground":
            w(
                f"    yaw at end of record {math.degrees(d['final_yaw']):.1f} deg, rate {math.degrees(d['final_yaw_rate']):.0f} deg/s "
                f"(CCW positive; sill spacing assumed {_fmt(d['sill_spacing'], 'length', system, _LD[system])})"
            )
        for n in dict.fromkeys(_notes_in_units(d["notes"], d["sill_spacing"], system)):
            w(f"    note: {n}")
        if v["restitution"] is not None:
            w(f"  restitution e = ΔV/V - 1 = {v['restitution']:.3f} ± {v['restitution_spread']:.3f} (accelerometers)")
        if v["stiffness"]:
            w("  stiffness (A, B from §7; energy balance: §6 crush energy of the test's own profile)")
            w(f"    {'method':26s} {'b0':>10s} {'A':>14s} {'B':>16s} {'G':>12s} {'E/KE':>6s} {'E/absorbed':>10s}")
            for s, eb in zip(v["stiffness"], v["energy_balance"]):
                w(
                    f"    {s['method']:26s} {(_fmt(s['b0'], 'speed', system, 1) if s['b0'] is not None else '-'):>10s} "
                    f"{_fmt(s['A'], 'A', system, 1):>14s} {_fmt(s['B'], 'B', system, 1):>16s} {_fmt(s['G'], 'G', system, 0):>12s} "
                    f"{eb['ratio_to_kinetic']:6.3f} {eb.get('ratio_to_absorbed', float('nan')):10.3f}"
                )
    b = res["barrier"]
    if b:
        w(
            f"barrier ({b['cells']} load cells, CFC 60; left out: {', '.join(str(e['channel']) for e in b['excluded']) or 'none'}):"
        )
        w(
            f"  impulse {_fmt(b['impulse'], 'impulse', system, 0)} = m × {_fmt(b['impulse_delta_v'], 'speed', system)}; "
            f"peak force {_fmt(b['peak_force'], 'force', system, 1)} at {b['peak_force_time'] * 1e3:.0f} ms"
        )
        w(
            f"  max dynamic crush {_fmt(b['max_dynamic_crush'], 'length', system, _LD[system])} at {b['time_of_max_crush'] * 1e3:.0f} ms; "
            f"absorbed energy {_fmt(b['absorbed_energy'], 'energy', system, 1)} (kinetic {_fmt(b['kinetic_energy'], 'energy', system, 1)}); "
            f"rebound {_fmt(b['rebound_speed'], 'speed', system)}, e = {b['restitution']:.3f} (load cells)"
        )
    mb = res["momentum_balance"]
    if mb:
        w(
            f"momentum balance m1 ΔV1 + m2 ΔV2 (theta = {math.degrees(mb['theta']):.0f} deg): relative mismatch {mb['relative']:.3f}, "
            f"|m2 ΔV2| / |m1 ΔV1| = {mb['magnitude_ratio']:.3f} (other sense of the angle: {mb['relative_other_sense']:.3f})"
        )


#: JSON field -> unit kind (a key of :data:`DISPLAY`, ``time`` in s, or a :mod:`crashmc.units` kind)
JSON_KINDS = {
    **dict.fromkeys(
        ("speed", "x", "y", "magnitude", "peak_magnitude", "peak_x", "peak_y", "spread", "sd", "b0")
        + ("impulse_delta_v", "rebound_speed"),
        "speed",
    ),
    **dict.fromkeys(
        ("width", "length", "wheelbase", "cg_behind_front_axle", "yaw_radius", "sill_spacing")
        + ("depths", "offset", "max_crush", "average", "max_dynamic_crush"),
        "length",
    ),
    "mass": "mass",
    "peak_force": "force",
    **dict.fromkeys(("absorbed_energy", "energy_at_max_crush", "kinetic_energy", "crush_energy"), "energy"),
    **dict.fromkeys(("impulse", "residual"), "impulse"),
    "A": "A",
    "B": "B",
    "G": "G",
    "b1": "barrier_slope",
    "d0": "energy_line_d0",
    "d1": "energy_line_d1",
    **dict.fromkeys(("final_yaw", "theta"), "angle"),
    "final_yaw_rate": "yaw_rate",
    **dict.fromkeys(("peak_time", "peak_force_time", "time_of_max_crush"), "time"),
}


def _unit(kind: str, system: str) -> tuple[float, str]:
    """(SI value of one display unit, its label): the text report's units, seconds for times,
    :func:`crashmc.units.display_unit` for the rest."""
    if kind in DISPLAY[system]:
        return DISPLAY[system][kind]
    if kind == "time":
        return 1.0, "s"
    return units.display_unit(kind, system)


def _in_units(obj, system: str, seen: dict, key: Optional[str] = None):
    """``obj`` with every field of :data:`JSON_KINDS` in ``system``'s units; ``seen`` collects
    field -> unit label."""
    if isinstance(obj, dict):
        return {k: _in_units(v, system, seen, k) for k, v in obj.items()}
    kind = JSON_KINDS.get(key or "")
    if isinstance(obj, (list, tuple)):
        return [_in_units(v, system, seen, key) for v in obj]
    if kind is None or obj is None or isinstance(obj, (bool, str)):
        return obj
    factor, label = _unit(kind, system)
    seen[key] = label
    return float(obj) / factor


_APART = re.compile(r"assumed (\d+(?:\.\d+)?) m apart")


def _notes_in_units(notes, spacing: Optional[float], system: str) -> list[str]:
    """The ΔV notes with the sill spacing ("assumed 1.384 m apart", metres in
    :mod:`crashmc.nhtsa.signals`) in ``system``'s length unit, as every other printed length."""

    def length(m: re.Match) -> str:
        d = spacing if spacing is not None else float(m.group(1))
        return f"assumed {_fmt(d, 'length', system, _LD[system])} apart"

    return [_APART.sub(length, n) for n in notes]


def _json_payload(res: dict, system: str) -> dict:
    """The result in ``system``'s units (``units_system``; ``units``: field -> unit label),
    vectors in crashmc's frame (``delta_v.axes``); the notes' lengths in those units too."""
    seen: dict = {}
    pub = _in_units(public(res), system, seen)
    for got, want in zip(pub["vehicles"], res["vehicles"]):
        got["delta_v"]["notes"] = _notes_in_units(want["delta_v"]["notes"], want["delta_v"]["sill_spacing"], system)
    pub["units_system"] = system
    pub["units"] = dict(sorted(seen.items()))
    pub["crashmc"] = crashmc.__version__
    return pub


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


def _check_b0(b0s: list) -> None:
    """--b0: refused outside [0, 30) mph or non-finite; warned about outside the plausible
    no-damage speeds of the case files' envelope (``vehicle{i}.stiffness.b0``)."""
    f = fields.field("vehicle1.stiffness.b0")
    plausible = f.plausible if f is not None else None
    for b in b0s:
        if not (math.isfinite(b) and 0 <= b < B0_VALID_MPH):
            raise InputError("--b0", f"must be finite and in [0, {B0_VALID_MPH:g}) mph", b)
        if plausible is not None and not plausible.contains(b * units.MPH):
            lo, hi = plausible.lo / units.MPH, plausible.hi / units.MPH
            warnings.warn(
                PlausibilityWarning(
                    "--b0",
                    f"{b:g} mph",
                    f"is outside the plausible range [{lo:g}, {hi:g} mph] of a no-damage speed"
                    + (f"; the case files' envelope: {f.source}" if f is not None and f.source else ""),
                ),
                stacklevel=2,
            )


def _check_sill_spacing(spacing: Optional[float]) -> None:
    """--sill-spacing (m): refused when non-finite or not > 0; warned about outside
    :data:`SILL_SPACING_PLAUSIBLE` (a spacing in mm typed as metres is 1000 times too large)."""
    if spacing is None:
        return
    if not (math.isfinite(spacing) and spacing > 0):
        raise InputError("--sill-spacing", "must be finite and > 0 (m)", spacing)
    lo, hi = SILL_SPACING_PLAUSIBLE
    if lo <= spacing <= hi:
        return
    hint = "the option is in metres"
    if lo <= spacing / 1000 <= hi:
        hint += f": {spacing:g} mm would be --sill-spacing {spacing / 1000:g}"
    elif lo <= spacing * units.IN <= hi:
        hint += f": {spacing:g} in would be --sill-spacing {spacing * units.IN:.3g}"
    warnings.warn(
        PlausibilityWarning(
            "--sill-spacing",
            f"{spacing:g} m",
            f"is outside the plausible range [{lo:g}, {hi:g} m] of a car's left/right sill accelerometer spacing "
            f"({hint}); the yaw angle found scales with 1/spacing, and the ground-frame ΔV turns with it",
        ),
        stacklevel=2,
    )


def _check_spacing_against_width(test: CrashTest, spacing: Optional[float]) -> None:
    """A plausible --sill-spacing wider than a vehicle of the test."""
    if spacing is None or not SILL_SPACING_PLAUSIBLE[0] <= spacing <= SILL_SPACING_PLAUSIBLE[1]:
        return
    for veh in test.vehicles:
        if veh.width is not None and spacing > veh.width:
            warnings.warn(
                PlausibilityWarning(
                    "--sill-spacing",
                    f"{spacing:g} m",
                    f"is wider than vehicle {veh.number} of test {test.number} ({veh.width:g} m wide): its sill "
                    "accelerometers lie inside its width",
                ),
                stacklevel=2,
            )


def cmd_nhtsa(args) -> int:
    """Run ``crashmc nhtsa``: returns 0; bad input raises :class:`crashmc.InputError`;
    implausible options and inconsistent crush depths issue :class:`crashmc.PlausibilityWarning`."""
    system = _units_arg(args)
    path = resolve(args.file, "FILE")
    b0s = getattr(args, "b0", None) or [3.0, 4.0, 5.0]
    _check_b0(b0s)
    spacing = getattr(args, "sill_spacing", None)
    _check_sill_spacing(spacing)
    case_path = _case_target(args.case, bool(getattr(args, "force", False))) if getattr(args, "case", None) else None
    test = read_test(path)
    _check_spacing_against_width(test, spacing)
    for veh in test.vehicles:
        w = crush_warning(test, veh, system)
        if w is not None:
            warnings.warn(w, stacklevel=2)
    res = analyze(test, b0_values=[b * units.MPH for b in b0s], sill_spacing=spacing)
    log = sys.stderr if getattr(args, "json", False) else sys.stdout
    if getattr(args, "out", None):
        for p in figures(test, res, args.out, system=system):
            print(f"wrote {p}", file=log)
    if case_path is not None:
        p = write_case(test, res, case_path, system=system)
        print(f"wrote {p}", file=log)
    if getattr(args, "json", False):
        emit_json(json.loads(json.dumps(_json_payload(res, system), default=_default, allow_nan=True)))
    else:
        _print(res, system)
    return 0
