"""The energy method (or crash3) along a sweep of the force direction or the approach angle
(docs/model.md §9), its physical, ill-conditioned and no-result regions shaded."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from crashmc.figures._common import COLORS, _plt, _unit
from crashmc.status import Status

__all__ = ["sweep"]

#: Shading of the sweep's regions: (face colour, hatch, alpha, legend label).
BAND_PHYSICAL = ("tab:green", None, 0.10, "both pre-impact speeds physical (v1 ≥ 0, v2 ≥ 0, valid)")
BAND_ILL = ("tab:purple", "///", 0.18, "speeds not determined (ill-conditioned / singular heading)")
BAND_INSIDE = ("0.45", None, 0.30, "no result: force from inside a vehicle (|α| > 90°) or parallel to a face")
BAND_POLE = ("tab:red", None, 0.35, "force parallel to a face (α = ±90°): tan² α pole, off scale")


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
