"""Force direction from other evidence (docs/model.md §9), checked on the published cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crashmc
from crashmc import units as u

from conftest import geometry_si, load_cases

CASES = {c["id"]: c for c in load_cases()}


def published(case_id):
    c = CASES[case_id]
    return geometry_si(c["inputs"]), c["inputs"]


def test_sweep_covers_the_circle_and_equals_the_energy_method():
    geo, i = published("table-4-3/4-4")
    grid, r = crashmc.sweep_theta_e(**geo, energy=i["energy_lbfft"] * u.LBF_FT, e=0.0, points=73)
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(2 * math.pi) and r.delta_v1.shape == (73,)
    one = crashmc.energy(**geo, energy=i["energy_lbfft"] * u.LBF_FT, theta_e=grid[5], e=0.0)
    assert r.delta_v1[5] == one.delta_v1 and r.v2[5] == one.v2


def test_directions_do_not_depend_on_energy():
    geo, _ = published("table-4-3/4-4")
    _, a = crashmc.sweep_theta_e(**geo, energy=1.0, e=0.0, points=37)
    _, b = crashmc.sweep_theta_e(**geo, energy=2.5e5, e=0.0, points=37)
    ok = np.isfinite(a.v1x_after)
    np.testing.assert_allclose(
        crashmc.heading(a.v1x_after, a.v1y_after)[ok], crashmc.heading(b.v1x_after, b.v1y_after)[ok], atol=1e-12
    )
    np.testing.assert_allclose(
        crashmc.heading(a.closing_vx, a.closing_vy), crashmc.heading(b.closing_vx, b.closing_vy), atol=1e-12
    )


@pytest.mark.parametrize("mom_id, en_id", [("table-4-1/4-2", "table-4-3/4-4"), ("table-5-1/5-2", "table-5-3/5-4")])
def test_speed_ratio_recovers_the_published_force_direction(mom_id, en_id):
    geo, i = published(en_id)
    mi = CASES[mom_id]["inputs"]
    roots = crashmc.pdof_from_speed_ratio(
        **geo, speed_ratio=mi["v2_mph"] / mi["v1_mph"], e=i["e"], energy=i["energy_lbfft"] * u.LBF_FT
    )
    got = roots.theta_e / u.DEG
    assert np.any(np.abs(got - i["theta_E_deg"]) < 0.02), got
    k = int(np.argmin(np.abs(got - i["theta_E_deg"])))
    assert roots.result.v1[k] / u.MPH == pytest.approx(mi["v1_mph"], rel=2e-3)
    assert roots.result.v2[k] / u.MPH == pytest.approx(mi["v2_mph"], rel=2e-3)


def test_speed_ratio_closed_form_equals_root_finding_at_tiny_restitution():
    geo, _ = published("table-4-3/4-4")
    exact = crashmc.pdof_from_speed_ratio(**geo, speed_ratio=2.0, e=0.0).theta_e
    near = crashmc.pdof_from_speed_ratio(**geo, speed_ratio=2.0, e=1e-9).theta_e
    assert np.min(np.abs(near - exact[0])) < 1e-6


@pytest.mark.parametrize("evidence", ["heading_after1", "heading_after2", "closing_heading"])
def test_evidence_recovers_the_force_direction_among_its_roots(evidence):
    geo, i = published("table-4-3/4-4")
    theta_e = 7.067 * u.DEG
    truth = crashmc.energy(**geo, energy=i["energy_lbfft"] * u.LBF_FT, theta_e=theta_e, e=0.0)
    observed = {
        "heading_after1": crashmc.heading(truth.v1x_after, truth.v1y_after),
        "heading_after2": crashmc.heading(truth.v2x_after, truth.v2y_after),
        "closing_heading": crashmc.heading(truth.closing_vx, truth.closing_vy),
    }[evidence]
    roots = crashmc.pdof_from_evidence(**geo, e=0.0, **{evidence: float(observed)})
    assert len(roots) >= 1 and np.all(roots.result.closing_speed_before > 0)
    assert np.min(np.abs(roots.theta_e - theta_e)) < 1e-9
    # every reported root really satisfies the evidence
    r = roots.result
    h = {
        "heading_after1": crashmc.heading(r.v1x_after, r.v1y_after),
        "heading_after2": crashmc.heading(r.v2x_after, r.v2y_after),
        "closing_heading": crashmc.heading(r.closing_vx, r.closing_vy),
    }[evidence]
    np.testing.assert_allclose(np.angle(np.exp(1j * (h - observed))), 0, atol=1e-8)


def test_separation_heading_with_restitution():
    geo, _ = published("table-5-3/5-4")
    roots = crashmc.pdof_from_evidence(**geo, e=0.15, separation_heading=crashmc.heading(math.sin(-1.0), -math.cos(-1.0)))
    assert np.min(np.abs(roots.theta_e + 1.0)) < 1e-9  # u_after = e s f points along f


def test_evidence_argument_rules():
    geo, _ = published("table-4-3/4-4")
    with pytest.raises(crashmc.InputError, match="exactly one"):
        crashmc.pdof_from_evidence(**geo)
    with pytest.raises(crashmc.InputError, match="exactly one"):
        crashmc.pdof_from_evidence(**geo, heading_after1=0.1, closing_heading=0.2)
    with pytest.raises(crashmc.InputError, match="needs e > 0"):
        crashmc.pdof_from_evidence(**geo, e=0.0, separation_heading=0.3)
    with pytest.raises(crashmc.InputError, match="speed_ratio"):
        crashmc.pdof_from_speed_ratio(**geo, speed_ratio=-1.0)
    with pytest.raises(crashmc.InputError, match="m1"):
        crashmc.pdof_from_evidence(**dict(geo, m1=np.ones(2)), closing_heading=0.1)
    # no default restitution of the pinned contact, nor a default energy for the sweep
    with pytest.raises(TypeError, match="needs e"):
        crashmc.pdof_from_evidence(**geo, closing_heading=0.1)
    with pytest.raises(TypeError, match="needs e"):
        crashmc.pdof_from_speed_ratio(**geo, speed_ratio=2.0, energy=1e5)
    with pytest.raises(TypeError, match="needs e"):
        crashmc.sweep_theta_e(**geo, energy=1e5, points=5)
    with pytest.raises(TypeError, match="energy"):
        crashmc.sweep_theta_e(**geo, e=0.0, points=5)  # type: ignore[call-arg]
