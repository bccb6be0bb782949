"""Reconstruction benchmark: crashmc.infer against emcee and pyabc on one tight-evidence
reconstruction, and the weighted engine's proposals/s against the forward engine's samples/s;
with ``--scaling``, crashmc.infer's effective samples against its budget and the time to a
precision, against a numpy importance sampler, emcee and pyabc, on two reconstructions.

    python benches/bench_infer.py [--reps 5] [--quick] [--rounds 7] [--throughput-only]
    python benches/bench_infer.py --scaling [--quick] [--json PATH] [--numpy-seconds 6]
        [--precision-mph 0.05] [--skip-emcee] [--skip-pyabc]

The problem: the momentum model (benches/numpy_baseline.py has the same kernel in numpy) with
v1 ~ N(13, 3), v2 ~ N(11, 3) m/s, theta_n ~ N(0.3, 0.1) rad uncertain, and vehicle 2's run-out
distance ~ N(d, 0.3) m truncated at 0 and drag ~ N(0.7, 0.05) (5 latent normals); evidence: a recorder's
ΔV_1 ± 0.25 m/s and vehicle 2's run-out (speed ± 0.3 m/s, direction ± 0.05 rad), simulated
from a true crash. The reference posterior pools 8 independent crashmc.infer runs of 65536 particles
(an independent check of the same code, not of its bias: the exactness tests cover that).

Accuracy: the RMS error of the posterior 5/50/95 % quantiles of v1 and v2 against the reference
over ``reps`` seeds. Effective samples: n_eff = mean over (v1, v2) of posterior variance /
MSE of the posterior mean (the number of independent posterior draws that would give the same
error); effective samples per second = n_eff / wall time.

Throughput: the weighted engine (weak evidence: ``weak_items``) against the forward engine
(``mc.run``) on the same model, in alternating rounds (see ``throughput``).

``--scaling`` runs three sections in one process on two problems (``PROBLEMS``): the tight
evidence above, and "velocities": v1, v2 ~ U(2, 30) m/s, e ~ U(0.05, 0.4), theta_n ~ N(0.3, 0.1)
rad, the rest of GEOM fixed, with five Gaussian observations simulated (errors drawn once) from
the true crash VTRUE: the four post-impact velocity components ± 1.5 mph and ΔV_1 ± 2 mph.

A. Scaling: crashmc.infer at n = 2·10⁷ and 8·10⁷ (``--quick``: n/20): evaluations, wall time,
   ESS, ESS per evaluation and per second, ESS(8·10⁷) / ESS(2·10⁷); mc.run on the same model
   and prior timed beside it (samples/s), and crashmc's ESS/s over the forward samples/s.
B. A numpy importance sampler from the prior (the same model: numpy_baseline.momentum, the
   prior's draws and the evidence's Gaussian log-likelihoods in numpy, chunks of 2^18 draws so
   memory is flat): run for ``--numpy-seconds`` per problem, ESS = (Σw)²/Σw², ESS/s, and
   crashmc's ESS/s over it. Its ESS at crashmc's budgets is extrapolated (ESS ∝ draws).
C. Time until the standard errors of the 5/50/95 % quantiles and the mean of v1 and v2 are
   all below ``--precision-mph``: crashmc.infer measured (``precision=``, budget 10⁹); the
   numpy sampler extrapolated from its run of section B with its delta-method errors
   (se ∝ 1/sqrt(ESS), so time ∝ se²); emcee (64 walkers, 2·10⁵ evaluations) from the
   integrated autocorrelation times of v1 and v2 (emcee's get_autocorr_time: the chain's
   errors are the iid errors times sqrt(τ)); pyabc (2·10⁴ simulations) from the delta method
   over its last population's weights, its ABC tolerance's bias not counted. The extrapolated
   rows assume se ∝ 1/sqrt(time), and say so in the table. emcee and pyabc rows read
   "not installed" when they are not.

Each section prints a markdown table (docs/reconstruction.md, Performance); ``--json PATH``
writes their numbers.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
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


def run_crashmc(n, seed):
    t = time.perf_counter()
    p = infer.run("momentum", prior(), items(), n=n, seed=seed, warn=False)
    dt = time.perf_counter() - t
    s = p.samples(resample=False)
    return stats_from(s["v1"], s["v2"], s["weight"]), dt, p.evals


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


def throughput(rounds: int, quick: bool = False) -> None:
    """Proposals per second of the weighted engine against samples per second of the forward
    engine on the same model and seed, in alternating rounds (best and median of the rounds'
    ratios): the engines alone (the core's runs of blocks, through the same local driver, after
    each has built its study), and whole calls (infer.run, its pilot system and kept proposals
    included, against mc.run). The tempered engine on the tight evidence is timed alongside."""
    from crashmc import _core
    from crashmc._drivers import run_local
    from crashmc.infer.evidence import compile_evidence
    from crashmc.infer.tempered import core_problem
    from crashmc.infer.weighted import WeightedPlan, run_weighted
    from crashmc.mc import FORWARD_CHECKPOINT
    from crashmc.mc.plan import DEFAULT_ACCEPT, RECONSTRUCTION_OUTPUTS, make_plan, status_codes

    plan = make_plan("momentum", prior(), n=1, seed=0, outputs="all")
    ins, outs = list(plan.input_names), list(plan.outputs)
    comp = compile_evidence("momentum", ins, outs, weak_items())
    spec = (plan, comp, tuple(status_codes(DEFAULT_ACCEPT)))
    ni = len(ins)
    # what infer.run follows: the inputs, the reconstruction's outputs, those the evidence reads
    read = set(core_problem(*spec).outputs_read) | {outs.index(o) for o in RECONSTRUCTION_OUTPUTS["momentum"]}
    cols = (*range(ni), *(ni + k for k in sorted(read)))
    print(f"{'n':>12}{'weighted M/s':>14}{'forward M/s':>13}{'ratio best':>12}{'ratio median':>14}   (engines alone)")
    for n in (4 * 10**6,) if quick else (4 * 10**6, 4 * 10**7):
        wp = WeightedPlan(spec, cols, n=n, seed=1, keep=1 << 14)
        weighted, fplan = wp.study(), make_plan("momentum", prior(), n=n, seed=1)
        study = fplan.study()
        tw, tf = [], []
        for _ in range(rounds):
            t = time.perf_counter()
            run_weighted(wp, weighted, threads=None)
            tw.append(time.perf_counter() - t)
            t = time.perf_counter()
            run_local(
                fplan,
                study,
                threads=None,
                progress=False,
                checkpoint=None,
                blocks_per_call=None,
                decode=_core.McAccumulator.from_bytes,
                kind=FORWARD_CHECKPOINT,
                desc="",
            )
            tf.append(time.perf_counter() - t)
        tw, tf = np.array(tw), np.array(tf)
        print(
            f"{n:>12,}{n / tw.min() / 1e6:>14.1f}{n / tf.min() / 1e6:>13.1f}{tf.min() / tw.min():>12.2f}{np.median(tf / tw):>14.2f}"
        )
    print(f"{'n':>12}{'infer.run M/s':>14}{'mc.run M/s':>13}{'ratio best':>12}{'ratio median':>14}   (whole calls)")
    for n in (4 * 10**6,) if quick else (4 * 10**6, 4 * 10**7):
        tw, tf, evals = [], [], 0
        for _ in range(rounds):
            t = time.perf_counter()
            post = infer.run("momentum", prior(), weak_items(), n=n, seed=1, warn=False)
            tw.append(time.perf_counter() - t)
            t = time.perf_counter()
            mc.run("momentum", prior(), n=n, seed=1)
            tf.append(time.perf_counter() - t)
            evals = post.evals
        assert post.engine == "weighted", "the weak evidence must run the weighted engine"
        rw, rf = evals / np.array(tw), n / np.array(tf)
        print(f"{n:>12,}{rw.max() / 1e6:>14.1f}{rf.max() / 1e6:>13.1f}{rw.max() / rf.max():>12.2f}{np.median(rw / rf):>14.2f}")
    n = 4 * 10**6
    t = time.perf_counter()
    p2 = infer.run("momentum", prior(), items(), n=n, seed=1, warn=False)
    dt_t = time.perf_counter() - t
    t = time.perf_counter()
    mc.run("momentum", prior(), n=n, seed=1)
    fwd = n / (time.perf_counter() - t)
    print(
        f"tempered engine (tight evidence, {p2.evals:,} evaluations): {p2.evals / dt_t / 1e6:.2f} M/s "
        f"({p2.evals / dt_t / fwd:.2f}x forward mc.run, {fwd / 1e6:.1f} M samples/s)"
    )


# ---- scaling, the numpy importance sampler and time to a precision (--scaling) ---------------
#: crashmc's budgets of the scaling section (times ``scale``)
SCALING_N = (2 * 10**7, 8 * 10**7)
#: the numpy sampler's chunk of draws, and the log weights below its largest it drops (e^-30)
NUMPY_CHUNK = 1 << 18
KEEP_LOG = 30.0


def sci(n: float) -> str:
    """2·10⁷ for 2e7; other numbers with thousands separators."""
    n = int(round(n))
    e = len(str(abs(n))) - 1
    m, r = divmod(n, 10**e) if n else (0, 1)
    if e >= 4 and r == 0:
        return ("" if m == 1 else f"{m}·") + "10" + str(e).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"{n:,}"


def markdown(header, rows) -> str:
    """A markdown table."""
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)])


def weighted_errors(x, w):
    """The Q quantiles and the mean of a weighted sample with their standard errors by the delta
    method (as the weighted engine's quantile_se): the error of the probability below a quantile,
    sqrt(Σ w² (1{x ≤ x_q} - q)²) / Σ w, over the density there from the quantiles at q ± δ
    (δ = min(0.02, q/2, (1 - q)/2)); the mean's sqrt(Σ w² (x - mean)²) / Σ w."""
    sw = w.sum()
    mean = float(np.sum(w * x) / sw)
    mean_se = float(np.sqrt(np.sum(w * w * (x - mean) ** 2)) / sw)
    qs = infer.weighted_quantile(x, w, Q)
    se = []
    for q, xq in zip(Q, qs):
        d = min(0.02, q / 2, (1 - q) / 2)
        lo, hi = infer.weighted_quantile(x, w, [q - d, q + d])
        prob_se = np.sqrt(np.sum(w * w * ((x <= xq) - q) ** 2)) / sw
        se.append(float(prob_se * (hi - lo) / (2 * d)))
    return qs, np.array(se), mean, mean_se


def worst_se(v1, v2, w, inflation=(1.0, 1.0)) -> float:
    """The largest standard error of the 5/50/95 % quantiles and mean of v1 and v2 (each times
    its ``inflation``: the square root of an autocorrelation time)."""
    out = 0.0
    for x, k in zip((v1, v2), inflation):
        _, se, _, mse = weighted_errors(x, w)
        out = max(out, k * float(se.max()), k * mse)
    return out


def numpy_is(problem, seconds, seed, chunk=NUMPY_CHUNK):
    """Importance sampling from the prior in numpy: chunks of ``chunk`` prior draws weighted by
    the evidence's likelihood until ``seconds`` have passed (at least two chunks). Memory is flat
    in the chunks but for the kept (v1, v2, log weight): those within e^-30 of the largest
    weight, which the quantiles need."""
    rng = np.random.default_rng(seed)
    top, sw, sw2, kept, chunks = -np.inf, 0.0, 0.0, [], 0
    t = time.perf_counter()
    with np.errstate(all="ignore"):
        while chunks < 2 or time.perf_counter() - t < seconds:
            x = problem.draw(rng, chunk)
            ll = problem.log_likelihood(x)
            m = float(ll.max())
            if m > top:
                sw, sw2, top = sw * math.exp(top - m), sw2 * math.exp(2 * (top - m)), m
            w = np.exp(ll - top)
            sw += float(w.sum())
            sw2 += float(np.dot(w, w))
            k = ll > top - KEEP_LOG
            kept.append((ll[k], x["v1"][k], x["v2"][k]))
            chunks += 1
    dt = time.perf_counter() - t
    ll, v1, v2 = (np.concatenate(c) for c in zip(*kept))
    return dict(samples=chunks * chunk, chunks=chunks, time=dt, ess=sw * sw / sw2, v1=v1, v2=v2, w=np.exp(ll - top))


def scaling(problems, scale=1.0, seed=1):
    """Section A: crashmc.infer at each of SCALING_N (times ``scale``) with mc.run on the same
    model and prior timed beside it."""
    rows = []
    for p in problems:
        base = None
        # warm-up calls: a process's first calls build the engines' tables and pools
        mc.run("momentum", p.prior(), n=10**4, seed=seed)
        infer.run("momentum", p.prior(), p.items(), n=10**4, seed=seed, warn=False)
        for n0 in SCALING_N:
            n = max(int(n0 * scale), 10**4)
            t = time.perf_counter()
            mc.run("momentum", p.prior(), n=n, seed=seed)
            tf = time.perf_counter() - t
            t = time.perf_counter()
            post = infer.run("momentum", p.prior(), p.items(), n=n, seed=seed, warn=False)
            dt = time.perf_counter() - t
            base = post.ess if base is None else base
            rows.append(
                dict(
                    problem=p.key,
                    n=n,
                    engine=post.engine,
                    evals=int(post.evals),
                    time=dt,
                    ess=float(post.ess),
                    ess_per_eval=post.ess / post.evals,
                    ess_per_s=post.ess / dt,
                    forward_per_s=n / tf,
                    ess_per_s_over_forward=post.ess / dt / (n / tf),
                    ess_growth=post.ess / base,
                )
            )
    return rows


def numpy_section(problems, scaling_rows, seconds, seed=2, chunk=NUMPY_CHUNK):
    """Section B: the numpy importance sampler on each problem, its ESS/s against crashmc's at
    each budget of ``scaling_rows``. Returns the rows and the runs (for section C)."""
    rows, runs = [], {}
    for p in problems:
        r = runs[p.key] = numpy_is(p, seconds, seed, chunk)
        rate = r["ess"] / r["time"]
        ours = [s for s in scaling_rows if s["problem"] == p.key]
        rows.append(
            dict(
                problem=p.key,
                samples=r["samples"],
                time=r["time"],
                samples_per_s=r["samples"] / r["time"],
                ess=r["ess"],
                ess_per_sample=r["ess"] / r["samples"],
                ess_per_s=rate,
                # ESS grows in proportion to the draws: at crashmc's budgets, extrapolated
                ess_at_n={s["n"]: r["ess"] / r["samples"] * s["n"] for s in ours},
                crashmc_over_numpy={s["n"]: s["ess_per_s"] / rate for s in ours},
            )
        )
    return rows, runs


def installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def precision_section(problems, numpy_runs, *, target, cap, emcee_budget, pyabc_budget, use_emcee=True, use_pyabc=True, seed=3):
    """Section C: the time until the standard errors of the 5/50/95 % quantiles and mean of v1
    and v2 are all below ``target`` (m/s). crashmc.infer runs to it (``precision=``, budget at
    most ``cap``); the others are extrapolated from a measured run with se ∝ 1/sqrt(time)."""
    rows = []
    for p in problems:
        t = time.perf_counter()
        post = infer.run("momentum", p.prior(), p.items(), n=cap, seed=seed, warn=False, precision={"v1": target, "v2": target})
        dt = time.perf_counter() - t
        se = max(max(float(np.max(post.quantile_se(v, Q))), post.mean_se(v)) for v in ("v1", "v2"))
        rows.append(
            dict(
                problem=p.key,
                method="crashmc.infer",
                evals=int(post.evals),
                time=dt,
                se=se,
                measured_evals=int(post.evals),
                measured_time=dt,
                how="measured (precision=)" + (f"; stopped at the budget n = {sci(cap)}" if post.evals >= 0.95 * cap else ""),
            )
        )
        r = numpy_runs[p.key]
        se = worst_se(r["v1"], r["v2"], r["w"])
        k = (se / target) ** 2
        rows.append(
            dict(
                problem=p.key,
                method="numpy importance sampler",
                evals=int(r["samples"] * k),
                time=r["time"] * k,
                se=se,
                measured_evals=r["samples"],
                measured_time=r["time"],
                how=f"extrapolated from {sci(r['samples'])} draws in {r['time']:.1f} s (ESS {r['ess']:,.0f}, delta method): se ∝ 1/√ESS",
            )
        )
        if not use_emcee or not installed("emcee"):
            rows.append(dict(problem=p.key, method="emcee", how="skipped" if installed("emcee") else "not installed"))
        else:
            v1, v2, tau, dt, evals = emcee_chain(p, emcee_budget, seed)
            # the chain's ESS is its length over tau: the iid errors times sqrt(tau)
            se = worst_se(v1, v2, np.ones_like(v1), np.sqrt(tau))
            k = (se / target) ** 2
            rows.append(
                dict(
                    problem=p.key,
                    method="emcee",
                    evals=int(evals * k),
                    time=dt * k,
                    se=se,
                    measured_evals=evals,
                    measured_time=dt,
                    tau=[float(x) for x in tau],
                    how=f"extrapolated from {sci(evals)} evaluations in {dt:.1f} s (64 walkers, integrated autocorrelation "
                    f"time {max(tau):.0f} steps): se ∝ 1/√time",
                )
            )
        if not use_pyabc or not installed("pyabc"):
            rows.append(dict(problem=p.key, method="pyabc", how="skipped" if installed("pyabc") else "not installed"))
        else:
            v1, v2, w, dt, evals = pyabc_population(p, pyabc_budget, seed)
            se = worst_se(v1, v2, w)
            k = (se / target) ** 2
            rows.append(
                dict(
                    problem=p.key,
                    method="pyabc",
                    evals=int(evals * k),
                    time=dt * k,
                    se=se,
                    measured_evals=evals,
                    measured_time=dt,
                    how=f"extrapolated from {sci(evals)} simulations in {dt:.1f} s (last population's weights, ESS "
                    f"{w.sum() ** 2 / np.sum(w * w):,.0f}, delta method): se ∝ 1/√time; the ABC tolerance's bias not counted",
                )
            )
    return rows


def scaling_tables(a_rows, b_rows, c_rows, target) -> str:
    """The three sections' markdown tables."""
    label = {p.key: p.label for p in PROBLEMS}
    out = [
        "crashmc.infer against its budget, and the forward engine (mc.run) on the same model and prior:",
        "",
        markdown(
            (
                "problem",
                "n",
                "engine",
                "evaluations",
                "time (s)",
                "ESS",
                "ESS / evaluation",
                "ESS / s",
                "forward (M samples/s)",
                "ESS/s ÷ forward samples/s",
                f"ESS ÷ ESS at n = {sci(a_rows[0]['n'])}",
            ),
            [
                (
                    label[r["problem"]],
                    sci(r["n"]),
                    r["engine"],
                    f"{r['evals']:,}",
                    f"{r['time']:.2f}",
                    f"{r['ess']:,.0f}",
                    f"{r['ess_per_eval']:.2e}",
                    f"{r['ess_per_s']:,.0f}",
                    f"{r['forward_per_s'] / 1e6:.1f}",
                    f"{r['ess_per_s_over_forward']:.2e}",
                    f"{r['ess_growth']:.2f}",
                )
                for r in a_rows
            ],
        ),
        "",
        "The numpy importance sampler from the prior (chunks of 2^18 draws; ESS = (Σw)²/Σw²), measured for a fixed time, "
        "ESS at crashmc's budgets extrapolated in proportion to the draws:",
        "",
        markdown(
            (
                "problem",
                "draws",
                "time (s)",
                "M draws/s",
                "ESS",
                "ESS / draw",
                "ESS / s",
                "ESS at crashmc's n (extrapolated)",
                "crashmc ESS/s ÷ numpy ESS/s",
            ),
            [
                (
                    label[r["problem"]],
                    sci(r["samples"]),
                    f"{r['time']:.2f}",
                    f"{r['samples_per_s'] / 1e6:.2f}",
                    f"{r['ess']:,.0f}",
                    f"{r['ess_per_sample']:.2e}",
                    f"{r['ess_per_s']:,.0f}",
                    ", ".join(f"{v:,.0f} at {sci(n)}" for n, v in r["ess_at_n"].items()),
                    ", ".join(f"{v:.3g}× at {sci(n)}" for n, v in r["crashmc_over_numpy"].items()),
                )
                for r in b_rows
            ],
        ),
        "",
        f"Time to the 5/50/95 % quantiles and mean of both speeds within ±{target / MPH:.2g} mph (1 se):",
        "",
    ]
    rows, ours = [], {r["problem"]: r["time"] for r in c_rows if r["method"] == "crashmc.infer"}
    for r in c_rows:
        if "time" not in r:
            rows.append((label[r["problem"]], r["method"], "", "", "", "", r["how"]))
            continue
        rows.append(
            (
                label[r["problem"]],
                r["method"],
                f"{r['se'] / MPH:.3f}",
                sci(r["evals"]),
                f"{r['time']:.3g}",
                f"{r['time'] / ours[r['problem']]:.3g}",
                r["how"],
            )
        )
    out.append(markdown(("problem", "method", "se at the run (mph)", "evaluations", "time (s)", "time ÷ crashmc's", "how"), rows))
    return "\n".join(out)


def scaling_suite(
    scale=1.0,
    *,
    numpy_seconds=6.0,
    numpy_chunk=NUMPY_CHUNK,
    target=0.05 * MPH,
    cap=10**9,
    emcee_budget=2 * 10**5,
    pyabc_budget=2 * 10**4,
    use_emcee=True,
    use_pyabc=True,
    json_path=None,
) -> dict:
    """Sections A, B and C in one run on PROBLEMS: prints their tables; writes the numbers to
    ``json_path``; returns them."""
    a = scaling(PROBLEMS, scale)
    b, runs = numpy_section(PROBLEMS, a, numpy_seconds, chunk=numpy_chunk)
    c = precision_section(
        PROBLEMS,
        runs,
        target=target,
        cap=max(int(cap * scale), 10**4),
        emcee_budget=emcee_budget,
        pyabc_budget=pyabc_budget,
        use_emcee=use_emcee,
        use_pyabc=use_pyabc,
    )
    print(
        "velocities problem: v1, v2 ~ U(2, 30) m/s, e ~ U(0.05, 0.4), theta_n ~ N(0.3, 0.1); observed "
        + ", ".join(f"{k} = {v:.3f}" for k, v in VOBS.items())
        + f" m/s (± {VEL_SD:.3f}, ΔV_1 ± {DV_SD:.3f}; truth v1 = {VTRUE['v1']}, v2 = {VTRUE['v2']})"
    )
    print(scaling_tables(a, b, c, target))
    out = dict(scale=scale, target_m_per_s=target, scaling=a, numpy=b, precision=c)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(out, f, indent=1, default=str)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds of the throughput comparison")
    ap.add_argument("--throughput-only", action="store_true")
    ap.add_argument("--scaling", action="store_true", help="the scaling, numpy sampler and time-to-precision sections only")
    ap.add_argument(
        "--numpy-seconds", type=float, default=None, help="time the numpy sampler runs a problem (default 6, --quick 1)"
    )
    ap.add_argument("--precision-mph", type=float, default=0.05, help="the standard error to reach (mph)")
    ap.add_argument("--skip-emcee", action="store_true")
    ap.add_argument("--skip-pyabc", action="store_true")
    ap.add_argument("--json", metavar="PATH", help="write the --scaling sections' numbers to PATH")
    a = ap.parse_args(argv)
    if a.scaling:
        quick = 1 / 20 if a.quick else 1.0
        scaling_suite(
            quick,
            numpy_seconds=a.numpy_seconds if a.numpy_seconds is not None else (1.0 if a.quick else 6.0),
            target=a.precision_mph * MPH,
            emcee_budget=int(2 * 10**5 * quick),
            pyabc_budget=int(2 * 10**4 * quick),
            use_emcee=not a.skip_emcee,
            use_pyabc=not a.skip_pyabc,
            json_path=a.json,
        )
        return 0
    if a.throughput_only:
        throughput(a.rounds, quick=a.quick)
        return 0
    print(
        f"evidence: ΔV1 = {EV['dv1']:.3f} ± 0.25 m/s, run-out {EV['d']:.2f} ± 0.3 m at drag 0.70 ± 0.05, "
        f"direction {EV['phi']:.3f} ± 0.05 rad (truth v1 = {TRUE['v1']}, v2 = {TRUE['v2']})"
    )
    t = time.perf_counter()
    # the reference: independent runs of 65536 particles pooled (each run's weights sum to 1)
    runs = [
        infer.run(
            "momentum", prior(), items(), n=4 * 10**6 if a.quick else 2 * 10**7, seed=12345 + k, particles=1 << 16, warn=False
        )
        for k in range(2 if a.quick else 8)
    ]
    pooled = [r.samples(resample=False) for r in runs]
    v1, v2 = (np.concatenate([s[v] for s in pooled]) for v in ("v1", "v2"))
    w = np.concatenate([s["weight"] / s["weight"].sum() for s in pooled])
    ref = stats_from(v1, v2, w)
    var = {n: float(np.sum(w * (x - ref[n][0]) ** 2) / np.sum(w)) for n, x in (("v1", v1), ("v2", v2))}
    ref_ess = float(w.sum() ** 2 / np.sum(w**2))
    print(
        f"reference: {len(runs)} runs, {sum(r.evals for r in runs):,} evaluations in {time.perf_counter() - t:.1f} s, "
        f"pooled ESS {ref_ess:.0f}; v1 5/50/95 % = {np.round(ref['v1'][1], 3)}, v2 = {np.round(ref['v2'][1], 3)}"
    )
    configs = [("crashmc.infer", run_crashmc, [2 * 10**5, 10**6]), ("emcee", run_emcee, [2 * 10**5, 10**6])]
    try:
        import pyabc  # noqa: F401

        configs.append(("pyabc", run_pyabc, [2 * 10**5]))
    except ImportError:
        print("pyabc: not installed")
    print(f"{'method':<15}{'budget':>10}{'evals':>11}{'time s':>9}{'quantile RMSE':>15}{'n_eff':>9}{'n_eff/s':>10}")
    rates: dict = {}
    for name, fn, budgets in configs:
        for n in budgets:
            errs, times, mse, evals = [], [], {"v1": [], "v2": []}, 0
            for r in range(a.reps if name != "pyabc" else min(a.reps, 2)):
                st, dt, evals = fn(n, 100 + r)
                errs.append(error(st, ref))
                times.append(dt)
                for v in mse:
                    mse[v].append((st[v][0] - ref[v][0]) ** 2)
            n_eff = np.mean([var[v] / max(np.mean(mse[v]), 1e-300) for v in mse])
            tm = float(np.mean(times))
            rates.setdefault(name, []).append(n_eff / tm)
            print(
                f"{name:<15}{n:>10,}{evals:>11,}{tm:>9.2f}{np.sqrt(np.mean(np.square(errs))):>15.4f}{n_eff:>9.0f}{n_eff / tm:>10.0f}"
            )
    # n_eff/s is speed at equal accuracy: time to a given MSE of the mean is n_eff-proportional
    ours = max(rates["crashmc.infer"])
    for name, r in rates.items():
        if name != "crashmc.infer":
            print(f"crashmc.infer / {name}: {ours / max(r):.0f}x effective samples per second (best budget of each)")
    throughput(a.rounds, quick=a.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
