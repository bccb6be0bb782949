"""From a :class:`crashmc.case.Case` to results: the calculations behind the CLI.

Each function maps case fields to the public API (momentum, energy, crash3, the §9 tools and
the Monte Carlo engine); none re-derives any physics.
"""

from __future__ import annotations

from typing import Any, Optional

import crashmc
from crashmc import mc
from crashmc.case import Case
from crashmc.pdof import theta_e_grid


def stiffness_ab(case: Case, i: int) -> tuple[float, float]:
    """(A, B) of vehicle i from A/B, a barrier line or an energy line (MODEL.md §7)."""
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


def contact_point(case: Case, i: int) -> tuple[float, float]:
    """Vehicle i's contact point: given x, y, or the centroid of its crush profile (§6)."""
    v = case.vehicles[i - 1]
    if "x" in v.values and "y" in v.values:
        return v.values["x"], v.values["y"]
    if v.crush is None:
        raise case.error(f"vehicle{i}.x", "give the contact point (x and y) or a crush profile")
    cp = crashmc.contact_point(v.crush["depths"], v.crush["positions"], face=v.crush["face"],
                               width=v.values["width"], a=v.values["a"], b=v.values["b"])
    if cp.status != crashmc.Status.OK:
        raise case.error(f"vehicle{i}.crush.depths", "has no crush area, so no contact point")
    return cp.x, cp.y


def geometry(case: Case) -> dict[str, float]:
    (x1, y1), (x2, y2) = contact_point(case, 1), contact_point(case, 2)
    return dict(m1=case.need("vehicle1.mass"), m2=case.need("vehicle2.mass"), k1=case.need("vehicle1.k"),
                k2=case.need("vehicle2.k"), x1=x1, y1=y1, x2=x2, y2=y2, theta=case.need("collision.theta"))


def has_crush(case: Case) -> bool:
    return all(v.crush is not None and v.stiffness is not None for v in case.vehicles)


def can_momentum(case: Case) -> bool:
    return all("v" in v.values for v in case.vehicles) and "theta_n" in case.collision


def can_energy(case: Case) -> bool:
    return "theta_e" in case.collision and ("energy" in case.collision or has_crush(case))


def _ratio(case: Case) -> dict:
    return {k: case.collision[k] for k in ("mu_frac", "mu", "mu_max") if k in case.collision}


def solve_momentum(case: Case):
    g = geometry(case)
    c = case.collision
    return crashmc.momentum(**g, v1=case.need("vehicle1.v"), v2=case.need("vehicle2.v"),
                            omega1=case.vehicles[0].values.get("omega", 0.0), omega2=case.vehicles[1].values.get("omega", 0.0),
                            theta_n=case.need("collision.theta_n"), e=c.get("e", 0.0), **_ratio(case))


def crash3_kwargs(case: Case) -> dict[str, Any]:
    (A1, B1), (A2, B2) = stiffness_ab(case, 1), stiffness_ab(case, 2)
    v1, v2 = (v.values for v in case.vehicles)
    return dict(depths1=case.vehicles[0].crush["depths"], positions1=case.vehicles[0].crush["positions"],
                depths2=case.vehicles[1].crush["depths"], positions2=case.vehicles[1].crush["positions"],
                face1=case.vehicles[0].crush["face"], face2=case.vehicles[1].crush["face"],
                m1=v1["mass"], m2=v2["mass"], k1=v1["k"], k2=v2["k"],
                width1=v1["width"], a1=v1["a"], b1=v1["b"], width2=v2["width"], a2=v2["a"], b2=v2["b"],
                A1=A1, B1=B1, A2=A2, B2=B2, theta_e=case.need("collision.theta_e"), theta=case.need("collision.theta"),
                e=case.collision.get("e", 0.0), omega1=v1.get("omega", 0.0), omega2=v2.get("omega", 0.0))


def solve_energy(case: Case):
    """The energy method: from crush profiles (crash3) when both vehicles have them, else
    from the case's dissipated energy."""
    if has_crush(case):
        kw = crash3_kwargs(case)
        d = {k: kw.pop(k) for k in ("depths1", "positions1", "depths2", "positions2")}
        return crashmc.crash3(d["depths1"], d["positions1"], d["depths2"], d["positions2"], **kw)
    c = case.collision
    return crashmc.energy(**geometry(case), energy=case.need("collision.energy"), theta_e=case.need("collision.theta_e"),
                          e=c.get("e", 0.0), omega1=case.vehicles[0].values.get("omega", 0.0),
                          omega2=case.vehicles[1].values.get("omega", 0.0))


def solve(case: Case) -> dict[str, Any]:
    """Both methods where the inputs allow; when only the momentum inputs are there, the
    energy method is fed its energy loss and force direction (MODEL.md §5)."""
    out: dict[str, Any] = {}
    if not (can_momentum(case) or can_energy(case)):
        raise case.error("collision", "gives neither the momentum inputs (vehicle speeds v, theta_n) nor the energy inputs (theta_e with energy or crush)")
    if can_momentum(case):
        out["momentum"] = solve_momentum(case)
    if can_energy(case):
        out["energy"] = solve_energy(case)
    elif "momentum" in out and out["momentum"].status == crashmc.Status.OK:
        m = out["momentum"]
        out["energy"] = crashmc.energy(**geometry(case), energy=m.energy_loss, theta_e=crashmc.units.pdof_x_to_theta_e(m.pdof_x),
                                       e=case.collision.get("e", 0.0))
        out["energy_from_momentum"] = True
    return out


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
    model = mc_model(case)
    u = case.uncertainty
    inputs: dict[Any, Any] = {}
    for i, v in enumerate(case.vehicles, 1):
        fields = ("mass", "k", "width", "a", "b", "omega") if model == "crash3" else ("mass", "k", "omega") + (("v",) if model == "momentum" else ())
        for f in fields:
            if f in v.values or f"vehicle{i}.{f}" in u:
                inputs[f"{_FIELD_TO_ARG[f]}{i}"] = u.get(f"vehicle{i}.{f}", v.values.get(f))
        if model == "crash3":
            for key in ("depths", "positions"):
                spread = u.get(f"vehicle{i}.crush.{key}")
                vals = v.crush[key]
                inputs[f"{key}{i}"] = mc.Profile(vals, sd=spread["sd"], offset_sd=spread["offset_sd"]) if spread else vals
            inputs[(f"A{i}", f"B{i}")] = _stiffness_pair(case, i)
        else:
            x, y = contact_point(case, i)
            inputs[f"x{i}"] = u.get(f"vehicle{i}.x", x)
            inputs[f"y{i}"] = u.get(f"vehicle{i}.y", y)
    for key, value in case.collision.items():
        inputs[key] = u.get(f"collision.{key}", value)
    for path, dist in u.items():
        if path.startswith("collision."):
            inputs[path.split(".", 1)[1]] = dist
    if model == "crash3":
        for k in ("energy", "theta_n", "mu_frac", "mu", "mu_max", "separation_vx", "separation_vy"):
            inputs.pop(k, None)
        inputs["face1"], inputs["face2"] = case.vehicles[0].crush["face"], case.vehicles[1].crush["face"]
    elif model == "energy":
        for k in ("theta_n", "mu_frac", "mu", "mu_max"):
            inputs.pop(k, None)
    else:
        for k in ("theta_e", "energy", "separation_vx", "separation_vy"):
            inputs.pop(k, None)
    return model, inputs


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


def run_mc(case: Case, *, samples: Optional[int] = None, seed: Optional[int] = None, **kw):
    model, inputs = mc_inputs(case)
    n = samples if samples is not None else case.mc.get("samples", 100_000)
    s = seed if seed is not None else case.mc.get("seed", 0)
    return mc.run(model, inputs, n=n, seed=s, **kw)


# ---- force direction (§9) ----------------------------------------------------------------------

def energy_geometry(case: Case) -> dict:
    if has_crush(case):
        kw = crash3_kwargs(case)
        r = crashmc.crash3(kw.pop("depths1"), kw.pop("positions1"), kw.pop("depths2"), kw.pop("positions2"), **kw)
        return dict(m1=kw["m1"], m2=kw["m2"], k1=kw["k1"], k2=kw["k2"], x1=r.x1, y1=r.y1, x2=r.x2, y2=r.y2, theta=kw["theta"]), float(r.energy)
    return geometry(case), case.collision.get("energy")


def _crash3_at(case: Case, theta_e):
    """crash3 at other force directions: the crush energies change with theta_e through each
    vehicle's force-angle correction (MODEL.md §6), so they are recomputed, not carried over."""
    kw = crash3_kwargs(case)
    kw["theta_e"] = theta_e
    return crashmc.crash3(kw.pop("depths1"), kw.pop("positions1"), kw.pop("depths2"), kw.pop("positions2"), **kw)


def sweep(case: Case, points: int = 37):
    """(theta_e grid, results): crash3 over the grid for crush cases, else the energy method."""
    if has_crush(case):
        grid = theta_e_grid(points)
        return grid, _crash3_at(case, grid)
    g, energy = energy_geometry(case)
    return crashmc.sweep_theta_e(**g, energy=energy if energy is not None else 1.0, e=case.collision.get("e", 0.0), points=points)


def find_pdof(case: Case, **evidence):
    """Roots from the §9 tools (directions depend on theta_e alone); for crush cases the
    magnitudes at each root come from crash3 at that root's theta_e."""
    g, energy = energy_geometry(case)
    e = case.collision.get("e", 0.0)
    if "speed_ratio" in evidence:
        roots = crashmc.pdof_from_speed_ratio(**g, speed_ratio=evidence["speed_ratio"], e=e, energy=energy)
    else:
        roots = crashmc.pdof_from_evidence(**g, e=e, energy=energy, **evidence)
    if has_crush(case):
        return crashmc.PdofRoots(roots.theta_e, _crash3_at(case, roots.theta_e))
    return roots

