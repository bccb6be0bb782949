"""Reconstruction benchmark: crashmc.infer against emcee and pyabc on one tight-evidence
reconstruction, and the weighted engine's proposals/s against the forward engine's samples/s.
bench_infer_scaling.py has crashmc.infer's effective samples against its budget, the time to a
precision against a numpy importance sampler, emcee and pyabc, and the speeds of the ways to
spend a budget (``--scaling`` here runs it, its arguments following).

    python benches/bench_infer.py [--reps 5] [--quick] [--rounds 7] [--throughput-only]
    python benches/bench_infer.py --scaling [bench_infer_scaling.py's arguments]

The problem (infer_problems.py, ``TIGHT``): the momentum model (benches/numpy_baseline.py has
the same kernel in numpy) with v1 ~ N(13, 3), v2 ~ N(11, 3) m/s, theta_n ~ N(0.3, 0.1) rad
uncertain, and vehicle 2's run-out distance ~ N(d, 0.3) m truncated at 0 and drag ~ N(0.7, 0.05)
(5 latent normals); evidence: a recorder's ΔV_1 ± 0.25 m/s and vehicle 2's run-out (speed
± 0.3 m/s, direction ± 0.05 rad), simulated from a true crash. The reference posterior averages 8
independent crashmc.infer runs of n = 2·10⁷ (an independent check of the same code, not of its
bias: the exactness tests cover that).

Accuracy: the RMS error of the posterior 5/50/95 % quantiles of v1 and v2 against the reference
over ``reps`` seeds. Effective samples: n_eff = mean over (v1, v2) of posterior variance /
MSE of the posterior mean (the number of independent posterior draws that would give the same
error); effective samples per second = n_eff / wall time.

Throughput: the weighted engine (weak evidence: ``weak_items``) against the forward engine
(``mc.run``) on the same model, in alternating rounds (see ``throughput``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from crashmc import infer, mc  # noqa: E402
from infer_problems import EV, TRUE, error, items, posterior_stats, prior, run_crashmc, run_emcee, run_pyabc, weak_items  # noqa: E402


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
            post = infer.run("momentum", prior(), weak_items(), n=n, seed=1, proposals="prior", warn=False)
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
        f"tight evidence ({p2.engine} engine, {p2.evals:,} evaluations): {p2.evals / dt_t / 1e6:.2f} M/s "
        f"({p2.evals / dt_t / fwd:.2f}x forward mc.run, {fwd / 1e6:.1f} M samples/s)"
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--scaling" in argv:
        import bench_infer_scaling

        return bench_infer_scaling.main([x for x in argv if x != "--scaling"])
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds of the throughput comparison")
    ap.add_argument("--throughput-only", action="store_true")
    ap.add_argument(
        "--scaling",
        action="store_true",
        help="run bench_infer_scaling.py instead (the other arguments are its own: see its --help)",
    )
    a = ap.parse_args(argv)
    if a.throughput_only:
        throughput(a.rounds, quick=a.quick)
        return 0
    print(
        f"evidence: ΔV1 = {EV['dv1']:.3f} ± 0.25 m/s, run-out {EV['d']:.2f} ± 0.3 m at drag 0.70 ± 0.05, "
        f"direction {EV['phi']:.3f} ± 0.05 rad (truth v1 = {TRUE['v1']}, v2 = {TRUE['v2']})"
    )
    t = time.perf_counter()
    # the reference: independent runs averaged (their means and quantiles, from every draw)
    runs = [
        infer.run("momentum", prior(), items(), n=4 * 10**6 if a.quick else 2 * 10**7, seed=12345 + k, warn=False)
        for k in range(2 if a.quick else 8)
    ]
    each = [posterior_stats(r) for r in runs]
    ref = {v: (float(np.mean([e[v][0] for e in each])), np.mean([e[v][1] for e in each], axis=0)) for v in ("v1", "v2")}
    var = {v: float(np.mean([r.std(v) ** 2 for r in runs])) for v in ("v1", "v2")}
    ref_ess = float(sum(r.ess for r in runs))
    print(
        f"reference: {len(runs)} runs, {sum(r.evals for r in runs):,} evaluations in {time.perf_counter() - t:.1f} s, "
        f"ESS {ref_ess:.0f} in all; v1 5/50/95 % = {np.round(ref['v1'][1], 3)}, v2 = {np.round(ref['v2'][1], 3)}"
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
