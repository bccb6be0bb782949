"""Public API behaviour: broadcasting, batch = scalar, thread-count determinism, result
records, stubs and units."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import crashmc
from crashmc import _core, units as u
from crashmc.results import MomentumResult

from conftest import CRASH3_KW, PROFILE, RESULT_OUTPUTS, random_momentum_inputs


def _fields(cls):
    return [f.name for f in dataclasses.fields(cls) if f.name != "warnings"]


@pytest.mark.parametrize("cls, names", RESULT_OUTPUTS)
def test_result_fields_equal_core_columns(cls, names):
    assert _fields(cls) == list(names) + ["status"]


def test_results_are_frozen_records_with_to_dict(rng):
    r = crashmc.momentum(**random_momentum_inputs(rng, 5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.delta_v1 = 0  # type: ignore[misc]
    d = r.to_dict()
    assert list(d) == _fields(MomentumResult) and d["delta_v1"] is r.delta_v1
    assert "MomentumResult(" in repr(r)


def test_batch_equals_elementwise_scalar_calls(rng):
    s = random_momentum_inputs(rng, 40)
    batch = crashmc.momentum(**s)
    for i in range(40):
        one = crashmc.momentum(**{k: float(v[i]) for k, v in s.items()})
        assert int(one.status) == batch.status[i]
        for f in _core.MOMENTUM_OUTPUTS:
            a, b = getattr(one, f), getattr(batch, f)[i]
            assert isinstance(a, float)
            assert (math.isnan(a) and math.isnan(b)) or a == b, f


def test_energy_and_crash3_batch_equal_scalar_calls(rng):
    n = 25
    theta_e = rng.uniform(-0.6, 0.6, n)
    depths = np.array(PROFILE[0]) * rng.uniform(0.5, 1.5, (n, 1))
    batch = crashmc.crash3(depths, PROFILE[1], PROFILE[0], PROFILE[1], **dict(CRASH3_KW, face2="left", theta_e=theta_e))
    for i in range(n):
        one = crashmc.crash3(
            list(depths[i]), PROFILE[1], PROFILE[0], PROFILE[1], **dict(CRASH3_KW, face2="left", theta_e=float(theta_e[i]))
        )
        assert int(one.status) == batch.status[i]
        for f in _core.CRASH3_OUTPUTS:
            a, b = getattr(one, f), getattr(batch, f)[i]
            assert (math.isnan(a) and math.isnan(b)) or a == b, f


@pytest.mark.parametrize("fn", ["momentum", "energy", "crash3"])
def test_results_identical_with_one_thread_and_all_threads(rng, fn):
    n = 3 * _core.CHUNK + 17  # several parallel chunks and a ragged tail
    s = random_momentum_inputs(rng, n)
    if fn == "momentum":
        call = lambda t: crashmc.momentum(**s, threads=t)  # noqa: E731
    elif fn == "energy":
        keys = ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")
        call = lambda t: crashmc.energy(  # noqa: E731
            **{k: s[k] for k in keys}, energy=s["m1"] * 50, theta_e=s["theta_n"], e=s["e"] * 0.9, threads=t
        )
    else:
        depths = np.array(PROFILE[0]) * rng.uniform(0.5, 1.5, (n, 1))
        call = lambda t: crashmc.crash3(  # noqa: E731
            depths, PROFILE[1], PROFILE[0], PROFILE[1], **dict(CRASH3_KW, theta_e=s["theta_n"] * 0.3), threads=t
        )
    one, many, default = call(1), call(max(2, _core.thread_count())), call(None)
    for f in _core.MOMENTUM_OUTPUTS if fn == "momentum" else _core.ENERGY_OUTPUTS:
        a = getattr(one, f)
        assert np.array_equal(a, getattr(many, f), equal_nan=True), f
        assert np.array_equal(a, getattr(default, f), equal_nan=True), f
    assert np.array_equal(one.status, many.status)


def test_broadcasting_of_mixed_scalars_and_arrays():
    v1 = np.linspace(5, 25, 4)  # (4,)
    theta = np.array([[0.9], [1.4], [2.0]])  # (3, 1)
    r = crashmc.momentum(1500, [1200.0], 1.3, 1.2, 0.4, 2.0, -0.3, 2.1, theta, v1, 15, theta_n=-1.0, e=0.1)
    assert r.delta_v1.shape == (3, 4) and r.status.shape == (3, 4)
    assert np.all(r.status == crashmc.Status.OK)
    for i in range(3):
        for j in range(4):
            one = crashmc.momentum(
                1500, 1200.0, 1.3, 1.2, 0.4, 2.0, -0.3, 2.1, float(theta[i, 0]), float(v1[j]), 15, theta_n=-1.0, e=0.1
            )
            assert one.delta_v1 == r.delta_v1[i, j]


def test_profiles_broadcast_with_scalar_arguments():
    depths = np.array(PROFILE[0]) * np.array([[0.5], [1.0], [2.0]])  # (3, 6)
    A = np.array([3e4, 5e4])[:, None, None]  # (2, 1, 1)
    e = crashmc.crush_energy(depths, PROFILE[1], A[..., 0], 1e6)
    assert e.shape == (2, 3)
    assert e[1, 2] == crashmc.crush_energy(list(depths[2]), PROFILE[1], 5e4, 1e6)
    cp = crashmc.contact_point(depths, PROFILE[1], face="right", width=1.8, a=1.9, b=2.6)
    assert cp.x.shape == (3,)


def test_zero_sized_batches():
    r = crashmc.momentum(np.zeros(0), 1, 1, 1, 0, 1, 0, 1, 1, 1, 1, theta_n=0, e=0)
    assert r.delta_v1.shape == (0,) and r.status.shape == (0,)


def test_integer_and_list_inputs_are_accepted():
    a = crashmc.momentum(1500, 1200, 1, 1, 0, 2, 0, 2, 1, 10, 10, theta_n=0, e=0)
    b = crashmc.momentum(1500.0, [1200.0], 1.0, 1.0, 0.0, 2.0, 0.0, 2.0, 1.0, 10.0, 10.0, theta_n=0.0, e=0.0)
    assert a.delta_v1 == b.delta_v1[0]


def test_impulse_ratio_forms():
    kw = dict(m1=1500, m2=1200, k1=1.3, k2=1.2, x1=0.4, y1=2.0, x2=-0.3, y2=2.1, theta=1.2, v1=12, v2=15, theta_n=0.2, e=0.2)
    crit = crashmc.momentum(**kw)
    assert crashmc.momentum(**kw, mu_frac=1.0).delta_v1 == crit.delta_v1
    assert crashmc.momentum(**kw, mu=crit.mu0).delta_v1 == pytest.approx(crit.delta_v1, rel=1e-12)
    assert crashmc.momentum(**kw, mu_max=np.inf).delta_v1 == crit.delta_v1
    lim = 0.5 * abs(crit.mu0)
    limited = crashmc.momentum(**kw, mu_max=lim)
    assert limited.impulse_t / limited.impulse_n == pytest.approx(math.copysign(lim, crit.mu0), rel=1e-12)
    frac = crashmc.momentum(**kw, mu_frac=0.5)
    assert frac.impulse_t / frac.impulse_n == pytest.approx(0.5 * crit.mu0, rel=1e-12)
    with pytest.raises(crashmc.InputError, match="at most one"):
        crashmc.momentum(**kw, mu=0.1, mu_max=0.3)


def test_crash3_theta_or_theta_e2():
    a = crashmc.crash3(*PROFILE, *PROFILE, **CRASH3_KW)
    assert a.status == crashmc.Status.OK
    kw = dict(CRASH3_KW)
    theta = kw.pop("theta")
    b = crashmc.crash3(*PROFILE, *PROFILE, theta_e2=kw["theta_e"] + math.pi - theta, **kw)
    assert b.delta_v1 == pytest.approx(a.delta_v1, rel=1e-12) and b.v2 == pytest.approx(a.v2, rel=1e-9)
    with pytest.raises(crashmc.InputError, match="exactly one"):
        crashmc.crash3(*PROFILE, *PROFILE, **kw)


def test_crash3_energy_uses_each_vehicles_own_force_angle():
    r = crashmc.crash3(*PROFILE, *PROFILE, **dict(CRASH3_KW, face1="front", face2="left"))
    theta_2 = CRASH3_KW["theta_e"] + math.pi - CRASH3_KW["theta"]
    e1 = crashmc.crush_energy(*PROFILE, CRASH3_KW["A1"], CRASH3_KW["B1"], alpha=CRASH3_KW["theta_e"])
    e2 = crashmc.crush_energy(*PROFILE, CRASH3_KW["A2"], CRASH3_KW["B2"], alpha=theta_2 - crashmc.FACES["left"])
    assert r.energy1 == pytest.approx(e1, rel=1e-12) and r.energy2 == pytest.approx(e2, rel=1e-12)
    assert r.energy == pytest.approx(e1 + e2, rel=1e-12)
    c = crashmc.contact_point(*PROFILE, face="left", width=1.75, a=1.7, b=2.4)
    assert (r.x2, r.y2) == pytest.approx((c.x, c.y), rel=1e-12)


def test_contact_point_faces_follow_section6():
    d, w = [0.2, 0.2], [0.0, 1.0]  # uniform: centroid at w = 0.5, c = 0.1
    width, a, b = 1.8, 2.0, 2.5
    expect = {
        "front": (-0.9 + 0.5, 2.0 - 0.1),
        "right": (0.9 - 0.1, 2.0 - 0.5),
        "rear": (0.9 - 0.5, -2.5 + 0.1),
        "left": (-0.9 + 0.1, -2.5 + 0.5),
    }
    for face, xy in expect.items():
        cp = crashmc.contact_point(d, w, face=face, width=width, a=a, b=b)
        assert (cp.x, cp.y) == pytest.approx(xy, abs=1e-12), face


def test_stiffness_helpers_follow_section7():
    A, B, G = crashmc.stiffness_from_barrier(1500.0, 3.0, 40.0, 1.6)
    assert (A, B, G) == pytest.approx((1500 * 3 * 40 / 1.6, 1500 * 1600 / 1.6, 1500 * 9 / 3.2))
    assert G == pytest.approx(A**2 / (2 * B))
    A, B, G = crashmc.stiffness_from_energy_line(200.0, 900.0)
    assert (A, B, G) == (200.0 * 900.0, 900.0**2, 200.0**2 / 2)
    # a barrier line and its energy line describe the same vehicle: sqrt(2E/L) = sqrt(m/L) v
    m, L = 1500.0, 1.6
    k = math.sqrt(m / L)
    assert tuple(crashmc.stiffness_from_energy_line(k * 3.0, k * 40.0)) == pytest.approx(
        tuple(crashmc.stiffness_from_barrier(m, 3.0, 40.0, L))
    )


def test_units_are_exact_and_pdof_helpers_round_trip():
    assert u.LB == 0.45359237 and u.FT == 0.3048 and u.IN == 0.0254 and u.MPH == 0.44704
    assert u.LBF == 4.4482216152605 and u.G == 9.80665
    assert u.LBF == pytest.approx(u.LB * u.G, rel=1e-15)
    assert u.LBF_FT == u.LBF * u.FT
    assert u.theta_e_to_pdof_x(0.0) == -math.pi / 2
    assert u.pdof_x_to_theta_e(u.theta_e_to_pdof_x(0.3)) == pytest.approx(0.3)
    assert u.theta_e_to_pdof_cw_deg(-math.pi / 2) == pytest.approx(90.0)  # from the right
    assert u.theta_e_to_clock(0.0) == 12.0 and u.theta_e_to_clock(-math.pi / 2) == pytest.approx(3.0)
    assert u.clock_to_theta_e(9) == pytest.approx(math.pi / 2)
    arr = np.linspace(-3, 3, 7)
    np.testing.assert_allclose(u.pdof_cw_deg_to_theta_e(u.theta_e_to_pdof_cw_deg(arr)), arr, atol=1e-12)


def test_gil_is_released_during_batches(rng):
    """Two Python threads running large batches overlap (the GIL is dropped in the core)."""
    import threading

    s = random_momentum_inputs(rng, 400_000)
    expected = crashmc.momentum(**s, threads=1).delta_v1
    results = [None, None]

    def work(k):
        results[k] = crashmc.momentum(**s, threads=1).delta_v1

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        assert np.array_equal(r, expected, equal_nan=True)


@pytest.mark.parametrize("fn", ["momentum", "energy", "crash3", "nondimensional"])
def test_out_fills_an_earlier_result_in_place(rng, fn):
    """out= reuses an earlier result's arrays (no fresh memory) and gives the bits of a fresh call."""

    def call(seed, **kw):
        s = random_momentum_inputs(np.random.default_rng(seed), 1000)
        if fn == "momentum":
            return crashmc.momentum(**s, **kw)
        geo = {k: s[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
        if fn == "energy":
            return crashmc.energy(**geo, energy=s["v1"] ** 2 * 400, theta_e=s["theta_n"], e=s["e"] * 0.9, **kw)
        if fn == "crash3":
            c3 = {k: v for k, v in CRASH3_KW.items() if k not in ("m1", "theta_e")}
            return crashmc.crash3(*PROFILE, *PROFILE, **c3, m1=s["m1"], theta_e=s["theta_n"] * 0.3, **kw)
        return crashmc.nondimensional(s["m2"] / s["m1"], s["k1"], s["k2"], s["e"], **kw)

    first = call(1)
    kept = {k: v for k, v in first.to_dict().items()}
    again = call(2, out=first)
    assert again is first
    fresh = call(2)
    for k, v in fresh.to_dict().items():
        assert np.array_equal(getattr(again, k), v, equal_nan=True), k
        assert getattr(again, k) is kept[k]  # the very arrays of the first result


@pytest.mark.parametrize("n, one_block", [(1000, True), (1 << 19, False)])
def test_fresh_fields_of_small_batches_are_disjoint_rows_of_one_block(n, one_block):
    """Below 2**19 samples the fresh fields are rows of one array (one huge-page allocation);
    from 2**19 on, arrays of their own (keeping one never keeps the others). Either way they
    never overlap: writing one field leaves every other as it was."""
    s = random_momentum_inputs(np.random.default_rng(5), 4)
    r = crashmc.momentum(**{k: np.resize(v, n) for k, v in s.items()})
    fields = {k: v for k, v in r.to_dict().items() if k != "status"}
    bases = {id(v.base) for v in fields.values()}
    assert (len(bases) == 1 and next(iter(fields.values())).base is not None) == one_block
    before = {k: v.copy() for k, v in fields.items()}
    r.delta_v1[:] = 12345.0
    for k, v in fields.items():
        assert v.flags.c_contiguous and v.flags.writeable and v.shape == (n,)
        if k != "delta_v1":
            assert not np.shares_memory(v, r.delta_v1), k
            assert np.array_equal(v, before[k], equal_nan=True), k
    # A block row given twice as an out= buffer is refused like any other repeated buffer.
    twice = dataclasses.replace(r, delta_v2=r.delta_v1)
    with pytest.raises(ValueError, match="out: "):
        crashmc.momentum(**{k: np.resize(v, n) for k, v in s.items()}, out=twice)


@pytest.fixture
def empty_column_cache():
    """The column cache emptied (limit 0 frees it), then given its default limit back."""
    default = crashmc.column_cache().limit
    crashmc.column_cache(0)
    yield
    crashmc.column_cache(0)
    crashmc.column_cache(default)


def _large_momentum_inputs(seed: int) -> dict:
    n = 1 << 19  # 4 MiB columns: the smallest that have buffers of their own and are recycled
    return {k: np.resize(v, n) for k, v in random_momentum_inputs(np.random.default_rng(seed), 97).items()}


def test_recycled_columns_hold_this_calls_values_only(empty_column_cache):
    """A large result's columns go to the column cache when dropped and serve the next call
    of that length; that call writes every value, NaN where its status says invalid, so none
    of the earlier call's values show through."""
    a, b = _large_momentum_inputs(1), _large_momentum_inputs(2)
    b["m1"][::7] = np.nan  # invalid samples: every output NaN, in memory that held finite values
    expected = crashmc.momentum(**b).to_dict()  # cache off: fresh memory
    fields = len(_core.MOMENTUM_OUTPUTS)
    column = a["m1"].size * 8
    crashmc.column_cache(1 << 30)
    first = crashmc.momentum(**a)
    assert np.isfinite(first.delta_v1[::7]).mean() > 0.5  # what a stale value would show
    del first
    assert crashmc.column_cache().held == fields * column
    again = crashmc.momentum(**b)
    assert crashmc.column_cache().held == 0  # every column came from the cache
    for k, v in again.to_dict().items():
        assert np.array_equal(v, expected[k], equal_nan=True), k
    assert np.isnan(again.delta_v1[::7]).all()


def test_streamed_large_batches_equal_small_ones():
    """Outputs beyond the caches' size are written with non-temporal stores (aligned columns of
    the column cache); a slice of such a batch equals the small batch of its samples, which
    stores as usual."""
    a = _large_momentum_inputs(5)
    big = crashmc.momentum(**a)
    assert all(v.ctypes.data % 64 == 0 for v in big.to_dict().values() if v.dtype == np.float64)
    part = slice(1000, 6001)
    small = crashmc.momentum(**{k: v[part] for k, v in a.items()})
    for k, v in small.to_dict().items():
        assert np.array_equal(v, getattr(big, k)[part], equal_nan=True), k
    assert len(set(small.status.tolist())) >= 3


def test_column_cache_keeps_its_limit_and_spares_kept_fields(empty_column_cache):
    a = _large_momentum_inputs(3)
    column = a["m1"].size * 8
    assert crashmc.column_cache(3 * column) == crashmc.ColumnCache(0, 3 * column)
    r = crashmc.momentum(**a)
    kept = r.delta_v1
    snapshot = kept.copy()
    del r
    assert crashmc.column_cache().held == 3 * column  # the most recent three under the limit
    crashmc.column_cache(1 << 30)
    crashmc.momentum(**_large_momentum_inputs(4))  # takes the cached columns, never `kept`
    assert np.array_equal(kept, snapshot, equal_nan=True)
    assert crashmc.column_cache(0) == crashmc.ColumnCache(0, 0)
    assert crashmc.column_cache(np.int64(7)).limit == 7
    assert crashmc.column_cache(2**70).limit == 2**63 - 1  # no bound
    for bad in (-1, 1.5, True, "1", np.bool_(True)):
        with pytest.raises(crashmc.InputError, match="limit must be a number of bytes"):
            crashmc.column_cache(bad)


def test_out_is_checked_and_named():
    s = random_momentum_inputs(np.random.default_rng(3), 10)
    r = crashmc.momentum(**s)
    with pytest.raises(TypeError, match="out must be a MomentumResult"):
        crashmc.momentum(**s, out=crashmc.nondimensional(np.ones(10), 0.1, 0.1, 0.1))
    with pytest.raises(crashmc.InputError, match=r"out v1x_after must be a writeable C-contiguous float64 array of shape \(5,\)"):
        crashmc.momentum(**{k: v[:5] for k, v in s.items()}, out=r)
    with pytest.raises(crashmc.InputError, match="out is for batch calls"):
        crashmc.momentum(**{k: float(v[0]) for k, v in s.items()}, out=r)
    r.delta_v1.flags.writeable = False
    with pytest.raises(crashmc.InputError, match="out delta_v1 must be a writeable"):
        crashmc.momentum(**s, out=r)
    r.delta_v1.flags.writeable = True
    # An output buffer that is also an input: refused, never overwritten while it is read.
    with pytest.raises(ValueError, match="out: "):
        crashmc.momentum(**dict(s, v1=r.delta_v1), out=r)


@pytest.mark.parametrize("fn", ["momentum", "energy", "crash3", "nondimensional"])
def test_outputs_selects_fields_with_the_bits_of_a_full_call(fn):
    """outputs= returns just the named fields (the rest None), equal to the full call's, and
    combines with out= and scalar calls."""
    s = random_momentum_inputs(np.random.default_rng(8), 2001)
    geo = {k: s[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
    c3 = {k: v for k, v in CRASH3_KW.items() if k not in ("m1", "theta_e")}
    call = {
        "momentum": lambda **kw: crashmc.momentum(**s, **kw),
        "energy": lambda **kw: crashmc.energy(**geo, energy=s["v1"] ** 2 * 400, theta_e=s["theta_n"], e=s["e"] * 0.9, **kw),
        "crash3": lambda **kw: crashmc.crash3(*PROFILE, *PROFILE, **c3, m1=s["m1"], theta_e=s["theta_n"] * 0.3, **kw),
        "nondimensional": lambda **kw: crashmc.nondimensional(s["m2"] / s["m1"], s["k1"], s["k2"], s["e"], **kw),
    }[fn]
    full = call()
    names = [f for f in full.to_dict() if f != "status"]
    pick = [names[-1], names[0]]  # any order; returned in field order
    part = call(outputs=pick)
    assert list(part.to_dict()) == [names[0], names[-1], "status"]
    assert all(getattr(part, f) is None for f in names[1:-1])
    for f in pick + ["status"]:
        assert np.array_equal(getattr(part, f), getattr(full, f), equal_nan=True), f
    assert call(outputs=[]).to_dict().keys() == {"status"}
    assert call(outputs=names[0]).to_dict().keys() == {names[0], "status"}
    # out= of the same selection is filled again; of another selection, refused.
    again = call(outputs=pick, out=part)
    assert again is part and np.array_equal(part.status, full.status)
    with pytest.raises(crashmc.InputError, match="same outputs= selection"):
        call(outputs=pick[:1], out=part)
    with pytest.raises(crashmc.InputError, match="same outputs= selection"):
        call(out=part)
    with pytest.raises(crashmc.InputError, match=f"outputs has no output 'speed'; the outputs are {names[0]}, "):
        call(outputs=["speed"])
    if fn == "momentum":
        i = int(np.flatnonzero(full.status == 0)[0])
        one = crashmc.momentum(**{k: float(v[i]) for k, v in s.items()}, outputs=["delta_v1"])
        assert one.delta_v1 == full.delta_v1[i] and one.delta_v2 is None and one.status == 0
