"""The two impact methods and the non-dimensional model, vectorized over numpy arrays.

All inputs are SI floats or arrays that broadcast together; outputs have the broadcast shape.
Angles are radians, counter-clockwise positive, in vehicle 1's impact frame (docs/model.md §1).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

import numpy as np

from crashmc import _core
from crashmc._arrays import ArrayLike, as_float_array, barrier_speeds, prepare, solve, threads_arg
from crashmc.errors import InputError
from crashmc.results import EnergyResult, MomentumResult, NondimResult

__all__ = ["momentum", "energy", "nondimensional", "partition_scale"]


def momentum(
    m1: ArrayLike,
    m2: ArrayLike,
    k1: ArrayLike,
    k2: ArrayLike,
    x1: ArrayLike,
    y1: ArrayLike,
    x2: ArrayLike,
    y2: ArrayLike,
    theta: ArrayLike,
    v1: ArrayLike,
    v2: ArrayLike,
    *,
    omega1: ArrayLike = 0.0,
    omega2: ArrayLike = 0.0,
    theta_n: ArrayLike,
    e: ArrayLike,
    mu_frac: Optional[ArrayLike] = None,
    mu: Optional[ArrayLike] = None,
    mu_max: Optional[ArrayLike] = None,
    threads: Optional[int] = None,
    out: Optional[MomentumResult] = None,
    outputs: Optional[Sequence[str]] = None,
) -> MomentumResult:
    """Brach's planar impulse-momentum method (docs/model.md §2-§3).

    Parameters (SI): masses ``m1, m2`` (kg; ``m2 = math.inf`` is a rigid barrier, which
    must stand still: ``v2 = 0``, ``omega2 = 0``); yaw radii of gyration ``k1, k2`` (m); the contact
    point in each body frame ``(x1, y1)``, ``(x2, y2)`` (m); vehicle 2's heading ``theta``
    (rad, CCW from vehicle 1's); pre-impact speeds ``v1, v2`` (m/s, signed along the
    headings) and yaw rates ``omega1, omega2`` (rad/s); the n-t axes ``theta_n`` (rad,
    n = (sin, -cos)); restitution ``e`` in [0, 1]; and at most one impulse-ratio form:
    ``mu_frac`` in [0, 1] (fraction of the critical ratio mu0; default 1, no sliding),
    ``mu`` (absolute, signed) or ``mu_max`` (friction limit: mu0 clipped to ±mu_max).
    ``threads``: rayon threads (None: all cores). ``out``: a result of an earlier call of the
    same shape to fill again in place (and return), instead of new arrays. ``outputs``: the
    names of the fields to return (default: all); the others are None and cost no memory,
    which is most of a large batch's time (every field is still computed).

    Returns a :class:`MomentumResult`; see :class:`crashmc.Status` for the flags.
    """
    forms = {"mu_frac": mu_frac, "mu": mu, "mu_max": mu_max}
    given = [k for k, v in forms.items() if v is not None]
    if len(given) > 1:
        raise InputError("mu_frac/mu/mu_max", f"give at most one impulse-ratio form, got {', '.join(given)}", show_value=False)
    mode = given[0] if given else "mu_frac"
    ratio = forms[mode] if given else 1.0
    args = dict(
        m1=m1,
        m2=m2,
        k1=k1,
        k2=k2,
        x1=x1,
        y1=y1,
        x2=x2,
        y2=y2,
        theta=theta,
        v1=v1,
        v2=v2,
        omega1=omega1,
        omega2=omega2,
        theta_n=theta_n,
        e=e,
        **{mode: ratio},  # the core's ratio column, named for the form the user gave
    )
    prep = prepare(args)
    return solve(
        MomentumResult,
        prep,
        out,
        outputs,
        lambda b, sel: _core.momentum(prep.columns, prep.n, mode, threads_arg(threads), b, sel),
    )


def energy(
    m1: ArrayLike,
    m2: ArrayLike,
    k1: ArrayLike,
    k2: ArrayLike,
    x1: ArrayLike,
    y1: ArrayLike,
    x2: ArrayLike,
    y2: ArrayLike,
    theta: ArrayLike,
    *,
    energy: ArrayLike,
    theta_e: ArrayLike,
    e: Optional[ArrayLike] = None,
    separation_vx: Optional[ArrayLike] = None,
    separation_vy: Optional[ArrayLike] = None,
    omega1: ArrayLike = 0.0,
    omega2: ArrayLike = 0.0,
    v1: Optional[ArrayLike] = None,
    v2: Optional[ArrayLike] = None,
    threads: Optional[int] = None,
    out: Optional[EnergyResult] = None,
    outputs: Optional[Sequence[str]] = None,
) -> EnergyResult:
    """The generalized CRASH3 energy method (docs/model.md §4).

    ``energy`` is the energy dissipated in crush (J, ≥ 0) and ``theta_e`` the direction the
    force on vehicle 1 comes from (rad, CCW from its heading; 0 = from the front). With ``e``
    in [0, 1) the contact is a pinned joint with restitution; giving the separation velocity
    ``(separation_vx, separation_vy)`` (m/s, vehicle 1's P relative to vehicle 2's after the
    impact) instead makes it a sideswipe (sliding), and then ``e`` must stay 0 since the
    separation velocity already holds the rebound. Known pre-impact yaw rates
    ``omega1, omega2`` (rad/s) enter the speed recovery. Other parameters (``threads``,
    ``out``, ``outputs``) as :func:`momentum`.

    One known pre-impact speed, ``v1`` or ``v2`` (m/s; from an event data recorder, or 0 for a
    stopped vehicle; NaN entries mean unknown), replaces the two-equation speed recovery: the
    other speed follows from the closing speed along the force line (§4), valid at any heading
    including head-on and rear-end (0° and 180°). ``speed_consistency`` is then the known
    speed less the two-equation solution's, where that is determined.

    ``m2 = math.inf`` makes vehicle 2 a rigid barrier (infinite mass and yaw inertia), at rest
    by definition (``v2`` and ``omega2`` may only be 0; a batch sample whose barrier moves is
    INVALID_INPUT); ``v1`` is then vehicle 1's impact speed from the
    crush, and a ``v1`` given (a measured speed) is compared with it: ``speed_consistency`` is
    the measured speed less the one the crush gives.

    Returns an :class:`EnergyResult`. ``speed_amplification`` says how much an error in the
    closing velocity is amplified in the speeds; beyond 5 the status is ILL_CONDITIONED (near
    head-on and rear-end headings with both speeds unknown). Pre-impact speeds are NaN where
    they are undetermined (SINGULAR_HEADING) while ΔV stays valid.
    """
    sideswipe = separation_vx is not None or separation_vy is not None
    if sideswipe:
        for name, v in (("separation_vx", separation_vx), ("separation_vy", separation_vy)):
            if v is None:
                raise InputError(name, "must be given with the other separation component for a sideswipe", show_value=False)
        if e is not None and np.any(as_float_array("e", e) != 0.0):
            raise InputError("e", "must be 0 when the separation velocity is given (it already holds the rebound)", e)
        e = 0.0
    elif e is None:
        raise TypeError("energy() needs e, the restitution of the pinned contact (or the separation velocity of a sideswipe)")
    barrier = barrier_speeds(m2, v1, v2, omega2)
    args = dict(
        m1=m1,
        m2=m2,
        k1=k1,
        k2=k2,
        x1=x1,
        y1=y1,
        x2=x2,
        y2=y2,
        theta=theta,
        energy=energy,
        theta_e=theta_e,
        e=e,
        separation_vx=0.0 if separation_vx is None else separation_vx,
        separation_vy=0.0 if separation_vy is None else separation_vy,
        omega1=omega1,
        omega2=omega2,
        **barrier.known,
    )
    prep = prepare(args)
    result = solve(
        EnergyResult,
        prep,
        out,
        outputs,
        lambda b, sel: _core.energy(prep.columns, prep.n, sideswipe, threads_arg(threads), b, sel),
    )
    return barrier.finish(result)


def nondimensional(
    m2_over_m1: ArrayLike,
    hbar1: ArrayLike,
    hbar2: ArrayLike,
    e: ArrayLike,
    sigma1: ArrayLike = 0.0,
    *,
    threads: Optional[int] = None,
    out: Optional[NondimResult] = None,
    outputs: Optional[Sequence[str]] = None,
) -> NondimResult:
    """The non-dimensional impact model and its energy partition (docs/model.md §8).

    ``m2_over_m1`` = M̄2, ``hbar_i`` = h_i²/k_i² (≥ 0), restitution ``e`` in [0, 1], and
    ``sigma1``: vehicle 1's P velocity along the force before impact, in units of the closing
    speed (vehicle 2's is sigma1 + 1; the default 0 has vehicle 1's P at rest along f).
    Velocities are in units of s_before, masses of m1, energies of m1 s_before².
    ``threads``, ``out``, ``outputs`` as :func:`momentum`.
    """
    prep = prepare(dict(m2_over_m1=m2_over_m1, hbar1=hbar1, hbar2=hbar2, e=e, sigma1=sigma1))
    return solve(
        NondimResult, prep, out, outputs, lambda b, sel: _core.nondimensional(prep.columns, prep.n, threads_arg(threads), b, sel)
    )


def partition_scale(m2_over_m1: float, hbar1: float, hbar2: float, e: float) -> float:
    """E_R / (m1 s_before²): the non-dimensional dissipated energy of §8, ½ M̄eff (1 - e²).

    A branch energy in units of the dissipated energy is ΔĒ / partition_scale, where ΔĒ is
    :func:`nondimensional`'s value (units of m1 s_before²)."""
    g1, g2 = 1.0 / (1.0 + hbar1), 1.0 / (1.0 + hbar2)
    m_eff = g1 * m2_over_m1 * g2 / (g1 + m2_over_m1 * g2)
    return 0.5 * m_eff * (1.0 - e * e)
