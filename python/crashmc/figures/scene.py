"""The impact scene: both vehicles at impact, crush profiles, contact point, impulse line,
n-t axes and labelled velocity arrows before and after."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Optional

import numpy as np

from crashmc import units
from crashmc.figures._common import COLORS, _f, _outline, _plt, _unit
from crashmc.figures._geometry import face_point

__all__ = ["scene"]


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
            pts = np.array([face_point(wp, cc, face, w, a, b) for wp, cc in zip(positions, depths)])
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
