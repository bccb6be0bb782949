"""One vehicle's crush profile in its body frame (docs/model.md §6): the crushed area, its
centroid, the contact point and the force line at the vehicle's own force angle."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from crashmc.crush import FACES, crush_centroid
from crashmc.figures._common import _f, _outline, _plt, _unit
from crashmc.figures._geometry import face_point

__all__ = ["crush_profile"]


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
    pts = np.array([face_point(w, c, face, width, a, b) for w, c in zip(positions, depths)])
    base = np.array([face_point(w, 0.0, face, width, a, b) for w in positions])
    poly = np.vstack([base, pts[::-1]])
    ax.fill(poly[:, 0] / lfac, poly[:, 1] / lfac, color="tab:red", alpha=0.25, label="crushed area")
    ax.plot(pts[:, 0] / lfac, pts[:, 1] / lfac, "-o", color="tab:red", ms=4, label="crush profile")
    outward = np.array([-math.sin(FACES[face]), math.cos(FACES[face])])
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
        cen = crush_centroid(depths, positions)
        cpt = np.array(face_point(_f(cen.w), _f(cen.c), face, width, a, b))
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
        phi = FACES[face] + alpha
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
