"""From a :class:`crashmc.case.Case` to results: the calculations behind the CLI.

Each function maps case fields to the public API (momentum, energy, crash3, the §9 tools and
the Monte Carlo engine); none re-derives any physics.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional

import numpy as np

import crashmc
from crashmc import mc
from crashmc.case import Case
from crashmc.errors import InputError, PlausibilityWarning, UnusedInputWarning
from crashmc.pdof import theta_e_grid
from crashmc.plausibility import screened, warn_all


def stiffness_ab(case: Case, i: int) -> tuple[float, float]:
    """(A, B) of vehicle i from A/B, a barrier line or an energy line (docs/model.md §7)."""
    s = case.vehicles[i - 1].stiffness
    if s is None:
        raise case.error(f"vehicle{i}.stiffness", "is required to compute crush energy")
    if "A" in s:
        return s["A"], s["B"]
    if "b0" in s:
        A, B, _ = crashmc.stiffness_from_barrier(s["test_mass"], s["b0"], s["b1"], s["test_width"])
        return A, B
    A, B, _ = crashmc.stiffness_from_energy_line(s["d0"], s["d1"])
    return A, B


def crush_table(case: Case, i: int) -> dict[str, Any]:
    """Vehicle i's crush table (face, depths, positions); a case error naming
    ``vehicle{i}.crush`` when the case has none."""
    crush = case.vehicles[i - 1].crush
    if crush is None:
        raise case.error(f"vehicle{i}.crush", "is required here")
    return crush


def crush_centroid_point(case: Case, i: int) -> tuple[float, float]:
    """Vehicle i's crush-area centroid in its body frame (§6)."""
    v, crush = case.vehicles[i - 1], crush_table(case, i)
    cp = crashmc.contact_point(
        crush["depths"], crush["positions"], face=crush["face"], width=v.values["width"], a=v.values["a"], b=v.values["b"]
    )
    if cp.status != crashmc.Status.OK:
        raise case.error(f"vehicle{i}.crush.depths", "has no crush area, so no contact point")
    return float(cp.x), float(cp.y)


def explicit_point(case: Case, i: int) -> Optional[tuple[float, float]]:
    """Vehicle i's contact point as the case gives it (x and y), if it does."""
    v = case.vehicles[i - 1].values
    if ("x" in v) != ("y" in v):
        missing = "y" if "x" in v else "x"
        raise case.error(f"vehicle{i}.{missing}", "the contact point needs both x and y")
    return (v["x"], v["y"]) if "x" in v else None


def contact_point(case: Case, i: int) -> tuple[float, float]:
    """Vehicle i's contact point: the case's x, y where given (they win over the crush
    profile, as the user may place P), else the centroid of its crush profile (§6)."""
    given = explicit_point(case, i)
    if given is not None:
        return given
    if case.vehicles[i - 1].crush is None:
        raise case.error(f"vehicle{i}.x", "give the contact point (x and y) or a crush profile")
    return crush_centroid_point(case, i)


def geometry(case: Case) -> dict[str, Any]:
    (x1, y1), (x2, y2) = contact_point(case, 1), contact_point(case, 2)
    return dict(
        m1=case.need("vehicle1.mass"),
        m2=case.need("vehicle2.mass"),
        k1=case.need("vehicle1.k"),
        k2=case.need("vehicle2.k"),
        x1=x1,
        y1=y1,
        x2=x2,
        y2=y2,
        theta=case.need("collision.theta"),
    )


def has_crush(case: Case) -> bool:
    """Both vehicles have crush profiles with stiffness (or vehicle 2 is a rigid barrier,
    which has none)."""
    return all((v.crush is not None and v.stiffness is not None) or v.barrier for v in case.vehicles)


def speeds_given(case: Case) -> list[int]:
    """The vehicles (1, 2) whose pre-impact speed the case gives (a barrier's is 0)."""
    return [i for i, v in enumerate(case.vehicles, 1) if "v" in v.values]


def can_momentum(case: Case) -> bool:
    return len(speeds_given(case)) == 2 and "theta_n" in case.collision


def can_energy(case: Case) -> bool:
    return "theta_e" in case.collision and ("energy" in case.collision or has_crush(case))


def is_sideswipe(case: Case) -> bool:
    return "separation_vx" in case.collision


def contact_kwargs(case: Case) -> dict[str, Any]:
    """The energy method's contact (§4): the case's separation velocity for a sideswipe, else
    a pinned joint with its restitution e."""
    c = case.collision
    if is_sideswipe(case):
        return dict(separation_vx=c["separation_vx"], separation_vy=c["separation_vy"])
    return dict(e=case.need("collision.e"))


def known_speed(case: Case) -> dict[str, Any]:
    """The energy method's known speed (§4): a case's single given speed, as ``v1=`` or
    ``v2=``; none when both are given (they are the momentum method's inputs). Against a
    barrier a given speed of vehicle 1 is the known one (the barrier's 0 is then a check)."""
    if case.vehicles[1].barrier:
        return {"v1": case.vehicles[0].values["v"]} if "v" in case.vehicles[0].values else {}
    given = speeds_given(case)
    if len(given) != 1:
        return {}
    i = given[0]
    return {f"v{i}": case.vehicles[i - 1].values["v"]}


def _ratio(case: Case) -> dict[str, Any]:
    return {k: case.collision[k] for k in ("mu_frac", "mu", "mu_max") if k in case.collision}


def _omegas(case: Case) -> dict[str, Any]:
    return dict(omega1=case.vehicles[0].values.get("omega", 0.0), omega2=case.vehicles[1].values.get("omega", 0.0))


@screened
def solve_momentum(case: Case):
    g = geometry(case)
    return crashmc.momentum(
        **g,
        v1=case.need("vehicle1.v"),
        v2=case.need("vehicle2.v"),
        **_omegas(case),
        theta_n=case.need("collision.theta_n"),
        e=case.need("collision.e"),
        **_ratio(case),
    )


def crash3_kwargs(case: Case) -> dict[str, Any]:
    """crashmc.crash3's arguments for the case (a rigid barrier has no vehicle 2 fields)."""
    wall = case.vehicles[1].barrier
    v1, v2 = (v.values for v in case.vehicles)
    c1 = crush_table(case, 1)
    A1, B1 = stiffness_ab(case, 1)
    kw: dict[str, Any] = dict(
        depths1=c1["depths"],
        positions1=c1["positions"],
        depths2=None,
        positions2=None,
        face1=c1["face"],
        m1=v1["mass"],
        m2=v2["mass"],
        k1=v1["k"],
        k2=v2["k"],
        width1=v1["width"],
        a1=v1["a"],
        b1=v1["b"],
        A1=A1,
        B1=B1,
        theta_e=case.need("collision.theta_e"),
        theta=case.need("collision.theta"),
        e=case.need("collision.e"),
        **_omegas(case),
        **known_speed(case),
    )
    if not wall:
        c2 = crush_table(case, 2)
        A2, B2 = stiffness_ab(case, 2)
        kw.update(depths2=c2["depths"], positions2=c2["positions"], face2=c2["face"], A2=A2, B2=B2)
        kw.update(width2=v2["width"], a2=v2["a"], b2=v2["b"])
    return kw


def _crash3(kw: dict):
    kw = dict(kw)
    return crashmc.crash3(kw.pop("depths1"), kw.pop("positions1"), kw.pop("depths2"), kw.pop("positions2"), **kw)


@screened
def solve_crush(case: Case):
    """crash3 on the case's profiles: crush energies, centroids and force angles (§6), and
    the energy method with the centroids as contact points."""
    return _crash3(crash3_kwargs(case))


@screened
def solve_energy(case: Case):
    """The energy method: from crush profiles (crash3) when both vehicles have them, else
    from the case's dissipated energy; pinned with restitution e, or a sideswipe with the
    case's separation velocity. A contact point the case gives wins over the crush centroid:
    crash3's crush energy then drives the energy method at the given points. One given
    speed is the known speed (§4)."""
    if has_crush(case):
        crush = solve_crush(case)
        if all(explicit_point(case, i) is None for i in (1, 2)) or not crush.valid:
            return crush
        r = crashmc.energy(
            **geometry(case),
            energy=crush.energy,
            theta_e=case.need("collision.theta_e"),
            e=case.need("collision.e"),
            **_omegas(case),
            **known_speed(case),
        )
        return with_crush_flags(r, crush)
    contact = contact_kwargs(case)
    return crashmc.energy(
        **geometry(case),
        energy=case.need("collision.energy"),
        theta_e=case.need("collision.theta_e"),
        **contact,
        **_omegas(case),
        **known_speed(case),
    )


def with_crush_flags(r, crush):
    """``r`` (the energy method at given contact points, fed crash3's crush energy) with the
    crush flags of ``crush`` (§6): where the crush has none, r's own status; where it makes
    the energy undefined, its status; a steep force angle flags a full result."""
    cs, rs = np.asarray(crush.status), np.asarray(r.status)
    full = np.isin(rs, (crashmc.Status.OK, crashmc.Status.NEGATIVE_SPEED))
    status = np.where(crush.valid, np.where(full & (cs == crashmc.Status.STEEP_FORCE_ANGLE), cs, rs), cs).astype(np.uint8)
    return dataclasses.replace(r, status=crashmc.Status(int(status)) if status.ndim == 0 else status)


@screened
def energy_from_momentum(case: Case, m):
    """The energy method fed a momentum result (§5): its energy loss, theta_E = PDOF_x + 90°
    and its separation velocity u_after (the sideswipe form), with the case's pre-impact yaw
    rates. This recovers the momentum method's speeds for every result, pinned or sliding,
    with or without restitution."""
    return crashmc.energy(
        **geometry(case),
        energy=m.energy_loss,
        theta_e=crashmc.units.pdof_x_to_theta_e(m.pdof_x),
        separation_vx=m.separation_vx,
        separation_vy=m.separation_vy,
        **_omegas(case),
    )


def _missing(case: Case) -> str:
    """What a case lacks for each method, field by field."""
    mom = [f"vehicle{i}.v" for i in (1, 2) if i not in speeds_given(case)] + (
        [] if "theta_n" in case.collision else ["collision.theta_n"]
    )
    en = [] if "theta_e" in case.collision else ["collision.theta_e"]
    if "energy" not in case.collision:
        if not any(v.crush is not None for v in case.vehicles):
            en.append("collision.energy (or crush profiles with stiffness on both vehicles)")
        else:
            en += [f"vehicle{i}.stiffness" for i, v in enumerate(case.vehicles, 1) if v.stiffness is None]
    return f"the momentum method needs {', '.join(mom)}; the energy method needs {', '.join(en)}"


def check_solvable(case: Case) -> None:
    """Refuses a case that no method can solve, or whose speeds are over-given, naming what
    is missing."""
    if not (can_momentum(case) or can_energy(case)):
        first = "collision.theta_e" if "theta_e" not in case.collision else "collision"
        raise case.error(first, f"is not enough to solve: {_missing(case)}")
    if can_energy(case) and not can_momentum(case) and len(speeds_given(case)) == 2 and not case.vehicles[1].barrier:
        raise case.error(
            "vehicle2.v",
            "both pre-impact speeds are given but no collision.theta_n: the energy method takes at most one "
            "known speed (it finds the other), so drop one of vehicle1.v and vehicle2.v, or give collision.theta_n "
            "to run the momentum method with both",
        )


@screened
def solve(case: Case) -> dict[str, Any]:
    """Both methods where the inputs allow; when only the momentum inputs are there, the
    energy method is fed its result (docs/model.md §5). Keys: "momentum", "energy", "crush" (the
    crash3 result of a crush case: crush energies, centroids, force angles),
    "energy_from_momentum"."""
    check_solvable(case)
    out: dict[str, Any] = {}
    if can_momentum(case):
        out["momentum"] = solve_momentum(case)
    if can_energy(case):
        out["energy"] = solve_energy(case)
        if has_crush(case):
            out["crush"] = out["energy"] if isinstance(out["energy"], crashmc.Crash3Result) else solve_crush(case)
    elif "momentum" in out and out["momentum"].status == crashmc.Status.OK:
        out["energy"] = energy_from_momentum(case, out["momentum"])
        out["energy_from_momentum"] = True
    ran = {m for m in ("momentum", "energy") if m in out and not (m == "energy" and "energy_from_momentum" in out)}
    warn_all(unused_inputs(case, ran, {}, fed="energy_from_momentum" in out))
    if "energy" in ran:
        warn_all(_speed_check(case, out["energy"]))
    return out


#: a known speed and the one the crush and headings give differ by more than this share of the
#: known speed plus SPEED_CHECK_FLOOR: one of them is wrong (docs/model.md §4)
SPEED_CHECK_SHARE = 0.2
SPEED_CHECK_FLOOR = 5.0 * crashmc.units.KPH


def _speed_check(case: Case, en) -> list:
    """A PlausibilityWarning when the energy method's known speed and the speed the crush (and,
    against a vehicle, the two-equation solution) gives disagree beyond the share above."""
    known = known_speed(case)
    d = float(np.asarray(en.speed_consistency)) if en.speed_consistency is not None else math.nan
    if len(known) != 1 or not math.isfinite(d) or _two_equation_amplification(case) > crashmc._core.AMPLIFICATION_MAX:
        return []  # near collinear headings the two-equation solution cannot contradict a known speed
    ((arg, v),) = known.items()
    if abs(d) <= SPEED_CHECK_SHARE * abs(v) + SPEED_CHECK_FLOOR:
        return []
    path = f"vehicle{arg[-1]}.v"
    solved = v - d
    shown = case.written.get(path)
    rule = (
        f"disagrees with the {crashmc.units.like(solved, 'speed', shown)} that the crush and headings give "
        f"(by {crashmc.units.like(abs(d), 'speed', shown)}, over {SPEED_CHECK_SHARE:.0%} + "
        f"{crashmc.units.like(SPEED_CHECK_FLOOR, 'speed', shown)}): one of them is wrong (a unit slip in the speed?)"
    )
    return [PlausibilityWarning(path, str(shown), rule, _where(case, path))]


def _two_equation_amplification(case: Case) -> float:
    """How much the two-equation speed recovery amplifies a closing-velocity error (§4): the
    largest singular value of d(v1, v2)/d(qx, qy) = [[cot theta, 1], [1/sin theta, 0]]; 0 for a
    barrier, whose known speed is its own 0."""
    if case.vehicles[1].barrier:
        return 0.0
    st, ct = math.sin(case.need("collision.theta")), math.cos(case.need("collision.theta"))
    if abs(st) < 1e-12:
        return math.inf
    a, b, c = ct / st, 1.0, 1.0 / st
    return 0.5 * (math.hypot(a, b - c) + math.hypot(a, b + c))


def _where(case: Case, path: str) -> str:
    from crashmc.case_base import _line_of, _uncertainty_line

    line = _uncertainty_line(case.text, path.removeprefix("uncertainty.")) if path.startswith("uncertainty.") else None
    line = line or _line_of(case.text, path)
    return f"{case.source}:{line}" if line else case.source


#: what each method reads of [collision], and why another does not
_COLLISION_USE = {
    "theta_n": ("momentum", "the n-t axes of the momentum method"),
    "mu_frac": ("momentum", "the momentum method's impulse ratio"),
    "mu": ("momentum", "the momentum method's impulse ratio"),
    "mu_max": ("momentum", "the momentum method's impulse ratio"),
    "theta_e": ("energy", "the energy method's force direction"),
    "energy": ("energy", "the energy method's dissipated energy"),
    "separation_vx": ("energy", "the energy method's sideswipe"),
    "separation_vy": ("energy", "the energy method's sideswipe"),
}


def unused_inputs(case: Case, ran: set, uncertainty: dict, *, fed: bool = False) -> list:
    """UnusedInputWarnings for the case's [collision] fields (and ``uncertainty`` entries) that
    none of the methods in ``ran`` ("momentum", "energy", "crash3") reads; ``fed``: the energy
    method is fed the momentum result (solve)."""
    reads = set()
    for m in ran:
        reads |= {k for k, (method, _) in _COLLISION_USE.items() if method == ("energy" if m == "crash3" else m)}
    if "crash3" in ran or ("energy" in ran and has_crush(case)):
        reads.discard("energy")  # the crush profiles give the energy
    out = []
    for key in list(case.collision) + [p.split(".", 1)[1] for p in uncertainty if p.startswith("collision.")]:
        if key in _COLLISION_USE and key not in reads:
            method, what = _COLLISION_USE[key]
            path = f"collision.{key}"
            why = (
                "the crush profiles give the energy"
                if key == "energy" and has_crush(case)
                else f"it is {what}, and the {method} method does not run"
                + (" (it is fed the momentum result)" if method == "energy" and fed else "")
            )
            varied = key not in case.collision
            shown = _uncertainty_text(case, key) if varied else case.written.get(path, case.collision.get(key))
            where = f"uncertainty.{path}" if varied else path
            out.append(UnusedInputWarning(where, str(shown), f"is not used: {why}", _where(case, where)))
    return out


def _uncertainty_text(case: Case, key: str) -> str:
    """The [uncertainty] entry of collision.``key`` as written (its line's value)."""
    from crashmc.case_base import _uncertainty_line

    line = _uncertainty_line(case.text, f"collision.{key}")
    text = case.text.splitlines()[line - 1] if line else ""
    return text.split("=", 1)[1].strip() if "=" in text else "its distribution"


# ---- Monte Carlo -------------------------------------------------------------------------------

_FIELD_TO_ARG = {"mass": "m", "k": "k", "width": "width", "a": "a", "b": "b", "x": "x", "y": "y", "v": "v", "omega": "omega"}


def mc_model(case: Case) -> str:
    if has_crush(case) and "theta_e" in case.collision:
        return "crash3"
    if can_energy(case):
        return "energy"
    if can_momentum(case):
        return "momentum"
    raise case.error("collision", "has no complete set of inputs for any model")


def mc_inputs(case: Case) -> tuple[str, dict]:
    """(model, inputs) for :func:`crashmc.mc.run`, with the case's uncertainty applied."""
    check_solvable(case)  # the same refusals as solve: no input is dropped unannounced
    model = mc_model(case)
    warn_all(unused_inputs(case, {model}, case.uncertainty))
    u = case.uncertainty
    inputs: dict[Any, Any] = {}
    wall = case.vehicles[1].barrier
    if model == "crash3":
        given = [i for i in (1, 2) if explicit_point(case, i) is not None and not case.vehicles[i - 1].barrier]
        if given:
            raise case.error(
                f"vehicle{given[0]}.x",
                "a Monte Carlo crash3 study takes its contact points from the crush "
                "centroids; remove x and y to use them (solve honours a given point)",
            )
    # one given speed is the energy methods' known speed (§4); two are the momentum method's
    known = [i for i in (1, 2) if "v" in case.vehicles[i - 1].values or f"vehicle{i}.v" in u]
    if wall:
        known = []  # a barrier is at rest: its 0 is the known speed, vehicle 1's follows from the crush
    for i, v in enumerate(case.vehicles, 1):
        if v.barrier:
            inputs["m2"] = math.inf  # a rigid barrier: the core needs nothing else of it (§2)
            if model == "momentum":
                inputs.update(k2=1.0, v2=0.0, x2=0.0, y2=0.0)
            elif model == "energy":
                inputs.update(k2=1.0, x2=0.0, y2=0.0)
            continue
        fields: tuple[str, ...] = ("mass", "k", "width", "a", "b", "omega") if model == "crash3" else ("mass", "k", "omega")
        if model == "momentum" or (len(known) == 1 and known[0] == i):
            fields += ("v",)
        for f in fields:
            if f in v.values or f"vehicle{i}.{f}" in u:
                inputs[f"{_FIELD_TO_ARG[f]}{i}"] = u.get(f"vehicle{i}.{f}", v.values.get(f))
        if model == "crash3":
            inputs.update(crush_inputs(case, i))
        else:
            x, y = contact_point(case, i)
            inputs[f"x{i}"] = u.get(f"vehicle{i}.x", x)
            inputs[f"y{i}"] = u.get(f"vehicle{i}.y", y)
    if not is_sideswipe(case) and "collision.e" not in u:
        case.need("collision.e")  # a pinned contact's restitution has no default
    for key, value in case.collision.items():
        inputs[key] = u.get(f"collision.{key}", value)
    for path, dist in u.items():
        if path.startswith("collision."):
            inputs[path.split(".", 1)[1]] = dist
    if model == "crash3":
        for k in ("energy", "theta_n", "mu_frac", "mu", "mu_max", "separation_vx", "separation_vy"):
            inputs.pop(k, None)
        inputs["face1"] = crush_table(case, 1)["face"]
        inputs["face2"] = case.vehicles[1].crush["face"] if case.vehicles[1].crush else "front"
    elif model == "energy":
        for k in ("theta_n", "mu_frac", "mu", "mu_max"):
            inputs.pop(k, None)
    else:
        for k in ("theta_e", "energy", "separation_vx", "separation_vy"):
            inputs.pop(k, None)
    return model, inputs


def crush_inputs(case: Case, i: int) -> dict:
    """Vehicle i's crush profile (``depths{i}``, ``positions{i}``) and stiffness pair
    (``("A{i}", "B{i}")``) as Monte Carlo inputs, with the case's uncertainty."""
    out: dict[Any, Any] = {}
    for key in ("depths", "positions"):
        spread = case.uncertainty.get(f"vehicle{i}.crush.{key}")
        vals = crush_table(case, i)[key]
        out[f"{key}{i}"] = mc.Profile(vals, sd=spread["sd"], offset_sd=spread["offset_sd"]) if spread else vals
    out[(f"A{i}", f"B{i}")] = _stiffness_pair(case, i)
    return out


def _stiffness_pair(case: Case, i: int):
    s = case.vehicles[i - 1].stiffness or {}
    spec = case.uncertainty.get(f"vehicle{i}.stiffness")
    single = {k: case.uncertainty[f"vehicle{i}.stiffness.{k}"] for k in s if f"vehicle{i}.stiffness.{k}" in case.uncertainty}
    if spec is not None:
        first, second, d0, d1, rho = spec
    else:
        first, second = ("A", "B") if "A" in s else ("b0", "b1") if "b0" in s else ("d0", "d1")
        d0, d1, rho = single.get(first, s.get(first)), single.get(second, s.get(second)), 0.0
    if first == "A":
        return mc.Correlated(d0, d1, rho=rho)
    if first == "b0":
        if "test_mass" not in s or "test_width" not in s:
            raise case.error(f"vehicle{i}.stiffness", "a barrier line needs test_mass and test_width")
        return mc.BarrierLine(d0, d1, mass=s["test_mass"], width=s["test_width"], rho=rho)
    return mc.EnergyLine(d0, d1, rho=rho)


@screened
def run_mc(case: Case, *, samples: Optional[int] = None, seed: Optional[int] = None, **kw):
    model, inputs = mc_inputs(case)
    n = samples if samples is not None else case.mc.get("samples", 100_000)
    s = seed if seed is not None else case.mc.get("seed", 0)
    if case.vehicles[1].barrier and "outputs" not in kw:
        # a rigid barrier has no crush, ΔV or rotation of its own to report
        kw["outputs"] = [o for o in mc.DEFAULT_OUTPUTS[model] if not o.endswith("2") and o != "omega2_after"]
    return mc.run(model, inputs, n=n, seed=s, **kw)


# ---- force direction (§9) ----------------------------------------------------------------------


def energy_source(case: Case) -> tuple[dict[str, Any], float, str]:
    """(geometry, dissipated energy, where the energy comes from) for the §9 tools: the crush
    profiles (at the case's theta_e), the case's energy, or the momentum result's energy loss
    (§5) for a momentum case."""
    check_solvable(case)
    if has_crush(case):
        r = solve_energy(case)
        g = (
            geometry(case)
            if any(explicit_point(case, i) for i in (1, 2))
            else dict(
                m1=case.need("vehicle1.mass"),
                m2=case.need("vehicle2.mass"),
                k1=case.need("vehicle1.k"),
                k2=case.need("vehicle2.k"),
                x1=float(r.x1),
                y1=float(r.y1),
                x2=float(r.x2),
                y2=float(r.y2),
                theta=case.need("collision.theta"),
            )
        )
        return g, float(solve_crush(case).energy), "crush profiles"
    if "energy" in case.collision:
        return geometry(case), case.collision["energy"], "collision.energy"
    m = solve_momentum(case)
    if m.status != crashmc.Status.OK:
        raise case.error(
            "collision", f"the momentum result is {crashmc.Status(int(m.status)).name}: it has no energy loss to use"
        )
    return geometry(case), float(m.energy_loss), "the momentum result's energy loss (§5)"


@screened
def _energy_at(case: Case, theta_e, theta=None):
    """The energy method at other force directions (and approach angles): crush cases
    recompute each vehicle's crush energy there, since its force-angle correction changes
    (§6); a given contact point still wins over the centroid."""
    if has_crush(case):
        kw = crash3_kwargs(case)
        kw["theta_e"] = theta_e
        if theta is not None:
            kw["theta"] = theta
        crush = _crash3(kw)
        if all(explicit_point(case, i) is None for i in (1, 2)):
            return crush
        g = dict(geometry(case), theta=kw["theta"])
        r = crashmc.energy(
            **g, energy=crush.energy, theta_e=theta_e, e=case.need("collision.e"), **_omegas(case), **known_speed(case)
        )
        return with_crush_flags(r, crush)
    g, energy, _ = energy_source(case)
    if theta is not None:
        g = dict(g, theta=theta)
    contact = contact_kwargs(case)
    return crashmc.energy(**g, energy=energy, theta_e=theta_e, **contact, **_omegas(case), **known_speed(case))


@screened
def sweep(case: Case, points: int = 361, over: str = "theta_e"):
    """(grid, results): every output of the energy method as theta_e goes 0–360° (§9), or as
    the approach angle theta does with theta_e fixed (``over="theta"``). Crush cases run
    crash3 at each point; momentum cases use the momentum result's energy loss (§5) and the
    case's restitution (a pinned contact)."""
    if over not in ("theta_e", "theta"):
        raise InputError("over", "must be theta_e or theta", over)
    grid = theta_e_grid(points)
    if over == "theta_e":
        return grid, _energy_at(case, grid)
    theta_e = case.collision.get("theta_e")
    if theta_e is None:
        if not can_momentum(case):
            raise case.error("collision.theta_e", "is needed to sweep the approach angle")
        theta_e = float(crashmc.units.pdof_x_to_theta_e(solve_momentum(case).pdof_x))
    return grid, _energy_at(case, np.full(grid.shape, theta_e), theta=grid)


@screened
def find_pdof(case: Case, **evidence):
    """Roots from the §9 tools; magnitudes at each root from the case's energy source
    (:func:`energy_source`), and for crush cases from crash3 at that root's theta_e."""
    g, energy, _ = energy_source(case)
    contact = contact_kwargs(case)
    if "speed_ratio" in evidence:
        roots = crashmc.pdof_from_speed_ratio(**g, speed_ratio=evidence["speed_ratio"], energy=energy, **contact)
    else:
        roots = crashmc.pdof_from_evidence(**g, energy=energy, **contact, **evidence)
    if has_crush(case):
        return crashmc.PdofRoots(roots.theta_e, _energy_at(case, roots.theta_e))
    return roots
