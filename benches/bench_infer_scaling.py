"""crashmc.infer's effective samples against its budget, against a numpy importance sampler,
emcee and pyabc, and the speeds of the ways it spends a budget, on the reconstructions of
infer_problems.py (``PROBLEMS``): the tight evidence of bench_infer.py (ΔV_1 and a run-out), and
"velocities" (uniform speeds, the post-impact velocity components and ΔV_1 observed).

    python benches/bench_infer_scaling.py [--quick] [--json PATH] [--numpy-seconds 6]
        [--precision-mph 0.05] [--skip-emcee] [--skip-pyabc] [--speeds]

The sections run in one process on both problems (``--speeds``: section D alone):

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
D. Speeds (tight evidence only): whole infer.run calls at n = 8·10⁶ (``--quick``: n/20) with
   each of ``proposals=`` "prior", "fitted" and "moves", in 3 alternating rounds: model
   evaluations per second (evaluations / wall time) of each and its best over "prior"'s best,
   beside the core's constants SPEED_PRIOR, SPEED_FITTED and SPEED_MOVES
   (``_core.predicted_rates``), the relative speeds the engine choice assumes.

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

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from crashmc import infer, mc  # noqa: E402
from crashmc.units import MPH  # noqa: E402
from infer_problems import (  # noqa: E402
    DV_SD,
    PROBLEMS,
    TIGHT,
    VEL_SD,
    VOBS,
    VTRUE,
    Q,
    emcee_chain,
    pyabc_population,
)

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


def extrapolated(p, method: str, se: float, target: float, evals: int, dt: float, how: str, **more) -> dict:
    """A row of the time-to-precision table for a run of ``evals`` in ``dt`` s whose largest
    error was ``se``: evaluations and time scaled by (se / target)² (se ∝ 1/√time)."""
    k = (se / target) ** 2
    return dict(
        problem=p.key,
        method=method,
        evals=int(evals * k),
        time=dt * k,
        se=se,
        measured_evals=evals,
        measured_time=dt,
        how=how,
        **more,
    )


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
            how = f"extrapolated from {sci(evals)} evaluations in {dt:.1f} s (64 walkers, integrated autocorrelation "
            how += f"time {max(tau):.0f} steps): se ∝ 1/√time"
            rows.append(extrapolated(p, "emcee", se, target, evals, dt, how, tau=[float(x) for x in tau]))
        if not use_pyabc or not installed("pyabc"):
            rows.append(dict(problem=p.key, method="pyabc", how="skipped" if installed("pyabc") else "not installed"))
        else:
            v1, v2, w, dt, evals = pyabc_population(p, pyabc_budget, seed)
            se = worst_se(v1, v2, w)
            how = f"extrapolated from {sci(evals)} simulations in {dt:.1f} s (last population's weights, ESS "
            how += f"{w.sum() ** 2 / np.sum(w * w):,.0f}, delta method): se ∝ 1/√time; the ABC tolerance's bias not counted"
            rows.append(extrapolated(p, "pyabc", se, target, evals, dt, how))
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


#: the proposals= values section D times, its budget (times ``scale``) and rounds
SPEED_PROPOSALS = ("prior", "fitted", "moves")
SPEEDS_N = 8 * 10**6
SPEED_ROUNDS = 3


def core_speeds() -> dict:
    """The core's SPEED_PRIOR, SPEED_FITTED and SPEED_MOVES by proposals= value: its predicted
    rates at unit speed, with the moves' ESS per evaluation at one latent dimension and the
    optimal acceptance rate (0.33) divided out."""
    from crashmc import _core

    r = _core.predicted_rates(1.0, 1.0, 1, 0.234)
    return {"prior": r["prior"], "fitted": r["fitted"], "moves": r["moves"] / 0.33}


def speeds(problem=TIGHT, n=SPEEDS_N, rounds=SPEED_ROUNDS, seed=1) -> list:
    """Section D: whole infer.run calls on ``problem`` with each of SPEED_PROPOSALS, in
    ``rounds`` alternating rounds after a warm-up call of each: model evaluations per second of
    each round, the best, and the best over "prior"'s best, beside the core's constants."""
    for p in SPEED_PROPOSALS:
        infer.run("momentum", problem.prior(), problem.items(), n=10**4, seed=seed, proposals=p, warn=False)
    rates: dict = {p: [] for p in SPEED_PROPOSALS}
    evals, engine = {}, {}
    for _ in range(rounds):
        for p in SPEED_PROPOSALS:
            t = time.perf_counter()
            post = infer.run("momentum", problem.prior(), problem.items(), n=n, seed=seed, proposals=p, warn=False)
            dt = time.perf_counter() - t
            rates[p].append(post.evals / dt)
            evals[p], engine[p] = int(post.evals), post.engine
    const = core_speeds()
    base = max(rates["prior"])
    return [
        dict(
            problem=problem.key,
            proposals=p,
            engine=engine[p],
            n=n,
            evals=evals[p],
            rates=rates[p],
            best=max(rates[p]),
            relative=max(rates[p]) / base,
            constant=const[p],
        )
        for p in SPEED_PROPOSALS
    ]


def speeds_table(rows) -> str:
    """Section D's markdown table."""
    name = {"prior": "SPEED_PRIOR", "fitted": "SPEED_FITTED", "moves": "SPEED_MOVES"}
    return "\n".join(
        [
            f"Whole infer.run calls at n = {sci(rows[0]['n'])} by proposals= (alternating rounds: {len(rows[0]['rates'])}), "
            "model evaluations per second beside the core's constants:",
            "",
            markdown(
                ("proposals", "engine", "evaluations", "M evaluations/s (rounds)", "best ÷ prior's best", "core constant"),
                [
                    (
                        r["proposals"],
                        r["engine"],
                        f"{r['evals']:,}",
                        ", ".join(f"{x / 1e6:.2f}" for x in r["rates"]),
                        f"{r['relative']:.2f}",
                        f"{name[r['proposals']]} = {r['constant']:.3g}",
                    )
                    for r in rows
                ],
            ),
        ]
    )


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
    speeds_n=SPEEDS_N,
    speed_rounds=SPEED_ROUNDS,
    json_path=None,
) -> dict:
    """Sections A, B, C and D in one run on PROBLEMS (D at a budget of ``speeds_n`` times
    ``scale``): prints their tables; writes the numbers to ``json_path``; returns them."""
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
    d = speeds(TIGHT, max(int(speeds_n * scale), 10**4), speed_rounds)
    print()
    print(speeds_table(d))
    out = dict(scale=scale, target_m_per_s=target, scaling=a, numpy=b, precision=c, speeds=d)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(out, f, indent=1, default=str)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="crashmc.infer's scaling, a numpy sampler, time to a precision and speeds")
    ap.add_argument("--quick", action="store_true", help="crashmc's budgets / 20, the numpy sampler 1 s")
    ap.add_argument(
        "--numpy-seconds", type=float, default=None, help="time the numpy sampler runs a problem (default 6, --quick 1)"
    )
    ap.add_argument("--precision-mph", type=float, default=0.05, help="the standard error to reach (mph)")
    ap.add_argument("--skip-emcee", action="store_true")
    ap.add_argument("--skip-pyabc", action="store_true")
    ap.add_argument("--speeds", action="store_true", help="section D alone: the speeds of proposals= prior, fitted, moves")
    ap.add_argument("--json", metavar="PATH", help="write the sections' numbers to PATH")
    a = ap.parse_args(argv)
    quick = 1 / 20 if a.quick else 1.0
    if a.speeds:
        d = speeds(TIGHT, int(SPEEDS_N * quick))
        print(speeds_table(d))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(dict(scale=quick, speeds=d), f, indent=1, default=str)
        return 0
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


if __name__ == "__main__":
    sys.exit(main())
