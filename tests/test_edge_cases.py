"""Numerical edge cases, each with its documented behaviour (docs/guarantees.md):
contact at the CG (h = 0), extreme mass ratios, e = 1, mu_frac = 0, the force at ±90° to a
crushed face, headings near parallel (sin theta → 0), and a separation velocity nearly
parallel to the force line."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crashmc
from crashmc import Status, _core

from conftest import CRASH3_VEHICLES, PROFILE

GEOMETRY = dict(m1=1500.0, m2=1200.0, k1=1.2, k2=1.1, x1=2.0, y1=0.3, x2=-2.2, y2=0.1, theta=1.3)
MOM = dict(GEOMETRY, v1=20.0, v2=12.0, theta_n=0.2, e=0.2)
EN = dict(GEOMETRY, energy=8e4, theta_e=0.3)


def _momentum_sums(r, kw):
    """Total linear momentum after the impact minus before (both components)."""
    st, ct = math.sin(kw["theta"]), math.cos(kw["theta"])
    px = kw["m2"] * kw["v2"] * -st
    py = kw["m1"] * kw["v1"] + kw["m2"] * kw["v2"] * ct
    return (kw["m1"] * r.v1x_after + kw["m2"] * r.v2x_after - px, kw["m1"] * r.v1y_after + kw["m2"] * r.v2y_after - py)


def test_contact_at_both_cgs_is_a_central_impact():
    """h = 0: no yaw change, gamma = 1, and ΔV from the point-mass formula (1+e) m_eff s / m."""
    kw = dict(MOM, x1=0.0, y1=0.0, x2=0.0, y2=0.0, mu_frac=0.0)
    r = crashmc.momentum(**kw)
    assert r.status == Status.OK
    assert r.omega1_after == 0.0 and r.omega2_after == 0.0
    m_eff = kw["m1"] * kw["m2"] / (kw["m1"] + kw["m2"])
    s = r.closing_speed_before
    assert r.delta_v1 == pytest.approx((1 + kw["e"]) * m_eff * s / kw["m1"], rel=1e-12)
    assert r.delta_v2 == pytest.approx((1 + kw["e"]) * m_eff * s / kw["m2"], rel=1e-12)
    e = crashmc.energy(**dict(EN, x1=0.0, y1=0.0, x2=0.0, y2=0.0, e=0.0))
    assert (e.h1, e.h2, e.gamma1, e.gamma2) == (0.0, 0.0, 1.0, 1.0)
    assert e.delta_v1_omega == 0.0 and e.omega1_after == 0.0
    assert e.m_eff == pytest.approx(m_eff, rel=1e-15)


@pytest.mark.parametrize("ratio", [1e-6, 1e-3, 1e3, 1e6])
def test_extreme_mass_ratios_conserve_momentum_and_stay_finite(ratio):
    kw = dict(MOM, m2=MOM["m1"] * ratio)
    r = crashmc.momentum(**kw)
    assert r.status == Status.OK
    assert all(np.isfinite(v) for k, v in r.to_dict().items() if k != "status")
    dpx, dpy = _momentum_sums(r, kw)
    scale = kw["m1"] * kw["v1"] + kw["m2"] * kw["v2"]
    assert abs(dpx) < 1e-12 * scale and abs(dpy) < 1e-12 * scale
    # Each vehicle's ΔV is in inverse proportion to its mass (one impulse).
    assert r.delta_v2 / r.delta_v1 == pytest.approx(1 / ratio, rel=1e-12)
    e = crashmc.energy(**dict(EN, m2=EN["m1"] * ratio, e=0.0))
    assert e.status in (Status.OK, Status.NEGATIVE_SPEED)
    # m_eff tends to the lighter vehicle's equivalent mass.
    light = min(e.gamma1 * EN["m1"], e.gamma2 * EN["m1"] * ratio)
    assert e.m_eff == pytest.approx(light, rel=2 * min(ratio, 1 / ratio) * max(e.gamma1, e.gamma2) / min(e.gamma1, e.gamma2))
    nd = crashmc.nondimensional(ratio, 0.3, 0.8, 0.2)
    assert nd.status == Status.OK and nd.delta_v2 / nd.delta_v1 == pytest.approx(1 / ratio, rel=1e-12)


def test_elastic_frictionless_impact_loses_no_energy():
    """e = 1, mu_frac = 0: the kinetic energy is kept to rounding; the impulse is normal."""
    r = crashmc.momentum(**dict(MOM, e=1.0, mu_frac=0.0))
    assert r.status == Status.OK
    ke = 0.5 * (MOM["m1"] * MOM["v1"] ** 2 + MOM["m2"] * MOM["v2"] ** 2)
    assert abs(r.energy_loss) < 1e-12 * ke
    assert r.impulse_t == 0.0 and r.mu0 != 0.0
    # The separation speed along n equals the closing speed (e = 1).
    assert r.closing_speed_after == pytest.approx(-r.closing_speed_before, rel=1e-12)


def test_mu_frac_zero_puts_the_impulse_on_the_normal():
    r = crashmc.momentum(**dict(MOM, mu_frac=np.array([0.0, 0.5, 1.0])))
    assert np.all(r.status == Status.OK)
    assert r.impulse_t[0] == 0.0 and r.impulse_t[1] != 0.0
    # pdof_x is then the direction of n = (sin theta_n, -cos theta_n), or its opposite.
    n_dir = math.atan2(-math.cos(MOM["theta_n"]), math.sin(MOM["theta_n"]))
    d = (r.pdof_x[0] - n_dir) % math.pi
    assert min(d, math.pi - d) < 1e-12
    # Energy loss grows as the tangential sliding is stopped.
    assert r.energy_loss[0] < r.energy_loss[1] < r.energy_loss[2]


def test_force_at_90_degrees_to_a_face_is_flagged_at_the_documented_threshold():
    """|cos α| < COS_ALPHA_MIN is FORCE_PARALLEL_TO_FACE (tan² α would explode), just above
    it the energy is finite and follows 1 + tan² α = 1 / cos² α."""
    c = _core.COS_ALPHA_MIN
    alphas = np.array(
        [math.acos(c * 0.5), math.acos(c * 2.0), -math.acos(c * 0.5), -math.acos(c * 2.0), math.pi / 2, -math.pi / 2]
    )
    energy, status = crashmc.crush_energy_status(*PROFILE, 3e4, 1e6, alpha=alphas)
    assert list(status) == [Status.FORCE_PARALLEL_TO_FACE, Status.OK] * 2 + [Status.FORCE_PARALLEL_TO_FACE] * 2
    e0 = crashmc.crush_energy(*PROFILE, 3e4, 1e6)
    assert energy[1] == pytest.approx(e0 / math.cos(alphas[1]) ** 2, rel=1e-9)
    assert np.isnan(energy[[0, 2, 4, 5]]).all()
    # In crash3 the flag comes from vehicle 1's face when theta_e is ±90° off its front.
    c3 = CRASH3_VEHICLES
    r = crashmc.crash3(*PROFILE, *PROFILE, **c3, theta_e=np.array([math.pi / 2, -math.pi / 2, math.pi / 2 - 0.01]), e=0.0)
    assert list(r.status[:2]) == [Status.FORCE_PARALLEL_TO_FACE] * 2
    # 0.57° inside parallel: computed, and flagged as beyond CRASH3's 45° (§6)
    assert r.status[2] == Status.STEEP_FORCE_ANGLE and np.isfinite(r.delta_v1[2])


def test_headings_near_parallel_flag_speeds_at_the_documented_threshold():
    """|sin theta| < SIN_THETA_MIN: SINGULAR_HEADING (v1, v2 NaN, ΔV kept); just above it the
    speeds are finite (large: they scale as 1 / sin theta)."""
    s = _core.SIN_THETA_MIN
    thetas = np.array([0.5 * s, 2 * s, math.pi - 0.5 * s, math.pi - 2 * s, -0.5 * s, -2 * s])
    r = crashmc.energy(**dict(EN, theta=thetas, e=0.0))
    singular = np.array([True, False] * 3)
    assert np.all((r.status == Status.SINGULAR_HEADING) == singular)
    assert np.isnan(r.v1[singular]).all() and np.isfinite(r.v1[~singular]).all()
    assert np.isfinite(r.delta_v1).all()
    # ΔV does not depend on theta when the contact points coincide with the CGs.
    c = crashmc.energy(**dict(EN, x1=0.0, y1=0.0, x2=0.0, y2=0.0, theta=thetas, e=0.0))
    assert np.ptp(c.delta_v1) == 0.0
    # The momentum method needs no sin theta: parallel headings are ordinary there.
    m = crashmc.momentum(**dict(MOM, theta=np.array([0.0, math.pi, 0.5 * s])))
    assert np.all(m.status == Status.OK)


def test_separation_along_the_force_line_equals_the_pinned_contact():
    """A sideswipe whose separation velocity lies on the force line is the pinned contact with
    e = separation / closing speed; turning it off the line changes the result continuously."""
    e = 0.25
    pinned = crashmc.energy(**EN, e=e)
    sep = np.array([pinned.separation_vx, pinned.separation_vy])  # e·s_before along the force line
    assert np.hypot(*sep) == pytest.approx(e * pinned.closing_speed_before, rel=1e-12)
    side = crashmc.energy(**EN, separation_vx=sep[0], separation_vy=sep[1])
    for k in ("delta_v1", "delta_v2", "closing_speed_before", "v1", "v2", "omega1_after"):
        assert getattr(side, k) == pytest.approx(getattr(pinned, k), rel=1e-12), k
    previous = 0.0
    for delta in (1e-3, 1e-2, 1e-1):
        c, s_ = math.cos(delta), math.sin(delta)
        rot = np.array([c * sep[0] - s_ * sep[1], s_ * sep[0] + c * sep[1]])
        turned = crashmc.energy(**EN, separation_vx=rot[0], separation_vy=rot[1])
        gap = abs(turned.v1 - pinned.v1)
        assert turned.status in (Status.OK, Status.NEGATIVE_SPEED)
        assert previous <= gap < 50 * delta * abs(pinned.v1)  # grows with the angle, no jump
        previous = gap


def test_tiny_and_huge_magnitudes_never_pass_as_results():
    """Finite inputs that overflow f64 become INVALID_INPUT (NaN), never inf or a number."""
    r = crashmc.momentum(**dict(MOM, v1=np.array([20.0, 1e200, 1e300]), k1=np.array([1.2, 1.2, 1e-300])))
    assert r.status[0] == Status.OK
    for i in (1, 2):
        assert r.status[i] in (Status.INVALID_INPUT, Status.OK, Status.NON_PHYSICAL_IMPULSE)
        vals = np.array([getattr(r, f)[i] for f in _core.MOMENTUM_OUTPUTS])
        assert not np.isinf(vals).any()
        if r.status[i] == Status.OK:
            assert np.isfinite(vals).all()
    with pytest.raises(crashmc.InputError, match=r"^v1 too large or too close to 0: a result overflows float64"):
        crashmc.momentum(**dict(MOM, v1=1e300))
