"""Crush energy, contact point and stiffness (docs/model.md §6-§7), and the CRASH3 pipeline.

A crush profile is an array of shape (..., n), n ≥ 2: depths C_j ≥ 0 (m) at strictly
increasing positions w_j (m) along the damaged face, linear between points. Leading
dimensions broadcast with each other and with the scalar arguments; any n works, and the two
vehicles of :func:`crash3` may use different n.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Optional

import numpy as np

from crashmc import _core
from crashmc._arrays import (
    ArrayLike,
    Prepared,
    as_float_array,
    as_profile,
    finish,
    barrier_speeds,
    pair_profiles,
    prepare,
    solve,
    threads_arg,
)
from crashmc import plausibility
from crashmc.errors import InputError
from crashmc.results import Centroid, ContactPoint, Crash3Result, Stiffness

__all__ = [
    "FACES",
    "crush_energy",
    "crush_centroid",
    "contact_point",
    "stiffness_from_barrier",
    "stiffness_from_energy_line",
    "crash3",
]

#: Damaged faces and the direction their normal force comes from (rad, CCW from heading, §6):
#: the core's.
FACES: dict[str, float] = dict(_core.FACE_NORMAL_ANGLES)


def _profiles(depths_name: str, depths: ArrayLike, positions_name: str, positions: ArrayLike):
    d, p = as_profile(depths_name, depths), as_profile(positions_name, positions)
    pair_profiles(d, p)
    return d, p


def _face(name: str, face: str) -> str:
    if face not in FACES:
        raise InputError(name, f"must be one of {', '.join(map(repr, FACES))}", face)
    return face


def crush_energy(
    depths: ArrayLike, positions: ArrayLike, A: ArrayLike, B: ArrayLike, *, alpha: ArrayLike = 0.0, threads: Optional[int] = None
):
    """Campbell crush energy E = E_0 (1 + tan² α) (J, docs/model.md §6).

    ``A`` (N/m) and ``B`` (N/m², > 0) are the stiffness coefficients, G = A²/(2B);
    ``alpha`` (rad) is the force angle from the face's normal. Returns the energy as a float
    (scalar call) or an array; batch calls put NaN where the sample is invalid or the force
    is parallel to the face (use :func:`crush_energy_status` to see why).
    """
    return crush_energy_status(depths, positions, A, B, alpha=alpha, threads=threads)[0]


def crush_energy_status(
    depths: ArrayLike, positions: ArrayLike, A: ArrayLike, B: ArrayLike, *, alpha: ArrayLike = 0.0, threads: Optional[int] = None
):
    """(energy, status) of :func:`crush_energy`."""
    d, p = _profiles("depths", depths, "positions", positions)
    prep = prepare(dict(A=A, B=B, alpha=alpha), (d, p))
    raw = _core.crush_energy(d.block(prep.shape), p.block(prep.shape), prep.columns, prep.n, threads_arg(threads))
    cols, status = finish(prep, raw)
    return cols["energy"], status


def crush_centroid(depths: ArrayLike, positions: ArrayLike, *, threads: Optional[int] = None) -> Centroid:
    """Centroid of the crush area (docs/model.md §6): width coordinate ``w`` and depth ``c`` (m),
    and the ``area`` (m²). A zero-area profile has status ZERO_CRUSH_AREA and NaN w, c."""
    d, p = _profiles("depths", depths, "positions", positions)
    prep = prepare({}, (d, p))
    cols, status = finish(prep, _core.crush_centroid(d.block(prep.shape), p.block(prep.shape), prep.n, threads_arg(threads)))
    return Centroid(**cols, status=status)


def contact_point(
    depths: ArrayLike,
    positions: ArrayLike,
    *,
    face: str,
    width: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    threads: Optional[int] = None,
) -> ContactPoint:
    """Contact point (x, y) in the body frame (m) from a crush profile on ``face``
    ("front", "right", "rear" or "left"; widths run clockwise from a corner, §6), for a vehicle
    of ``width`` W_L, CG-to-front ``a`` and CG-to-rear ``b`` (m)."""
    d, p = _profiles("depths", depths, "positions", positions)
    prep = prepare(dict(width=width, a=a, b=b), (d, p))
    raw = _core.contact_point(
        d.block(prep.shape), p.block(prep.shape), _face("face", face), prep.columns, prep.n, threads_arg(threads)
    )
    cols, status = finish(prep, raw)
    return ContactPoint(**cols, status=status)


#: the unit kinds of the stiffness functions' arguments (b0, b1 are a barrier line's here, not
#: the CG-to-rear distance b1 of the impact solvers)
STIFFNESS_KINDS = {
    "mass": "mass",
    "b0": "speed",
    "b1": "barrier_slope",
    "width": "length",
    "d0": "energy_line_d0",
    "d1": "energy_line_d1",
}


def _stiffness(core_fn, args: dict) -> Stiffness:
    prep: Prepared = prepare(args, screen=False, kinds=STIFFNESS_KINDS)
    cols, status = finish(prep, core_fn(prep.columns, prep.n))
    return Stiffness(**cols, status=status)


def stiffness_from_barrier(mass: ArrayLike, b0: ArrayLike, b1: ArrayLike, width: ArrayLike) -> Stiffness:
    """(A, B, G) from a rigid-barrier line "impact speed = b0 + b1 · crush" (docs/model.md §7).

    ``mass`` (kg), ``b0`` no-damage speed (m/s, ≥ 0), ``b1`` slope (1/s, > 0), crush ``width``
    (m). Unpacks as ``A, B, G``.
    """
    return _stiffness(_core.stiffness_from_barrier, dict(mass=mass, b0=b0, b1=b1, width=width))


def stiffness_from_energy_line(d0: ArrayLike, d1: ArrayLike) -> Stiffness:
    """(A, B, G) from the crash-energy line "sqrt(2E/L) = d0 + d1 c" (docs/model.md §7);
    ``d0`` in sqrt(N), ``d1`` in sqrt(N)/m."""
    return _stiffness(_core.stiffness_from_energy_line, dict(d0=d0, d1=d1))


def crash3(
    depths1: ArrayLike,
    positions1: ArrayLike,
    depths2: Optional[ArrayLike] = None,
    positions2: Optional[ArrayLike] = None,
    *,
    face1: str,
    face2: Optional[str] = None,
    m1: ArrayLike,
    m2: ArrayLike,
    k1: ArrayLike,
    k2: ArrayLike,
    width1: ArrayLike,
    a1: ArrayLike,
    b1: ArrayLike,
    width2: Optional[ArrayLike] = None,
    a2: Optional[ArrayLike] = None,
    b2: Optional[ArrayLike] = None,
    A1: ArrayLike,
    B1: ArrayLike,
    A2: Optional[ArrayLike] = None,
    B2: Optional[ArrayLike] = None,
    theta_e: ArrayLike,
    theta: Optional[ArrayLike] = None,
    theta_e2: Optional[ArrayLike] = None,
    e: ArrayLike,
    omega1: ArrayLike = 0.0,
    omega2: ArrayLike = 0.0,
    v1: Optional[ArrayLike] = None,
    v2: Optional[ArrayLike] = None,
    threads: Optional[int] = None,
    out: Optional[Crash3Result] = None,
    outputs: Optional[Sequence[str]] = None,
) -> Crash3Result:
    """The energy method driven from two crush profiles (docs/model.md §4 + §6).

    Each vehicle's crush energy uses its own stiffness (``A_i`` N/m, ``B_i`` N/m²) and its
    own force-angle correction: alpha1 = theta_e - normal(face1) for vehicle 1 and
    alpha2 = theta_2 - normal(face2) with theta_2 = theta_e + π - theta for vehicle 2.
    The crush centroids are the contact points; the total energy then drives
    :func:`crashmc.energy` (pinned contact with restitution ``e``).

    The approach angle is given either as ``theta`` (vehicle 2's heading, rad) or as vehicle
    2's own force direction ``theta_e2`` (theta = theta_e + π - theta_e2). Vehicle sizes:
    ``width_i`` W_L, CG-to-front ``a_i``, CG-to-rear ``b_i`` (m). A known pre-impact speed
    ``v1`` or ``v2`` (m/s) works as in :func:`crashmc.energy`. ``threads``, ``out`` and
    ``outputs`` as :func:`crashmc.momentum`.

    Every physical input is required: vehicle 2's profile, ``face2``, ``width2``, ``a2``,
    ``b2``, ``A2`` and ``B2`` too, unless ``m2 = math.inf`` makes vehicle 2 a rigid barrier
    (infinite mass and yaw inertia, no crush energy of its own, at rest: ``v2`` may only be 0),
    as in a barrier test or the barrier equivalent speed: they are then optional and unused
    (a value given is still checked, as in a batch that mixes barriers and vehicles).

    Flags of the force direction (§6): FORCE_FROM_INSIDE where the force on a crushed face
    comes from inside the vehicle (|α| > 90°: the profile is on the wrong face, or theta_e
    is wrong), STEEP_FORCE_ANGLE beyond |α| = 45°, CRASH3's own limit for the correction.
    """
    if (theta is None) == (theta_e2 is None):
        raise InputError("theta/theta_e2", "give exactly one: vehicle 2's heading or its own force direction", show_value=False)
    if theta is None:
        theta = as_float_array("theta_e", theta_e) + math.pi - as_float_array("theta_e2", theta_e2)
    barrier = bool(np.all(as_float_array("m2", m2) == math.inf))
    vehicle2 = dict(depths2=depths2, positions2=positions2, face2=face2, width2=width2, a2=a2, b2=b2, A2=A2, B2=B2)
    missing = [k for k, v in vehicle2.items() if v is None]
    placeholders: set[str] = set()
    if barrier:
        # unused: a barrier absorbs no crush energy and its size enters no result; what is
        # given is still checked like any input, so a batch's sample equals its one-sample call
        placeholders = set(missing)
        depths2 = [0.0, 0.0] if depths2 is None else depths2
        positions2 = [0.0, 1.0] if positions2 is None else positions2
        face2 = "front" if face2 is None else face2
        width2, a2, b2 = (1.0 if x is None else x for x in (width2, a2, b2))
        A2 = 0.0 if A2 is None else A2
        B2 = 1.0 if B2 is None else B2
    elif missing:
        raise TypeError(f"crash3() is missing vehicle 2's {', '.join(missing)} (only a rigid barrier, m2 = inf, has none)")
    assert face2 is not None and depths2 is not None and positions2 is not None
    wall = barrier_speeds(m2, v1, v2, omega2)
    d1, p1 = _profiles("depths1", depths1, "positions1", positions1)
    d2, p2 = _profiles("depths2", depths2, "positions2", positions2)
    args = dict(
        m1=m1,
        m2=m2,
        k1=k1,
        k2=k2,
        width1=width1,
        a1=a1,
        b1=b1,
        width2=width2,
        a2=a2,
        b2=b2,
        A1=A1,
        B1=B1,
        A2=A2,
        B2=B2,
        theta_e=theta_e,
        theta=theta,
        e=e,
        omega1=omega1,
        omega2=omega2,
        **wall.known,
    )
    sizes = ("m1", "m2", "width1", "a1", "b1", "width2", "a2", "b2")
    shapes: dict[str, Any] = {k: as_float_array(k, args[k]) for k in sizes} | dict(face1=face1, face2=face2)
    profiles = {"depths1": d1.values, "positions1": p1.values, "depths2": d2.values, "positions2": p2.values}
    doubtful = tuple(plausibility.check_profiles(shapes, profiles))
    prep = prepare(args, (d1, p1, d2, p2), skip=placeholders, extra=doubtful)
    s = prep.shape
    f1, f2 = _face("face1", face1), _face("face2", face2)
    return wall.finish(
        solve(
            Crash3Result,
            prep,
            out,
            outputs,
            lambda b, sel: _core.crash3(
                prep.columns, d1.block(s), p1.block(s), f1, d2.block(s), p2.block(s), f2, prep.n, threads_arg(threads), b, sel
            ),
        )
    )
