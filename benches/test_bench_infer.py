"""The reconstruction engines (crashmc.infer: tempered SMC in the core on the tight-evidence
momentum reconstruction of infer_problems.py, a recorder's ΔV and a run-out; the weighted engine
on its weak evidence), beside the forward Monte Carlo engine on the same prior: one table per
budget. bench_infer.py compares it with
emcee and pyabc at equal accuracy.

    python -m pytest benches/test_bench_infer.py --benchmark-only

The smoke tests run bench_infer_scaling.py's scaling, numpy sampler, time-to-precision and
speeds sections at a tiny scale and check their numbers and tables, never their speed:

    python -m pytest benches/test_bench_infer.py --benchmark-disable
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bench_infer
import bench_infer_scaling as bi
from crashmc import infer, mc
from crashmc.units import MPH
from infer_problems import PROBLEMS, items, prior, weak_items

from conftest import bench_param, record_rate, size_label

SIZES = (200_000,)
IMPLS = ("crashmc.mc.run (forward, no evidence)", "crashmc.infer.run", "crashmc.infer.run (weak evidence: weighted engine)")

PARAMS = [bench_param(n, group=f"reconstruction, momentum, n={size_label(n)}", impl=impl) for n in SIZES for impl in IMPLS]

#: the sections' scale: crashmc budgets of 2·10⁴ and 8·10⁴
TINY = 1e-3


@pytest.mark.parametrize("n, impl", PARAMS)
def test_reconstruction(benchmark, n, impl):
    if impl.startswith("crashmc.mc.run"):
        result = benchmark(mc.run, "momentum", prior(), n=n, seed=1)
        assert result.n == n
    elif impl.endswith("weighted engine)"):
        post = benchmark(infer.run, "momentum", prior(), weak_items(), n=n, seed=1, proposals="prior", warn=False)
        assert post.engine == "weighted" and post.evals == n
    else:
        post = benchmark(infer.run, "momentum", prior(), items(), n=n, seed=1, warn=False)
        assert post.ess > 100
    record_rate(benchmark, n)


def _positive(*values):
    return all(math.isfinite(v) and v > 0 for v in values)


@pytest.mark.parametrize("problem", PROBLEMS, ids=lambda p: p.key)
def test_problem_in_numpy(problem):
    """The numpy prior and likelihood are those of the crashmc problem: the evidence is likely
    at the truth, and the numpy sampler's posterior median of v1 agrees with crashmc's."""
    x = problem.draw(np.random.default_rng(0), 1000)
    assert all(v.shape == (1000,) and np.isfinite(v).all() for v in x.values())
    r = bi.numpy_is(problem, 0.0, 0, chunk=1 << 14)
    assert r["chunks"] == 2 and r["samples"] == 2 << 14 and _positive(r["ess"], r["time"])
    q, se, mean, mean_se = bi.weighted_errors(r["v1"], r["w"])
    assert np.all(np.diff(q) > 0) and _positive(*se, mean_se)
    post = infer.run("momentum", problem.prior(), problem.items(), n=2 * 10**5, seed=1, warn=False)
    assert abs(post.quantile("v1", 0.5) - q[1]) < 5 * (se[1] + post.quantile_se("v1", 0.5))


def test_scaling_and_numpy_sections():
    a = bi.scaling(PROBLEMS, TINY)
    assert [r["problem"] for r in a] == ["tight", "tight", "velocities", "velocities"]
    for r in a:
        assert r["n"] in (20_000, 80_000)
        assert _positive(r["evals"], r["time"], r["ess"], r["ess_per_s"], r["forward_per_s"], r["ess_per_s_over_forward"])
    b, runs = bi.numpy_section(PROBLEMS, a, 0.0, chunk=1 << 12)
    assert set(runs) == {"tight", "velocities"}
    for r in b:
        assert _positive(r["samples"], r["time"], r["ess"], r["ess_per_s"], *r["crashmc_over_numpy"].values())
        assert set(r["ess_at_n"]) == {20_000, 80_000}


def test_scaling_suite(tmp_path, capsys):
    path = tmp_path / "scaling.json"
    out = bi.scaling_suite(
        TINY, numpy_seconds=0.0, numpy_chunk=1 << 12, target=0.5 * MPH, emcee_budget=64 * 40, pyabc_budget=1000, json_path=path
    )
    text = capsys.readouterr().out
    assert (
        sum(line.startswith("|---|") for line in text.splitlines()) == 4
        and "crashmc ESS/s ÷ numpy ESS/s" in text
        and "time ÷ crashmc's" in text
        and "SPEED_MOVES" in text
    )
    saved = json.loads(path.read_text())
    assert saved["scale"] == TINY and [r["proposals"] for r in saved["speeds"]] == list(bi.SPEED_PROPOSALS)
    timed = [r for r in out["precision"] if "time" in r]
    assert {r["method"] for r in timed} >= {"crashmc.infer", "numpy importance sampler"}
    for r in timed:
        assert _positive(r["time"], r["se"], r["measured_time"]) and r["evals"] > 0
    for r in out["precision"]:
        if r["method"] == "crashmc.infer":
            assert r["se"] <= 0.5 * MPH or "budget" in r["how"]


def test_speeds(capsys):
    rows = bi.speeds(n=200_000, rounds=1)
    assert [r["proposals"] for r in rows] == ["prior", "fitted", "moves"]
    for r in rows:
        assert len(r["rates"]) == 1 and r["evals"] > 0 and _positive(r["best"], r["relative"], r["constant"])
    assert rows[0]["relative"] == 1.0 and rows[0]["constant"] == 1.0
    text = bi.speeds_table(rows)
    print(text)
    assert text.count("\n| ") == 4 and "SPEED_FITTED" in text


def test_scaling_delegation(capsys):
    """bench_infer.py --scaling runs bench_infer_scaling.py with the other arguments."""
    with pytest.raises(SystemExit):
        bench_infer.main(["--scaling", "--help"])
    assert "--speeds" in capsys.readouterr().out
