"""Bad input and flagged cases (docs/model.md §10): every status path, every scalar error."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crashmc
from crashmc import Status, _core
from crashmc.status import UNDEFINED_OUTPUTS

from conftest import CRASH3_KW as C3
from conftest import PROFILE

MOM = dict(
    m1=1500.0, m2=1200.0, k1=1.3, k2=1.2, x1=0.4, y1=2.0, x2=-0.3, y2=2.1, theta=1.4, v1=12.0, v2=15.0, theta_n=-1.0, e=0.1
)
GEO = {k: MOM[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
EN = dict(GEO, energy=8e4, theta_e=-0.6, e=0.1)  # force from the front-right: both speeds > 0

BAD_FLOATS = [math.nan, math.inf, -math.inf]


def test_status_enum_matches_core():
    assert [s.name.lower() for s in Status] == list(_core.STATUS_NAMES)


# --- scalar calls raise InputError naming the argument and the rule ---------------------------

# m2 = +inf is a rigid barrier (§2): valid where it stands still, so not among the bad values
MOMENTUM_RULES = (
    [(a, v) for a in ("m1", "m2", "k1", "k2") for v in (0.0, -1.0, *BAD_FLOATS) if not (a == "m2" and v == math.inf)]
    + [(a, v) for a in ("x1", "y1", "x2", "y2", "theta", "v1", "v2", "theta_n") for v in BAD_FLOATS]
    + [("e", -0.1), ("e", 1.5), ("e", math.nan), ("omega1", math.inf), ("omega2", math.nan)]
)


@pytest.mark.parametrize("arg, value", MOMENTUM_RULES)
def test_momentum_scalar_errors_name_the_argument(arg, value):
    with pytest.raises(crashmc.InputError) as exc:
        crashmc.momentum(**dict(MOM, **{arg: value}))
    assert exc.value.arg == arg
    assert str(exc.value).startswith(f"{arg} must")
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize(
    "form, value, rule",
    [
        ("mu_frac", 1.5, "[0, 1]"),
        ("mu_frac", -0.1, "[0, 1]"),
        ("mu_frac", math.nan, "finite"),
        ("mu", math.inf, "finite"),
        ("mu_max", -0.2, ">= 0"),
        ("mu_max", math.nan, ">= 0"),
    ],
)
def test_momentum_ratio_errors(form, value, rule):
    with pytest.raises(crashmc.InputError, match=rf"^{form} must.*{rule}".replace("[", r"\[").replace("]", r"\]")):
        crashmc.momentum(**MOM, **{form: value})


ENERGY_RULES = [
    ("energy", -1.0),
    ("energy", math.nan),
    ("theta_e", math.inf),
    ("e", 1.0),
    ("e", -0.01),
    ("m2", 0.0),
    ("k1", -2.0),
    ("omega1", math.nan),
]


@pytest.mark.parametrize("arg, value", ENERGY_RULES)
def test_energy_scalar_errors_name_the_argument(arg, value):
    with pytest.raises(crashmc.InputError) as exc:
        crashmc.energy(**dict(EN, **{arg: value}))
    assert exc.value.arg == arg


def test_energy_e_equal_one_explains_why():
    with pytest.raises(crashmc.InputError, match=r"e must be in \[0, 1\) \(e = 1 leaves no energy"):
        crashmc.energy(**dict(EN, e=1.0))


def test_sideswipe_argument_rules():
    with pytest.raises(crashmc.InputError, match="separation_vy"):
        crashmc.energy(**dict(EN, e=0.0), separation_vx=1.0)
    with pytest.raises(crashmc.InputError, match="^e must be 0"):
        crashmc.energy(**EN, separation_vx=1.0, separation_vy=0.0)
    with pytest.raises(crashmc.InputError, match="^separation_vx must be finite"):
        crashmc.energy(**dict(EN, e=0.0), separation_vx=math.nan, separation_vy=0.0)


@pytest.mark.parametrize(
    "kwargs, arg",
    [
        (dict(depths=[0.1, -0.2, 0.1]), "depths"),
        (dict(depths=[0.1, math.nan, 0.1]), "depths"),
        (dict(positions=[0.0, 0.5, 0.5]), "positions"),
        (dict(positions=[0.0, math.inf, 2.0]), "positions"),
        (dict(B=0.0), "B"),
        (dict(B=-5.0), "B"),
        (dict(A=math.nan), "A"),
        (dict(alpha=math.inf), "alpha"),
        (dict(depths=[0.1], positions=[0.0]), "depths"),
    ],
)
def test_crush_energy_errors(kwargs, arg):
    args = dict(depths=[0.1, 0.2, 0.1], positions=[0.0, 0.5, 1.0], A=3e4, B=1e6, alpha=0.0)
    args.update(kwargs)
    with pytest.raises(crashmc.InputError) as exc:
        crashmc.crush_energy(args["depths"], args["positions"], args["A"], args["B"], alpha=args["alpha"])
    assert exc.value.arg == arg


def test_profile_shape_errors():
    with pytest.raises(crashmc.InputError, match="has 3 points per profile but positions has 2"):
        crashmc.crush_centroid([0.1, 0.2, 0.3], [0.0, 1.0])
    with pytest.raises(crashmc.InputError, match="^depths must be an array of profile points"):
        crashmc.crush_centroid(0.3, [0.0, 1.0])
    with pytest.raises(crashmc.InputError, match="^face must be one of"):
        crashmc.contact_point(*PROFILE, face="roof", width=1.8, a=2, b=2)


@pytest.mark.parametrize(
    "arg, value", [("width1", 0.0), ("a2", -1.0), ("B1", 0.0), ("A2", math.nan), ("m1", -5.0), ("theta_e", math.nan), ("e", 1.0)]
)
def test_crash3_scalar_errors(arg, value):
    with pytest.raises(crashmc.InputError) as exc:
        crashmc.crash3(*PROFILE, *PROFILE, **dict(C3, **{arg: value}))
    assert exc.value.arg == arg


def test_crash3_profile_error_names_the_vehicle():
    with pytest.raises(crashmc.InputError) as exc:
        crashmc.crash3(PROFILE[0], PROFILE[1], [0.1, -0.1, 0.2], [0.0, 0.5, 1.0], **C3)
    assert exc.value.arg == "depths2"


@pytest.mark.parametrize(
    "fn, kwargs, arg",
    [
        (crashmc.stiffness_from_barrier, dict(mass=-1, b0=3, b1=40, width=1.6), "mass"),
        (crashmc.stiffness_from_barrier, dict(mass=1500, b0=-3, b1=40, width=1.6), "b0"),
        (crashmc.stiffness_from_barrier, dict(mass=1500, b0=3, b1=0, width=1.6), "b1"),
        (crashmc.stiffness_from_barrier, dict(mass=1500, b0=3, b1=40, width=math.inf), "width"),
        (crashmc.stiffness_from_energy_line, dict(d0=math.nan, d1=1), "d0"),
        (crashmc.stiffness_from_energy_line, dict(d0=1, d1=-1), "d1"),
        (crashmc.nondimensional, dict(m2_over_m1=0, hbar1=0, hbar2=0, e=0), "m2_over_m1"),
        (crashmc.nondimensional, dict(m2_over_m1=1, hbar1=-1, hbar2=0, e=0), "hbar1"),
        (crashmc.nondimensional, dict(m2_over_m1=1, hbar1=0, hbar2=0, e=2), "e"),
    ],
)
def test_other_scalar_errors(fn, kwargs, arg):
    with pytest.raises(crashmc.InputError) as exc:
        fn(**kwargs)
    assert exc.value.arg == arg


@pytest.mark.parametrize("value", ["1500", None, 1 + 2j, np.array([1 + 1j]), np.array(["a"]), [1.0, None], True])
def test_wrong_types_raise_type_error_naming_the_argument(value):
    with pytest.raises(TypeError, match="^m1 must be a real number"):
        crashmc.momentum(**dict(MOM, m1=value))


def test_non_broadcasting_shapes_name_the_arguments():
    with pytest.raises(crashmc.InputError, match=r"m1\(3,\).*v1\(4,\)"):
        crashmc.momentum(**dict(MOM, m1=np.ones(3) * 1500, v1=np.ones(4)))


# --- batch calls: a status per sample, NaN where invalid, never an exception ------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-300, 1e300])
def test_batch_never_raises_for_one_bad_sample(bad):
    m1 = np.array([1500.0, bad, 1500.0])
    r = crashmc.momentum(**dict(MOM, m1=m1))
    assert r.status[0] == Status.OK and r.status[2] == Status.OK
    if bad in (1e-300, 1e300):
        # Valid masses: solved (m1 = 1e300), or, where the 2x2 collision matrix overflows f64
        # (m1 = 1e-300), INVALID_INPUT by the §10 overflow guard: never a number from overflow.
        values = np.array([getattr(r, f)[1] for f in _core.MOMENTUM_OUTPUTS])
        assert r.status[1] == (Status.OK if bad == 1e300 else Status.INVALID_INPUT)
        assert np.isfinite(values).all() if bad == 1e300 else np.isnan(values).all()
    else:
        assert r.status[1] == Status.INVALID_INPUT
        assert all(np.isnan(getattr(r, f)[1]) for f in _core.MOMENTUM_OUTPUTS)


def _assert_nan(result, fields, mask):
    for f in fields:
        assert np.isnan(np.asarray(getattr(result, f))[mask]).all(), f


def _assert_finite(result, fields, mask):
    for f in set(fields) - set(UNDEFINED_OUTPUTS):
        assert np.isfinite(np.asarray(getattr(result, f))[mask]).all(), f


def test_status_separating_contact():
    r = crashmc.momentum(**dict(MOM, theta_n=MOM["theta_n"] + np.pi))  # n flipped: the points separate along n
    assert r.status == Status.SEPARATING_CONTACT
    _assert_nan(r, [f for f in _core.MOMENTUM_OUTPUTS if f not in ("closing_vx", "closing_vy")], ...)
    _assert_finite(r, ["closing_vx", "closing_vy"], ...)


def test_status_non_physical_impulse():
    rng = np.random.default_rng(1)
    from conftest import random_momentum_inputs

    r = crashmc.momentum(**random_momentum_inputs(rng, 50_000))
    bad = r.status == Status.NON_PHYSICAL_IMPULSE
    assert bad.any()
    _assert_nan(r, ["delta_v1", "delta_v2", "energy_loss", "v2y_after", "omega1_after", "pdof_x", "impulse_n"], bad)


def test_status_singular_heading_keeps_delta_v():
    r = crashmc.energy(**dict(EN, theta=np.array([0.0, np.pi, 1e-12, 0.5])))
    assert list(r.status[:3]) == [Status.SINGULAR_HEADING] * 3 and r.status[3] == Status.OK
    sing = r.status == Status.SINGULAR_HEADING
    _assert_nan(r, ["v1", "v2", "v1x_after", "v1y_after", "v2x_after", "v2y_after"], sing)
    _assert_finite(
        r,
        [
            "delta_v1",
            "delta_v2",
            "omega1_after",
            "omega2_after",
            "closing_speed_before",
            "closing_vx",
            "closing_vy",
            "m_eff",
            "gamma1",
        ],
        sing,
    )


def test_status_negative_speed_keeps_values():
    # A force from behind vehicle 1 with vehicle 2 ahead and slower: vehicle 1 must have moved backwards.
    r = crashmc.energy(**dict(EN, theta_e=np.linspace(-np.pi, np.pi, 73)))
    neg = r.status == Status.NEGATIVE_SPEED
    assert neg.any() and (r.status == Status.OK).any()
    assert np.all(np.minimum(r.v1, r.v2)[neg] < 0)
    _assert_finite(r, _core.ENERGY_OUTPUTS, neg)


def test_status_zero_crush_area():
    c = crashmc.crush_centroid([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]], [0.0, 0.5, 1.0])
    assert list(c.status) == [Status.ZERO_CRUSH_AREA, Status.OK]
    assert np.isnan(c.w[0]) and c.area[0] == 0.0
    r = crashmc.crash3([0.0] * 6, PROFILE[1], *PROFILE, **C3)
    assert r.status == Status.ZERO_CRUSH_AREA
    _assert_nan(r, ["x1", "y1", "delta_v1", "v1"], ...)
    _assert_finite(r, ["energy1", "energy2", "x2", "y2"], ...)  # G·width still dissipates energy


def test_status_force_parallel_to_face():
    e = crashmc.crush_energy(*PROFILE, 3e4, 1e6, alpha=np.array([0.2, np.pi / 2, -np.pi / 2]))
    assert np.isfinite(e[0]) and np.isnan(e[1:]).all()
    _, st = crashmc.crush_energy_status(*PROFILE, 3e4, 1e6, alpha=np.pi / 2)
    assert st == Status.FORCE_PARALLEL_TO_FACE
    r = crashmc.crash3(*PROFILE, *PROFILE, **dict(C3, theta_e=np.pi / 2))
    assert r.status == Status.FORCE_PARALLEL_TO_FACE
    assert np.isnan(r.energy1) and np.isfinite(r.energy2) and np.isnan(r.delta_v1)


def test_invalid_samples_in_every_batch_function_are_nan():
    nan2 = np.array([np.nan, 1.0])
    checks = [
        crashmc.energy(**dict(EN, energy=nan2 * 8e4)),
        crashmc.crash3(*PROFILE, *PROFILE, **dict(C3, B1=nan2 * 1e6)),
        crashmc.nondimensional(nan2, 0.2, 0.3, 0.1),
        crashmc.crush_centroid(np.array([[0.1, np.nan], [0.1, 0.2]]), [0.0, 1.0]),
        crashmc.contact_point(*PROFILE, face="front", width=nan2, a=2, b=2),
        crashmc.stiffness_from_barrier(nan2, 3, 40, 1.6),
        crashmc.stiffness_from_energy_line(nan2, 3),
    ]
    for r in checks:
        assert list(r.status) == [Status.INVALID_INPUT, Status.OK], type(r).__name__
        for f, v in r.to_dict().items():
            if f != "status":
                assert np.isnan(v[0]), (type(r).__name__, f)
