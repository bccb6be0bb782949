"""Finding the force direction theta_e from other evidence (docs/model.md §9).

theta_e is the hardest input of the energy method. For the pinned contact the dissipated
energy only scales magnitudes, so every direction in the solution depends on theta_e alone
and these tools work without an energy (a unit one is used; pass ``energy`` to get speeds at
the roots). A sideswipe (a given separation velocity ``separation_vx, separation_vy``) needs
the energy, since the separation velocity does not scale with it:

* :func:`sweep_theta_e`: every output of :func:`crashmc.energy` as theta_e goes 0..360°;
* :func:`pdof_from_speed_ratio`: theta_e from |v2|/|v1| and the approach angle (closed form
  for the pinned joint with e = 0, J ∝ -K⁻¹ u_before; root-finding otherwise);
* :func:`pdof_from_evidence`: the theta_e values at which an observed direction holds:
  vehicle 1's or 2's post-impact direction of travel, or the closing or separation velocity
  heading. All physical roots (s_before > 0) are returned.

Headings follow docs/model.md §1: CCW from vehicle 1's heading, so a velocity (v_x, v_y) has
heading atan2(-v_x, v_y) (vehicle 2's pre-impact velocity has heading theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from crashmc.errors import InputError
from crashmc.impact import energy as energy_method
from crashmc.impact import momentum
from crashmc.results import EnergyResult
from crashmc.units import pdof_x_to_theta_e

__all__ = ["PdofRoots", "heading", "pdof_from_evidence", "pdof_from_speed_ratio", "sweep_theta_e", "theta_e_grid"]

TWO_PI = 2.0 * math.pi


def heading(vx, vy):
    """Heading of a velocity (rad, CCW from vehicle 1's heading, docs/model.md §1)."""
    return np.arctan2(-np.asarray(vx, dtype=float), np.asarray(vy, dtype=float))


def _wrap(a):
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


def _geometry(m1, m2, k1, k2, x1, y1, x2, y2, theta) -> dict:
    geo = dict(m1=m1, m2=m2, k1=k1, k2=k2, x1=x1, y1=y1, x2=x2, y2=y2, theta=theta)
    for name, v in geo.items():
        if np.ndim(v) != 0:
            raise InputError(name, "must be a scalar for force-direction searches", v)
    return {k: float(v) for k, v in geo.items()}


def theta_e_grid(points: int) -> np.ndarray:
    """``points`` evenly spaced force directions over [0, 2π] (both ends included)."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise InputError("points", "must be a whole number >= 2", points)
    return np.linspace(0.0, TWO_PI, points)


def _solver(
    geo: dict,
    e: Optional[float],
    energy: Optional[float],
    separation_vx: Optional[float],
    separation_vy: Optional[float],
    threads: Optional[int] = None,
):
    """The energy method at given force directions: pinned with restitution ``e``, or a
    sideswipe with the given separation velocity (which needs ``energy``)."""
    if separation_vx is None and separation_vy is None:
        return lambda theta_e: energy_method(
            **geo, energy=1.0 if energy is None else energy, theta_e=theta_e, e=e, threads=threads
        )
    if energy is None:
        raise InputError(
            "energy", "is needed with a separation velocity: the sideswipe's directions depend on it", show_value=False
        )
    return lambda theta_e: energy_method(
        **geo, energy=energy, theta_e=theta_e, separation_vx=separation_vx, separation_vy=separation_vy, threads=threads
    )


def sweep_theta_e(
    m1,
    m2,
    k1,
    k2,
    x1,
    y1,
    x2,
    y2,
    theta,
    *,
    energy: float,
    e: Optional[float] = None,
    separation_vx: Optional[float] = None,
    separation_vy: Optional[float] = None,
    points: int = 361,
    threads: Optional[int] = None,
) -> tuple[np.ndarray, EnergyResult]:
    """(theta_e grid over [0, 2π], the energy method at every grid point) (docs/model.md §9):
    pinned with restitution ``e``, or a sideswipe with the given separation velocity."""
    grid = theta_e_grid(points)
    geo = _geometry(m1, m2, k1, k2, x1, y1, x2, y2, theta)
    return grid, _solver(geo, e, energy, separation_vx, separation_vy, threads)(grid)


@dataclass(frozen=True)
class PdofRoots:
    """The force directions that satisfy the evidence, and the energy method at each."""

    theta_e: np.ndarray
    result: EnergyResult

    def __len__(self) -> int:
        return int(self.theta_e.size)


def _roots(solve, error, grid_points: int = 7201, iterations: int = 60):
    """theta_e in (-π, π] where ``error(solve(theta_e))`` (a wrapped angle difference) crosses
    zero continuously; bisection on all brackets at once."""
    grid = np.linspace(0.0, TWO_PI, grid_points)
    f = error(solve(grid))
    a, b = f[:-1], f[1:]
    # a real crossing: opposite signs, both small (a wrapped angle jumping by 2π is not a root)
    cross = (np.sign(a) != np.sign(b)) & np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) < 1.0)
    cross |= a == 0.0
    lo, hi = grid[:-1][cross], grid[1:][cross]
    flo = a[cross]
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        fm = error(solve(mid))
        left = (np.sign(fm) == np.sign(flo)) & (flo != 0.0)
        lo, flo = np.where(left, mid, lo), np.where(left, fm, flo)
        hi = np.where(left, hi, mid)
    roots = 0.5 * (lo + hi)
    return np.unique(np.round(_wrap(roots), 13)) if roots.size else roots


def _finish(solve, roots: np.ndarray) -> PdofRoots:
    """Keeps the physical roots (s_before > 0), with the energy method solved once at each."""
    res = solve(roots)
    physical = np.asarray(res.closing_speed_before > 0)
    kept = EnergyResult(**{k: np.asarray(v)[physical] for k, v in res.to_dict().items()})
    return PdofRoots(roots[physical], kept)


def pdof_from_speed_ratio(
    m1,
    m2,
    k1,
    k2,
    x1,
    y1,
    x2,
    y2,
    theta,
    *,
    speed_ratio: float,
    e: Optional[float] = None,
    energy: Optional[float] = None,
    separation_vx: Optional[float] = None,
    separation_vy: Optional[float] = None,
) -> PdofRoots:
    """Force directions consistent with |v2| / |v1| = ``speed_ratio`` (docs/model.md §9).

    The closing velocity then points along (ρ sin θ, 1 - ρ cos θ). For the pinned joint with
    e = 0 the impulse is closed-form, J ∝ -K⁻¹ u_before; otherwise the theta_e values whose
    closing velocity has that direction are found by root-finding. Pass ``energy`` (J) to
    get the speeds at the roots in ``result``; a sideswipe (``separation_vx, separation_vy``)
    needs it.
    """
    geo = _geometry(m1, m2, k1, k2, x1, y1, x2, y2, theta)
    solve = _solver(geo, e, energy, separation_vx, separation_vy)
    sideswipe = separation_vx is not None or separation_vy is not None
    rho = float(speed_ratio)
    if not (math.isfinite(rho) and rho >= 0):
        raise InputError("speed_ratio", "must be finite and >= 0", speed_ratio)
    ux, uy = rho * math.sin(geo["theta"]), 1.0 - rho * math.cos(geo["theta"])
    if ux == 0.0 and uy == 0.0:
        raise InputError("speed_ratio", "makes the closing velocity zero: no impact", speed_ratio)
    if e == 0.0 and not sideswipe:
        # Pinned, e = 0: J = -K⁻¹ u_before, which is exactly what the momentum method computes
        # for e = 0 and full sticking (independent of its n-t axes; n is taken against u so
        # that the points approach). Speeds v1 = 1, v2 = ρ give u_before = (ρ sin θ, 1 - ρ cos θ).
        norm = math.hypot(ux, uy)
        theta_n = math.atan2(-ux / norm, uy / norm)
        m = momentum(**geo, v1=1.0, v2=rho, theta_n=theta_n, e=0.0, mu_frac=1.0)
        return _finish(solve, np.array([pdof_x_to_theta_e(m.pdof_x)]))
    target = math.atan2(-ux, uy)  # heading of the closing velocity
    roots = _roots(solve, lambda r: _wrap(heading(r.closing_vx, r.closing_vy) - target))
    return _finish(solve, roots)


EVIDENCE = ("heading_after1", "heading_after2", "closing_heading", "separation_heading")


def pdof_from_evidence(
    m1,
    m2,
    k1,
    k2,
    x1,
    y1,
    x2,
    y2,
    theta,
    *,
    e: Optional[float] = None,
    energy: Optional[float] = None,
    heading_after1: Optional[float] = None,
    heading_after2: Optional[float] = None,
    closing_heading: Optional[float] = None,
    separation_heading: Optional[float] = None,
    separation_vx: Optional[float] = None,
    separation_vy: Optional[float] = None,
) -> PdofRoots:
    """All physical force directions at which one scene observation holds (docs/model.md §9).

    Give exactly one of: ``heading_after1`` / ``heading_after2`` (a vehicle's post-impact
    direction of travel), ``closing_heading`` (of u_before) or ``separation_heading`` (of
    u_after; needs e > 0 in the pinned model), all in rad, CCW from vehicle 1's heading.
    A sideswipe (``separation_vx, separation_vy``, m/s) needs ``energy``.
    """
    given = {
        k: v
        for k, v in dict(
            heading_after1=heading_after1,
            heading_after2=heading_after2,
            closing_heading=closing_heading,
            separation_heading=separation_heading,
        ).items()
        if v is not None
    }
    if len(given) != 1:
        named = ", ".join(given) or "none"
        raise InputError("evidence", f"must be exactly one of {', '.join(EVIDENCE)} (given: {named})", show_value=False)
    ((name, target),) = given.items()
    target = float(target)
    if not math.isfinite(target):
        raise InputError(name, "must be finite", target)
    sideswipe = separation_vx is not None or separation_vy is not None
    if name == "separation_heading" and sideswipe:
        raise InputError("separation_heading", "is fixed by the given separation velocity", target)
    if name == "separation_heading" and e == 0.0:
        raise InputError("separation_heading", "needs e > 0: with e = 0 the pinned contact does not separate", target)
    geo = _geometry(m1, m2, k1, k2, x1, y1, x2, y2, theta)
    pick = {
        "heading_after1": lambda r: heading(r.v1x_after, r.v1y_after),
        "heading_after2": lambda r: heading(r.v2x_after, r.v2y_after),
        "closing_heading": lambda r: heading(r.closing_vx, r.closing_vy),
        "separation_heading": lambda r: heading(r.separation_vx, r.separation_vy),
    }[name]
    solve = _solver(geo, e, energy, separation_vx, separation_vy)
    roots = _roots(solve, lambda r: _wrap(pick(r) - target))
    return _finish(solve, roots)
