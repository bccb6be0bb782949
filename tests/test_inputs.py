"""Inputs that make no physical sense are refused in the user's terms, implausible ones warn,
and no public function fills in a physical quantity the user left out (crashmc.fields)."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

import crashmc
from crashmc import mc, workflow
from crashmc import units as u
from crashmc.case import loads
from crashmc.cli.commands import _cases_dir
from crashmc.mc.example import example_inputs

from conftest import CRASH3_KW, PROFILE, case_refused, replace_once

CRASH3_CASE = (_cases_dir() / "illustrative_crash3.toml").read_text()
BOTH_CASE = (_cases_dir() / "illustrative_both_methods.toml").read_text()
RECON_CASE = (_cases_dir() / "illustrative_reconstruction.toml").read_text()


# ---- angles need an angle unit ----------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('theta = "-2.40 rad"', 'theta = "-120"', "collision.theta"),
        ('theta_e = "0.40 rad"', 'theta_e = "22 %"', "collision.theta_e"),
        ('theta = "-2.40 rad"', 'theta = "-2.40 rad"\ntheta_n = "25"', "collision.theta_n"),
        (
            '"collision.theta_e" = { dist = "normal", mean = "0.40 rad", sd = "0.087 rad" }',
            '"collision.theta_e" = { dist = "normal", mean = "0.40 rad", sd = "6" }',
            "uncertainty.collision.theta_e",
        ),
        (
            '"vehicle2.omega" = { dist = "uniform", lo = "-0.1 rad/s", hi = "0.1 rad/s" }',
            '"vehicle2.omega" = { dist = "uniform", lo = "-0.1 1/s", hi = "0.1 1/s" }',
            "uncertainty.vehicle2.omega",
        ),
    ],
)
def test_finding1_unitless_angle_strings_are_refused(old, new, field):
    case_refused(replace_once(CRASH3_CASE, old, new), field, "no angle unit")


def test_finding1_unitless_angle_in_evidence_is_refused():
    m = re.search(r'direction = "([^"]+)"', RECON_CASE)
    assert m, "the reconstruction case has a run-out direction"
    number = m.group(1).split()[0]
    case_refused(replace_once(RECON_CASE, m.group(0), f'direction = "{number}"'), "direction", "no angle unit")


def test_finding1_an_angle_is_no_pure_number():
    case_refused(replace_once(CRASH3_CASE, "e = 0.10", 'e = "5 deg"'), "collision.e", "is an angle")


# ---- no hidden physical defaults --------------------------------------------------------------


@pytest.mark.parametrize("missing", ["A2", "B2", "width2", "a2", "b2", "face2", "depths2"])
def test_finding2_crash3_needs_every_vehicle2_field(missing):
    kw = dict(CRASH3_KW, depths2=PROFILE[0], positions2=PROFILE[1])
    del kw[missing]
    with pytest.raises(TypeError, match=missing):
        crashmc.crash3(PROFILE[0], PROFILE[1], **kw)


@pytest.mark.parametrize("fn", ["momentum", "energy", "crash3"])
def test_finding2_restitution_is_required(fn):
    if fn == "momentum":
        call = lambda **kw: crashmc.momentum(1500, 1400, 1.3, 1.3, 0, 1.5, 0, 1.5, -2.4, 15, 10, theta_n=0.3, **kw)  # noqa: E731
    elif fn == "energy":
        call = lambda **kw: crashmc.energy(1500, 1400, 1.3, 1.3, 0, 1.5, 0, 1.5, -2.4, energy=1e5, theta_e=0.3, **kw)  # noqa: E731
    else:
        kw0 = {k: v for k, v in CRASH3_KW.items() if k != "e"}
        call = lambda **kw: crashmc.crash3(*PROFILE, *PROFILE, **kw0, **kw)  # noqa: E731
    with pytest.raises(TypeError, match=r"\be\b"):
        call()
    assert np.isfinite(call(e=0.1).delta_v1)


def test_finding2_monte_carlo_needs_restitution_and_faces():
    inputs = example_inputs()
    for key in ("e", "face1", "face2"):
        broken = {k: v for k, v in inputs.items() if k != key}
        with pytest.raises(crashmc.InputError, match=key):
            mc.run("crash3", broken, n=1000, seed=1)


# ---- a rigid barrier is at rest ---------------------------------------------------------------

BARRIER_CASE = """
[vehicle1]
mass = "1500 kg"
k = "1.3 m"
width = "1.8 m"
a = "1.9 m"
b = "2.6 m"
v = "57.09 km/h"
[vehicle1.crush]
face = "front"
depths = ["0.40 m", "0.45 m", "0.50 m", "0.45 m", "0.40 m", "0.35 m"]
positions = ["0 m", "0.34 m", "0.68 m", "1.02 m", "1.36 m", "1.70 m"]
[vehicle1.stiffness]
A = "50 kN/m"
B = "900 kN/m^2"
[vehicle2]
barrier = true
[collision]
theta = "180 deg"
theta_e = "0 deg"
e = 0.1
"""


def test_finding3_the_barrier_does_not_move():
    case = loads(BARRIER_CASE, "wall.toml")
    out = workflow.solve(case)
    en = out["energy"]
    assert en.v2 == 0.0
    # vehicle 1's speed comes from the crush; the given speed is compared with it
    free = workflow.solve(loads(BARRIER_CASE.replace('v = "57.09 km/h"\n', ""), "wall.toml"))["energy"]
    assert en.v1 == pytest.approx(free.v1, rel=1e-12)
    assert en.speed_consistency == pytest.approx(57.09 * u.KPH - free.v1, rel=1e-12)
    assert abs(en.speed_consistency) > 0.01  # the crush and the given speed disagree: said, not hidden


def test_finding3_a_moving_barrier_is_refused():
    kw = {k: v for k, v in CRASH3_KW.items() if k not in ("m2", "width2", "a2", "b2", "A2", "B2", "face2")}
    with pytest.raises(crashmc.InputError, match="v2"):
        crashmc.crash3(*PROFILE, m2=math.inf, v2=1.0, **kw)
    with pytest.raises(crashmc.InputError, match="v2"):
        crashmc.energy(1500, math.inf, 1.3, 1.0, 0, 1.9, 0, 0, math.pi, energy=1e5, theta_e=0.0, e=0.1, v2=0.3)


def test_finding3_barrier_studies_keep_the_barrier_at_rest():
    case = loads(BARRIER_CASE, "wall.toml")
    result = workflow.run_mc(case, samples=2000, seed=1, keep=200, outputs=["v1", "v2"])
    assert np.all(result.samples["v2"][np.isfinite(result.samples["v2"])] == 0.0)


# ---- an [uncertainty] entry and the case's own value ------------------------------------------


def test_finding4_uncertainty_mean_must_equal_the_case_value():
    text = replace_once(
        CRASH3_CASE,
        '"vehicle1.mass" = { dist = "normal", mean = "1650 kg", sd = "40 kg" }',
        '"vehicle1.mass" = { dist = "normal", mean = "2650 kg", sd = "40 kg" }',
    )
    case_refused(text, "uncertainty.vehicle1.mass.mean", "2650 kg", "1650 kg")


def test_finding4_uncertainty_mean_may_take_the_case_value():
    text = replace_once(
        CRASH3_CASE,
        '"vehicle1.mass" = { dist = "normal", mean = "1650 kg", sd = "40 kg" }',
        '"vehicle1.mass" = { dist = "normal", sd = "40 kg" }',
    )
    assert loads(text).uncertainty["vehicle1.mass"] == mc.Normal(1650.0, 40.0)


def test_finding4_a_range_must_contain_the_case_value():
    text = replace_once(
        CRASH3_CASE,
        '"vehicle2.mass" = { dist = "normal", mean = "1420 kg", sd = "35 kg" }',
        '"vehicle2.mass" = { dist = "uniform", lo = "1500 kg", hi = "1600 kg" }',
    )
    case_refused(text, "uncertainty.vehicle2.mass", "does not contain")


# ---- the plausibility envelope ----------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('k = "1.28 m"', 'k = "125 m"', "vehicle2.k"),
        ('mass = "1650 kg"', 'mass = "1650 g"', "vehicle1.mass"),
        (
            'positions = ["0 m", "0.34 m", "0.68 m", "1.02 m", "1.36 m", "1.70 m"]',
            'positions = ["0 m", "1 m", "2 m", "3 m", "4 m", "5 m"]',
            "vehicle1.crush.positions",
        ),
        (
            'depths = ["0.12 m", "0.30 m", "0.42 m", "0.44 m", "0.33 m", "0.15 m"]',
            'depths = ["3 m", "4 m", "5 m", "5 m", "4 m", "3 m"]',
            "vehicle1.crush.depths",
        ),
        ('b = "2.70 m"', 'b = "2.70 m"\nx = "-10 m"\ny = "0 m"', "vehicle1.x"),
        ('b = "2.70 m"', 'b = "2.70 m"\nv = "1000 m/s"', "vehicle1.v"),
        ("e = 0.10", "e = 0.9", "collision.e"),
        ('theta = "-2.40 rad"', 'theta = "-2400 deg"', "collision.theta"),
        ('b1 = "22 1/s"', 'b1 = "0.22 1/s"', "vehicle1.stiffness"),
        (
            '"vehicle2.omega" = { dist = "uniform", lo = "-0.1 rad/s", hi = "0.1 rad/s" }',
            '"vehicle2.omega" = { dist = "uniform", lo = "-10 rad/s", hi = "10 rad/s" }',
            "uncertainty.vehicle2.omega",
        ),
    ],
)
def test_finding5_implausible_inputs_warn_naming_the_field(old, new, field):
    base = CRASH3_CASE if field.startswith("uncertainty.") else CRASH3_CASE.split("[uncertainty]")[0]
    text = replace_once(base, old, new)
    with pytest.warns(crashmc.PlausibilityWarning) as record:
        case = loads(text, "case.toml")
    messages = [str(w.message) for w in record if issubclass(w.category, crashmc.PlausibilityWarning)]
    assert any(m.startswith("case.toml:") and f" {field} = " in m for m in messages), messages
    assert [str(w) for w in case.warnings] == messages  # the case carries them too
    with warnings.catch_warnings():
        warnings.simplefilter("error", crashmc.PlausibilityWarning)
        with pytest.raises(crashmc.PlausibilityWarning):
            loads(text, "case.toml")


def test_finding5_shipped_cases_are_plausible():
    for path in sorted(_cases_dir().iterdir()):
        if path.name.endswith(".toml"):
            with warnings.catch_warnings():
                warnings.simplefilter("error", crashmc.PlausibilityWarning)
                loads(path.read_text(), path.name)


def test_finding5_scalar_api_arguments_warn_and_arrays_do_not():
    args = dict(m1=1.48, m2=1400, k1=1.3, k2=1.3, x1=0, y1=1.5, x2=0, y2=1.5, theta=-2.4, v1=15, v2=10, theta_n=0.3, e=0.1)
    with pytest.warns(crashmc.PlausibilityWarning, match=r"m1 = 1\.48 kg"):
        r = crashmc.momentum(**args)
    assert [w.field for w in r.warnings] == ["m1"]  # the result carries them
    with warnings.catch_warnings():
        warnings.simplefilter("error", crashmc.PlausibilityWarning)
        crashmc.momentum(**dict(args, m1=np.array([1.48, 1500.0])))


def test_finding5_monte_carlo_inputs_warn_and_the_result_carries_them():
    inputs = dict(example_inputs(), m1=mc.Normal(16.5, 0.4))
    with pytest.warns(crashmc.PlausibilityWarning, match="m1"):
        result = mc.run("crash3", inputs, n=2000, seed=1)
    assert any(w.field == "m1" for w in result.plausibility_warnings)


# ---- a distribution's support and the input's valid range -------------------------------------


def test_finding6_a_distribution_leaving_the_valid_range_is_refused():
    text = replace_once(
        CRASH3_CASE,
        '"collision.e" = { dist = "truncnormal", mean = 0.10, sd = 0.05, lo = 0.0, hi = 0.3 }',
        '"collision.e" = { dist = "normal", mean = 0.10, sd = 0.5 }',
    )
    case_refused(text, "uncertainty.collision.e", "truncnormal", "outside the valid range")
    with pytest.raises(crashmc.InputError, match=r"^e has 0\.4"):
        mc.run("crash3", dict(example_inputs(), e=mc.Normal(0.1, 0.5)), n=1000, seed=1)


def test_finding6_a_truncated_distribution_inside_the_range_is_accepted():
    inputs = dict(example_inputs(), e=mc.TruncatedNormal(0.1, 0.5, 0.0, 1.0))
    assert mc.run("crash3", inputs, n=1000, seed=1).n == 1000


# ---- errors in the user's terms ---------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, field, shown",
    [
        ('b1 = "22 1/s"', 'b1 = "-22 1/s"', "vehicle1.stiffness.b1", "-22 1/s"),
        ('mass = "1420 kg"', 'mass = "-1420 kg"', "vehicle2.mass", "-1420 kg"),
        ('"0.44 m", "0.33 m"', '"-0.44 m", "0.33 m"', "vehicle1.crush.depths", "-0.44 m"),
        ("e = 0.10", "e = 1.5", "collision.e", "[0, 1]"),
        ("e = 0.10", "e = 1.0", "collision.e", "below 1 for the energy method"),
        (
            '"vehicle2.omega" = { dist = "uniform", lo = "-0.1 rad/s", hi = "0.1 rad/s" }',
            '"vehicle2.omega" = { dist = "uniform", lo = "25 deg/s", hi = "20 deg/s" }',
            "uncertainty.vehicle2.omega",
            "'25 deg/s' must be below hi = '20 deg/s'",
        ),
    ],
)
def test_finding10_refusals_in_the_users_terms(old, new, field, shown):
    case_refused(replace_once(CRASH3_CASE, old, new), field, shown)


def test_finding10_stiffness_b_in_us_units():
    text = replace_once(
        replace_once(
            CRASH3_CASE,
            'b0 = "2.2 m/s"\nb1 = "22 1/s"\ntest_mass = "1500 kg"\ntest_width = "1.7 m"',
            'A = "300 lbf/in"\nB = "-110 lbf/in^2"',
        ),
        '"vehicle1.stiffness" = { b0 = { dist = "normal", mean = "2.2 m/s", sd = "0.3 m/s" }, b1 = { dist = "normal", mean = "22 1/s", sd = "2.5 1/s" }, rho = -0.3 }\n',
        "",
    )
    case_refused(text, "vehicle1.stiffness.B", "-110 lbf/in^2", "> 0 lbf/in^2")


def test_finding10_a_typo_in_an_evidence_name_suggests_the_output():
    m = re.search(r'^"?delta_v1"?\s*=', RECON_CASE, re.M)
    assert m, "the reconstruction case observes delta_v1"
    case_refused(replace_once(RECON_CASE, m.group(0), '"deltav1" ='), "evidence.deltav1", "did you mean delta_v1")


def test_finding10_a_typo_in_a_field_name_suggests_the_field():
    case_refused(replace_once(CRASH3_CASE, 'k = "1.35 m"', 'kk = "1.35 m"'), "vehicle1.kk", "did you mean k")


def test_quantities_with_units_enter_the_api_in_si():
    pint = pytest.importorskip("pint")
    q = pint.UnitRegistry().Quantity
    args = dict(m1=1500, m2=1400, k1=1.3, k2=1.3, x1=0, y1=1.5, x2=0, y2=1.5, theta=-2.4, v1=15, v2=10, theta_n=0.3, e=0.1)
    base = crashmc.momentum(**args)
    same = crashmc.momentum(**dict(args, m1=q(1500 / u.LB, "lb"), theta=q(math.degrees(-2.4), "deg"), v1=q(54, "km/h")))
    assert same.delta_v1 == pytest.approx(base.delta_v1, rel=1e-12)
    for name, wrong in (("m1", q(3, "m")), ("theta", q(3, "")), ("v1", q(15, "kg")), ("e", q(5, "deg"))):
        with pytest.raises(crashmc.InputError, match=f"^{name} must be"):
            crashmc.momentum(**dict(args, **{name: wrong}))


def test_finding6_invalid_input_counts_name_the_inputs_responsible(tmp_path, capsys):
    from crashmc import cli

    text = replace_once(
        CRASH3_CASE,
        '"collision.e" = { dist = "truncnormal", mean = 0.10, sd = 0.05, lo = 0.0, hi = 0.3 }',
        '"collision.e" = { dist = "normal", mean = 0.10, sd = 0.032 }',  # 0.09 % below 0: accepted
    )
    path = tmp_path / "case.toml"
    path.write_text(text)
    assert cli.main(["mc", str(path), "--samples", "100000", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"invalid_input [1-9][\d,]*", out), out
    assert "invalid_input: a sampled input left its valid range" in out and "e (0.0889 % of its draws)" in out
    result = mc.run("crash3", dict(example_inputs(), e=mc.Normal(0.1, 0.032)), n=100_000, seed=1)
    n_bad = result.status_counts["invalid_input"]
    assert list(result.invalid_inputs) == ["e"]
    # the count is what the distribution's share predicts (binomial, 5 sd)
    p = result.invalid_inputs["e"]
    assert abs(n_bad - p * result.n) < 5 * math.sqrt(p * result.n)


def test_finding13_both_speeds_without_theta_n_are_refused_by_solve_and_mc(tmp_path, capsys):
    from crashmc import cli

    text = (_cases_dir() / "published_4_3.toml").read_text().replace('y = "60 in"\n', 'y = "60 in"\nv = "20 mph"\n')
    path = tmp_path / "both.toml"
    path.write_text(text)
    for command in (["solve"], ["mc", "--samples", "1000"]):
        assert cli.main([command[0], str(path), *command[1:]]) == 2
        err = capsys.readouterr().err
        assert "both pre-impact speeds are given but no collision.theta_n" in err, err
