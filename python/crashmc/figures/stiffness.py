"""A stiffness line (docs/model.md §7): barrier-test or crash-energy line with its A, B, G."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from crashmc.crush import stiffness_from_barrier, stiffness_from_energy_line
from crashmc.figures._common import _f, _plt, _unit

__all__ = ["stiffness"]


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
    G: Optional[float]
    if kind == "barrier":
        if b0 is None or b1 is None:
            if A is None or B is None or mass is None or width is None:
                raise ValueError("a barrier line needs b0 and b1, or A and B with the test mass and crush width")
            b1 = math.sqrt(B * width / mass)
            b0 = A * width / (mass * b1)
        if mass is not None and width is not None:
            A, B, G = (_f(x) for x in stiffness_from_barrier(mass, b0, b1, width))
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
        A, B, G = (_f(x) for x in stiffness_from_energy_line(d0, d1))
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
    if A is not None and B is not None and G is not None:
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
