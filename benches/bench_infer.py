"""Reconstruction benchmark: crashmc.infer against emcee and pyabc on one tight-evidence
reconstruction, and the weighted engine's proposals/s against the forward engine's samples/s.

    python benches/bench_infer.py [--reps 5] [--quick] [--rounds 7] [--throughput-only]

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
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from crashmc import infer, mc  # noqa: E402

import numpy_baseline as nb  # noqa: E402

G = 9.80665
GEOM = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.25, x1=0.3, y1=1.9, x2=-0.2, y2=1.9, theta=-2.4, e=0.1)
MEAN = np.array([13.0, 11.0, 0.3])
SD = np.array([3.0, 3.0, 0.1])
TRUE = dict(v1=14.5, v2=9.0, theta_n=0.32)


def forward(v1, v2, theta_n):
    g = GEOM
    return nb.momentum(
        g["m1"], g["m2"], g["k1"], g["k2"], g["x1"], g["y1"], g["x2"], g["y2"], g["theta"], v1, v2, 0.0, 0.0, theta_n, g["e"], 1.0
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


def log_prob(z):
    """Log posterior density in the latent normals z (rows: v1, v2, theta_n, distance, drag)."""
    z = np.atleast_2d(z)
    v1, v2, tn = (MEAN + SD * z[:, :3]).T
    d, f = EV["d"] + 0.3 * z[:, 3], 0.7 + 0.05 * z[:, 4]
    r = forward(v1, v2, tn)
    lp = -0.5 * np.sum(z * z, axis=1)
    lp -= 0.5 * ((r["delta_v1"] - EV["dv1"]) / 0.25) ** 2
    s = np.sqrt(np.maximum(2 * f * G * d, 0.0))
    vx, vy = r["v2x_after"], r["v2y_after"]
    lp -= 0.5 * ((np.hypot(vx, vy) - s) / 0.3) ** 2
    dphi = np.angle(np.exp(1j * (np.arctan2(-vx, vy) - EV["phi"])))
    lp -= 0.5 * (dphi / 0.05) ** 2
    ok = np.isfinite(lp) & (d >= 0) & (f > 0)
    return np.where(ok, lp, -np.inf)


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


def run_emcee(n, seed):
    import emcee

    walkers = 64
    steps = max(40, n // walkers)
    rng = np.random.default_rng(seed)
    t = time.perf_counter()
    np.random.seed(seed)
    sampler = emcee.EnsembleSampler(walkers, 5, log_prob, vectorize=True)
    # start near the prior mode: emcee has no tempering, walkers drawn from the prior
    # would mostly sit at log L = -inf distance
    p0 = rng.standard_normal((walkers, 5)) * 0.5
    sampler.run_mcmc(p0, steps, progress=False)
    chain = sampler.get_chain(discard=steps // 3, flat=True)
    dt = time.perf_counter() - t
    v1, v2 = MEAN[0] + SD[0] * chain[:, 0], MEAN[1] + SD[1] * chain[:, 1]
    return stats_from(v1, v2), dt, walkers * steps


def run_pyabc(n, seed):
    import logging

    import pyabc

    logging.getLogger("ABC").setLevel(logging.ERROR)
    logging.getLogger("Epsilon").setLevel(logging.ERROR)
    logging.getLogger("Sampler").setLevel(logging.ERROR)
    np.random.seed(seed)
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
    import tempfile

    db = "sqlite:///" + os.path.join(tempfile.mkdtemp(), "abc.db")
    t = time.perf_counter()
    abc = pyabc.ABCSMC(model, pr, distance, population_size=1000, sampler=pyabc.sampler.SingleCoreSampler())
    abc.new(db, obs)
    h = abc.run(minimum_epsilon=1.0, max_total_nr_simulations=n, max_nr_populations=12)
    dt = time.perf_counter() - t
    df, w = h.get_distribution()
    return stats_from(df["v1"].to_numpy(), df["v2"].to_numpy(), w), dt, int(h.total_nr_simulations)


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds of the throughput comparison")
    ap.add_argument("--throughput-only", action="store_true")
    a = ap.parse_args(argv)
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
