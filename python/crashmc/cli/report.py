"""What the ``crashmc`` command line prints and writes: tables in the chosen units, the
per-vehicle report of a solved case, JSON payloads and report folders (atomic files,
figures)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any, Optional

import numpy as np

import crashmc
from crashmc import units
from crashmc.errors import InputError, PlausibilityWarning

# printed quantities: field -> (label, kind)
FIELDS = {
    "v1": ("pre-impact speed, vehicle 1", "speed"),
    "v2": ("pre-impact speed, vehicle 2", "speed"),
    "v1x_after": ("post-impact Vx, vehicle 1", "speed"),
    "v1y_after": ("post-impact Vy, vehicle 1", "speed"),
    "v2x_after": ("post-impact Vx, vehicle 2", "speed"),
    "v2y_after": ("post-impact Vy, vehicle 2", "speed"),
    "omega1_after": ("post-impact yaw rate 1", "yaw_rate"),
    "omega2_after": ("post-impact yaw rate 2", "yaw_rate"),
    "delta_v1": ("delta-V, vehicle 1", "speed"),
    "delta_v2": ("delta-V, vehicle 2", "speed"),
    "energy_loss": ("energy dissipated", "energy"),
    "energy": ("crush energy, both vehicles", "energy"),
    "energy1": ("crush energy, vehicle 1", "energy"),
    "energy2": ("crush energy, vehicle 2", "energy"),
    "bes1": ("BES, vehicle 1", "speed"),
    "bes2": ("BES, vehicle 2", "speed"),
    "pdof_x": ("impulse direction PDOF_x", "angle"),
    "closing_speed_before": ("closing speed on impulse line", "speed"),
    "closing_speed_after": ("separating speed on impulse line", "speed"),
    "closing_vx": ("closing velocity x", "speed"),
    "closing_vy": ("closing velocity y", "speed"),
    "separation_vx": ("separation velocity x", "speed"),
    "separation_vy": ("separation velocity y", "speed"),
    "speed_amplification": ("speed error amplification", "dimensionless"),
    "speed_consistency": ("known less solved speed", "speed"),
    "crush_energy": ("crush energy of the evidence profiles", "energy"),
}
#: parts of a reconstruction's derived run-out values ("runout2.speed"), by unit kind
RUNOUT_PARTS = {"speed": "speed", "model_speed": "speed", "model_direction": "angle"}
#: the rows of ``crashmc solve``: the pre-impact speeds (the energy method's outputs, the
#: momentum method's inputs), then the outputs both methods give, in the core's momentum order
SOLVE_ROWS = ("v1", "v2", *(o for o in crashmc._core.MOMENTUM_OUTPUTS if o in crashmc._core.ENERGY_OUTPUTS))


def show(value: float, kind: str, system: str) -> float:
    """An SI value in the display system."""
    return float(units.to_display(value, kind, system)[0])


def unit(kind: str, system: str) -> str:
    return units.display_unit(kind, system)[1]


def kind_of(name: str) -> str:
    """The unit kind of an output, input or derived quantity: angles by prefix, then
    :data:`FIELDS`, a run-out's parts, else dimensionless."""
    if name.startswith(("alpha", "pdof", "theta")):
        return "angle"
    if "." in name:
        return RUNOUT_PARTS.get(name.rsplit(".", 1)[1], "dimensionless")
    return FIELDS.get(name, (name, "dimensionless"))[1]


def fmt(x: Optional[float], width: int = 12) -> str:
    if x is None:
        return f"{'-':>{width}s}"
    return f"{x:{width}.3f}" if math.isfinite(x) and abs(x) < 1e7 else f"{x:{width}.5g}"


def json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as JSON; an object gets ``warnings``: the messages of this command's
    warnings (:func:`warn`, plausibility warnings), after any it holds already."""
    if isinstance(obj, dict):
        obj = dict(obj, warnings=[*obj.get("warnings", []), *WARNINGS])
    print(json.dumps(obj, indent=2, default=json_default, allow_nan=True))


# ---- warnings -------------------------------------------------------------------------------------

#: the messages of the warnings printed while the current command runs, in order, each once
WARNINGS: list[str] = []


def warn(message: str) -> None:
    """Print ``crashmc: warning: message`` to stderr (once per command) and keep it for the
    JSON output."""
    if message not in WARNINGS:
        WARNINGS.append(message)
        print(f"crashmc: warning: {message}", file=sys.stderr)


def watch_warnings(strict: bool) -> None:
    """For one command, inside ``warnings.catch_warnings()``: a
    :class:`~crashmc.PlausibilityWarning` is printed as ``crashmc: warning: <message>`` (each
    once, kept for the JSON output), or with ``strict`` raised (the caller reports it as bad
    input). Other warnings keep Python's handling."""
    WARNINGS.clear()
    warnings.simplefilter("error" if strict else "always", PlausibilityWarning)
    others = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, PlausibilityWarning):
            warn(str(message))
        else:
            others(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def status_name(r) -> str:
    return crashmc.Status(int(r.status)).name.lower()


# ---- a solved case, in words --------------------------------------------------------------------


#: what a status that leaves a method's outputs undefined means, and what to check
NO_RESULT_WORDS = {
    "invalid_input": "an input is non-finite or out of its range, so every output is undefined: check the case's values",
    "separating_contact": "the contact points separate along the normal n (u_n >= 0): with these speeds, theta and "
    "theta_n the vehicles do not close on each other, so there is no impact; check the speeds (signed along each "
    "heading), theta and theta_n",
    "non_physical_impulse": "this restitution and impulse ratio give a pulling impulse or create energy (§3), not a "
    "physical result: change mu_frac, e or theta_n",
    "zero_crush_area": "a crush profile has no area, so there is no contact point and no crush energy: check its depths",
    "force_parallel_to_face": "the force is parallel to a crushed face (|alpha| = 90 deg from its normal), where the "
    "tan² alpha correction is undefined: check theta_e and the crushed faces",
    "force_from_inside": "the force on a crushed face comes from inside the vehicle (|alpha| > 90 deg from the face's "
    "normal): a crush profile is on the wrong face or theta_e is wrong",
}


def has_result(status) -> bool:
    """Whether a status leaves numbers to report: the valid statuses, and SINGULAR_HEADING
    (ΔV and the closing speed are determined, the pre-impact speeds are not)."""
    return bool(crashmc.is_valid(int(status))) or int(status) == crashmc.Status.SINGULAR_HEADING


def no_result(case, out: dict) -> dict[str, str]:
    """Per method of a solved case whose status gives no numbers: its status and, in words,
    what it means and what to check (the vehicle and face where the force comes from inside)."""
    reasons = {}
    for method in ("momentum", "energy"):
        r = out.get(method)
        if r is None or has_result(r.status):
            continue
        name = status_name(r)
        why = NO_RESULT_WORDS.get(name, name.replace("_", " "))
        crush = out.get("crush")
        if name == "force_from_inside" and method == "energy" and crush is not None:
            inside = []
            for i in (1, 2):
                a = math.degrees(float(getattr(crush, f"alpha{i}")))
                v = case.vehicles[i - 1]
                if not v.barrier and v.crush and abs(a) > 90:
                    inside.append(
                        f"the force on vehicle {i}'s crushed face ({v.crush['face']}) comes from inside the vehicle "
                        f"(alpha = {a:.1f} deg from the face's normal): the profile is on the wrong face or theta_e is wrong"
                    )
            why = "; ".join(inside) or why
        reasons[method] = f"status {name}: {why}"
    return reasons


def status_notes(case, out: dict, system: str) -> list[str]:
    """What each method's status means for this case, in a reconstructionist's words; a
    method without a result says so first (:func:`no_result`)."""
    notes = [f"the {m} column has no result: {why}" for m, why in no_result(case, out).items()]
    en, crush = out.get("energy"), out.get("crush")
    S = crashmc.Status
    if en is None:
        return notes
    s = S(int(en.status))
    if crush is not None:
        faces = [v.crush["face"] if v.crush else "" for v in case.vehicles]
        for i, alpha in ((1, crush.alpha1), (2, crush.alpha2)):
            if case.vehicles[i - 1].barrier:
                continue
            a = math.degrees(float(alpha))
            if 45 < abs(a) <= 90:
                notes.append(
                    f"vehicle {i}: the force is {a:.1f} deg from its {faces[i - 1]}'s normal, beyond CRASH3's 45 deg: "
                    f"the tan² alpha correction multiplies its crush energy by {1 / math.cos(math.radians(a)) ** 2:.2f}"
                )
    if s == S.SINGULAR_HEADING:
        notes.append(
            "the headings are collinear (head-on or rear-end): the pre-impact speeds are not determined by the "
            f"energy method; ΔV and the closing speed ({show(en.closing_speed_before, 'speed', system):.1f} "
            f"{unit('speed', system)}) are. Give one known speed (vehicle1.v or vehicle2.v), or reconstruct from evidence"
        )
    elif s == S.ILL_CONDITIONED:
        notes.append(
            f"the headings are near collinear: an error in the closing velocity is amplified up to "
            f"{float(en.speed_amplification):.0f}x in the pre-impact speeds (above the bound of "
            f"{crashmc._core.AMPLIFICATION_MAX:g}), so these inputs do not determine them{_theta_e_sensitivity(case, out, system)}. "
            f"ΔV and the closing speed ({show(en.closing_speed_before, 'speed', system):.1f} {unit('speed', system)}) are "
            "determined. Give one known speed (vehicle1.v or vehicle2.v), or reconstruct from evidence"
        )
    known = [i for i in (1, 2) if "v" in case.vehicles[i - 1].values] if out.get("momentum") is None else []
    negative = negative_speed_notes(en, known, system)
    notes += negative
    if s == S.NEGATIVE_SPEED and not negative:
        notes.append(
            "a recovered pre-impact speed is negative (moving backwards): the inputs (theta_e, theta, energy) are "
            "inconsistent with forward travel"
        )
    if len(known) == 1 and crashmc.is_valid(en.status):
        i = known[0]
        d = float(en.speed_consistency)
        check = (
            f"; the two-equation solution differs from it by {show(d, 'speed', system):.2f} {unit('speed', system)}"
            if math.isfinite(d)
            else "; the two-equation solution is undetermined at this heading"
        )
        notes.append(
            f"vehicle {i}'s speed is known; vehicle {3 - i}'s follows from the closing speed along the force line "
            f"(§4), error amplification {float(en.speed_amplification):.2f}{check}"
        )
    return notes


#: a recovered speed this close to zero (m/s) is zero up to round-off, not a vehicle moving backwards
ROUND_OFF_SPEED = 1e-6


def negative_speed_notes(en, known, system: str) -> list[str]:
    """Per vehicle whose pre-impact speed the energy method recovered (not a known speed of
    the case, listed in ``known``) and reports (a status with numbers, not ILL_CONDITIONED or
    SINGULAR_HEADING, which leave the speeds undetermined): a note when that speed is negative,
    whatever the status says (STEEP_FORCE_ANGLE, say, takes the status before NEGATIVE_SPEED)."""
    S = crashmc.Status
    s = int(en.status)
    if not has_result(s) or s in (S.ILL_CONDITIONED, S.SINGULAR_HEADING):
        return []
    notes = []
    for i in (1, 2):
        if i in known:
            continue
        v = float(getattr(en, f"v{i}"))
        if not (math.isfinite(v) and v < 0):
            continue
        shown = f"{show(v, 'speed', system):.1f} {unit('speed', system)}"
        if v > -ROUND_OFF_SPEED:
            notes.append(
                f"vehicle {i}'s recovered pre-impact speed is negative only by round-off ({v:.1e} m/s): it was at rest, "
                "not moving backwards"
            )
            continue
        flag = "" if s == S.NEGATIVE_SPEED else f"; the status shows {S(s).name}, which takes precedence over NEGATIVE_SPEED"
        notes.append(
            f"vehicle {i}'s recovered pre-impact speed is negative, {shown}: it would be moving backwards along its "
            f"heading{flag}; the inputs (theta_e, theta, energy) are inconsistent with forward travel: check theta_e first"
        )
    return notes


def _theta_e_sensitivity(case, out: dict, system: str) -> str:
    """How far 1 deg of theta_e moves the recovered speeds (both signs, re-solved)."""
    from crashmc import workflow

    if out.get("energy_from_momentum"):
        return ""
    en = out["energy"]
    te = float(units.pdof_x_to_theta_e(float(en.pdof_x)))
    r = workflow._energy_at(case, np.array([te - units.DEG, te + units.DEG]))
    moves = [float(np.max(np.abs(np.asarray(getattr(r, f)) - float(getattr(en, f))))) for f in ("v1", "v2")]
    if not all(math.isfinite(m) for m in moves):
        return ""
    return (
        f": 1 deg of theta_e moves them by {show(moves[0], 'speed', system):.1f} and "
        f"{show(moves[1], 'speed', system):.1f} {unit('speed', system)}"
    )


def vehicle_report(case, out: dict, system: str) -> list[dict]:
    """Per vehicle: crush energy, stiffness, crush width, centroid and contact point, moment
    arm, gamma, equivalent mass, BES, ΔV (magnitude and components), PDOF (degrees clockwise
    and clock) and the force angle, in SI (the caller converts)."""
    from crashmc import workflow

    en, crush = out.get("energy"), out.get("crush")
    if en is None:
        return []
    theta = case.need("collision.theta")
    theta_e = float(units.pdof_x_to_theta_e(float(en.pdof_x)))
    rows = []
    for i in (1, 2):
        v = case.vehicles[i - 1]
        m = v.values["mass"]
        own = theta_e if i == 1 else theta_e + math.pi - theta  # the vehicle's own force direction (§4)
        dv = float(getattr(en, f"delta_v{i}"))
        # the impulse on vehicle 2 is -J; its body frame is vehicle 1's rotated by theta
        jx, jy = (math.sin(theta_e), -math.cos(theta_e)) if i == 1 else (-math.sin(theta_e), math.cos(theta_e))
        bx, by = (
            (jx, jy) if i == 1 else (math.cos(theta) * jx + math.sin(theta) * jy, -math.sin(theta) * jx + math.cos(theta) * jy)
        )
        row: dict[str, Any] = dict(
            vehicle=i,
            mass=m,
            delta_v=dict(magnitude=dv, longitudinal=dv * by, lateral=dv * bx, x=dv * jx, y=dv * jy),
            pdof_deg=units.theta_e_to_pdof_cw_deg(own),
            clock=units.theta_e_to_clock(own),
            h=float(getattr(en, f"h{i}", math.nan)),
            gamma=float(getattr(en, f"gamma{i}", math.nan)),
        )
        row["m_eq"] = row["gamma"] * m
        contact = workflow.explicit_point(case, i)
        if crush is not None and v.barrier:
            nan = math.nan  # a rigid barrier: no crush, no stiffness (§2)
            row.update(
                face="barrier",
                crush_energy=0.0,
                A=nan,
                B=nan,
                G=nan,
                crush_width=nan,
                max_crush=nan,
                alpha_deg=nan,
                centroid=dict(x=nan, y=nan),
                bes=nan,
            )
        elif crush is not None:
            A, B = workflow.stiffness_ab(case, i)
            energy_i = float(getattr(crush, f"energy{i}"))
            positions = v.crush["positions"]
            row.update(
                face=v.crush["face"],
                crush_energy=energy_i,
                A=A,
                B=B,
                G=A * A / (2 * B),
                crush_width=positions[-1] - positions[0],
                max_crush=max(v.crush["depths"]),
                alpha_deg=math.degrees(float(getattr(crush, f"alpha{i}"))),
                centroid=dict(x=float(getattr(crush, f"x{i}")), y=float(getattr(crush, f"y{i}"))),
                bes=math.sqrt(2 * energy_i / m) if energy_i >= 0 else math.nan,
            )
        x, y = contact if contact is not None else workflow.contact_point(case, i)
        row["contact_point"] = dict(x=x, y=y, given=contact is not None)
        rows.append(row)
    return rows


_VEHICLE_LINES = (
    ("crush_energy", "crush energy", "energy"),
    ("A", "stiffness A", "stiffness_a"),
    ("B", "stiffness B", "stiffness_b"),
    ("G", "stiffness G", "stiffness_g"),
    ("crush_width", "crush width", "length"),
    ("max_crush", "maximum crush", "crush"),
    ("alpha_deg", "force angle to the face's normal (deg)", None),
    ("h", "moment arm h", "length"),
    ("gamma", "gamma = k²/(k² + h²)", "dimensionless"),
    ("m_eq", "equivalent mass gamma m", "mass"),
    ("bes", "barrier equivalent speed (BES)", "speed"),
    ("pdof_deg", "PDOF (deg clockwise from heading)", None),
    ("clock", "PDOF clock direction (h)", None),
)


def print_vehicles(rows: list[dict], en, system: str) -> None:
    if not rows:
        return
    print()
    print(f"{'per vehicle':40s} {'unit':>9s} {'vehicle 1':>12s} {'vehicle 2':>12s}")
    for key, label, kind in _VEHICLE_LINES:
        if key not in rows[0]:
            continue
        vals = [r[key] for r in rows]
        u = unit(kind, system) if kind else ""
        print(f"{label:40s} {u:>9s} " + " ".join(fmt(show(v, kind, system) if kind else v) for v in vals))
    for part in ("magnitude", "longitudinal", "lateral"):
        vals = [show(r["delta_v"][part], "speed", system) for r in rows]
        print(
            f"{'ΔV ' + part + (' (+ forward)' if part == 'longitudinal' else ' (+ right)' if part == 'lateral' else ''):40s} "
            f"{unit('speed', system):>9s} " + " ".join(fmt(v) for v in vals)
        )
    for r in rows:
        cp = r["contact_point"]
        where = "given in the case" if cp["given"] else "crush centroid"
        line = f"vehicle {r['vehicle']}: contact point P ({where}) x {show(cp['x'], 'length', system):.3f}, y {show(cp['y'], 'length', system):.3f} {unit('length', system)}"
        if "centroid" in r and cp["given"]:
            c = r["centroid"]
            line += f"; crush centroid x {show(c['x'], 'length', system):.3f}, y {show(c['y'], 'length', system):.3f} {unit('length', system)}"
        print(line)
    m_eff = float(getattr(en, "m_eff", math.nan))
    print(
        f"effective mass M_eff {show(m_eff, 'mass', system):.1f} {unit('mass', system)}; separation velocity "
        f"({show(en.separation_vx, 'speed', system):.3f}, {show(en.separation_vy, 'speed', system):.3f}) {unit('speed', system)}"
    )


def vehicles_json(rows: list[dict], system: str) -> list[dict]:
    kinds = {k: kind for k, _, kind in _VEHICLE_LINES}
    kinds.update(mass="mass")
    out = []
    for r in rows:
        o: dict[str, Any] = {}
        for k, v in r.items():
            if k == "delta_v":
                o[k] = {p: show(x, "speed", system) for p, x in v.items()}
            elif k in ("centroid", "contact_point"):
                o[k] = {p: (x if p == "given" else show(x, "length", system)) for p, x in v.items()}
            elif kind := kinds.get(k):
                o[k] = show(v, kind, system)
            else:
                o[k] = v
        out.append(o)
    return out


# ---- Monte Carlo summaries ------------------------------------------------------------------------


def mc_summary(result, system: str) -> dict:
    rows = {}
    for r in result.summary():
        label, kind = FIELDS.get(r["output"], (r["output"], ""))[0], kind_of(r["output"])
        conv = lambda x: show(x, kind, system)  # noqa: E731
        rows[r["output"]] = dict(
            label=label,
            unit=unit(kind, system),
            count=r["count"],
            mean=conv(r["mean"]),
            std=conv(r["std"]),
            p5=conv(r["p5"]),
            p50=conv(r["p50"]),
            p95=conv(r["p95"]),
        )
    return rows


def print_mc(case, result, system: str, seconds: Optional[float] = None, table: bool = True) -> None:
    """The study's identity, its status counts in words and (``table``) the statistics."""
    rate = f", {result.n / seconds / 1e6:.1f} M samples/s" if seconds else ""
    print(
        f"{case.title or case.source}: {result.n:,} samples, seed {result.seed}, model {result.model}{rate}"
        + ("" if result.complete else "  [INCOMPLETE: interrupted]")
    )
    print("status: " + ", ".join(f"{k} {v:,}" for k, v in result.status_counts.items() if v))
    flagged = {k: v for k, v in result.status_counts.items() if v and k != "ok"}
    if flagged.get("invalid_input"):
        causes = ", ".join(f"{name} ({100 * p:.3g} % of its draws)" for name, p in result.invalid_inputs.items())
        print(
            "  invalid_input: a sampled input left its valid range"
            + (f"; the inputs whose distributions reach outside it: {causes}" if causes else "")
            + ": left out"
        )
    if flagged.get("ill_conditioned"):
        print(
            f"  ill_conditioned: near-collinear headings; their ΔV is in the statistics, their pre-impact speeds are not "
            f"(error amplification > {crashmc._core.AMPLIFICATION_MAX:g}); a known speed (v1 or v2) determines them"
        )
    if flagged.get("force_from_inside"):
        print("  force_from_inside: the force on a crushed face comes from inside the vehicle (|alpha| > 90 deg): left out")
    if flagged.get("steep_force_angle"):
        print("  steep_force_angle: a force angle beyond CRASH3's 45 deg from a face's normal: left out of the statistics")
    if flagged.get("negative_speed"):
        print("  negative_speed: a recovered speed is negative: left out of the statistics")
    if not table:
        return
    print(f"{'quantity':34s} {'unit':>7s} {'count':>10s} {'p5':>12s} {'p50':>12s} {'p95':>12s} {'mean':>12s}")
    for row in mc_summary(result, system).values():
        print(
            f"{row['label']:34s} {row['unit']:>7s} {row['count']:>10,d} {fmt(row['p5'])} {fmt(row['p50'])} {fmt(row['p95'])} {fmt(row['mean'])}"
        )


# ---- report folders -------------------------------------------------------------------------------


def out_folder(out_dir: str, marker: str, force: bool) -> Path:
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


def atomic_write(path: Path, text: str) -> None:
    """Write a temporary file beside ``path``, then rename: never a half-written report."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a report is meant to be shared
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError("--out", f"is not writable ({exc.strerror})", str(path.parent)) from None


def figures(d: Path, make: dict, **provenance) -> list[Path]:
    """Render each figure (PNG and SVG); without matplotlib, say so and skip them."""
    from crashmc import figures as plots

    try:
        plots._plt()
    except ImportError:
        print("crashmc: figures skipped: install matplotlib (pip install 'crashmc[plot]')", file=sys.stderr)
        return []
    paths = []
    for name, build in make.items():
        paths += plots.save(build(plots), d, name, version=crashmc.__version__, **provenance)
    return paths


def mc_report(case, result, system: str, out_dir: Optional[str], force: bool) -> list[Path]:
    """summary.json, summary.csv and the ΔV/speed histograms, each recording the crashmc
    version, the case, the seed and the sample count."""
    if out_dir is None:
        return []
    d = out_folder(out_dir, "summary.json", force)
    stats = mc_summary(result, system)
    payload = dict(
        crashmc=crashmc.__version__,
        case=case.source,
        title=case.title,
        seed=result.seed,
        samples=result.n,
        samples_requested=result.n_requested,
        complete=result.complete,
        model=result.model,
        status_counts=result.status_counts,
        invalid_inputs=result.invalid_inputs,
        units=system,
        statistics=stats,
        warnings=list(WARNINGS),
    )
    before = set(d.iterdir())
    try:
        buf = io.StringIO()
        buf.write(
            f"# crashmc {crashmc.__version__}, case {case.source}, seed {result.seed}, {result.n} samples, units {system}\n"
        )
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["output", "label", "unit", "count", "mean", "std", "p5", "p50", "p95"])
        for k, v in stats.items():
            w.writerow([k, v["label"], v["unit"], v["count"], *(repr(v[c]) for c in ("mean", "std", "p5", "p50", "p95"))])
        atomic_write(d / "summary.csv", buf.getvalue())
        figs = figures(
            d,
            {"mc_histograms": lambda p: p.mc_histograms(result, system=system)},
            case=case.source,
            seed=result.seed,
            samples=result.n,
        )
        atomic_write(d / "summary.json", json.dumps(payload, indent=2, default=json_default))
        return [d / "summary.json", d / "summary.csv", *figs]
    except BaseException:
        # A failed report leaves no files of its own behind (each file is atomic, and the
        # summary.json marker comes last, so a folder without it never looks complete).
        for p in set(d.iterdir()) - before:
            p.unlink(missing_ok=True)
        raise
