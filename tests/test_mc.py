"""Monte Carlo studies (crashmc.mc): reproducibility, statistical correctness, long-run
safety, bad parameters, QMC and sensitivity."""

from __future__ import annotations

import math
import os
import signal
import threading

import numpy as np
import pytest

import crashmc
from crashmc import mc
from crashmc._arrays import KNOWN_SPEED_ARGS
from crashmc.errors import InputError
from crashmc.mc.example import example_inputs
from crashmc.status import UNDEFINED_OUTPUTS

N = 200_000
LINEAR = dict(
    m1=1500.0, m2=1200.0, k1=1.3, k2=1.2, x1=0.4, y1=2.0, x2=-0.3, y2=2.1, theta=1.4, v2=12.0, theta_n=-1.0, e=0.0, mu_frac=1.0
)


def _fingerprint(r: mc.MCResult):
    """Every statistic of a result, to the bit."""
    out = [r.n, tuple(r.status_counts.items())]
    for o in r.outputs:
        counts, edges = r.histogram(o)
        out += [
            o,
            r.count(o),
            r.mean(o).hex(),
            r.std(o).hex(),
            r.min(o).hex(),
            r.max(o).hex(),
            tuple(float(x).hex() for x in r.quantile(o, [0.01, 0.05, 0.5, 0.95, 0.99])),
            counts.tobytes(),
            edges.tobytes(),
        ]
    return out


@pytest.fixture(scope="module")
def reference_run():
    return mc.run("crash3", example_inputs(), n=N, seed=11)


def test_example_study_is_mostly_physical(reference_run):
    r = reference_run
    assert r.complete and r.n == N and sum(r.status_counts.values()) == N
    assert r.status_counts["ok"] > 0.9 * N
    assert r.count("delta_v1") == r.status_counts["ok"]
    assert 0 < r.quantile("delta_v1", 0.05) < r.quantile("delta_v1", 0.5) < r.quantile("delta_v1", 0.95)
    assert "delta_v1" in str(r) and "seed 11" in str(r)


@pytest.mark.parametrize(
    "kw", [dict(threads=1), dict(threads=2), dict(threads=2, blocks_per_call=1), dict(threads=1, blocks_per_call=5)]
)
def test_bit_identical_for_any_thread_count_and_chunking(reference_run, kw):
    assert _fingerprint(mc.run("crash3", example_inputs(), n=N, seed=11, **kw)) == _fingerprint(reference_run)


def test_different_seeds_differ(reference_run):
    other = mc.run("crash3", example_inputs(), n=N, seed=12)
    assert other.mean("delta_v1") != reference_run.mean("delta_v1")
    # ... but agree statistically
    se = reference_run.std("delta_v1") / math.sqrt(reference_run.count("delta_v1"))
    assert abs(other.mean("delta_v1") - reference_run.mean("delta_v1")) < 6 * se


def test_kept_samples_are_the_run_draws_and_equal_the_batch_solver():
    inputs = example_inputs()
    r = mc.run("crash3", inputs, n=50_000, seed=3, keep=3000, outputs="all")
    s = r.samples
    assert s["status"].shape == (3000,) and s["depths1"].shape == (3000, 6)
    names = crashmc._core.CRASH3_INPUTS
    batch = crashmc.crash3(
        s["depths1"],
        s["positions1"],
        s["depths2"],
        s["positions2"],
        face1=inputs["face1"],
        face2=inputs["face2"],
        **{KNOWN_SPEED_ARGS.get(k, k): s[k] for k in names},
    )
    for f in crashmc._core.CRASH3_OUTPUTS:
        assert np.array_equal(getattr(batch, f), s[f], equal_nan=True), f
    assert np.array_equal(batch.status, s["status"])
    np.testing.assert_array_equal(s["bes1"], np.sqrt(2 * s["energy1"] / s["m1"]))
    assert (s["depths1"] >= 0).all()
    frame = r.to_pandas()
    assert len(frame) == 3000 and "depths1[5]" in frame and "delta_v1" in frame


@pytest.mark.parametrize("outputs", [None, ("bes1", "delta_v2", "bes2")])
def test_statistics_equal_numpy_over_every_kept_sample(outputs):
    """The fused statistics (lane partial sums, histogram scatter, outputs stored only when
    tracked: bes without energy1/energy2 tracked) against numpy over the same samples:
    counts, min and max exactly, moments to rounding, histogram counts exactly."""
    n = 20_000  # two blocks, the second partial, and a partial last tile
    r = mc.run("crash3", example_inputs(), n=n, seed=4, keep=n, block_size=16_384, outputs=outputs)
    s = r.samples
    ok = s["status"] == crashmc.Status.OK
    assert 0 < ok.sum() < n
    for o in r.outputs:
        x = s[o][ok & np.isfinite(s[o])]
        assert r.count(o) == x.size, o
        assert r.min(o) == x.min() and r.max(o) == x.max(), o
        assert r.mean(o) == pytest.approx(x.mean(), rel=1e-12, abs=1e-12), o
        assert r.std(o) == pytest.approx(x.std(ddof=1), rel=1e-9), o
        counts, edges = r.histogram(o)
        # the engine's bin of x: floor((x - lo) * (bins / (hi - lo))), the same IEEE steps
        pos = (x - edges[0]) * (len(counts) / (edges[-1] - edges[0]))
        inside = (pos >= 0) & (pos < len(counts))
        np.testing.assert_array_equal(counts, np.bincount(pos[inside].astype(np.int64), minlength=len(counts)))
        assert r.histogram_outside(o) == ((pos < 0).sum(), (pos >= len(counts)).sum()), o


def test_zero_variance_study_equals_the_deterministic_solve():
    inputs = {k: (v.mean if isinstance(v, mc.Profile) else v) for k, v in example_inputs().items() if not isinstance(k, tuple)}
    const = {}
    for k, v in inputs.items():
        if isinstance(v, mc.Normal):
            const[k] = v.mean
        elif isinstance(v, mc.TruncatedNormal):
            const[k] = v.mean
        elif isinstance(v, mc.Uniform):
            const[k] = 0.5 * (v.lo + v.hi)
        else:
            const[k] = v
    const.update(A1=4.3e4, B1=4.4e5, A2=4.7e4, B2=5.2e5)
    r = mc.run("crash3", const, n=70_000, seed=5, outputs="all")
    det = crashmc.crash3(
        const["depths1"],
        const["positions1"],
        const["depths2"],
        const["positions2"],
        face1=const["face1"],
        face2=const["face2"],
        **{KNOWN_SPEED_ARGS.get(k, k): const.get(k, math.nan) for k in crashmc._core.CRASH3_INPUTS},
    )
    assert det.status == crashmc.Status.OK and r.status_counts["ok"] == 70_000
    for o in set(crashmc._core.CRASH3_OUTPUTS) - set(UNDEFINED_OUTPUTS):
        v = getattr(det, o)
        assert r.mean(o) == v and r.std(o) == 0.0 and r.min(o) == v == r.max(o), o
        assert r.quantile(o, 0.5) == v and r.quantile(o, 0.05) == v, o


def test_linear_map_of_a_normal_input_has_the_known_distribution():
    """With e = 0 and no sliding, J = -K⁻¹ u is linear in u and so in v1: v1x_after is then
    Normal(a + b μ, |b| σ) for v1 ~ Normal(μ, σ)."""
    mu, sigma, n = 15.0, 1.5, 400_000
    f = lambda v1: crashmc.momentum(**LINEAR, v1=v1).v1x_after  # noqa: E731
    a, b = f(0.0), f(1.0) - f(0.0)
    assert f(30.0) == pytest.approx(a + 30 * b, rel=1e-12)  # linear indeed
    r = mc.run("momentum", dict(LINEAR, v1=mc.Normal(mu, sigma)), n=n, seed=8)
    assert r.status_counts["ok"] == n
    m, s = a + b * mu, abs(b) * sigma
    assert abs(r.mean("v1x_after") - m) < 4 * s / math.sqrt(n)
    assert abs(r.std("v1x_after") - s) < 4 * s / math.sqrt(2 * n)
    for q, z in ((0.05, -1.6448536269514722), (0.5, 0.0), (0.95, 1.6448536269514722)):
        tol = 4 * s * math.sqrt(q * (1 - q) / n) / (math.exp(-z * z / 2) / math.sqrt(2 * math.pi)) + r.quantile_resolution(
            "v1x_after"
        )
        assert abs(r.quantile("v1x_after", q) - (m + z * s)) < tol, q


def test_correlated_pair_has_the_requested_correlation():
    inputs = dict(example_inputs())
    inputs[("A1", "B1")] = mc.Correlated(mc.Normal(4.5e4, 4e3), mc.Normal(4.5e5, 5e4), rho=0.7)
    r = mc.run("crash3", inputs, n=20_000, seed=2, keep=20_000)
    rho = np.corrcoef(r.samples["A1"], r.samples["B1"])[0, 1]
    assert abs(rho - 0.7) < 4 * (1 - 0.49) / math.sqrt(20_000)
    assert abs(r.samples["A1"].mean() - 4.5e4) < 4 * 4e3 / math.sqrt(20_000)


def test_barrier_line_stiffness_follows_section7():
    r = mc.run("crash3", example_inputs(), n=20_000, seed=4, keep=20_000)
    A, B = r.samples["A1"], r.samples["B1"]
    m, L = 1500.0, 1.7
    b1 = np.sqrt(B * L / m)
    b0 = A * L / (m * b1)
    assert abs(b0.mean() - 2.2) < 4 * 0.3 / math.sqrt(20_000) and abs(b1.mean() - 22.0) < 4 * 2.5 / math.sqrt(20_000)
    assert abs(np.corrcoef(b0, b1)[0, 1] + 0.3) < 0.03


def test_invalid_samples_are_counted_not_dropped():
    # e = 1 lies in e's valid range [0, 1], but the energy method needs e < 1 (no energy left to
    # dissipate): the kernel rejects a third of the draws as invalid input
    geo = {k: LINEAR[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
    study = dict(geo, energy=8e4, theta_e=-0.6, e=mc.Empirical([0.0, 0.1, 1.0]))
    with pytest.warns(crashmc.PlausibilityWarning, match="^e "):
        r = mc.run("energy", study, n=30_000, seed=1, keep=30_000)
    c = r.status_counts
    assert c["invalid_input"] > 0.25 * 30_000 and sum(c.values()) == 30_000
    assert r.count("delta_v1") == c["ok"]
    s = r.samples
    assert np.array_equal(s["status"] == crashmc.Status.INVALID_INPUT, s["e"] == 1.0)
    # a distribution with a share outside the valid range is refused before any work, naming it
    with pytest.raises(crashmc.InputError) as exc:
        mc.run("momentum", dict(LINEAR, v1=15.0, e=mc.Uniform(0.0, 1.5)), n=30_000, seed=1)
    assert exc.value.arg == "e" and "0.333 of its distribution outside the valid range" in exc.value.rule


def test_accept_lets_flagged_samples_in():
    only_ok = mc.run("crash3", example_inputs(), n=50_000, seed=9)
    with_neg = mc.run("crash3", example_inputs(), n=50_000, seed=9, accept=("ok", "negative_speed"))
    assert with_neg.count("delta_v1") == only_ok.count("delta_v1") + only_ok.status_counts["negative_speed"]


def test_checkpoint_resume_equals_an_uninterrupted_run(tmp_path):
    n = 4_000_000  # ~3 s on one thread: the SIGINT at 0.2 s lands well inside the run
    full = mc.run("crash3", example_inputs(), n=n, seed=21)
    ck = tmp_path / "study.ckpt"
    # Interrupt a run after a short while with a real SIGINT, as Ctrl-C would.
    timer = threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        part = mc.run("crash3", example_inputs(), n=n, seed=21, threads=1, checkpoint=ck, blocks_per_call=1)
    finally:
        timer.cancel()
    assert not part.complete and 0 < part.n < n and sum(part.status_counts.values()) == part.n
    assert "INCOMPLETE" in str(part)
    assert ck.exists()
    resumed = mc.run("crash3", example_inputs(), n=n, seed=21, checkpoint=ck)
    assert resumed.complete
    assert _fingerprint(resumed) == _fingerprint(full)
    with pytest.raises(crashmc.InputError, match="different study"):
        mc.run("crash3", example_inputs(), n=n, seed=22, checkpoint=ck)


def test_memory_is_flat_in_n():
    """The engine keeps one accumulator per worker: a 30x larger run allocates nothing more."""
    import resource

    mc.run("crash3", example_inputs(), n=100_000, seed=1)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    mc.run("crash3", example_inputs(), n=3_000_000, seed=1)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert after - before < 50 * 1024  # KiB: far below the 3e6 × 40 × 8 B = 1 GB a stored run needs


@pytest.mark.parametrize(
    "bad, arg",
    [
        (lambda: mc.Normal(1.0, -0.1), "sd"),
        (lambda: mc.Uniform(2.0, 1.0), "lo"),
        (lambda: mc.Triangular(0.0, 2.0, 1.0), "mode"),
        (lambda: mc.TruncatedNormal(0.0, 1.0, 1.0, 1.0), "lo"),
        (lambda: mc.TruncatedNormal(0.0, 0.0, -1.0, 1.0), "sd"),
        (lambda: mc.LogNormal(0.0, -1.0), "sigma"),
        (lambda: mc.Empirical([]), "data"),
        (lambda: mc.Normal(math.nan, 1.0), "mean"),
        (lambda: mc.Correlated(mc.Normal(0, 1), mc.Normal(0, 1), rho=1.5), "rho"),
        (lambda: mc.BarrierLine(mc.Normal(2, 0.1), 20.0, mass=-1.0, width=1.7), "mass"),
        (lambda: mc.Profile([0.1, 0.2, 0.3], sd=[0.01, 0.02]), "sd"),
        (lambda: mc.Profile([0.1]), "mean"),
    ],
)
def test_bad_distribution_parameters_raise_before_any_work(bad, arg):
    with pytest.raises(crashmc.InputError) as exc:
        bad()
    assert exc.value.arg == arg


@pytest.mark.parametrize(
    "change, arg",
    [
        (dict(depths1=[0.1, 0.2, 0.3]), "depths1"),
        (dict(wheelbase=2.7), "wheelbase"),
        (dict(face1="roof"), "face1"),
        (dict(m1="heavy"), "m1"),  # not a number: an InputError, as infer's evidence reports it
    ],
)
def test_bad_study_inputs_name_the_input(change, arg):
    inputs = dict(example_inputs(), **change)
    with pytest.raises(crashmc.InputError) as exc:
        mc.run("crash3", inputs, n=10, seed=1)
    assert exc.value.arg == arg


def test_bad_run_options():
    inputs = example_inputs()
    for kw, arg in (
        (dict(n=0), "n"),
        (dict(seed=-1), "seed"),
        (dict(accept=("great",)), "accept"),
        (dict(keep=-3), "keep"),
        (dict(keep="all"), "keep"),
        (dict(outputs=("speed",)), "outputs"),
        (dict(bins=3), "bins"),
    ):
        args = dict(n=10, seed=1) | kw
        with pytest.raises(crashmc.InputError) as exc:
            mc.run("crash3", inputs, **args)
        assert exc.value.arg == arg
    with pytest.raises(crashmc.InputError, match="missing"):
        mc.run("crash3", {k: v for k, v in inputs.items() if k != "m1"}, n=10, seed=1)
    with pytest.raises(crashmc.InputError, match="given twice"):
        mc.run("crash3", dict(inputs, A1=4e4), n=10, seed=1)
    with pytest.raises(crashmc.InputError, match="model"):
        mc.run("crush", inputs, n=10, seed=1)


def test_energy_and_momentum_models():
    geo = {k: LINEAR[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
    r = mc.run("energy", dict(geo, energy=mc.Normal(8e4, 8e3), theta_e=mc.Normal(-0.6, 0.05), e=0.1), n=50_000, seed=1)
    det = crashmc.energy(**geo, energy=8e4, theta_e=-0.6, e=0.1)
    assert abs(r.mean("delta_v1") - det.delta_v1) < 0.01 * det.delta_v1
    sideswipe = dict(geo, energy=mc.Normal(8e4, 8e3), theta_e=-0.6, e=0.0, separation_vx=0.5, separation_vy=mc.Normal(0.0, 0.2))
    side = mc.run("energy", sideswipe, n=20_000, seed=1)
    assert side.status_counts["ok"] > 0
    mom = mc.run("momentum", dict(LINEAR, v1=mc.Normal(15, 1), mu_frac=mc.Uniform(0.5, 1.0)), n=20_000, seed=1)
    assert mom.count("delta_v1") > 0
    # e is a required input of a pinned contact: no default restitution; a sideswipe's separation
    # velocity holds the rebound, so its e is 0 by definition (given otherwise, refused)
    pinned = dict(geo, energy=8e4, theta_e=-0.6)
    for model, study in (("energy", pinned), ("momentum", dict(LINEAR, v1=15.0))):
        with pytest.raises(crashmc.InputError, match=f"required input of the {model} model") as exc:
            mc.run(model, {k: v for k, v in study.items() if k != "e"}, n=10, seed=1)
        assert exc.value.arg == "e"
    no_e = mc.run("energy", {k: v for k, v in sideswipe.items() if k != "e"}, n=20_000, seed=1)
    assert no_e.mean("delta_v1") == side.mean("delta_v1")
    with pytest.raises(crashmc.InputError, match="must be 0 with a separation velocity") as exc:
        mc.run("energy", dict(sideswipe, e=0.1), n=10, seed=1)
    assert exc.value.arg == "e"


def test_quasi_monte_carlo_designs_agree_with_random_sampling(reference_run):
    for sampler in ("sobol", "lhs"):
        q = mc.run("crash3", example_inputs(), n=2**14, seed=11, sampler=sampler)
        assert q.runner == sampler and q.n == 2**14
        se = reference_run.std("delta_v1") / math.sqrt(q.count("delta_v1"))
        assert abs(q.mean("delta_v1") - reference_run.mean("delta_v1")) < 5 * se
        assert abs(q.std("delta_v1") / reference_run.std("delta_v1") - 1) < 0.05


def test_progress_bar(capsys):
    mc.run("crash3", example_inputs(), n=40_000, seed=1, progress=True)
    assert "samples" in capsys.readouterr().err


def test_sobol_indices_find_the_input_that_drives_delta_v():
    """ΔV of the energy method depends on the energy strongly, on the force direction
    through the moment arms, and not at all on a pre-impact yaw rate."""
    geo = {k: LINEAR[k] for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")}
    inputs = dict(geo, energy=mc.Uniform(4e4, 1.2e5), theta_e=mc.Normal(-0.6, 0.05), e=0.1, omega2=mc.Uniform(-0.2, 0.2))
    s = mc.sobol_indices("energy", inputs, n=1024, seed=1, outputs=("delta_v1",))
    rank = s.ranking("delta_v1")
    assert rank[0][0] == "energy" and rank[0][1] > 0.8
    st = dict(zip(s.groups, s.ST["delta_v1"]))
    assert abs(st["omega2"]) < 0.01
    assert "energy" in str(s)


def test_a_run_on_dask_is_bit_identical_to_local(reference_run):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = mc.run("crash3", example_inputs(), n=N, seed=11, client=client)
    assert r.runner == "dask" and r.to_dict()["runner"] == "dask"
    assert _fingerprint(r) == _fingerprint(reference_run)


def test_the_core_names_the_input_a_bad_distribution_breaks():
    # a window the Python class accepts, which holds no probability (inside m1's valid range,
    # 40 sd above its mean)
    with pytest.raises(crashmc.InputError) as exc:
        mc.run("crash3", dict(example_inputs(), m1=mc.TruncatedNormal(1500.0, 1.0, 1540.0, 1541.0)), n=10, seed=1)
    assert exc.value.arg == "m1" and "no probability" in exc.value.rule
    # such a window outside the input's valid range is refused by the plan first, naming the input
    with pytest.raises(crashmc.InputError) as exc:
        mc.run("crash3", dict(example_inputs(), e=mc.TruncatedNormal(0.0, 1.0, 40.0, 41.0)), n=10, seed=1)
    assert exc.value.arg == "e" and "outside the valid range (must be in [0, 1])" in exc.value.rule
    core = crashmc._core
    inputs = {n: core.Dist.normal(1.0, -1.0) for n in core.ENERGY_INPUTS}
    kw = dict(outputs=["delta_v1"], accept=[0], accept_speeds=[0], seed=1, n=10, block_size=10, bins=16)
    with pytest.raises(crashmc.InputError) as exc:
        core.McStudy(core.Model.energy(core.Contact.PINNED), inputs, [], [], **kw)
    assert (exc.value.arg, exc.value.rule) == ("m1", "sd must be >= 0, got -1")
    with pytest.raises(crashmc.InputError) as exc:
        core.McStudy(
            core.Model.energy(core.Contact.PINNED),
            dict(inputs, m1=core.Dist.const(1500.0), wheels=core.Dist.const(4.0)),
            [],
            [],
            **kw,
        )
    assert exc.value.arg == "wheels"
    with pytest.raises(crashmc.InputError) as exc:
        core.McStudy(
            core.Model.energy(core.Contact.PINNED),
            {n: core.Dist.const(1.0) for n in core.ENERGY_INPUTS},
            [],
            [],
            **dict(kw, outputs=["speed"]),
        )
    assert exc.value.arg == "outputs"


def test_uniform_designs_go_through_the_cores_map_in_the_documented_order():
    plan = mc.make_plan("crash3", example_inputs(), n=4096 * 3, seed=2)
    study = plan.study()
    dims = study.dimensions
    scalars = [p for g, p in dims if "," not in g and "[" not in p and ":" not in p]
    assert scalars == ["m1", "m2", "k1", "k2", "theta_e", "theta", "e", "omega2"]  # input order
    assert [p for g, p in dims if "," in g] == ["A1", "B1", "A2", "B2"]
    assert [p for _, p in dims][-7:] == ["depths2:offset"] + [f"depths2[{j}]" for j in range(6)]
    u = np.random.default_rng(1).random((plan.n, len(dims)))
    whole = study.run_uniforms(u)
    parts = study.run_uniforms(u[:4096])
    parts.merge(study.run_uniforms(u[4096:]))
    assert whole.to_bytes() == parts.to_bytes() and whole.n == plan.n
    cols, status = study.solve_uniforms(u[:1000])
    assert len(cols) == len(plan.outputs) and status.shape == (1000,)
    first = study.solve_uniforms(u[:1])
    assert [c[0] for c in first[0]] == [c[0] for c in cols] or np.isnan(cols[0][0])
    with pytest.raises(crashmc.InputError) as exc:
        study.run_uniforms(np.full((2, len(dims)), 1.5))
    assert exc.value.arg == "u"
    with pytest.raises(crashmc.InputError) as exc:
        study.run_uniforms(np.full((2, len(dims) + 1), 0.5))
    assert exc.value.arg == "u"


def test_a_joint_key_with_fixed_values_says_where_they_go():
    inputs = example_inputs()
    inputs[("A1", "B1")] = (50_000.0, 1e6)
    with pytest.raises(InputError, match="fixed values go under their own keys, 'A1' and 'B1'"):
        mc.run("crash3", inputs, n=1000, seed=1)
