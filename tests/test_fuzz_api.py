"""Fuzzing the public API: every call over the full float range, odd dtypes and
layouts either raises InputError/TypeError naming an argument, or returns a status per sample
with NaN where the status says invalid, and a batch agrees sample by sample with scalar calls.

Each sample's values mix the extremes (NaN, ±inf, ±0, ±1e-300, ±1e300, subnormals, the
largest double), arbitrary floats, and plausible values, so that OK samples occur too.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import crashmc
from crashmc import InputError, Status
from crashmc.status import UNDEFINED_OUTPUTS, VALID_STATUSES

from conftest import CRASH3_KW, PROFILE

EXTREMES = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324, -1.0, 1.7976931348623157e308]

# Per function: the array arguments with a plausible value each (SI).
MOMENTUM = dict(
    m1=1500.0,
    m2=1200.0,
    k1=1.2,
    k2=1.1,
    x1=2.0,
    y1=0.3,
    x2=-2.2,
    y2=0.1,
    theta=1.3,
    v1=20.0,
    v2=12.0,
    omega1=0.1,
    omega2=-0.2,
    theta_n=0.2,
    e=0.2,
)
ENERGY = dict(
    m1=1500.0,
    m2=1200.0,
    k1=1.2,
    k2=1.1,
    x1=2.0,
    y1=0.3,
    x2=-2.2,
    y2=0.1,
    theta=1.3,
    energy=8.0e4,
    theta_e=0.3,
    e=0.2,
    omega1=0.0,
    omega2=0.0,
)
NONDIM = dict(m2_over_m1=0.8, hbar1=0.5, hbar2=1.2, e=0.3, sigma1=-0.2)
CRUSH = dict(A=5e4, B=1e6, alpha=0.2)
CONTACT = dict(width=1.8, a=1.9, b=2.6)
BARRIER = dict(mass=1500.0, b0=2.2, b1=30.0, width=1.7)
ENERGY_LINE = dict(d0=220.0, d1=1000.0)
# the array arguments only: the faces (required) are drawn apart, as strings
CRASH3 = {k: v for k, v in dict(CRASH3_KW, omega1=0.0, omega2=0.0).items() if k not in ("face1", "face2")}
DEPTHS, POSITIONS = (list(p) for p in PROFILE)

N = 4  # samples per fuzzed batch


def value(typical: float):
    """One sample's value: an extreme, any float, or a plausible value nearby."""
    return st.one_of(
        st.sampled_from(EXTREMES),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(0.5, 1.5).map(lambda f: typical * f),
        st.just(typical),
        st.just(typical),
        st.just(typical),
    )


def column(typical: float):
    """A scalar (broadcast) or N values, as float64, float32, float16 or int arrays, and in
    contiguous, strided or read-only layout."""
    batch = st.lists(value(typical), min_size=N, max_size=N).map(np.array)
    return st.one_of(st.just(typical), batch, batch.map(_layout), batch.map(_readonly), batch.map(_as_f32), batch.map(_as_int))


def _layout(a: np.ndarray) -> np.ndarray:
    """The same values, non-contiguous (every other element of a longer array)."""
    out = np.empty(2 * a.size)
    out[::2] = a
    return out[::2]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a.flags.writeable = False
    return a


def _as_f32(a: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):  # 1e300 becomes inf in float32: part of the fuzz
        return a.astype(np.float32)


def _as_int(a: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(a) & (np.abs(a) < 2**62), a, 7).astype(np.int64)


def columns(spec: dict):
    return st.fixed_dictionaries({k: column(v) for k, v in spec.items()})


def as_f64(v):
    return np.asarray(v).astype(np.float64)


PROFILES = {"depths", "positions", "depths1", "positions1", "depths2", "positions2"}


def sample(args: dict, i: int) -> dict:
    """Sample i of a fuzzed batch: Python floats (the float64 value the batch saw), and the
    sample's own row of a per-sample profile block."""

    def one(k, v):
        if k in PROFILES:
            return v[i].tolist() if np.ndim(v) == 2 else list(v)
        return float(as_f64(v).reshape(-1)[i]) if np.ndim(v) else float(v)

    return {k: one(k, v) for k, v in args.items()}


def check(fn, args: dict, fixed: dict, names: set[str], outputs: list[str]):
    """The fuzz contract for one batch call and its N scalar twins."""
    try:
        batch = fn(**args, **fixed)
    except InputError as err:
        # Only whole-call rules (or a one-sample call's own rule) may raise, naming the argument.
        _assert_names(err, names)
        return
    status = np.asarray(batch.status)
    assert status.dtype == np.uint8 and status.shape == (N,) or status.shape == ()
    cols = {f: np.broadcast_to(np.asarray(getattr(batch, f), dtype=float), (N,)) for f in outputs}
    status = np.broadcast_to(status, (N,))
    for i in range(N):
        s = Status(int(status[i]))
        row = {f: c[i] for f, c in cols.items()}
        if s is Status.INVALID_INPUT:
            assert all(math.isnan(v) for v in row.values()), (s, row)
        if s in VALID_STATUSES:
            # A valid status must never carry an overflowed or undefined number (but the
            # outputs defined only with a known speed).
            assert all(math.isfinite(v) for f, v in row.items() if f not in UNDEFINED_OUTPUTS), (s, row)
        try:
            one = fn(**sample(args, i), **fixed)
        except InputError as err:
            assert s is Status.INVALID_INPUT, (s, err)
            _assert_names(err, names)
            continue
        assert s is not Status.INVALID_INPUT
        assert int(one.status) == s
        for f in outputs:
            a, b = getattr(one, f), row[f]
            assert (math.isnan(a) and math.isnan(b)) or a == b, (f, a, b)


def _assert_names(err: InputError, names: set[str]) -> None:
    """The message starts with the rule-breaking argument, or (overflow) the extreme ones."""
    assert err.arg == "inputs" or set(err.arg.split(", ")) <= names, err
    assert str(err).startswith(err.arg), err


# CRASHMC_FUZZ_EXAMPLES raises the count for a long local hunt (see docs/guarantees.md).
FUZZ = settings(
    max_examples=int(os.environ.get("CRASHMC_FUZZ_EXAMPLES", "150")), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@FUZZ
@given(args=columns(MOMENTUM), form=st.sampled_from(["mu_frac", "mu", "mu_max"]), ratio=column(0.6))
def test_fuzz_momentum(args, form, ratio):
    check(crashmc.momentum, {**args, form: ratio}, {}, set(MOMENTUM) | {form}, list(crashmc._core.MOMENTUM_OUTPUTS))


@FUZZ
@given(args=columns(ENERGY), sideswipe=st.booleans(), svx=column(-2.0), svy=column(0.5))
def test_fuzz_energy(args, sideswipe, svx, svy):
    if sideswipe:
        args = {**args, "e": 0.0, "separation_vx": svx, "separation_vy": svy}
    check(crashmc.energy, args, {}, set(ENERGY) | {"separation_vx", "separation_vy"}, list(crashmc._core.ENERGY_OUTPUTS))


@FUZZ
@given(args=columns(NONDIM))
def test_fuzz_nondimensional(args):
    check(crashmc.nondimensional, args, {}, set(NONDIM), list(crashmc._core.NONDIM_OUTPUTS))


def profile(typical: list[float]):
    """One profile for the whole batch, or one per sample, with fuzzed points."""
    one = st.tuples(*[value(t) for t in typical]).map(np.array)
    return st.one_of(st.just(np.array(typical)), one, st.lists(one, min_size=N, max_size=N).map(np.array))


@FUZZ
@given(depths=profile(DEPTHS), positions=profile(POSITIONS), args=columns(CRUSH))
def test_fuzz_crush_energy(depths, positions, args):
    def fn(**kw):
        d, p = kw.pop("depths"), kw.pop("positions")
        return crashmc.crush_energy_status(d, p, **kw)

    class Wrapped:
        def __init__(self, r):
            self.energy, self.status = r

    check(
        lambda **kw: Wrapped(fn(**kw)),
        _with_profiles(args, depths, positions),
        {},
        set(CRUSH) | {"depths", "positions"},
        ["energy"],
    )


@FUZZ
@given(depths=profile(DEPTHS), positions=profile(POSITIONS), args=columns(CONTACT), face=st.sampled_from(sorted(crashmc.FACES)))
def test_fuzz_contact_point_and_centroid(depths, positions, args, face):
    kw = _with_profiles(args, depths, positions)
    check(crashmc.contact_point, kw, {"face": face}, set(CONTACT) | {"depths", "positions"}, ["x", "y"])
    check(crashmc.crush_centroid, _with_profiles({}, depths, positions), {}, {"depths", "positions"}, ["w", "c", "area"])


@FUZZ
@given(barrier=columns(BARRIER), line=columns(ENERGY_LINE))
def test_fuzz_stiffness(barrier, line):
    check(crashmc.stiffness_from_barrier, barrier, {}, set(BARRIER), ["A", "B", "G"])
    check(crashmc.stiffness_from_energy_line, line, {}, set(ENERGY_LINE), ["A", "B", "G"])


@FUZZ
@given(
    args=columns(CRASH3),
    d1=profile(DEPTHS),
    d2=profile(DEPTHS[::-1]),
    faces=st.tuples(st.sampled_from(sorted(crashmc.FACES)), st.sampled_from(sorted(crashmc.FACES))),
)
def test_fuzz_crash3(args, d1, d2, faces):
    p = np.array(POSITIONS)
    kw = {**args, "depths1": d1, "positions1": p, "depths2": d2, "positions2": p}
    check(
        _crash3,
        kw,
        {"face1": faces[0], "face2": faces[1]},
        set(CRASH3) | {"depths1", "depths2", "positions2", "face2"},
        list(crashmc._core.CRASH3_OUTPUTS),
    )


def _crash3(**kw):
    """crash3 as the fuzz calls it: vehicle 2's fields are given to every call, since a batch
    whose lanes mix barriers and vehicles needs them (a barrier leaves them unused but checked)."""
    return crashmc.crash3(**kw)


def _with_profiles(args, depths, positions):
    return {**args, "depths": depths, "positions": positions}


# -- whole-call argument errors: each raises, naming the argument ------------------------------

BASE = dict(MOMENTUM)


@pytest.mark.parametrize(
    "bad, exc, pattern",
    [
        (10**400, InputError, r"m1 .*float64 range"),
        ([1.0, 10**400], InputError, r"m1 .*float64 range"),
        ([[1.0, 2.0], [3.0]], TypeError, r"m1 .*ragged|m1 .*shape"),
        ("1500", TypeError, r"m1 must be a real number"),
        (None, TypeError, r"m1 must be a real number"),
        (True, TypeError, r"m1 .*dtype bool"),
        (1 + 2j, TypeError, r"m1 .*complex"),
        (np.array(["a"]), TypeError, r"m1 .*dtype"),
        (np.array([1.0, None], dtype=object), TypeError, r"m1 .*dtype object"),
        (np.datetime64("2020"), TypeError, r"m1 .*datetime"),
        ({"a": 1}, TypeError, r"m1 must be a real number"),
    ],
)
def test_unconvertible_arguments_name_the_argument(bad, exc, pattern):
    with pytest.raises(exc, match=pattern):
        crashmc.momentum(**{**BASE, "m1": bad})


def test_masked_values_become_invalid_samples():
    m1 = np.ma.masked_array([1500.0, 1600.0], mask=[False, True])
    r = crashmc.momentum(**{**BASE, "m1": m1})
    assert list(r.status) == [Status.OK, Status.INVALID_INPUT]
    assert np.isnan(r.delta_v1[1]) and np.isfinite(r.delta_v1[0])


@pytest.mark.parametrize(
    "threads, exc",
    [
        (-1, InputError),
        (1.5, TypeError),
        ("2", TypeError),
        (True, TypeError),
        (10**6, InputError),
    ],
)
def test_bad_thread_counts_name_threads(threads, exc):
    with pytest.raises(exc, match="threads"):
        crashmc.momentum(**BASE, threads=threads)
    with pytest.raises(exc, match="threads"):
        crashmc.mc.run("momentum", {**BASE, "m1": crashmc.mc.Normal(1500, 10)}, n=10, seed=1, threads=threads)


@pytest.mark.parametrize(
    "depths, positions, pattern",
    [
        (np.zeros((3, 0)), np.zeros((3, 0)), r"depths .*at least 2 points"),
        (np.zeros((3, 1)), np.zeros((3, 1)), r"depths .*at least 2 points"),
        ([0.1, 0.2, 0.3], [0.0, 1.0], r"depths has 3 points per profile but positions has 2"),
        (np.zeros((3, 4)), np.zeros((2, 4)), r"do not broadcast"),
        (0.3, [0.0, 1.0], r"depths must be an array of profile points"),
    ],
)
def test_profile_shape_errors_name_the_argument(depths, positions, pattern):
    with pytest.raises(InputError, match=pattern):
        crashmc.crush_energy(depths, positions, 5e4, 1e6)


@pytest.mark.parametrize("fn", ["momentum", "energy", "crash3", "nondimensional", "crush_energy"])
def test_empty_batches_return_empty_results(fn):
    e = np.array([])
    if fn == "momentum":
        r = crashmc.momentum(**{**BASE, "v1": e})
    elif fn == "energy":
        r = crashmc.energy(**{**ENERGY, "energy": e})
    elif fn == "crash3":
        r = crashmc.crash3(DEPTHS, POSITIONS, DEPTHS, POSITIONS, face1="front", face2="front", **{**CRASH3, "theta_e": e})
    elif fn == "nondimensional":
        r = crashmc.nondimensional(**{**NONDIM, "e": e})
    else:
        energy, status = crashmc.crush_energy_status(np.zeros((0, 6)), np.zeros((0, 6)), 5e4, 1e6)
        assert energy.shape == status.shape == (0,)
        return
    assert r.status.shape == (0,) and r.delta_v1.shape == (0,)


def test_messages_quote_the_offending_value():
    with pytest.raises(InputError, match=re.escape("m1 must be finite and > 0, got -1.0")):
        crashmc.momentum(**{**BASE, "m1": -1.0})


@pytest.mark.parametrize(
    "option, value",
    [
        ("block_size", True),
        ("block_size", 0),
        ("block_size", 10**12),
        ("bins", 10**9),
        ("seed", 2**64),
        ("seed", 1.5),
        ("n", 10**13),
        ("keep", -1),
        ("outputs", ["nope"]),
        ("accept", ["bogus"]),
    ],
)
def test_monte_carlo_options_are_checked_before_any_work(option, value):
    study = dict(MOMENTUM, m1=crashmc.mc.Normal(1500.0, 30.0))
    kw = {"n": 1000, "seed": 1, option: value}
    with pytest.raises(InputError) as exc:
        crashmc.mc.run("momentum", study, **kw)
    assert str(exc.value).startswith(option), exc.value
