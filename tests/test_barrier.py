"""A rigid barrier as the second body (m2 = inf): infinite mass and yaw inertia, no crush
energy of its own, standing still; the configuration of barrier tests and of BES."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crashmc
from crashmc import reference
from crashmc import units as u

INF = math.inf
CAR = dict(m1=1719.0, k1=1.3, x1=0.0, y1=2.4)
WALL = dict(m2=INF, k2=1.0, x2=0.0, y2=0.0, theta=math.pi)
#: a frontal crush profile and crash3's vehicle 1 against a barrier (m2 = inf: no vehicle 2 fields)
BES_DEPTHS = [0.30, 0.42, 0.48, 0.48, 0.42, 0.30]
BES_POSITIONS = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5]
BES_CAR = dict(
    m1=1719.0,
    k1=1.3,
    width1=1.5,
    a1=2.4,
    b1=2.4,
    A1=5.5e4,
    B1=1.2e6,
    face1="front",
    theta_e=0.0,
    theta=math.pi,
    m2=INF,
    k2=1.0,
    e=0.0,
)


@pytest.mark.parametrize("e", [0.0, 0.17])
def test_central_barrier_impact_is_the_one_dimensional_collision(e):
    """Force along the line through the CG (h = 0): E = ½ m (1 − e²) V², ΔV = (1 + e) V."""
    V = 57.09 * u.KPH
    E = 0.5 * CAR["m1"] * (1 - e * e) * V * V
    r = crashmc.energy(**CAR, **WALL, energy=E, theta_e=0.0, e=e)
    assert r.status == crashmc.Status.OK
    assert r.v1 == pytest.approx(V, rel=1e-13) and r.v2 == 0.0 and r.delta_v2 == 0.0
    assert r.delta_v1 == pytest.approx((1 + e) * V, rel=1e-13) and r.m_eff == pytest.approx(CAR["m1"], rel=1e-15)
    assert r.v1y_after == pytest.approx(-e * V, rel=1e-12) and r.speed_amplification == pytest.approx(1.0)
    m = crashmc.momentum(**CAR, **WALL, v1=V, v2=0.0, theta_n=0.0, e=e)
    assert m.status == crashmc.Status.OK
    assert m.energy_loss == pytest.approx(E, rel=1e-12) and m.delta_v1 == pytest.approx((1 + e) * V, rel=1e-12)
    assert m.delta_v2 == 0.0 and m.v2x_after == 0.0 and m.v2y_after == 0.0 and m.omega2_after == 0.0


def test_offset_barrier_impact_momentum_and_energy_agree():
    """An offset impact spins the car; the energy method fed the momentum result (§5) gives
    its speed back, and the barrier takes the impulse without moving."""
    car = dict(CAR, x1=0.55)
    m = crashmc.momentum(**car, **WALL, v1=15.0, v2=0.0, theta_n=0.1, e=0.1, mu_frac=0.7)
    assert m.status == crashmc.Status.OK and m.omega1_after != 0.0
    en = crashmc.energy(
        **car,
        **WALL,
        energy=m.energy_loss,
        theta_e=u.pdof_x_to_theta_e(m.pdof_x),
        separation_vx=m.separation_vx,
        separation_vy=m.separation_vy,
    )
    assert en.status == crashmc.Status.OK
    for f in ("v1x_after", "v1y_after", "omega1_after", "delta_v1", "closing_speed_before"):
        assert getattr(en, f) == pytest.approx(getattr(m, f), rel=1e-9, abs=1e-12), f
    assert en.v1 == pytest.approx(15.0, rel=1e-12) and en.v2 == 0.0
    ref = reference.energy(
        **car,
        **WALL,
        energy=float(m.energy_loss),
        theta_e=float(u.pdof_x_to_theta_e(m.pdof_x)),
        separation_vx=float(m.separation_vx),
        separation_vy=float(m.separation_vy),
    )
    assert ref["v1"] == pytest.approx(float(en.v1), rel=1e-9) and ref["m_eff"] == pytest.approx(float(en.m_eff), rel=1e-12)


def test_a_barrier_must_stand_still_in_the_momentum_method():
    with pytest.raises(crashmc.InputError, match="v2 must be 0 for a rigid barrier"):
        crashmc.momentum(**CAR, **WALL, v1=15.0, v2=1.0, theta_n=0.0, e=0.0)
    r = crashmc.momentum(**CAR, **dict(WALL, m2=np.array([INF, INF])), v1=15.0, v2=np.array([0.0, 2.0]), theta_n=0.0, e=0.0)
    assert list(r.status) == [crashmc.Status.OK, crashmc.Status.INVALID_INPUT]


def _same(a, b) -> bool:
    """Two results equal field by field (NaN equal to NaN)."""
    return all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a.to_dict().values(), b.to_dict().values()))


def test_a_barrier_is_at_rest_in_the_energy_methods():
    """energy and crash3 refuse a moving barrier, naming v2; v2 = 0 is the barrier at rest."""
    kw = dict(**CAR, **WALL, energy=4e4, theta_e=0.0, e=0.1)
    with pytest.raises(crashmc.InputError, match="^v2 must be 0 where m2 = inf") as exc:
        crashmc.energy(**kw, v2=1.0)
    assert exc.value.arg == "v2"
    at_rest = crashmc.energy(**kw)
    assert _same(crashmc.energy(**kw, v2=0.0), at_rest) and at_rest.v2 == 0.0
    # a batch reports per sample (§10): the moving barrier's sample is INVALID_INPUT, NaN throughout
    batch = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **BES_CAR, v2=np.array([0.0, 2.0]))
    assert list(batch.status) == [crashmc.Status.OK, crashmc.Status.INVALID_INPUT]
    assert np.isnan(batch.v1[1]) and np.isnan(batch.energy[1]) and np.isfinite(batch.v1[0])
    with pytest.raises(crashmc.InputError, match="^omega2 must be 0 where m2 = inf") as exc:
        crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **BES_CAR, omega2=1.0)
    assert exc.value.arg == "omega2"
    spinning = crashmc.energy(**dict(kw, omega2=np.array([0.0, 3.0])))
    assert list(spinning.status) == [crashmc.Status.OK, crashmc.Status.INVALID_INPUT]
    r = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **BES_CAR, v2=0.0)
    assert _same(r, crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **BES_CAR)) and r.v2 == 0.0


@pytest.mark.parametrize("e", [0.0, 0.17])
def test_a_speed_given_against_a_barrier_is_compared_with_the_crush(e):
    """A barrier is at rest: a v1 given to energy() or crash3() is a measured speed, not an
    input. v1 is the crush's (the call without v1), speed_consistency = given - crush v1."""
    given = np.array([10.0, 15.9, 25.0])
    en = dict(**CAR, **WALL, energy=1.2e5, theta_e=0.1, e=e)
    alone = crashmc.energy(**en)
    assert alone.status == crashmc.Status.OK and np.isnan(alone.speed_consistency)
    measured = crashmc.energy(**en, v1=given)
    np.testing.assert_array_equal(measured.v1, np.full(3, alone.v1))
    np.testing.assert_array_equal(measured.delta_v1, np.full(3, alone.delta_v1))
    np.testing.assert_array_equal(measured.speed_consistency, given - alone.v1)
    assert list(measured.status) == [crashmc.Status.OK] * 3
    one = crashmc.energy(**en, v1=15.9)
    assert one.v1 == alone.v1 and one.speed_consistency == 15.9 - alone.v1
    c3 = dict(BES_CAR, e=e)
    alone = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **c3)
    assert alone.status == crashmc.Status.OK
    measured = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **c3, v1=given)
    np.testing.assert_array_equal(measured.v1, np.full(3, alone.v1))
    np.testing.assert_array_equal(measured.energy, np.full(3, alone.energy))
    np.testing.assert_array_equal(measured.speed_consistency, given - alone.v1)
    one = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **c3, v1=15.9)
    assert one.v1 == alone.v1 and one.speed_consistency == 15.9 - alone.v1


def test_crash3_into_a_barrier_is_the_barrier_equivalent_speed():
    """A frontal profile into a barrier: vehicle 2 absorbs nothing, and for a central force
    with e = 0 the recovered impact speed is the BES sqrt(2 E / m)."""
    depths, positions, kw = BES_DEPTHS, BES_POSITIONS, BES_CAR
    r = crashmc.crash3(depths, positions, **kw)
    assert r.status == crashmc.Status.OK and r.energy2 == 0.0
    e1 = crashmc.crush_energy(depths, positions, 5.5e4, 1.2e6)
    assert r.energy1 == pytest.approx(float(e1), rel=1e-12)
    assert r.v1 == pytest.approx(math.sqrt(2 * float(e1) / 1719.0), rel=1e-9)  # the centroid lies on the centre line
    # a vehicle (finite m2) needs all of vehicle 2's fields ...
    with pytest.raises(TypeError, match="missing vehicle 2's depths2, positions2, face2, width2, a2, b2, A2, B2"):
        crashmc.crash3(depths, positions, **dict(kw, m2=1500.0))
    # ... which a barrier does not use: given, they are checked like any input and change nothing
    vehicle2 = dict(face2="front", width2=1.75, a2=1.7, b2=2.4, A2=4e4, B2=8.5e5)
    assert _same(crashmc.crash3(depths, positions, depths, positions, **kw, **vehicle2), r)
    with pytest.raises(crashmc.InputError, match="B2"):
        crashmc.crash3(depths, positions, depths, positions, **kw, **dict(vehicle2, B2=math.nan))


def test_monte_carlo_against_a_barrier_refuses_a_speed_input():
    """A study with m2 = inf: v1 follows from the crush (no input), v2 can only be 0; crash3
    needs no face2 (nor any other vehicle 2 field)."""
    study = dict(**CAR, **WALL, energy=crashmc.mc.Normal(1.2e5, 1e4), theta_e=0.0, e=0.1)
    for model, inputs in (("energy", study), ("crash3", dict(BES_CAR, depths1=BES_DEPTHS, positions1=BES_POSITIONS))):
        with pytest.raises(crashmc.InputError, match="no input against a rigid barrier") as exc:
            crashmc.mc.run(model, dict(inputs, v1=15.0), n=10, seed=1)
        assert exc.value.arg == "v1"
        with pytest.raises(crashmc.InputError, match="a rigid barrier") as exc:
            crashmc.mc.run(model, dict(inputs, v2=crashmc.mc.Normal(1.0, 0.1)), n=10, seed=1)
        assert exc.value.arg == "v2"
    r = crashmc.mc.run("energy", study, n=2000, seed=1, keep=2000)
    assert r.status_counts["ok"] == 2000 and np.all(r.samples["v2"] == 0.0)
    r = crashmc.mc.run("crash3", dict(BES_CAR, depths1=BES_DEPTHS, positions1=BES_POSITIONS), n=1000, seed=1)
    one = crashmc.crash3(BES_DEPTHS, BES_POSITIONS, **BES_CAR)
    assert r.status_counts["ok"] == 1000 and r.mean("v1") == pytest.approx(float(one.v1), rel=1e-12)


def test_barrier_lanes_equal_scalar_calls():
    rng = np.random.default_rng(3)
    n = 64
    m2 = np.where(rng.random(n) < 0.5, INF, rng.uniform(800, 2000, n))
    kw = dict(
        m1=rng.uniform(900, 2500, n),
        m2=m2,
        k1=rng.uniform(1, 1.6, n),
        k2=1.2,
        x1=rng.uniform(-0.8, 0.8, n),
        y1=2.0,
        x2=0.3,
        y2=2.0,
        theta=rng.uniform(-3, 3, n),
        energy=rng.uniform(1e4, 2e5, n),
        theta_e=rng.uniform(-0.5, 0.5, n),
        e=0.1,
    )
    batch = crashmc.energy(**kw)
    for i in range(n):
        one = crashmc.energy(**{k: (v[i] if np.ndim(v) else v) for k, v in kw.items()})
        assert int(batch.status[i]) == int(one.status)
        for f in ("v1", "v2", "delta_v1", "delta_v2", "m_eff", "speed_amplification"):
            a, b = float(getattr(batch, f)[i]), float(getattr(one, f))
            assert (math.isnan(a) and math.isnan(b)) or a == b, (f, i)


def test_barrier_case_files_solve_and_run_monte_carlo(tmp_path):
    """`[vehicle2] barrier = true`: solve gives the barrier's 0 speed and no crush of its own;
    mc runs the crash3 model with m2 = inf; a vehicle 1 barrier is refused."""
    from pathlib import Path

    from crashmc import workflow
    from crashmc.case import CaseError, load, loads

    path = Path(__file__).parent / "data" / "barrier_case.toml"
    case = load(path)
    out = workflow.solve(case)
    en = out["energy"]
    assert en.status == crashmc.Status.OK and en.v2 == 0.0 and out["crush"].energy2 == 0.0
    m_eff, e = float(en.m_eff), case.collision["e"]
    assert en.v1 == pytest.approx(math.sqrt(2 * float(out["crush"].energy) / (m_eff * (1 - e * e))), rel=1e-12)
    r = workflow.run_mc(case, samples=5000, seed=1)
    assert r.status_counts["ok"] == 5000 and "delta_v2" not in r.outputs
    assert r.mean("v1") == pytest.approx(float(en.v1), rel=0.05)
    text = path.read_text()
    with pytest.raises(CaseError, match="vehicle1.barrier"):
        loads(text.replace("[vehicle1]\n", "[vehicle1]\nbarrier = true\n"), "c.toml")
    with pytest.raises(CaseError, match="vehicle2.mass: a rigid barrier has no other fields"):
        loads(text.replace("barrier = true", 'barrier = true\nmass = "1 kg"'), "c.toml")
