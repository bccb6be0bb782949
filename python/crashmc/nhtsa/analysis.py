"""One test analysed end to end (docs/model.md §12): the figures the CLI and the validation report print.

:func:`analyze` returns a plain dict in SI (the CLI's ``--json`` payload) and keeps the
computed objects (ΔV pulses, barrier pulse, stiffness estimates) under ``"_objects"``.
"""

from __future__ import annotations

import math
import warnings
from typing import Optional, Sequence

import numpy as np

from crashmc import units
from crashmc.nhtsa.reader import CrashTest, sae_to_model
from crashmc.nhtsa.signals import AXES, NoUsableSensorError, barrier_pulse, delta_v, frame_text, momentum_balance, restitution
from crashmc.nhtsa.stiffness import B0_RANGE, energy_balance, stiffness_table, summarize

__all__ = ["AXES", "analyze", "frame_text", "vtv_theta", "yaw_radius"]


def yaw_radius(veh) -> Optional[float]:
    """Yaw radius of gyration estimated as k = sqrt(a' b') (a', b' the CG's distances to the
    axles): an assumption, the files carry no yaw inertia."""
    if veh.wheelbase is None or veh.cg_behind_front_axle is None:
        return None
    a = veh.cg_behind_front_axle
    return math.sqrt(a * (veh.wheelbase - a))


def vtv_theta(test: CrashTest) -> float:
    """Vehicle 2's heading CCW from vehicle 1's (rad, §1) in a vehicle-to-vehicle test: head-on
    (π) turned by the test's angle off head-on (IMPANG read as degrees from head-on, 353 = 7°),
    in the sense that points vehicle 2's principal force to the side its CDC clock says (an
    11 o'clock CDC on vehicle 2 means θ = 180° − 7°)."""
    ang = test.info.impact_angle or 0.0
    off = math.remainder(ang, 2 * math.pi)  # signed, e.g. 353° -> −7°
    damage = test.vehicle(2).damage
    clock = damage.clock if damage else None
    mag = abs(off)
    if clock is not None and clock in (1, 2, 3, 4, 5):
        return math.pi + mag
    return math.pi - mag


def _sensor_final(s) -> dict:
    """A sensor's final ΔV, its SAE components turned into crashmc's frame."""
    x, y = sae_to_model(float(s.dvx[-1]), float(s.dvy[-1]))
    return dict(label=s.label, x=float(x), y=float(y))


def _dv_dict(dv) -> dict:
    return dict(
        x=dv.x,
        y=dv.y,
        magnitude=dv.magnitude,
        peak_magnitude=dv.peak_magnitude,
        peak_x=dv.peak_x,
        peak_y=dv.peak_y,
        peak_time=dv.peak_time,
        spread=dv.spread,
        sd=dv.sd,
        frame=dv.frame,
        axes=AXES,
        frame_text=frame_text(dv.frame, dv.vehicle),
        sill_spacing=dv.sill_spacing,
        final_yaw=dv.final_yaw,
        final_yaw_rate=dv.final_yaw_rate,
        sensors=[_sensor_final(s) for s in dv.sensors],
        excluded=[dict(channel=n, reason=r) for n, r in dv.excluded],
        notes=list(dv.notes),
    )


def analyze(
    test: CrashTest,
    *,
    b0_values: Sequence[float] = B0_RANGE,
    sill_spacing: Optional[float] = None,
    cfc_accel: float = 180.0,
    cfc_force: float = 60.0,
) -> dict:
    """Every §12 figure of ``test``: per vehicle the measured ΔV (ground frame where a sill
    pair allows), restitution (barrier tests), stiffness by every method over ``b0_values``
    (m/s) with the energy balance of each; the barrier figures; the momentum balance of a
    vehicle-to-vehicle test. SI throughout."""
    objects: dict = {"delta_v": {}, "stiffness": {}, "barrier": None}
    out: dict = dict(
        test=test.number,
        title=test.info.title,
        configuration=test.configuration,
        date=test.info.date,
        vehicles=[],
        barrier=None,
        momentum_balance=None,
        flagged=list(test.flagged),
        missing=len(test.missing),
    )
    bp = None
    if test.configuration == "VTB":
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                bp = barrier_pulse(test, cfc=cfc_force)
            out["barrier_warnings"] = [str(w.message) for w in caught]
        except NoUsableSensorError:
            bp = None
    objects["barrier"] = bp
    for veh in test.vehicles:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            dv = delta_v(test, veh.number, cfc=cfc_accel, sill_spacing=sill_spacing)
        objects["delta_v"][veh.number] = dv
        e = None
        e_spread = None
        if test.configuration == "VTB" and veh.speed:
            e, e_spread = restitution(dv, veh.speed)
        stiff = []
        balance = []
        if test.configuration == "VTB" and veh.crush.complete:
            est = stiffness_table(test, vehicle=veh.number, b0_values=b0_values, barrier=bp, delta_v=dv)
            objects["stiffness"][veh.number] = est
            for s in est:
                eb = energy_balance(test, s, vehicle=veh.number)
                if bp is not None:
                    eb["absorbed_energy"] = bp.absorbed_energy
                    eb["ratio_to_absorbed"] = eb["crush_energy"] / bp.absorbed_energy
                balance.append(eb)
                stiff.append(s.as_dict())
            summ = summarize(est)
            objects["summary"] = summ
        dmg = veh.damage
        out["vehicles"].append(
            dict(
                number=veh.number,
                year=veh.year,
                mass=veh.mass,
                speed=veh.speed,
                width=veh.width,
                length=veh.length,
                wheelbase=veh.wheelbase,
                cg_behind_front_axle=veh.cg_behind_front_axle,
                yaw_radius=yaw_radius(veh),
                damage=None
                if dmg is None
                else dict(
                    text=dmg.text,
                    clock=dmg.clock,
                    face=dmg.face,
                    horizontal=dmg.horizontal,
                    vertical=dmg.vertical,
                    distribution=dmg.distribution,
                    extent=dmg.extent,
                ),
                delta_v=_dv_dict(dv),
                delta_v_warnings=[str(w.message) for w in caught],
                restitution=e,
                restitution_spread=e_spread,
                stiffness=stiff,
                energy_balance=balance,
                crush=dict(
                    depths=list(veh.crush.depths),
                    width=veh.crush.width,
                    offset=veh.crush.offset,
                    max_crush=veh.crush.max_crush,
                    average=veh.crush.average,
                    face=veh.crush.face,
                    comment=veh.comment,
                ),
            )
        )
    if bp is not None:
        m = bp.mass
        out["barrier"] = dict(
            impulse=bp.impulse,
            impulse_delta_v=bp.impulse_delta_v,
            peak_force=bp.peak_force,
            peak_force_time=bp.peak_force_time,
            max_dynamic_crush=bp.max_dynamic_crush,
            time_of_max_crush=bp.time_of_max_crush,
            absorbed_energy=bp.absorbed_energy,
            energy_at_max_crush=bp.energy_at_max_crush,
            kinetic_energy=0.5 * m * bp.speed**2,
            rebound_speed=bp.rebound_speed,
            restitution=bp.restitution,
            cells=len(bp.cells),
            excluded=[dict(channel=n, reason=r) for n, r in bp.excluded],
        )
    if test.configuration == "VTV" and len(test.vehicles) == 2:
        theta = vtv_theta(test)
        mb = momentum_balance(test, objects["delta_v"][1], objects["delta_v"][2], theta=theta)
        alt = momentum_balance(test, objects["delta_v"][1], objects["delta_v"][2], theta=2 * math.pi - theta)
        out["momentum_balance"] = dict(
            theta=theta,
            axes=f"vehicle 1's axes at contact: {AXES}",
            relative=mb["relative"],
            residual=mb["residual"].tolist(),
            magnitude_ratio=mb["magnitude_ratio"],
            relative_other_sense=alt["relative"],
        )
    out["_objects"] = objects
    return out


def public(result: dict) -> dict:
    """The result without its computed objects (for JSON)."""
    return {k: v for k, v in result.items() if not k.startswith("_")}


def mph(v: float) -> float:
    return v / units.MPH


def as_array(x) -> np.ndarray:
    return np.asarray(x, dtype=float)
