"""The reconstruction problems the benchmarks share (bench_infer.py, bench_infer_scaling.py,
test_bench_infer.py), each with its crashmc version (prior, evidence items) and its numpy
version (the prior's draws, the evidence's log-likelihood, emcee's log density, pyabc's model),
and the emcee and pyabc runners on them.

The tight-evidence problem (``TIGHT``): the momentum model (numpy_baseline.py has the same kernel
in numpy) with v1 ~ N(13, 3), v2 ~ N(11, 3) m/s, theta_n ~ N(0.3, 0.1) rad uncertain, and vehicle
2's run-out distance ~ N(d, 0.3) m truncated at 0 and drag ~ N(0.7, 0.05) (5 latent normals);
evidence: a recorder's ΔV_1 ± 0.25 m/s and vehicle 2's run-out (speed ± 0.3 m/s, direction
± 0.05 rad), simulated from a true crash. ``weak_items`` is weaker evidence on the same prior,
which the weighted engine carries.

The velocities problem (``VELOCITIES_PROBLEM``): v1, v2 ~ U(2, 30) m/s, e ~ U(0.05, 0.4),
theta_n ~ N(0.3, 0.1) rad, the rest of GEOM fixed, with five Gaussian observations simulated
(errors drawn once) from the true crash VTRUE: the four post-impact velocity components
± 1.5 mph and ΔV_1 ± 2 mph.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from crashmc import infer, mc  # noqa: E402
from crashmc.units import MPH  # noqa: E402

import numpy_baseline as nb  # noqa: E402

G = 9.80665
GEOM = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.25, x1=0.3, y1=1.9, x2=-0.2, y2=1.9, theta=-2.4, e=0.1)
MEAN = np.array([13.0, 11.0, 0.3])
SD = np.array([3.0, 3.0, 0.1])
TRUE = dict(v1=14.5, v2=9.0, theta_n=0.32)


def forward(v1, v2, theta_n, e=None):
    g = GEOM
    e = g["e"] if e is None else e
    return nb.momentum(
        g["m1"], g["m2"], g["k1"], g["k2"], g["x1"], g["y1"], g["x2"], g["y2"], g["theta"], v1, v2, 0.0, 0.0, theta_n, e, 1.0
    )


def evidence():
    r = forward(np.array([TRUE["v1"]]), np.array([TRUE["v2"]]), np.array([TRUE["theta_n"]]))
    vx, vy = float(r["v2x_after"][0]), float(r["v2y_after"][0])
    s = math.hypot(vx, vy)
    d = s * s / (2 * 0.7 * G)
    return dict(dv1=float(r["delta_v1"][0]), d=d, phi=math.atan2(-vx, vy))


EV = evidence()


def items():
    return [
        infer.Observe("delta_v1", EV["dv1"], 0.25),
        infer.RunOut(
            2,
            # truncated at 0, as log_prob's d >= 0
            distance=mc.TruncatedNormal(EV["d"], 0.3, 0.0, math.inf),
            drag=mc.Normal(0.7, 0.05),
            direction=EV["phi"],
            direction_sd=0.05,
            speed_sd=0.3,
        ),
    ]


def prior():
    return dict(GEOM, v1=mc.Normal(13.0, 3.0), v2=mc.Normal(11.0, 3.0), theta_n=mc.Normal(0.3, 0.1))


def log_likelihood(v1, v2, tn, d, f):
    """The evidence's Gaussian log-likelihood of items() (-inf where the model refuses the crash)."""
    r = forward(v1, v2, tn)
    ll = -0.5 * ((r["delta_v1"] - EV["dv1"]) / 0.25) ** 2
    s = np.sqrt(np.maximum(2 * f * G * d, 0.0))
    vx, vy = r["v2x_after"], r["v2y_after"]
    ll -= 0.5 * ((np.hypot(vx, vy) - s) / 0.3) ** 2
    dphi = np.angle(np.exp(1j * (np.arctan2(-vx, vy) - EV["phi"])))
    ll -= 0.5 * (dphi / 0.05) ** 2
    ok = np.isfinite(ll) & (d >= 0) & (f > 0)
    return np.where(ok, ll, -np.inf)


def log_prob(z):
    """Log posterior density in the latent normals z (rows: v1, v2, theta_n, distance, drag)."""
    z = np.atleast_2d(z)
    v1, v2, tn = (MEAN + SD * z[:, :3]).T
    d, f = EV["d"] + 0.3 * z[:, 3], 0.7 + 0.05 * z[:, 4]
    return log_likelihood(v1, v2, tn, d, f) - 0.5 * np.sum(z * z, axis=1)


Q = [0.05, 0.5, 0.95]


def stats_from(v1, v2, w=None):
    w = np.ones_like(v1) if w is None else w
    return {n: (np.sum(w * x) / np.sum(w), infer.weighted_quantile(x, w, Q)) for n, x in (("v1", v1), ("v2", v2))}


def posterior_stats(p):
    """A posterior's means and 5/50/95 % quantiles of both speeds, from every draw it holds
    (the weighted engines' statistics of all proposals, not only their kept ones)."""
    return {v: (p.mean(v), np.asarray(p.quantile(v, Q))) for v in ("v1", "v2")}


def run_crashmc(n, seed):
    t = time.perf_counter()
    p = infer.run("momentum", prior(), items(), n=n, seed=seed, warn=False)
    dt = time.perf_counter() - t
    return posterior_stats(p), dt, p.evals


def emcee_chain(problem, n, seed):
    """emcee's ensemble sampler on ``problem`` for about ``n`` evaluations: the kept (v1, v2)
    chain (flat), the integrated autocorrelation times of v1 and v2 (steps), the wall time and
    the evaluations."""
    import emcee

    walkers = 64
    steps = max(40, n // walkers)
    rng = np.random.default_rng(seed)
    t = time.perf_counter()
    np.random.seed(seed)
    # start near the posterior mode: emcee has no tempering, walkers drawn from the prior
    # would mostly sit at zero likelihood
    p0 = problem.start(rng, walkers)
    sampler = emcee.EnsembleSampler(walkers, p0.shape[1], problem.log_prob, vectorize=True)
    sampler.run_mcmc(p0, steps, progress=False)
    chain = sampler.get_chain(discard=steps // 3, flat=True)
    dt = time.perf_counter() - t
    # v1 and v2 are linear in the first two parameters of both problems
    tau = sampler.get_autocorr_time(discard=steps // 3, tol=0)[:2]
    v1, v2 = problem.speeds(chain)
    return v1, v2, tau, dt, walkers * steps


def run_emcee(n, seed):
    v1, v2, _, dt, evals = emcee_chain(TIGHT, n, seed)
    return stats_from(v1, v2), dt, evals


def pyabc_population(problem, n, seed, population=1000):
    """pyabc's ABC-SMC on ``problem`` (single core) for at most ``n`` simulations: the last
    population's (v1, v2) and weights, the wall time and the simulations."""
    import logging
    import tempfile

    import pyabc

    for name in ("ABC", "Epsilon", "Sampler"):
        logging.getLogger(name).setLevel(logging.ERROR)
    np.random.seed(seed)
    pr, model, distance, obs = problem.abc(pyabc)
    db = "sqlite:///" + os.path.join(tempfile.mkdtemp(), "abc.db")
    t = time.perf_counter()
    abc = pyabc.ABCSMC(model, pr, distance, population_size=population, sampler=pyabc.sampler.SingleCoreSampler())
    abc.new(db, obs)
    h = abc.run(minimum_epsilon=1.0, max_total_nr_simulations=n, max_nr_populations=12)
    dt = time.perf_counter() - t
    df, w = h.get_distribution()
    return df["v1"].to_numpy(), df["v2"].to_numpy(), np.asarray(w, dtype=float), dt, int(h.total_nr_simulations)


def run_pyabc(n, seed):
    v1, v2, w, dt, evals = pyabc_population(TIGHT, n, seed)
    return stats_from(v1, v2, w), dt, evals


def tight_abc(pyabc):
    """pyabc's prior, model, distance and observed summaries of items()."""
    obs = {"dv1": EV["dv1"], "speed": math.sqrt(2 * 0.7 * G * EV["d"]), "phi": EV["phi"]}

    def model(p):
        r = forward(np.array([p["v1"]]), np.array([p["v2"]]), np.array([p["theta_n"]]))
        d, f = p["d"], p["f"]
        vx, vy = float(r["v2x_after"][0]), float(r["v2y_after"][0])
        return {
            "dv1": float(r["delta_v1"][0]) + 0.25 * np.random.randn(),
            "speed": math.hypot(vx, vy) + 0.3 * np.random.randn() - (math.sqrt(max(2 * f * G * d, 0)) - obs["speed"]),
            "phi": math.atan2(-vx, vy) + 0.05 * np.random.randn(),
        }

    def distance(x, y):
        return (
            math.sqrt(
                ((x["dv1"] - y["dv1"]) / 0.25) ** 2 + ((x["speed"] - y["speed"]) / 0.3) ** 2 + ((x["phi"] - y["phi"]) / 0.05) ** 2
            )
            if np.isfinite(x["dv1"])
            else math.inf
        )

    pr = pyabc.Distribution(
        v1=pyabc.RV("norm", 13, 3),
        v2=pyabc.RV("norm", 11, 3),
        theta_n=pyabc.RV("norm", 0.3, 0.1),
        d=pyabc.RV("norm", EV["d"], 0.3),
        f=pyabc.RV("norm", 0.7, 0.05),
    )
    return pr, model, distance, obs


def tight_draw(rng, k):
    """k draws of prior() and items()' evidence inputs (the run-out's distance and drag)."""
    d = rng.normal(EV["d"], 0.3, k)
    while (bad := d < 0).any():
        d[bad] = rng.normal(EV["d"], 0.3, int(bad.sum()))
    return dict(
        v1=rng.normal(13.0, 3.0, k), v2=rng.normal(11.0, 3.0, k), theta_n=rng.normal(0.3, 0.1, k), d=d, f=rng.normal(0.7, 0.05, k)
    )


def tight_log_likelihood(x):
    return log_likelihood(x["v1"], x["v2"], x["theta_n"], x["d"], x["f"])


# ---- the second problem: uniform speeds, five Gaussian observations of the post-impact motion
V_RANGE = (2.0, 30.0)
E_RANGE = (0.05, 0.4)
THETA_N = (0.3, 0.1)
VTRUE = dict(v1=14.5, v2=9.0, theta_n=0.32, e=0.15)
VELOCITIES = ("v1x_after", "v1y_after", "v2x_after", "v2y_after")
VEL_SD, DV_SD = 1.5 * MPH, 2.0 * MPH


def velocity_evidence(seed=7):
    """The post-impact velocity components (± 1.5 mph) and ΔV_1 (± 2 mph) of the true crash
    VTRUE, each with its Gaussian error drawn once."""
    r = forward(*(np.array([VTRUE[k]]) for k in ("v1", "v2", "theta_n", "e")))
    rng = np.random.default_rng(seed)
    obs = {k: float(r[k][0]) + VEL_SD * rng.standard_normal() for k in VELOCITIES}
    obs["delta_v1"] = float(r["delta_v1"][0]) + DV_SD * rng.standard_normal()
    return obs


VOBS = velocity_evidence()
VSD = {**{k: VEL_SD for k in VELOCITIES}, "delta_v1": DV_SD}


def velocities_prior():
    return dict(GEOM, v1=mc.Uniform(*V_RANGE), v2=mc.Uniform(*V_RANGE), e=mc.Uniform(*E_RANGE), theta_n=mc.Normal(*THETA_N))


def velocities_items():
    return [infer.Observe(k, VOBS[k], sd) for k, sd in VSD.items()]


def velocities_draw(rng, k):
    return dict(
        v1=rng.uniform(*V_RANGE, k), v2=rng.uniform(*V_RANGE, k), theta_n=rng.normal(*THETA_N, k), e=rng.uniform(*E_RANGE, k)
    )


def velocities_log_likelihood(x):
    r = forward(x["v1"], x["v2"], x["theta_n"], x["e"])
    ll = sum(-0.5 * ((r[k] - VOBS[k]) / sd) ** 2 for k, sd in VSD.items())
    # ΔV_1 is NaN where the model refuses the crash
    return np.where(np.isfinite(ll), ll, -np.inf)


def velocities_log_prob(x):
    """Log posterior density in (v1, v2, theta_n, e)."""
    x = np.atleast_2d(x)
    v1, v2, tn, e = x.T
    inside = (
        (V_RANGE[0] <= v1) & (v1 <= V_RANGE[1]) & (V_RANGE[0] <= v2) & (v2 <= V_RANGE[1]) & (E_RANGE[0] <= e) & (e <= E_RANGE[1])
    )
    with np.errstate(all="ignore"):
        lp = velocities_log_likelihood(dict(v1=v1, v2=v2, theta_n=tn, e=e)) - 0.5 * ((tn - THETA_N[0]) / THETA_N[1]) ** 2
    return np.where(inside, lp, -np.inf)


def velocities_abc(pyabc):
    def model(p):
        r = forward(*(np.array([p[k]]) for k in ("v1", "v2", "theta_n", "e")))
        return {k: float(r[k][0]) + sd * np.random.randn() for k, sd in VSD.items()}

    def distance(x, y):
        d = math.sqrt(sum(((x[k] - y[k]) / sd) ** 2 for k, sd in VSD.items()))
        return d if math.isfinite(d) else math.inf

    pr = pyabc.Distribution(
        v1=pyabc.RV("uniform", V_RANGE[0], V_RANGE[1] - V_RANGE[0]),
        v2=pyabc.RV("uniform", V_RANGE[0], V_RANGE[1] - V_RANGE[0]),
        theta_n=pyabc.RV("norm", *THETA_N),
        e=pyabc.RV("uniform", E_RANGE[0], E_RANGE[1] - E_RANGE[0]),
    )
    return pr, model, distance, dict(VOBS)


@dataclass(frozen=True)
class Problem:
    """A reconstruction in crashmc (prior, items) and the same in numpy: the prior's draws and
    the evidence's log-likelihood (the importance sampler), a log density with a start near its
    mode (emcee) and pyabc's parts."""

    key: str
    label: str
    prior: Callable[[], dict]
    items: Callable[[], list]
    draw: Callable  # (rng, k) -> dict of k draws of every uncertain input
    log_likelihood: Callable  # draws -> log-likelihood (-inf where the model refuses)
    log_prob: Callable  # emcee's vectorized log density of its parameters
    start: Callable  # (rng, walkers) -> emcee's first positions
    speeds: Callable  # emcee's flat chain -> (v1, v2)
    abc: Callable  # pyabc -> (prior, model, distance, observed summaries)


TIGHT = Problem(
    "tight",
    "tight evidence (ΔV_1, run-out)",
    prior,
    items,
    tight_draw,
    tight_log_likelihood,
    log_prob,
    lambda rng, k: rng.standard_normal((k, 5)) * 0.5,
    lambda c: (MEAN[0] + SD[0] * c[:, 0], MEAN[1] + SD[1] * c[:, 1]),
    tight_abc,
)
VELOCITIES_PROBLEM = Problem(
    "velocities",
    "uniform speeds, post-impact velocities and ΔV_1",
    velocities_prior,
    velocities_items,
    velocities_draw,
    velocities_log_likelihood,
    velocities_log_prob,
    lambda rng, k: (
        np.array([VTRUE[n] for n in ("v1", "v2", "theta_n", "e")]) + rng.standard_normal((k, 4)) * [0.3, 0.3, 0.02, 0.02]
    ),
    lambda c: (c[:, 0], c[:, 1]),
    velocities_abc,
)
PROBLEMS = (TIGHT, VELOCITIES_PROBLEM)


def error(st, ref):
    q = np.concatenate([st[n][1] - ref[n][1] for n in ("v1", "v2")])
    return float(np.sqrt(np.mean(q**2)))


def weak_items():
    """Weak evidence, which the weighted engine carries: a crush-based ΔV_1 ± 1 m/s and vehicle
    2's run-out speed ± 1.5 m/s (distance ± 0.5 m, drag ± 0.08)."""
    return [
        infer.Observe("delta_v1", EV["dv1"], 1.0),
        infer.RunOut(2, distance=mc.TruncatedNormal(EV["d"], 0.5, 0.0, math.inf), drag=mc.Normal(0.7, 0.08), speed_sd=1.5),
    ]
