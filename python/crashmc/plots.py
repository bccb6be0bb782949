"""Figures for reports (matplotlib, the optional ``crashmc[plot]`` extra).

* :func:`mc_histograms`: distributions of a Monte Carlo study's tracked outputs (ΔV, and the
  pre-impact speeds where the study has them), median and credible interval in the legend,
  the number of samples behind each histogram and the flagged statuses in the titles;
* :func:`sweep`: magnitudes, pre- and post-impact speeds and post-impact headings against the
  force direction theta_e (or the approach angle theta), with the physical band shaded and the
  ill-conditioned, force-from-inside and force-parallel-to-a-face regions marked (docs/model.md §9);
* :func:`scene`: vehicle outlines at impact, crush profiles, contact point, impulse line,
  n-t axes (momentum), labelled velocity arrows before and after with a scale bar;
* :func:`crush_profile`: one vehicle's crush profile in its body frame, crush-area centroid,
  contact point and the force line at the vehicle's own force angle α (§6);
* :func:`stiffness`: a barrier-test line or crash-energy line with its A, B, G (§7);
* :func:`energy_partition` and :func:`energy_partition_thesis_example`: the §8 branch
  energies against sigma1, scaled so that the dissipated energy is E_R;
* :func:`sensitivity`: Sobol' first-order and total indices.

Every function takes ``system`` ("us", "si" or "metric") for its axis units
(:func:`crashmc.units.display_unit`) and returns a matplotlib Figure; :func:`save` writes it
as PNG and SVG with the crashmc version, case, seed and sample count in the files' metadata
and in a footer.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from crashmc import units
from crashmc.status import Status

__all__ = [
    "crush_profile",
    "energy_partition",
    "energy_partition_thesis_example",
    "mc_histograms",
    "save",
    "scene",
    "sensitivity",
    "stiffness",
    "sweep",
]

COLORS = ("tab:blue", "tab:orange")

#: Shading of the sweep's regions: (face colour, hatch, alpha, legend label).
BAND_PHYSICAL = ("tab:green", None, 0.10, "both pre-impact speeds physical (v1 ≥ 0, v2 ≥ 0, valid)")
BAND_ILL = ("tab:purple", "///", 0.18, "speeds not determined (ill-conditioned / singular heading)")
BAND_INSIDE = ("0.45", None, 0.30, "no result: force from inside a vehicle (|α| > 90°) or parallel to a face")
BAND_POLE = ("tab:red", None, 0.35, "force parallel to a face (α = ±90°): tan² α pole, off scale")


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _pretty(label: str) -> str:
    """A unit label as it reads on a figure: lbf·ft, in², √N."""
    label = label.replace("*", "·").replace("^2", "²")
    if "··0.5" in label:
        unit, _, rest = label.partition("··0.5")
        label = f"√{unit}{rest}"
    return label


def _unit(kind: str, system: str) -> tuple[float, str]:
    """(SI value of one display unit, its label as printed on figures)."""
    factor, label = units.display_unit(kind, system)
    return factor, _pretty(label)


def _f(x) -> float:
    """A scalar from a scalar or a one-element array (result records hold arrays)."""
    return float(np.asarray(x, dtype=float).reshape(-1)[0])


# ---- Monte Carlo histograms ---------------------------------------------------------------------

_SPEED_PAIRS = (("delta_v1", "delta_v2"), ("v1", "v2"))


def _output_kind(name: str) -> tuple[str, str]:
    """(display kind, description) of a tracked Monte Carlo output."""
    if name.startswith("delta_v"):
        return "speed", "ΔV"
    if name in ("v1", "v2"):
        return "speed", "pre-impact speed"
    if name.startswith("bes"):
        return "speed", "barrier equivalent speed"
    if name.startswith("closing_speed"):
        return "speed", "closing speed along the force line"
    if "_after" in name and name[:2] in ("v1", "v2"):
        return ("speed", "post-impact velocity, " + name[2:3] + " component") if name[2] in "xy" else ("speed", name)
    if name.startswith("omega"):
        return "yaw_rate", "post-impact yaw rate"
    if name.startswith("energy"):
        return "energy", {
            "energy_loss": "energy dissipated",
            "energy1": "crush energy, vehicle 1",
            "energy2": "crush energy, vehicle 2",
        }.get(name, "crush energy")
    if name.startswith("pdof"):
        return "angle", "PDOF_x (impulse direction on vehicle 1)"
    return "dimensionless", name


def _num(x: float) -> str:
    """Three or four significant figures, no exponent for ordinary values."""
    return f"{x:,.1f}" if abs(x) >= 10 else f"{x:.2f}"


def _vehicle(name: str) -> Optional[str]:
    for tag in ("1", "2"):
        if name.endswith(tag) or name.startswith(f"v{tag}") or f"{tag}_" in name:
            return tag
    return None


def _default_panels(result) -> list[tuple[str, ...]]:
    tracked = set(result.outputs)
    panels: list[tuple[str, ...]] = [p for p in _SPEED_PAIRS if set(p) <= tracked]
    if ("v1", "v2") not in panels:  # a momentum study: the speeds are inputs, show what it dissipates
        for extra in (("energy_loss",), ("energy",)):
            if set(extra) <= tracked:
                panels.append(extra)
                break
    if not panels:
        panels = [(o,) for o in result.outputs[:2]]
    return panels


def _status_line(result) -> str:
    """The statuses other than OK, with what happened to them."""
    plan = getattr(result, "_plan", None)
    accept = set(getattr(plan, "accept", (Status.OK, Status.ILL_CONDITIONED)))
    accept_speeds = set(getattr(plan, "accept_speeds", (Status.OK,)))
    parts = []
    for name, count in result.status_counts.items():
        if not count or name == "ok":
            continue
        code = Status[name.upper()]
        if code in accept and code not in accept_speeds:
            how = "in the ΔV histograms, left out of the speed statistics"
        elif code in accept:
            how = "in the histograms"
        else:
            how = "left out of the histograms"
        parts.append(f"{name} {count:,} ({how})")
    return "flagged: " + "; ".join(parts) if parts else "no sample flagged"


def mc_histograms(
    result, outputs: Optional[Sequence[Sequence[str]]] = None, system: str = "us", level: float = 0.90, bins: int = 80
):
    """One panel per group of outputs (vehicles 1 and 2 overlaid), the ``level`` credible
    interval shaded and the median dashed; the legend gives each output's median and
    interval. ``outputs`` (a sequence of pairs or single names) defaults to what the study
    tracks: the ΔV pair, the pre-impact speed pair where tracked (crash3, energy), and the
    dissipated energy of a momentum study (whose speeds are inputs).

    A histogram counts only the samples with a full result (``result.count(name)`` of
    ``result.n``); each panel's title says how many, and the figure's title lists the flagged
    statuses and whether they entered the histograms. Histograms are rebinned from the
    exact fine histograms of the run."""
    plt = _plt()
    panels = _default_panels(result) if outputs is None else [tuple([p] if isinstance(p, str) else p) for p in outputs]
    tracked = set(result.outputs)
    missing = [o for p in panels for o in p if o not in tracked]
    if missing:
        raise KeyError(f"{', '.join(map(repr, missing))} not tracked by this study; tracked: {', '.join(result.outputs)}")
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 5.0), squeeze=False)
    for ax, group in zip(axes[0], panels):
        kind, what = _output_kind(group[0])
        factor, label = _unit(kind, system)
        counts_txt = []
        points = []  # outputs without spread (constant inputs): drawn as a line, not a histogram
        for j, name in enumerate(group):
            color = COLORS[j % 2] if len(group) > 1 else "tab:green"
            veh = _vehicle(name) if len(group) > 1 else None
            tag = f"vehicle {veh}" if veh else what
            n_valid = result.count(name)
            counts_txt.append(f"{n_valid:,}")
            counts, edges = result.histogram(name)
            if counts.sum() == 0 or n_valid == 0:
                ax.plot([], [], color=color, label=f"{tag}: no sample with a full result")
                continue
            lo, hi = result.credible_interval(name, level)
            med = result.quantile(name, 0.5)
            if result.max(name) - result.min(name) <= 1e-6 * max(abs(med), 1e-300):
                ax.axvline(
                    med / factor, color=color, lw=2.5, label=f"{tag}: every sample {_num(med / factor)} {label} (no spread)"
                )
                points.append(med / factor)
                continue
            group_by = max(1, counts.size // bins)
            c = counts[: counts.size // group_by * group_by].reshape(-1, group_by).sum(1)
            e = edges[: c.size * group_by + 1 : group_by]
            keep = np.flatnonzero(c)
            lo_i, hi_i = keep[0], keep[-1] + 1
            widths = np.diff(e)[lo_i:hi_i] / factor
            dens = c[lo_i:hi_i] / c.sum() / widths
            ax.stairs(dens, e[lo_i : hi_i + 1] / factor, color=color, fill=True, alpha=0.30)
            ax.stairs(
                dens,
                e[lo_i : hi_i + 1] / factor,
                color=color,
                label=f"{tag}: median {_num(med / factor)}, {level:.0%} interval "
                f"{_num(lo / factor)} – {_num(hi / factor)} {label}",
            )
            ax.axvspan(lo / factor, hi / factor, color=color, alpha=0.10)
            ax.axvline(med / factor, color=color, lw=1.5, ls="--")
        if points and len(points) == len(group):
            mid, half = 0.5 * (min(points) + max(points)), max(0.5 * (max(points) - min(points)), 0.02 * abs(max(points)), 1e-9)
            ax.set_xlim(mid - 1.6 * half, mid + 1.6 * half)
            ax.set_yticks([])
        else:
            ax.set_ylim(0, ax.get_ylim()[1] * 1.05)
        ax.ticklabel_format(axis="x", useOffset=False, style="plain")
        ax.set_xlabel(f"{what} ({label})" if label else what)
        ax.set_ylabel(f"probability density (1/{label})" if label else "probability density")
        samples = counts_txt[0] if len(set(counts_txt)) == 1 else " and ".join(counts_txt)
        ax.set_title(f"{what}: {samples} of {result.n:,} samples with a full result", fontsize=10)
        ax.legend(fontsize=9, loc="upper center", bbox_to_anchor=(0.5, -0.15), frameon=False)
        ax.grid(alpha=0.25)
    fig.suptitle(
        f"{result.model} Monte Carlo, {result.n:,} samples: histograms count only the samples with a full "
        f"result; median dashed, {level:.0%} interval shaded\n{_status_line(result)}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


# ---- sweeps -------------------------------------------------------------------------------------


def _runs(mask, x) -> list[tuple[float, float]]:
    """Spans of x where ``mask`` holds, each widened to half-way to its neighbours."""
    mask = np.asarray(mask, dtype=bool)
    x = np.asarray(x, dtype=float)
    if not mask.any():
        return []
    mid = np.concatenate([[x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]]])
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(mid[s], mid[e]) for s, e in zip(starts, ends)]


def _crossings(y, x) -> list[float]:
    """x where y changes sign between neighbours (linear interpolation)."""
    y = np.asarray(y, dtype=float)
    out = []
    for k in range(len(y) - 1):
        a, b = y[k], y[k + 1]
        if np.isfinite(a) and np.isfinite(b) and (a == 0 or a * b < 0):
            out.append(x[k] + (x[k + 1] - x[k]) * (a / (a - b) if a != b else 0.0))
    return out


def _broken(deg):
    """Angles in degrees with NaN where they wrap, so a line never jumps across the axis."""
    deg = np.asarray(deg, dtype=float).copy()
    jump = np.flatnonzero(np.abs(np.diff(deg)) > 180.0)
    return np.insert(deg, jump + 1, np.nan), jump + 1


def _with_breaks(x, deg):
    y, where = _broken(deg)
    return np.insert(np.asarray(x, dtype=float), where, np.nan), y


def _limits(values, ref_mask, *, top=1.25, below=0.0):
    """y limits from the values where ``ref_mask`` holds: (-below·hi, top·hi), hi the largest
    of them (at least 0)."""
    ref = np.concatenate([v[ref_mask & np.isfinite(v)] for v in values])
    if ref.size == 0:
        ref = np.concatenate([v[np.isfinite(v)] for v in values])
    if ref.size == 0 or not np.abs(ref).max() > 0:
        return None
    hi = max(float(ref.max()), 0.25 * float(np.abs(ref).max()))
    return -below * hi, top * hi


def sweep(grid, r, theta_e: Optional[float] = None, system: str = "us", over: str = "theta_e", marker: Optional[float] = None):
    """The energy method (or crash3) along a sweep (docs/model.md §9, the thesis's θE sweeps).

    ``grid`` (rad) is the swept force direction theta_e (``over="theta_e"``) or approach angle
    theta (``over="theta"``); ``r`` the EnergyResult or Crash3Result over it. ``marker``
    marks the case's value of the swept angle. For ``over="theta_e"``, ``theta_e`` does the
    same (the older spelling); for ``over="theta"`` it is the fixed force direction, named in
    the title.

    Three panels share the x axis: magnitudes along the force line (closing and separating
    speeds, ΔV); pre-impact speeds (solid) and post-impact speeds (dashed); the post-impact
    directions of travel (headings CCW from vehicle 1's heading, :func:`crashmc.heading`).
    Regions: green where both pre-impact speeds are physical (valid status, v1 ≥ 0, v2 ≥ 0);
    hatched purple where the speeds are not determined (ILL_CONDITIONED, SINGULAR_HEADING);
    grey where the force comes from inside a vehicle (FORCE_FROM_INSIDE: no result); red
    bands at the tan² α poles (a force parallel to a crushed face, crash3 results). The y range
    is set by the physical region; values beyond it (near the poles) are clipped.
    """
    from crashmc.pdof import heading

    if over not in ("theta_e", "theta"):
        raise ValueError(f"over must be 'theta_e' or 'theta', got {over!r}")
    plt = _plt()
    from matplotlib.patches import Patch

    factor, label = _unit("speed", system)
    x = np.degrees(np.asarray(grid, dtype=float))
    status = np.asarray(r.status).astype(int)
    v1, v2 = np.asarray(r.v1, dtype=float), np.asarray(r.v2, dtype=float)
    valid = np.isin(
        status, [int(s) for s in (Status.OK, Status.NEGATIVE_SPEED, Status.ILL_CONDITIONED, Status.STEEP_FORCE_ANGLE)]
    )
    ill = np.isin(status, [int(Status.ILL_CONDITIONED), int(Status.SINGULAR_HEADING)])
    inside = status == int(Status.FORCE_FROM_INSIDE)
    physical = valid & ~ill & (v1 >= 0) & (v2 >= 0)

    # tan² α poles (crash3): where a vehicle's force angle crosses ±90°; only those next to
    # results are drawn (a pole inside a force-from-inside region changes nothing)
    poles = []
    for name in ("alpha1", "alpha2"):
        if hasattr(r, name):
            poles += _crossings(np.cos(np.asarray(getattr(r, name), dtype=float)), x)
    parallel = status == int(Status.FORCE_PARALLEL_TO_FACE)
    if not poles:
        poles = [0.5 * (a + b) for a, b in _runs(parallel, x)]
    no_result = inside | parallel
    near = max(2, len(x) // 90)

    def beside_results(p):
        k = int(np.searchsorted(x, p))
        window = slice(max(0, k - near), min(len(x), k + near))
        return bool((~no_result[window]).any())

    poles = [p for p in poles if beside_results(p)]

    def grey_side(p):
        """+1 if the region right of the pole has no result (the label goes there), else -1."""
        k = int(np.searchsorted(x, p))
        right = no_result[min(k, len(x) - 1) : min(len(x), k + near)].mean() if k < len(x) else 0.0
        left = no_result[max(0, k - near) : k].mean() if k > 0 else 0.0
        return 1 if right >= left else -1

    fig, (a, b, c) = plt.subplots(3, 1, figsize=(12.5, 11.5), sharex=True, gridspec_kw=dict(height_ratios=(1.0, 1.2, 0.9)))

    # magnitudes
    mags = [
        (np.asarray(r.closing_speed_before, dtype=float), "closing speed s_before", "k", "-"),
        (np.abs(np.asarray(r.closing_speed_after, dtype=float)), "separating speed |s_after|", "0.5", "-"),
        (np.asarray(r.delta_v1, dtype=float), "ΔV vehicle 1", COLORS[0], "-"),
        (np.asarray(r.delta_v2, dtype=float), "ΔV vehicle 2", COLORS[1], "-"),
    ]
    for y, lab, col, ls in mags:
        a.plot(x, y / factor, color=col, ls=ls, label=lab)
    a.set_ylabel(f"speed ({label})")
    a.set_title("magnitudes along the force line", fontsize=10)
    # y ranges: magnitudes from every valid result within CRASH3's force-angle range (no
    # STEEP_FORCE_ANGLE: those grow without bound towards the tan² α poles), speeds from the
    # physical band
    moderate = valid & (status != int(Status.STEEP_FORCE_ANGLE))
    lim = _limits([m[0] / factor for m in mags], moderate if moderate.any() else valid)
    if lim:
        a.set_ylim(0, lim[1])

    # speeds
    after1 = np.hypot(r.v1x_after, r.v1y_after)
    after2 = np.hypot(r.v2x_after, r.v2y_after)
    b.plot(x, v1 / factor, color=COLORS[0], label="vehicle 1 before (signed)")
    b.plot(x, v2 / factor, color=COLORS[1], label="vehicle 2 before (signed)")
    b.plot(x, after1 / factor, color=COLORS[0], ls="--", label="vehicle 1 after")
    b.plot(x, after2 / factor, color=COLORS[1], ls="--", label="vehicle 2 after")
    b.axhline(0, color="k", lw=0.6)
    b.set_ylabel(f"speed ({label})")
    b.set_title(
        "pre-impact speeds (solid; negative = moving backwards: not physical) and post-impact speeds (dashed)", fontsize=10
    )
    for ref in (physical & moderate, physical, moderate, valid):
        if ref.any():
            break
    lim = _limits([v1 / factor, v2 / factor, after1 / factor, after2 / factor], ref, top=1.4, below=0.35)
    if lim:
        b.set_ylim(*lim)

    # post-impact headings
    for vx, vy, col, lab in (
        (r.v1x_after, r.v1y_after, COLORS[0], "vehicle 1 after"),
        (r.v2x_after, r.v2y_after, COLORS[1], "vehicle 2 after"),
    ):
        hx, hy = _with_breaks(x, np.degrees(heading(vx, vy)))
        c.plot(hx, hy, color=col, ls="--", label=lab)
    c.axhline(0, color=COLORS[0], lw=0.8, ls=":", label="vehicle 1 before (0°)")
    if over == "theta":
        hx, hy = _with_breaks(x, np.degrees(np.angle(np.exp(1j * np.radians(x)))))
        c.plot(hx, hy, color=COLORS[1], lw=0.8, ls=":", label="vehicle 2 before (theta)")
    c.set_ylim(-180, 180)
    c.set_yticks(range(-180, 181, 90))
    c.set_ylabel("heading (deg, CCW from\nvehicle 1's heading)")
    c.set_title("post-impact directions of travel", fontsize=10)

    # regions, on every panel
    bands = [(physical, BAND_PHYSICAL), (ill, BAND_ILL), (no_result, BAND_INSIDE)]
    for ax in (a, b, c):
        for mask, (col, hatch, alpha, _) in bands:
            for x0, x1 in _runs(mask, x):
                if hatch:
                    ax.axvspan(x0, x1, facecolor="none", edgecolor=col, hatch=hatch, alpha=0.6, lw=0)
                    ax.axvspan(x0, x1, color=col, alpha=alpha * 0.4, lw=0)
                else:
                    ax.axvspan(x0, x1, color=col, alpha=alpha, lw=0)
        span = x.max() - x.min()
        for p in poles:
            ax.axvspan(p - 0.004 * span, p + 0.004 * span, color=BAND_POLE[0], alpha=BAND_POLE[2], lw=0)
    for ax in (a, b):
        for p in poles:
            side = grey_side(p)
            ax.annotate(
                "force parallel to a face",
                xy=(p, 0.97),
                xycoords=("data", "axes fraction"),
                xytext=(4 * side, 0),
                textcoords="offset points",
                ha="left" if side > 0 else "right",
                va="top",
                rotation=90,
                fontsize=7,
                color=BAND_POLE[0],
            )

    chosen = marker if marker is not None else (theta_e if over == "theta_e" else None)
    what = (
        "force direction theta_e (deg, CCW from vehicle 1's heading: 0 = from the front)"
        if over == "theta_e"
        else "approach angle theta (deg, vehicle 2's heading CCW from vehicle 1's)"
    )
    for ax in (a, b, c):
        if chosen is not None:
            cx = math.degrees(chosen)
            if x.min() <= cx % 360 <= x.max() and not x.min() <= cx <= x.max():
                cx %= 360
            ax.axvline(cx, color="k", ls=":", lw=1.2, label=f"case {'theta_e' if over == 'theta_e' else 'theta'}")
        ax.grid(alpha=0.25)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    c.set_xlabel(what)
    step = 45 if (x.max() - x.min()) > 120 else 15
    c.set_xticks(np.arange(math.ceil(x.min() / step) * step, x.max() + 1e-9, step))
    c.set_xlim(x.min(), x.max())

    handles = [
        Patch(facecolor=col, alpha=max(alpha, 0.25), hatch=hatch, edgecolor=col if hatch else "none", label=lab)
        for col, hatch, alpha, lab in (BAND_PHYSICAL, BAND_ILL, BAND_INSIDE, BAND_POLE)
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False, bbox_to_anchor=(0.5, 0.0))
    title = "energy method" if not hasattr(r, "alpha1") else "crash3 (crush energy recomputed at each force direction)"
    fixed = ""
    if over == "theta" and theta_e is not None and theta_e != marker:
        fixed = f", theta_e = {math.degrees(theta_e):.1f}°"
    fig.suptitle(f"{title}: sweep over {'theta_e' if over == 'theta_e' else 'theta'}{fixed}", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.98))
    return fig


# ---- the impact scene ---------------------------------------------------------------------------


def _outline(width, a, b):
    return np.array([[-width / 2, -b], [width / 2, -b], [width / 2, a], [-width / 2, a], [-width / 2, -b]])


def _round_value(x: float) -> float:
    """A round number (1, 2, 5 × 10^k) not above x."""
    if not x > 0:
        return 1.0
    k = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**k <= x:
            return m * 10**k
    return 10**k


def scene(
    geometry: dict,
    result,
    *,
    dims: Sequence[tuple[float, float, float]],
    profiles=None,
    system: str = "us",
    theta_n: Optional[float] = None,
    labels: Optional[Sequence[str]] = None,
    speeds: Optional[tuple[float, float]] = None,
):
    """Both vehicles at impact in vehicle 1's frame, the contact point P at the origin.

    Outlines and CGs, the crushed faces' profiles (``profiles`` = ((depths, positions, face)
    of each vehicle, m) or None), the impulse line through P with the direction of the
    impulse on vehicle 1 (PDOF_x = atan2(J_y, J_x)), the n-t axes at P when ``theta_n`` is
    given (the momentum method's θ1, §3), and velocity arrows at the CGs before (solid) and
    after (dashed), each labelled with its value, with a scale bar.

    ``geometry`` holds x1, y1, x2, y2 (m) and theta (rad); ``dims`` = ((W_L, a, b) of vehicle
    1, of vehicle 2) in m. ``result`` is an EnergyResult, Crash3Result or MomentumResult
    (scalar or one-element); a momentum result has no pre-impact speeds: pass
    ``speeds=(v1, v2)`` (m/s, signed along the headings). ``labels`` names the vehicles.
    """
    from crashmc.reference import contact_point

    plt = _plt()
    factor, label = _unit("speed", system)
    lfac, llab = _unit("length", system)
    names = tuple(labels) if labels is not None else ("vehicle 1", "vehicle 2")
    th = float(geometry["theta"])
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    r1 = np.array([geometry["x1"], geometry["y1"]], dtype=float)
    r2 = rot @ np.array([geometry["x2"], geometry["y2"]], dtype=float)
    cg = (-r1, -r2)
    rots = (np.eye(2), rot)
    fig, ax = plt.subplots(figsize=(9.5, 8.5))
    outlines = [np.zeros((1, 2))]
    for i in range(2):
        w, a, b = dims[i]
        body = _outline(w, a, b) @ rots[i].T + cg[i]
        outlines.append(body)
        ax.fill(body[:, 0] / lfac, body[:, 1] / lfac, color=COLORS[i], alpha=0.08)
        ax.plot(body[:, 0] / lfac, body[:, 1] / lfac, color=COLORS[i], lw=1.5, label=names[i])
        ax.plot(*(cg[i] / lfac), "o", color=COLORS[i], ms=6)
        ax.annotate(
            f"CG {i + 1}", cg[i] / lfac, xytext=(-6, -12), textcoords="offset points", fontsize=8, color=COLORS[i], ha="right"
        )
        if profiles is not None and profiles[i] is not None:
            depths, positions, face = profiles[i]
            pts = np.array([contact_point(wp, cc, face, w, a, b) for wp, cc in zip(positions, depths)])
            world = pts @ rots[i].T + cg[i]
            ax.plot(
                world[:, 0] / lfac,
                world[:, 1] / lfac,
                color=COLORS[i],
                lw=2.5,
                alpha=0.9,
                marker=".",
                label=f"{names[i]} crush profile ({face})",
            )

    pts_all = np.vstack(outlines)
    half = 0.5 * float(np.max(pts_all.max(0) - pts_all.min(0)))
    arrows: list[tuple[Any, Any]] = []  # (tail, tip) of every arrow, in plotted units
    ax.plot(0, 0, "k*", ms=13, label="contact point P", zorder=5)

    # impulse line and the impulse on vehicle 1
    pdof = _f(result.pdof_x)
    if math.isfinite(pdof):
        j = np.array([math.cos(pdof), math.sin(pdof)])
        L = 0.9 * half
        ax.plot(
            [-L * j[0] / lfac, L * j[0] / lfac], [-L * j[1] / lfac, L * j[1] / lfac], "k-.", lw=1, label="impulse line through P"
        )
        ax.annotate(
            "", xy=0.35 * half * j / lfac, xytext=(0, 0), arrowprops=dict(arrowstyle="-|>", color="k", lw=2.2, mutation_scale=16)
        )
        arrows.append((np.zeros(2), 0.35 * half * j / lfac))
        ax.plot(
            [],
            [],
            "k",
            lw=2.2,
            marker=">",
            ms=6,
            label=f"impulse on vehicle 1\n(PDOF_x {math.degrees(pdof):.1f}°, "
            f"theta_e {math.degrees(float(units.pdof_x_to_theta_e(pdof))):.1f}°)",
        )

    if theta_n is not None:
        n = np.array([math.sin(theta_n), -math.cos(theta_n)])
        t = np.array([math.cos(theta_n), math.sin(theta_n)])
        for vec, name in ((n, "n"), (t, "t")):
            tip = 0.22 * half * vec / lfac
            ax.annotate("", xy=tip, xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="tab:green", lw=1.6))
            ax.annotate(
                name,
                tip,
                xytext=(3 * np.sign(vec[0] or 1), 3),
                textcoords="offset points",
                color="tab:green",
                fontsize=10,
                fontweight="bold",
            )
        ax.plot([], [], color="tab:green", label=f"n-t axes (theta_n {math.degrees(theta_n):.1f}°)")

    # velocities
    if speeds is not None:
        s1, s2 = float(speeds[0]), float(speeds[1])
    elif hasattr(result, "v1"):
        s1, s2 = _f(result.v1), _f(result.v2)
    else:
        s1 = s2 = math.nan
    vel_before = (np.array([0.0, s1]), s2 * np.array([-math.sin(th), math.cos(th)]))
    vel_after = (np.array([_f(result.v1x_after), _f(result.v1y_after)]), np.array([_f(result.v2x_after), _f(result.v2y_after)]))
    finite = [float(np.hypot(*v)) for v in vel_before + vel_after if np.all(np.isfinite(v))]
    fastest = max(finite + [1e-9])
    scale = 0.85 * half / fastest  # m of drawing per m/s: the fastest arrow spans 85 % of the half-size
    speed_labels: list[tuple[str, Any, Any, str]] = []  # (text, arrow tip, direction, colour)
    for i in range(2):
        for v, ls, when in ((vel_before[i], "-", "before"), (vel_after[i], "--", "after")):
            if not np.all(np.isfinite(v)) or np.hypot(*v) < 1e-9:
                continue
            tip = (cg[i] + v * scale) / lfac
            ax.annotate(
                "",
                xy=tip,
                xytext=cg[i] / lfac,
                arrowprops=dict(arrowstyle="-|>", color=COLORS[i], ls=ls, lw=1.8, mutation_scale=14),
            )
            arrows.append((cg[i] / lfac, tip))
            speed_labels.append((f"{np.hypot(*v) / factor:.1f} {label} {when}", tip, v / np.hypot(*v), COLORS[i]))
            pts_all = np.vstack([pts_all, cg[i] + v * scale])
    if not math.isfinite(s1):
        ax.text(0.01, 0.01, "pre-impact speeds not given (pass speeds=(v1, v2))", transform=ax.transAxes, fontsize=8)

    ax.set_aspect("equal")
    lo, hi = pts_all.min(0) / lfac, pts_all.max(0) / lfac
    pad = 0.12 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - 2 * pad, hi[1] + pad)
    # scale bar: a round speed, bottom left
    bar = _round_value(fastest / factor / 2)
    x0, y0 = lo[0] - 0.5 * pad, lo[1] - 1.4 * pad
    length = bar * factor * scale / lfac
    ax.plot([x0, x0 + length], [y0, y0], color="k", lw=3, solid_capstyle="butt")
    ax.annotate(
        f"{bar:g} {label}", (x0 + length / 2, y0), xytext=(0, 4), textcoords="offset points", ha="center", va="bottom", fontsize=9
    )
    ax.set_xlabel(f"x ({llab}), vehicle 1's right")
    ax.set_ylabel(f"y ({llab}), vehicle 1's heading")
    ax.set_title("impact configuration: velocities at the CGs before (solid) and after (dashed)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _place_labels(fig, ax, speed_labels, arrows)
    return fig


def _place_labels(fig, ax, labels, arrows) -> None:
    """Each speed label beside its arrow's tip, at the first of a few offsets where it covers
    no arrow, no label placed before and nothing outside the axes (else where it covers
    least): labels go last, once the layout is fixed, so the test is in final display units."""
    fig.canvas.draw()  # applies the equal aspect, which moves the axes
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    t = np.linspace(0.0, 1.0, 60)[:, None]
    lines = [ax.transData.transform(a + t * (b - a)) for a, b in arrows]
    taken = [c.get_window_extent(renderer) for c in ax.texts]  # the CG labels
    for text, tip, d, color in labels:
        perp = np.array([-d[1], d[0]])
        if np.dot(perp, tip) < 0:
            perp = -perp  # away from P, the busiest place, first
        best = None
        for off in (9 * perp + 4 * d, 9 * perp - 6 * d, 8 * d, -9 * perp + 4 * d, -9 * perp - 6 * d, 9 * perp + 16 * d):
            ann = ax.annotate(
                text,
                tip,
                xytext=off,
                textcoords="offset points",
                fontsize=8,
                color=color,
                zorder=6,
                ha="left" if off[0] > 2 else "right" if off[0] < -2 else "center",
                va="bottom" if off[1] > 2 else "top" if off[1] < -2 else "center",
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85),
            )
            box = ann.get_window_extent(renderer).padded(3)
            cost = sum(int(box.count_contains(seg)) for seg in lines)
            cost += sum(100 for other in taken if box.overlaps(other))
            cost += 0 if frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1) else 50
            if best is None or cost < best[0]:
                if best is not None:
                    best[1].remove()
                best = (cost, ann, box)
            else:
                ann.remove()
            if cost == 0:
                break
        if best is not None:
            taken.append(best[2])


# ---- one vehicle's crush profile ----------------------------------------------------------------

FACE_NORMAL = {"front": 0.0, "right": -0.5 * math.pi, "rear": math.pi, "left": 0.5 * math.pi}


def crush_profile(
    depths,
    positions,
    face: str,
    *,
    width: float,
    a: float,
    b: float,
    alpha: Optional[float] = None,
    centroid: Optional[tuple[float, float]] = None,
    contact: Optional[tuple[float, float]] = None,
    system: str = "us",
    title: Optional[str] = None,
):
    """One vehicle's crush profile in its body frame (docs/model.md §6): outline, the crushed area,
    the crush points (depths C_j at positions w_j along ``face``), the crush-area centroid,
    an explicit contact point ``contact`` (body (x, y), m) where it differs from the centroid,
    and the force line through the contact point at the vehicle's own force angle ``alpha``
    (rad, relative to the face's inward normal: the force comes from the face's normal
    direction turned by alpha). ``centroid`` = body (x, y) (m) overrides the computed one
    (e.g. crash3's x_i, y_i).
    Beyond 45° the angle is drawn in red (outside CRASH3's range for the tan² α correction),
    beyond 90° the force comes from inside the vehicle.

    ``width`` W_L, ``a``, ``b`` (m) as in :func:`crashmc.contact_point`; depths and positions
    in m."""
    import crashmc
    from crashmc.reference import contact_point

    plt = _plt()
    lfac, llab = _unit("length", system)
    cfac, clab = _unit("crush", system)
    depths = np.asarray(depths, dtype=float)
    positions = np.asarray(positions, dtype=float)
    fig, ax = plt.subplots(figsize=(7.5, 8.0))
    body = _outline(width, a, b)
    ax.plot(body[:, 0] / lfac, body[:, 1] / lfac, color="k", lw=1.5, label="undeformed outline")
    ax.plot(0, 0, "ko", ms=6)
    ax.annotate("CG", (0, 0), xytext=(5, -10), textcoords="offset points", fontsize=8)
    pts = np.array([contact_point(w, c, face, width, a, b) for w, c in zip(positions, depths)])
    base = np.array([contact_point(w, 0.0, face, width, a, b) for w in positions])
    poly = np.vstack([base, pts[::-1]])
    ax.fill(poly[:, 0] / lfac, poly[:, 1] / lfac, color="tab:red", alpha=0.25, label="crushed area")
    ax.plot(pts[:, 0] / lfac, pts[:, 1] / lfac, "-o", color="tab:red", ms=4, label="crush profile")
    outward = np.array([-math.sin(FACE_NORMAL[face]), math.cos(FACE_NORMAL[face])])
    inward = -outward
    # each depth is a dotted measurement line from the undeformed face, labelled outside the
    # vehicle, written along the outward normal so that neighbouring labels never collide
    rot_text = 90.0 if face in ("front", "rear") else 0.0
    for k, (p0, p, c) in enumerate(zip(base, pts, depths)):
        ax.plot([p0[0] / lfac, p[0] / lfac], [p0[1] / lfac, p[1] / lfac], color="tab:red", lw=0.7, ls=":")
        ax.annotate(
            f"C{k + 1} = {c / cfac:.3g} {clab}",
            p0 / lfac,
            xytext=(4 * outward[0], 4 * outward[1]),
            textcoords="offset points",
            fontsize=7,
            color="tab:red",
            rotation=rot_text,
            zorder=6,
            bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.8),
            ha="center" if rot_text else ("left" if outward[0] > 0 else "right"),
            va=("bottom" if outward[1] > 0 else "top") if rot_text else "center",
        )
    if centroid is None:
        cen = crashmc.crush_centroid(depths, positions)
        cpt = np.array(contact_point(_f(cen.w), _f(cen.c), face, width, a, b))
    else:
        cpt = np.asarray(centroid, dtype=float)
    ax.plot(*(cpt / lfac), "k*", ms=12, label=f"crush-area centroid (x {cpt[0] / lfac:.3g}, y {cpt[1] / lfac:.3g} {llab})")
    point = cpt
    if contact is not None:
        cp = np.asarray(contact, dtype=float)
        if np.hypot(*(cp - cpt)) > 1e-3:
            ax.plot(*(cp / lfac), "P", color="tab:purple", ms=10, label="contact point (given)")
            point = cp
    if alpha is not None:
        phi = FACE_NORMAL[face] + alpha
        src = np.array([-math.sin(phi), math.cos(phi)])  # the direction the force comes from
        L = 0.45 * max(width, a + b)
        start = point + L * src
        deg = math.degrees(alpha)
        steep = abs(deg) > 45.0
        col = "tab:red" if steep else "tab:green"
        ax.annotate(
            "", xy=point / lfac, xytext=start / lfac, arrowprops=dict(arrowstyle="-|>", color=col, lw=2.0, mutation_scale=16)
        )
        ax.plot(
            [start[0] / lfac, (point - 0.6 * L * src)[0] / lfac],
            [start[1] / lfac, (point - 0.6 * L * src)[1] / lfac],
            color=col,
            ls="-.",
            lw=1,
            label="force line",
        )
        normal_start = point - L * 0.6 * inward
        ax.plot(
            [normal_start[0] / lfac, point[0] / lfac],
            [normal_start[1] / lfac, point[1] / lfac],
            color="0.5",
            ls=":",
            lw=1,
            label="face normal",
        )
        note = f"α = {deg:.1f}°"
        if abs(deg) > 90.0:
            note += "\nforce from inside the vehicle"
        elif steep:
            note += "\nbeyond 45°: outside CRASH3's range\nfor the tan² α correction"
        ax.annotate(
            note,
            start / lfac,
            xytext=(0, 8),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=9,
            color=col,
            fontweight="bold" if steep else "normal",
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec=col, alpha=0.9),
        )
        extra = np.vstack([start, point - 0.6 * L * src])
    else:
        extra = np.zeros((0, 2))
    allp = np.vstack([body, extra])
    lo, hi = allp.min(0) / lfac, allp.max(0) / lfac
    pad = 0.12 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + 1.6 * pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({llab}), right")
    ax.set_ylabel(f"y ({llab}), forward")
    ax.set_title(title or f"crush profile, {face} face (depths in {clab})", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


# ---- stiffness lines ----------------------------------------------------------------------------


def stiffness(
    *,
    kind: str,
    A: Optional[float],
    B: Optional[float],
    mass: Optional[float] = None,
    width: Optional[float] = None,
    b0: Optional[float] = None,
    b1: Optional[float] = None,
    d0: Optional[float] = None,
    d1: Optional[float] = None,
    points=None,
    system: str = "us",
    title: Optional[str] = None,
):
    """A stiffness line (docs/model.md §7) with its coefficients A, B, G annotated.

    * ``kind="barrier"``: impact speed = b0 + b1 · crush (the thesis's Fig 4-4) for a test
      vehicle of ``mass`` (kg) and crush ``width`` L (m); b0 (m/s) and b1 (1/s) given, or
      derived from A, B: b1 = sqrt(B L/m), b0 = A L/(m b1).
    * ``kind="energy"`` (or ``"energy_line"``): sqrt(2E/L) = d0 + d1 c; d0 (√N) and d1 (√N/m)
      given, or derived: d1 = sqrt(B), d0 = A/d1.
    * ``kind="ab"``: stiffness given as A and B only: the barrier line where ``mass`` and
      ``width`` are given, else the crash-energy line (which needs neither).

    ``A`` (N/m), ``B`` (N/m²) may be None when the line's parameters are given. ``points``:
    test points (crush m, speed m/s) or (crush m, sqrt(2E/L) √N), drawn as markers."""
    from crashmc import reference as ref

    if kind == "energy_line":
        kind = "energy"
    elif kind == "ab":
        kind = "barrier" if mass is not None and width is not None else "energy"
    if kind not in ("barrier", "energy"):
        raise ValueError(f"kind must be 'barrier', 'energy' (or 'energy_line') or 'ab', got {kind!r}")
    plt = _plt()
    cfac, clab = _unit("crush", system)
    afac, alab = _unit("stiffness_a", system)
    bfac, blab = _unit("stiffness_b", system)
    gfac, glab = _unit("stiffness_g", system)
    if kind == "barrier":
        if b0 is None or b1 is None:
            if A is None or B is None or mass is None or width is None:
                raise ValueError("a barrier line needs b0 and b1, or A and B with the test mass and crush width")
            b1 = math.sqrt(B * width / mass)
            b0 = A * width / (mass * b1)
        if mass is not None and width is not None:
            A, B, G = ref.stiffness_from_barrier(mass, b0, b1, width)
        else:  # the line alone: A and B as given (they need the test's mass and width)
            G = A * A / (2 * B) if A is not None and B is not None else None
        p0, p1 = b0, b1
        yfac, ylab = _unit("speed", system)
        yname = "impact speed"
        eq = f"impact speed = b0 + b1 · crush\nb0 = {b0 / yfac:.3g} {ylab}, b1 = {b1:.3g} 1/s"
    else:
        if d0 is None or d1 is None:
            if A is None or B is None:
                raise ValueError("an energy line needs d0 and d1, or A and B")
            d1 = math.sqrt(B)
            d0 = A / d1
        A, B, G = ref.stiffness_from_energy_line(d0, d1)
        p0, p1 = d0, d1
        yfac, ylab = _unit("energy_line_d0", system)
        d1fac, d1lab = _unit("energy_line_d1", system)
        yname = "√(2E/L)"
        eq = f"√(2E/L) = d0 + d1 · c\nd0 = {d0 / yfac:.4g} {ylab}, d1 = {d1 / d1fac:.4g} {d1lab}"
    pts = np.asarray(points, dtype=float).reshape(-1, 2) if points is not None else np.zeros((0, 2))
    cmax = max([0.6] + list(pts[:, 0] * 1.15))
    c = np.linspace(0.0, cmax, 50)
    fig, ax = plt.subplots(figsize=(8, 5.2))
    ax.plot(c / cfac, (p0 + p1 * c) / yfac, color="tab:blue", lw=2, label="stiffness line")
    ax.plot([0], [p0 / yfac], "o", color="tab:blue", ms=6)
    ax.annotate(
        "no-damage speed b0" if kind == "barrier" else "d0",
        (0, p0 / yfac),
        xytext=(8, -4),
        textcoords="offset points",
        fontsize=8,
        va="top",
    )
    if pts.size:
        ax.plot(pts[:, 0] / cfac, pts[:, 1] / yfac, "s", color="tab:red", ms=7, label="test points")
    if A is not None and B is not None:
        text = f"{eq}\nA = {A / afac:,.4g} {alab}\nB = {B / bfac:,.4g} {blab}\nG = A²/2B = {G / gfac:,.4g} {glab}"
    else:
        text = f"{eq}\n(A, B need the test mass and crush width)"
    if kind == "barrier" and mass is not None and width is not None:
        text += (
            f"\n(test mass {mass / _unit('mass', system)[0]:,.0f} {_unit('mass', system)[1]}, "
            f"width {width / _unit('length', system)[0]:.3g} {_unit('length', system)[1]})"
        )
    ax.text(
        0.98,
        0.03,
        text,
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=8.5,
        bbox=dict(boxstyle="round,pad=0.4", fc="white", ec="0.6"),
    )
    ax.set_xlim(0, cmax / cfac)
    ax.set_ylim(0, max((p0 + p1 * cmax), *(list(pts[:, 1]) or [0])) / yfac * 1.08)
    ax.set_xlabel(f"residual crush ({clab})")
    ax.set_ylabel(f"{yname} ({ylab})")
    ax.set_title(title or ("barrier-test stiffness line" if kind == "barrier" else "crash-energy stiffness line"), fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


# ---- energy partition ---------------------------------------------------------------------------

#: The thesis's example of the energy partition (its Fig 3-1): identical 3500 lb vehicles with
#: k = h = 4 ft (h̄ = 1), dissipated energy E_R = 10,000 lbf·ft, sigma1 from -2 to 1.
THESIS_EXAMPLE: dict[str, Any] = dict(weight_lb=3500.0, k_ft=4.0, h_ft=4.0, energy_lbfft=10_000.0, sigma1=(-2.0, 1.0))

_BRANCHES = (
    ("energy1p", "vehicle 1, point P", COLORS[0], "-"),
    ("energy2p", "vehicle 2, point P", COLORS[1], "-"),
    ("energy1", "vehicle 1, translation", COLORS[0], "--"),
    ("energy2", "vehicle 2, translation", COLORS[1], "--"),
    ("energy1_omega", "vehicle 1, rotation", COLORS[0], ":"),
    ("energy2_omega", "vehicle 2, rotation", COLORS[1], ":"),
)


def partition_scale(m2_over_m1: float, hbar1: float, hbar2: float, e: float) -> float:
    """E_R / (m1 s_before²): the non-dimensional dissipated energy of §8, ½ M̄eff (1 - e²).

    A branch energy in units of the dissipated energy is ΔĒ / partition_scale, where ΔĒ is
    :func:`crashmc.nondimensional`'s value (units of m1 s_before²)."""
    g1, g2 = 1.0 / (1.0 + hbar1), 1.0 / (1.0 + hbar2)
    m_eff = g1 * m2_over_m1 * g2 / (g1 + m2_over_m1 * g2)
    return 0.5 * m_eff * (1.0 - e * e)


def energy_partition(
    m2_over_m1: float,
    hbar1: float,
    hbar2: float,
    e: float,
    sigma1=None,
    *,
    energy: Optional[float] = None,
    system: str = "us",
    title: Optional[str] = None,
):
    """The six §8 branch energies and the dissipated energy against sigma1.

    Normalization: every energy is divided by the dissipated energy E_R, so the dissipated
    line is 1; given ``energy`` = E_R (J), they are multiplied by it and drawn in the display
    unit of ``system``, the dissipated line then being E_R. With ΔĒ the values of
    :func:`crashmc.nondimensional` (units of m1 s_before²), the plotted quantity is

        ΔE / E_R = ΔĒ / (½ M̄eff (1 - e²))

    because E_R = ½ M_eff (1 - e²) s_before² (§4). (In units of ½ m1 s_before², the kinetic
    energy of vehicle 1 at the closing speed, the same energies are 2 ΔĒ.) With e = 1 nothing
    is dissipated and the energies are drawn in units of m1 s_before² instead.

    ``sigma1``: vehicle 1's P velocity along f before impact in units of the closing speed
    (default -2..1, the thesis's range)."""
    import crashmc

    plt = _plt()
    s = np.linspace(-2.0, 1.0, 301) if sigma1 is None else np.asarray(sigma1, dtype=float)
    r = crashmc.nondimensional(m2_over_m1, hbar1, hbar2, e, s)
    scale = partition_scale(m2_over_m1, hbar1, hbar2, e)
    if scale > 0:
        if energy is None:
            mult, ylabel = 1.0 / scale, "energy given up / dissipated energy E_R\n(= ΔĒ / (½ M̄eff (1 − e²)), ΔĒ in m1 s_before²)"
        else:
            efac, elab = _unit("energy", system)
            mult = energy / efac / scale
            ylabel = f"energy given up ({elab})\n(= E_R · ΔĒ / (½ M̄eff (1 − e²)), ΔĒ in m1 s_before²)"
    else:
        mult, ylabel = 1.0, "energy given up (units of m1 s_before²)"
    from matplotlib.ticker import StrMethodFormatter

    fig, ax = plt.subplots(figsize=(11.5, 5.4))
    for name, lab, col, ls in _BRANCHES:
        # vehicle 1 drawn wider underneath: where the two vehicles' branches coincide
        # (identical vehicles) both colours stay visible
        ax.plot(s, np.asarray(getattr(r, name)) * mult, label=lab, color=col, ls=ls, lw=3.0 if "1" in name else 1.4)
    ax.plot(s, np.asarray(r.energy_loss) * mult, "k", lw=2.2, label="dissipated (sum of the P branches)")
    ax.yaxis.set_major_formatter(StrMethodFormatter("{x:,.6g}"))
    legend_at = 1.01
    if scale > 0 and energy is not None:
        er = energy / _unit("energy", system)[0]
        sec = ax.secondary_yaxis("right", functions=(lambda y: y / er, lambda y: y * er))
        sec.set_ylabel("/ E_R")
        legend_at = 1.09
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlim(s.min(), s.max())
    ax.set_xlabel("sigma1: vehicle 1's P velocity along f before impact (units of the closing speed; vehicle 2's is sigma1 + 1)")
    ax.set_ylabel(ylabel)
    ax.set_title(title or f"§8 energy partition: M̄2 = {m2_over_m1:g}, h̄1 = {hbar1:g}, h̄2 = {hbar2:g}, e = {e:g}", fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(legend_at, 0.5), frameon=False)  # outside: the lines cross
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def energy_partition_thesis_example(system: str = "us", e: float = 0.0):
    """The thesis's energy-partition figure (its Fig 3-1): identical 3500 lb vehicles,
    k = h = 4 ft (h̄1 = h̄2 = h²/k² = 1), E_R = 10,000 lbf·ft dissipated, sigma1 from -2 to 1;
    energies in the display unit of ``system``, the dissipated line at E_R
    (:func:`energy_partition` states the normalization)."""
    ex = THESIS_EXAMPLE
    hbar = (ex["h_ft"] / ex["k_ft"]) ** 2
    lo, hi = ex["sigma1"]
    s = np.linspace(lo, hi, 301)
    m = ex["weight_lb"]
    title = (
        f"energy partition, the thesis's example: identical {m:,.0f} lb vehicles, k = h = {ex['k_ft']:g} ft "
        f"(h̄ = {hbar:g}), e = {e:g}, E_R = {ex['energy_lbfft']:,.0f} lbf·ft"
    )
    return energy_partition(1.0, hbar, hbar, e, s, energy=ex["energy_lbfft"] * units.LBF_FT, system=system, title=title)


# ---- Sobol' indices -----------------------------------------------------------------------------


def sensitivity(indices, output: str):
    """Sobol' first-order and total indices of ``output`` with their confidence intervals."""
    plt = _plt()
    order = np.argsort(-indices.ST[output])
    names = [indices.groups[i] for i in order]
    y = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(names) + 1.5))
    ax.barh(y - 0.2, indices.S1[output][order], 0.4, xerr=indices.S1_conf[output][order], label="first order S1")
    ax.barh(y + 0.2, indices.ST[output][order], 0.4, xerr=indices.ST_conf[output][order], label="total ST")
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set_xlabel("Sobol' index (share of variance)")
    ax.set_title(f"what drives {output}")
    ax.legend()
    fig.tight_layout()
    return fig


def save(fig, folder, name: str, *, version: str, case: str, seed=None, samples=None) -> list[Path]:
    """Writes ``name``.png and ``name``.svg with the provenance in a footer and metadata."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    prov = (
        f"crashmc {version} | case {case}"
        + (f" | seed {seed}" if seed is not None else "")
        + (f" | {samples:,} samples" if samples is not None else "")
    )
    fig.text(0.995, 0.003, prov, ha="right", va="bottom", fontsize=6, color="0.4")
    paths = []
    for ext, meta in (
        ("png", {"Software": f"crashmc {version}", "Description": prov}),
        ("svg", {"Creator": f"crashmc {version}", "Description": prov}),
    ):
        p = d / f"{name}.{ext}"
        tmp = d / f".{name}.tmp.{ext}"
        try:
            fig.savefig(tmp, format=ext, dpi=130, metadata=meta)
            tmp.replace(p)
        finally:
            tmp.unlink(missing_ok=True)  # left only if saving failed
        paths.append(p)
    _plt().close(fig)
    return paths
