"""The reconstruction engines (crashmc.infer: tempered SMC in the core on the tight-evidence
momentum reconstruction of bench_infer.py, a recorder's ΔV and a run-out; the weighted engine
on its weak evidence), beside the forward Monte Carlo engine on the same prior: one table per
budget. bench_infer.py compares it with
emcee and pyabc at equal accuracy.

    python -m pytest benches/test_bench_infer.py --benchmark-only
"""

from __future__ import annotations

import pytest

from bench_infer import items, prior, weak_items
from crashmc import infer, mc

from conftest import bench_param, record_rate, size_label

SIZES = (200_000,)
IMPLS = ("crashmc.mc.run (forward, no evidence)", "crashmc.infer.run", "crashmc.infer.run (weak evidence: weighted engine)")

PARAMS = [bench_param(n, group=f"reconstruction, momentum, n={size_label(n)}", impl=impl) for n in SIZES for impl in IMPLS]


@pytest.mark.parametrize("n, impl", PARAMS)
def test_reconstruction(benchmark, n, impl):
    if impl.startswith("crashmc.mc.run"):
        result = benchmark(mc.run, "momentum", prior(), n=n, seed=1)
        assert result.n == n
    elif impl.endswith("weighted engine)"):
        post = benchmark(infer.run, "momentum", prior(), weak_items(), n=n, seed=1, warn=False)
        assert post.engine == "weighted" and post.evals == n
    else:
        post = benchmark(infer.run, "momentum", prior(), items(), n=n, seed=1, warn=False)
        assert post.ess > 100
    record_rate(benchmark, n)
