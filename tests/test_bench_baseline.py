"""The numpy baseline of benches/ computes what crashmc computes (so the benchmark ratios
compare the same equations)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import crashmc

from conftest import CRASH3_VEHICLES, random_momentum_inputs

_spec = importlib.util.spec_from_file_location("numpy_baseline", Path(__file__).parents[1] / "benches" / "numpy_baseline.py")
baseline = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(baseline)


def test_momentum_baseline_equals_crashmc(rng):
    s = random_momentum_inputs(rng, 20_000)
    s["mu_frac"] = rng.uniform(0, 1, 20_000)
    r = crashmc.momentum(**s)
    b = baseline.momentum(**s)
    ok = r.status == crashmc.Status.OK
    for f in ("delta_v1", "delta_v2", "energy_loss", "v1x_after", "omega2_after"):
        np.testing.assert_allclose(b[f][ok], getattr(r, f)[ok], rtol=1e-8, atol=1e-8)
    assert np.array_equal(np.isnan(b["delta_v1"]), ~ok)


def test_energy_baseline_equals_crashmc(rng):
    s = random_momentum_inputs(rng, 20_000)
    keys = ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta", "omega1", "omega2")
    args = {k: s[k] for k in keys}
    en, te, e = rng.uniform(0, 5e5, 20_000), rng.uniform(-3, 3, 20_000), rng.uniform(0, 0.9, 20_000)
    r = crashmc.energy(**args, energy=en, theta_e=te, e=e)
    b = baseline.energy(**args, energy=en, theta_e=te, e=e)
    for f in ("v1", "v2", "delta_v1", "delta_v2p", "omega1_after", "v2y_after"):
        np.testing.assert_allclose(b[f], getattr(r, f), rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("n", [1, 1000])
def test_crash3_baseline_equals_crashmc(rng, n):
    d = np.array([0.05, 0.25, 0.40, 0.42, 0.30, 0.10]) * rng.uniform(0.5, 1.5, (n, 1))
    w = np.linspace(0, 1.7, 6)
    kw = dict(CRASH3_VEHICLES, theta_e=rng.uniform(0, 0.4, n), e=0.1)
    r = crashmc.crash3(d, w, d[::-1], w, **kw)
    # the baseline's front crushes take no distances to the rear (b1, b2)
    b = baseline.crash3(d, w, d[::-1], w, **{k: v for k, v in kw.items() if k not in ("b1", "b2", "face1", "face2")})
    for f in ("energy1", "energy2", "x1", "y2", "delta_v1", "v1", "v2"):
        np.testing.assert_allclose(b[f], getattr(r, f), rtol=1e-9)
