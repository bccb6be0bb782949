"""crashmc.infer's budget and its errors (docs/reconstruction.md): the standard errors a run
reports cover the exact posterior at their nominal rate, two separated modes keep their masses,
a run spends the n evaluations it is given and turns them into effective samples, and
``precision=`` stops a run once its errors are below the targets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crashmc
from crashmc import infer, mc
from crashmc.errors import InputError
from test_infer import momentum_inputs, quadrature

#: the quantiles a run's errors and precision targets are about (with the mean)
Q = np.array([0.05, 0.5, 0.95])
#: ΔV_1 observed (m/s) in test_infer's momentum case: tight (the prior draw's ESS collapses) and weak
TIGHT, WEAK = (6.5, 0.25), (6.5, 3.0)


def grid_quantiles(nodes, density, q):
    """Quantiles of a smooth density known at equally spaced nodes: the trapezoid CDF with its
    Euler-Maclaurin end correction (-h²/12 p'), inverted by Newton's method on each cell's
    cubic Hermite interpolant (F' = p). Both steps are O(h⁴): a plain trapezoid CDF read
    linearly is O(h²), 1e-4 m/s off in the tails of test_infer's 801-point grid."""
    h = nodes[1] - nodes[0]
    p = density / (np.sum(density) * h)
    dp = np.gradient(p, h)
    F = np.concatenate([[0.0], np.cumsum(0.5 * h * (p[1:] + p[:-1]))]) - h * h / 12 * (dp - dp[0])
    F = F / F[-1]
    q = np.atleast_1d(np.asarray(q, dtype=float))
    i = np.clip(np.searchsorted(F, q) - 1, 0, len(p) - 2)
    f0, f1, d0, d1 = F[i], F[i + 1], h * p[i], h * p[i + 1]
    s = (q - f0) / (f1 - f0)
    for _ in range(6):
        val = (2 * s**3 - 3 * s**2 + 1) * f0 + (s**3 - 2 * s**2 + s) * d0 + (3 * s**2 - 2 * s**3) * f1 + (s**3 - s**2) * d1
        slope = (6 * s**2 - 6 * s) * (f0 - f1) + (3 * s**2 - 4 * s + 1) * d0 + (3 * s**2 - 2 * s) * d1
        s = s - (val - q) / slope
    return nodes[i] + s * h


def exact_summary(value, sd):
    """The mean and 5/50/95 % quantiles of v1 and v2 given ΔV_1 = value ± sd, from test_infer's
    quadrature (801 × 801 nodes over ±7 prior sd). On 401 and 1601 nodes (±8 sd) they agree
    with these to 1e-7 m/s: the quadrature is exact next to the smallest error a run reports
    here (0.007 m/s)."""
    v1, v2, w = quadrature(value, sd)
    m = math.isqrt(w.size)
    w = w.reshape(m, m)
    out = {}
    for name, nodes, p in (("v1", v1.reshape(m, m)[:, 0], w.sum(axis=1)), ("v2", v2.reshape(m, m)[0], w.sum(axis=0))):
        out[name] = np.concatenate([[np.sum(p * nodes) / np.sum(p)], grid_quantiles(nodes, p, Q)])
    return out


def estimates_and_errors(post, name):
    """A run's mean and 5/50/95 % quantiles of ``name`` and the standard errors it reports."""
    est = np.concatenate([[post.mean(name)], post.quantile(name, Q)])
    se = np.concatenate([[post.mean_se(name)], post.quantile_se(name, Q)])
    return est, se


@pytest.mark.slow
@pytest.mark.parametrize("evidence", [TIGHT, WEAK], ids=["tight", "weak"])
def test_reported_errors_cover_the_truth_at_their_nominal_rate(evidence):
    """100 seeds at n = 2e5 against the quadrature posterior: z = (estimate - truth) / se for
    the mean and 5/50/95 % quantiles of v1 and v2 (800 per case).

    With honest errors z is N(0, 1) (an error from many draws: P(|z| ≤ 2) = 0.954, E z² = 1) or
    Student's t with 15 degrees of freedom (the spread of 16 islands: 0.936, 15/13 = 1.15). The
    8 values of a seed are correlated (a speed's mean and median by 0.8, v1's and v2's by up
    to -0.9 on the tight evidence's ridge), so the 800 carry about as much as 300 independent
    ones: binomial sd sqrt(0.95 · 0.05 / 300) = 0.013 (resampling the seeds measured 0.012
    tight, 0.010 weak). [0.90, 0.99] is 3 sd beyond either honest rate: errors stated at 0.8
    times the true ones (|z| ≤ 2 then holds 0.89) fail it, as do errors from many draws stated
    1.35 times too large (0.993). E z² has sd 0.09 (tight) and 0.07 (weak) by the same
    resampling; [0.6, 1.6] is over 4 sd from 1 and 1.15, and errors at 0.75 times the true ones
    (E z² × 1.78) or 1.3 times them (× 0.59) fail it. A quantity biased by half its error fails
    the last check: the mean of 100 z has sd 0.11, 0.4 is 3.7 sd."""
    value, sd = evidence
    truth = exact_summary(value, sd)
    z = []
    for seed in range(100):
        post = infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", value, sd)], n=200_000, seed=seed)
        row = []
        for name in ("v1", "v2"):
            est, se = estimates_and_errors(post, name)
            assert np.all(np.isfinite(se) & (se > 0)), (seed, name, se)
            row.append((est - truth[name]) / se)
        z.append(np.concatenate(row))
    z = np.array(z)
    inside, z2 = float(np.mean(np.abs(z) <= 2)), float(np.mean(z**2))
    where = f"{post.engine} engine: P(|z| <= 2) = {inside:.3f}, mean z² = {z2:.3f}"
    assert 0.90 <= inside <= 0.99, where
    assert 0.6 <= z2 <= 1.6, where
    labels = [f"{name} {s}" for name in ("v1", "v2") for s in ("mean", "q05", "q50", "q95")]
    bias = dict(zip(labels, np.round(z.mean(axis=0), 3)))
    assert max(abs(b) for b in bias.values()) <= 0.4, (where, bias)


#: A frictionless (mu = 0) head-on impact on the line of centres (contact points on both
#: vehicles' centrelines): only the normal impulse acts, and ΔV_1 depends on theta_n through
#: cos(theta_n) and sin²(theta_n) alone, the same for ±theta_n (at v1 = 15 m/s: 13.28 m/s at 0,
#: 8.18 at ±0.4, 5.37 at ±0.6).
HEAD_ON = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.25, x1=0.0, y1=2.3, x2=0.0, y2=2.3, theta=math.pi, v2=10.0, e=0.1, mu=0.0)
#: v1 ~ N(15, 1.5), theta_n ~ N(0.2, 0.5) (off centre: the modes' masses differ), ΔV_1 = 8.2 ± 0.2
HEAD_ON_V1, HEAD_ON_THETA_N, HEAD_ON_DV1 = (15.0, 1.5), (0.2, 0.5), (8.2, 0.2)


def head_on_quadrature():
    """The posterior of theta_n on a grid over (v1, theta_n): v1 over ±8 prior sd (801 nodes),
    theta_n over [-1.5, 1.5] rad (3001 nodes, 1/33 of a mode's sd). Past 1.5 rad ΔV_1 is below
    1 m/s for any v1 on the grid, so no mass lies off it. On 1601 × 6001 nodes P(theta_n > 0)
    and the modes' means agree with these to 1e-11."""
    v1 = HEAD_ON_V1[0] + HEAD_ON_V1[1] * np.linspace(-8.0, 8.0, 801)
    theta_n = np.linspace(-1.5, 1.5, 3001)
    v, t = (a.ravel() for a in np.meshgrid(v1, theta_n, indexing="ij"))
    g = HEAD_ON
    r = crashmc.momentum(
        g["m1"],
        g["m2"],
        g["k1"],
        g["k2"],
        g["x1"],
        g["y1"],
        g["x2"],
        g["y2"],
        g["theta"],
        v,
        g["v2"],
        theta_n=t,
        e=g["e"],
        mu=g["mu"],
    )
    ok = np.isin(r.status, [int(crashmc.Status.OK), int(crashmc.Status.ILL_CONDITIONED)])
    (m1, s1), (mt, st), (value, sd) = HEAD_ON_V1, HEAD_ON_THETA_N, HEAD_ON_DV1
    log_w = -0.5 * (((v - m1) / s1) ** 2 + ((t - mt) / st) ** 2 + ((r.delta_v1 - value) / sd) ** 2)
    w = np.where(ok & np.isfinite(log_w), np.exp(log_w), 0.0).reshape(len(v1), len(theta_n)).sum(axis=0)
    return theta_n, w / w.sum()


@pytest.mark.slow
def test_two_separated_modes_keep_their_masses():
    """theta_n's posterior has two modes near ±0.395 rad (sd 0.033 each) with masses 0.65 and
    0.35, and less than 1e-4 of the mass between them: no sampler crosses, so the masses are
    whatever the run gave each mode. 8 seeds at n = 1e6 against quadrature.

    Each run: P(theta_n > 0) within 4 of its own reported error. The mean of theta_n is
    E_- + P (E_+ - E_-), and the modes' means E_± vary between runs over ten times less than
    P (E_+ - E_-) does, so mean_se(theta_n) / (E_+ - E_-) is the run's error of P (high by
    under 1 %: it also holds E_±'s).
    Over the 8 runs (independent seeds): the mean of P and of each mode's mean within 4 of their
    spread's standard error (Student's t, 7 degrees of freedom: exceeded with probability
    0.005), and the reported error of P within [0.4, 2.5] of the spread (an sd from 8 runs is
    good to about 25 %), so errors stated too large fail too."""
    theta_n, p = head_on_quadrature()
    pos = theta_n > 0
    exact_p = float(p[pos].sum())
    exact_plus, exact_minus = (float(np.sum(p[s] * theta_n[s]) / np.sum(p[s])) for s in (pos, ~pos))
    exact_mean = float(np.sum(p * theta_n))
    # the case is what it claims: two modes, unequal masses, nothing between them
    assert p[np.abs(theta_n) < 0.2].sum() < 1e-4 and 0.6 < exact_p < 0.7, (p[np.abs(theta_n) < 0.2].sum(), exact_p)
    inputs = dict(HEAD_ON, v1=mc.Normal(*HEAD_ON_V1), theta_n=mc.Normal(*HEAD_ON_THETA_N))
    rows = []
    for seed in range(8):
        post = infer.run("momentum", inputs, [infer.Observe("delta_v1", *HEAD_ON_DV1)], n=1_000_000, seed=seed)
        s = post.samples(resample=False)
        x, w = s["theta_n"], s["weight"]
        plus, minus = (float(np.sum(w[k] * x[k]) / np.sum(w[k])) for k in (x > 0, x < 0))
        mass = 1.0 - post.cdf("theta_n", 0.0)
        se = post.mean_se("theta_n") / (exact_plus - exact_minus)
        assert abs(mass - exact_p) <= 4 * se, (seed, post.engine, mass, exact_p, se)
        assert abs(post.mean("theta_n") - exact_mean) <= 4 * post.mean_se("theta_n"), (seed, post.mean("theta_n"), exact_mean)
        rows.append((mass, plus, minus, se))
    rows = np.array(rows)
    spread = rows[:, :3].std(axis=0, ddof=1)
    for k, (label, exact) in enumerate(
        (("P(theta_n > 0)", exact_p), ("E[theta_n | +]", exact_plus), ("E[theta_n | -]", exact_minus))
    ):
        assert abs(rows[:, k].mean() - exact) <= 4 * spread[k] / math.sqrt(len(rows)), (label, rows[:, k], exact)
    ratio = rows[:, 3].mean() / spread[0]
    assert 0.4 <= ratio <= 2.5, (ratio, rows[:, 3], rows[:, 0])


@pytest.mark.parametrize("evidence", [TIGHT, WEAK], ids=["tight", "weak"])
def test_n_means_n(evidence):
    """A run spends the budget it is given, within 5 %, whatever the engine: with tight
    evidence too, not only the weighted engine's weak evidence."""
    for n in (200_000, 1_000_000):
        post = infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", *evidence)], n=n, seed=2)
        assert abs(post.evals - n) <= 0.05 * n, (n, post.engine, post.evals)


def test_ess_grows_in_proportion_to_n():
    """Four times the budget buys (nearly) four times the effective sample size, also past the
    65536 particles a tempered system holds (n = 2e6 and 8e6, tight evidence)."""
    ev = [infer.Observe("delta_v1", *TIGHT)]
    small = infer.run("momentum", momentum_inputs(), ev, n=2_000_000, seed=3)
    large = infer.run("momentum", momentum_inputs(), ev, n=8_000_000, seed=3)
    assert large.ess >= 3 * small.ess, (small.engine, small.ess, large.engine, large.ess)


def test_precision_stops_when_the_errors_are_below_the_targets():
    """precision= ends a run once the errors of the named quantities' mean and 5/50/95 %
    quantiles are all below their targets (m/s): a loose target well before n, with every error
    below it; an unreachable one spends n, warns, and says so."""
    ev = [infer.Observe("delta_v1", *TIGHT)]
    n, target = 10_000_000, 0.05
    post = infer.run("momentum", momentum_inputs(), ev, n=n, seed=4, precision={"v1": target, "v2": target})
    assert post.evals < 0.5 * n, post.evals
    assert post.info["precision_reached"]
    for name in ("v1", "v2"):
        _, se = estimates_and_errors(post, name)
        assert np.all(se <= target), (name, se)
    n = 400_000
    with pytest.warns(infer.ReconstructionWarning):
        post = infer.run("momentum", momentum_inputs(), ev, n=n, seed=4, precision={"v1": 1e-4, "v2": 1e-4})
    assert abs(post.evals - n) <= 0.05 * n, post.evals
    assert not post.info["precision_reached"]


@pytest.mark.parametrize(
    "precision",
    [
        {"v9": 0.1},
        {"v1": 0.0},
        {"v1": -0.1},
        {"v1": math.nan},
        {"v1": math.inf},
        {"v1": 0.1, "delta_v9": 0.1},
        {"v1": "0.1 mph"},
        {"v1": True},
        {},
        [("v1", 0.1)],
    ],
    ids=["unknown", "zero", "negative", "nan", "inf", "unknown-second", "string", "bool", "empty", "not-a-mapping"],
)
def test_precision_is_refused_for_unknown_names_or_bad_values(precision):
    """A target for a quantity the reconstruction does not have, or one that is not a finite
    error > 0, is an InputError naming precision, before any work."""
    with pytest.raises(InputError) as exc:
        infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", *TIGHT)], n=10_000, seed=1, precision=precision)
    assert "precision" in exc.value.arg, (exc.value.arg, exc.value.rule)


def test_an_unknown_way_to_spend_the_budget_is_refused():
    with pytest.raises(InputError, match="proposals") as exc:
        infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", *TIGHT)], n=10_000, seed=1, proposals="fast")
    assert "auto" in exc.value.rule and exc.value.arg == "proposals"


def test_precision_takes_quantities_and_warns_of_a_target_no_run_can_miss():
    """A pint quantity converts by the quantity's kind (another dimension is refused by name);
    a target as large as the posterior sd (a value meant in other units, say) warns."""
    pint = pytest.importorskip("pint")
    u = pint.UnitRegistry()
    ev = [infer.Observe("delta_v1", *TIGHT)]
    post = infer.run("momentum", momentum_inputs(), ev, n=200_000, seed=5, precision={"v1": 0.05 * u.mph}, warn=False)
    assert post.info["precision_reached"] and post.quantile_se("v1", 0.5) <= 0.05 * 0.44704
    with pytest.raises(InputError, match=r"precision\['v1'\] must be a speed"):
        infer.run("momentum", momentum_inputs(), ev, n=10_000, seed=1, precision={"v1": 0.02 * u.meter})
    with pytest.warns(infer.ReconstructionWarning, match=r"precision\['v1'\] = 500 \(SI\) is not below v1's posterior sd"):
        infer.run("momentum", momentum_inputs(), ev, n=200_000, seed=5, precision={"v1": 500.0})
