"""Crush stiffness from barrier tests (docs/model.md §12, §7), every method the data allow.

Each method gives a barrier line "speed = b0 + b1 · crush" or a crash-energy line
"sqrt(2E/L) = d0 + d1 c"; (A, B, G) always come from :func:`crashmc.stiffness_from_barrier`
or :func:`crashmc.stiffness_from_energy_line` (§7 is written once, there).

Methods (named as in :class:`StiffnessEstimate`'s ``method``):

* ``campbell_impact_speed``: Campbell / CRASH3 with the impact speed V,
  b1 = (V − b0) / C_avg;
* ``campbell_energy_speed``: the same with the energy-equivalent speed sqrt(V² − v_rebound²)
  (the crush absorbed only the energy that did not rebound);
* ``load_cell_fit``: a least-squares line of the load-cell force per unit width against the
  dynamic crush over the loading phase, F/L = A + B x (a fit, not Campbell's residual-crush
  model: it uses dynamic, not residual, crush);
* ``multi_test_least_squares`` (:func:`multi_test_stiffness`): several tests of one vehicle,
  a least-squares line through (C_avg, V sqrt(m/L)) (for tests of equal m and L, the
  (C_avg, speed) line), with the covariance of (A, B).

The no-damage speed b0 is an assumption (commonly 3-5 mph for fronts): a visible parameter of
every Campbell method, swept by :func:`stiffness_table`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

import crashmc
from crashmc import units
from crashmc.errors import InputError

__all__ = [
    "DEFAULT_B0",
    "B0_RANGE",
    "StiffnessEstimate",
    "campbell",
    "load_cell_fit",
    "multi_test_stiffness",
    "StiffnessSummary",
    "stiffness_table",
    "summarize",
    "energy_balance",
    "barrier_equivalent_speed",
]

#: default no-damage speed b0 of a frontal barrier line (m/s): 5 mph
DEFAULT_B0 = 5.0 * units.MPH
#: b0 values swept for the uncertainty (m/s): 3, 4, 5 mph
B0_RANGE = (3.0 * units.MPH, 4.0 * units.MPH, 5.0 * units.MPH)


@dataclass(frozen=True)
class StiffnessEstimate:
    """A stiffness estimate: ``A`` N/m, ``B`` N/m², ``G`` J/m (§6-§7), its line parameters
    (``b0`` m/s and ``b1`` 1/s of the barrier line where the method has one; ``d0``, ``d1`` of the
    energy line always), the ``mass`` and ``width`` it is for, and ``cov_AB`` where known."""

    method: str
    A: float
    B: float
    G: float
    d0: float
    d1: float
    b0: Optional[float]
    b1: Optional[float]
    mass: Optional[float]
    width: float
    cov_AB: Optional[tuple[tuple[float, float], tuple[float, float]]] = None
    note: str = ""

    def as_dict(self) -> dict:
        return dict(
            method=self.method, b0=self.b0, b1=self.b1, A=self.A, B=self.B, G=self.G, d0=self.d0, d1=self.d1, note=self.note
        )


def _from_barrier(method: str, mass: float, b0: float, b1: float, width: float, note: str = "") -> StiffnessEstimate:
    s = crashmc.stiffness_from_barrier(mass, b0, b1, width)
    if not crashmc.is_valid(s.status):
        raise InputError(method, f"gives an invalid barrier line (b0 {b0:g} m/s, b1 {b1:g} 1/s): {s.status!r}", (b0, b1))
    k = math.sqrt(mass / width)
    return StiffnessEstimate(
        method=method,
        A=float(s.A),
        B=float(s.B),
        G=float(s.G),
        d0=b0 * k,
        d1=b1 * k,
        b0=b0,
        b1=b1,
        mass=mass,
        width=width,
        note=note,
    )


def campbell(
    mass: float, speed: float, c_avg: float, width: float, *, b0: float = DEFAULT_B0, method: str = "campbell_impact_speed"
) -> StiffnessEstimate:
    """Campbell's one-test stiffness (§12): b1 = (speed − b0) / c_avg, then §7.

    ``mass`` kg (the test mass), ``speed`` m/s (the impact speed, or the energy-equivalent speed
    for ``campbell_energy_speed``), ``c_avg`` m (trapezoid average residual crush), ``width`` m
    (the crush width LENCNT), ``b0`` m/s (no-damage speed)."""
    for name, v in (("mass", mass), ("speed", speed), ("c_avg", c_avg), ("width", width)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(name, "must be finite and > 0", v)
    if not (math.isfinite(b0) and 0 <= b0 < speed):
        raise InputError("b0", f"must be in [0, speed = {speed:g} m/s)", b0)
    return _from_barrier(method, mass, b0, (speed - b0) / c_avg, width, note=f"b0 = {b0 / units.MPH:.1f} mph")


def load_cell_fit(crush: np.ndarray, force: np.ndarray, width: float, *, min_crush: float = 0.0) -> StiffnessEstimate:
    """Least-squares line of force per unit width against dynamic crush, F/L = A + B x, over
    the loading phase given (``crush`` m, ``force`` N, points with crush > ``min_crush``).
    The energy line follows from A, B (§7): d1 = sqrt(B), d0 = A / d1."""
    x, f = np.asarray(crush, dtype=float), np.asarray(force, dtype=float)
    if x.shape != f.shape or x.ndim != 1:
        raise InputError("crush", "and force must be 1-D arrays of one length", (x.shape, f.shape))
    keep = x > min_crush
    if keep.sum() < 3:
        raise InputError("crush", "needs at least 3 loading points", int(keep.sum()))
    if not (math.isfinite(width) and width > 0):
        raise InputError("width", "must be finite and > 0", width)
    B, A = np.polyfit(x[keep], f[keep] / width, 1)
    if not B > 0:
        raise InputError("load_cell_fit", "gives a slope B <= 0: the force does not rise with crush", float(B))
    d1 = math.sqrt(B)
    d0 = A / d1
    if d0 < 0:
        raise InputError("load_cell_fit", "gives A < 0 (a negative force at zero crush)", float(A))
    s = crashmc.stiffness_from_energy_line(d0, d1)
    return StiffnessEstimate(
        method="load_cell_fit",
        A=float(s.A),
        B=float(s.B),
        G=float(s.G),
        d0=d0,
        d1=d1,
        b0=None,
        b1=None,
        mass=None,
        width=width,
        note="force per unit width against dynamic crush, loading phase (least squares)",
    )


def multi_test_stiffness(
    tests: Sequence[tuple[float, float, float, float]],
    *,
    b0: Optional[float] = None,
    mass: Optional[float] = None,
    width: Optional[float] = None,
) -> StiffnessEstimate:
    """Several barrier tests of one vehicle: ``tests`` is a sequence of (mass kg, speed m/s,
    c_avg m, width m). A least-squares line through (C_avg, V sqrt(m/L)), the energy line
    sqrt(2E/L) = d0 + d1 C with E = ½ m V²; with ``b0`` given, the line is forced through
    d0 = b0 sqrt(m/L) (mean m/L). The covariance of (A, B) is propagated from that of (d0, d1)
    (A = d0 d1, B = d1²); it needs at least 3 tests for a free line, 2 for a forced one.
    ``mass``, ``width``: for the barrier line b0, b1 reported (default: the tests' means)."""
    arr = np.asarray(tests, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise InputError("tests", "must be a sequence of (mass, speed, c_avg, width)", np.shape(tests))
    if not (np.isfinite(arr).all() and (arr > 0).all()):
        raise InputError("tests", "must be finite and > 0", arr.tolist())
    m, V, C, L = arr.T
    n = len(arr)
    y = V * np.sqrt(m / L)
    mw = float(np.mean(m / L))
    if b0 is None:
        if n < 3 or np.ptp(C) <= 0:
            raise InputError("tests", "need at least 3 tests with different crush for a free least-squares line", n)
        X = np.column_stack([np.ones(n), C])
        coef, *_ = np.linalg.lstsq(X, y, rcond=None)
        resid = y - X @ coef
        s2 = float(resid @ resid) / (n - 2)
        cov = s2 * np.linalg.inv(X.T @ X)
        d0, d1 = float(coef[0]), float(coef[1])
    else:
        if n < 2:
            raise InputError("tests", "need at least 2 tests for a line through a given b0", n)
        d0 = b0 * math.sqrt(mw)
        d1 = float(C @ (y - d0) / (C @ C))
        resid = y - d0 - d1 * C
        s2 = float(resid @ resid) / (n - 1)
        cov = np.array([[0.0, 0.0], [0.0, s2 / float(C @ C)]])
    if not d1 > 0 or d0 < 0:
        raise InputError("tests", f"give a line with d0 {d0:g} < 0 or slope d1 {d1:g} <= 0", (d0, d1))
    s = crashmc.stiffness_from_energy_line(d0, d1)
    Jac = np.array([[d1, d0], [0.0, 2.0 * d1]])
    cAB = Jac @ cov @ Jac.T
    mm = float(np.mean(m)) if mass is None else mass
    ww = float(np.mean(L)) if width is None else width
    k = math.sqrt(mm / ww)
    return StiffnessEstimate(
        method="multi_test_least_squares",
        A=float(s.A),
        B=float(s.B),
        G=float(s.G),
        d0=d0,
        d1=d1,
        b0=d0 / k,
        b1=d1 / k,
        mass=mm,
        width=ww,
        cov_AB=((float(cAB[0, 0]), float(cAB[0, 1])), (float(cAB[1, 0]), float(cAB[1, 1]))),
        note=f"{n} tests" + ("" if b0 is None else f", through b0 = {b0 / units.MPH:.1f} mph"),
    )


def barrier_equivalent_speed(energy: float, mass: float) -> float:
    """Barrier equivalent speed BES = sqrt(2E/m) (m/s) of a crush energy E (J) for mass m (kg).

    The one place a barrier test's predicted speed is computed from crush energy (a rigid,
    immovable barrier absorbing nothing, no rebound); swap it for the core's rigid barrier body
    where available."""
    if not (math.isfinite(energy) and energy >= 0):
        raise InputError("energy", "must be finite and >= 0", energy)
    if not (math.isfinite(mass) and mass > 0):
        raise InputError("mass", "must be finite and > 0", mass)
    return math.sqrt(2.0 * energy / mass)


@dataclass(frozen=True)
class StiffnessSummary:
    """The spread of several stiffness estimates (methods × b0), as the uncertainty of the
    energy line: mean and sd of d0 and d1 and their correlation, and of A and B."""

    estimates: tuple[StiffnessEstimate, ...]
    d0: float
    d1: float
    d0_sd: float
    d1_sd: float
    rho: float
    A: float
    B: float
    A_sd: float
    B_sd: float

    def __str__(self) -> str:
        return (
            f"{len(self.estimates)} estimates: A {self.A / 1e3:.1f} ± {self.A_sd / 1e3:.1f} kN/m, "
            f"B {self.B / 1e3:.0f} ± {self.B_sd / 1e3:.0f} kN/m²; energy line d0 {self.d0:.1f} ± {self.d0_sd:.1f} N^0.5, "
            f"d1 {self.d1:.0f} ± {self.d1_sd:.0f} N^0.5/m, correlation {self.rho:+.2f}"
        )

    def energy_line(self, *, min_sd_fraction: float = 0.02):
        """The uncertainty as ``crashmc.mc.EnergyLine`` of normals (sd at least
        ``min_sd_fraction`` of the mean), a correlated (d0, d1) pair for a Monte Carlo study."""
        from crashmc.mc import EnergyLine, Normal

        s0 = max(self.d0_sd, min_sd_fraction * self.d0)
        s1 = max(self.d1_sd, min_sd_fraction * self.d1)
        return EnergyLine(Normal(self.d0, s0), Normal(self.d1, s1), rho=float(np.clip(self.rho, -0.99, 0.99)))


def summarize(estimates: Sequence[StiffnessEstimate]) -> StiffnessSummary:
    """Mean, sd and (d0, d1) correlation over the estimates."""
    if not estimates:
        raise InputError("estimates", "must not be empty", estimates)
    d0 = np.array([e.d0 for e in estimates])
    d1 = np.array([e.d1 for e in estimates])
    A = np.array([e.A for e in estimates])
    B = np.array([e.B for e in estimates])
    sd = lambda a: float(a.std(ddof=1)) if a.size > 1 else 0.0
    rho = float(np.corrcoef(d0, d1)[0, 1]) if d0.size > 2 and d0.std() > 0 and d1.std() > 0 else 0.0
    return StiffnessSummary(
        tuple(estimates), float(d0.mean()), float(d1.mean()), sd(d0), sd(d1), rho, float(A.mean()), float(B.mean()), sd(A), sd(B)
    )


def stiffness_table(
    test, *, vehicle: int = 1, b0_values: Sequence[float] = B0_RANGE, barrier=None, delta_v=None
) -> list[StiffnessEstimate]:
    """Every stiffness method the barrier test allows, each Campbell method at every b0 of
    ``b0_values`` (m/s): Campbell with V, with the energy-equivalent speed (rebound from the
    load cells, else from the accelerometers' restitution), and the load-cell fit.
    ``barrier``, ``delta_v``: a :class:`BarrierPulse` / :class:`DeltaV` already computed."""
    from crashmc.nhtsa.signals import barrier_pulse, delta_v as _dv, restitution, NoUsableSensorError

    veh = test.vehicle(vehicle)
    if veh.mass is None or veh.speed is None:
        raise InputError(f"test {test.number} vehicle {vehicle}", "needs its mass and speed", (veh.mass, veh.speed))
    c_avg = veh.crush.average
    L = veh.crush.width
    if c_avg is None or L is None or not c_avg > 0:
        raise InputError(
            f"test {test.number} vehicle {vehicle} crush", "needs a complete profile with crush > 0", veh.crush.depths
        )
    if barrier is None and test.configuration == "VTB":
        try:
            barrier = barrier_pulse(test, vehicle=vehicle)
        except NoUsableSensorError:
            barrier = None
    V = veh.speed
    if barrier is not None:
        v_reb = barrier.rebound_speed
        src = "load cells"
    else:
        dv = delta_v if delta_v is not None else _dv(test, vehicle)
        v_reb = restitution(dv, V)[0] * V
        src = "accelerometers"
    out = []
    for b0 in b0_values:
        out.append(campbell(veh.mass, V, c_avg, L, b0=b0))
        ve = math.sqrt(max(V * V - v_reb * v_reb, 0.0))
        e = campbell(veh.mass, ve, c_avg, L, b0=b0, method="campbell_energy_speed")
        out.append(StiffnessEstimate(**{**e.__dict__, "note": e.note + f", rebound {v_reb:.2f} m/s from the {src}"}))
    if barrier is not None:
        x, f = barrier.loading()
        out.append(load_cell_fit(x, f, L))
    return out


def energy_balance(test, estimate: StiffnessEstimate, *, vehicle: int = 1) -> dict:
    """§12 energy balance: the §6 crush energy (``crashmc.crush_energy``) of the test's own
    residual profile with the estimate's A, B, against the test's energies: the kinetic energy
    ½ m V² and the energy not returned by rebound (load cells' ∫F dx where available).
    Returns a dict of energies (J) and ratios."""
    veh = test.vehicle(vehicle)
    d = veh.crush.usable_depths(f"test {test.number} vehicle {vehicle} crush")
    E = float(crashmc.crush_energy(d, veh.crush.positions, estimate.A, estimate.B))
    ke = 0.5 * veh.mass * veh.speed**2
    return dict(method=estimate.method, b0=estimate.b0, crush_energy=E, kinetic_energy=ke, ratio_to_kinetic=E / ke)
