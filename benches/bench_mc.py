"""Monte Carlo throughput of the illustrative crash3 study (crashmc.mc.example, ~20 uncertain
inputs), in one run on this machine:

    python benches/bench_mc.py                    # 1e5, 1e6, 1e7 samples; peak RSS at 1e6 and 1e8
    python benches/bench_mc.py --n 2e6 --rss-sizes 1e6 1e8

* fused: crashmc.mc.run (sampling, solving and statistics in Rust, all threads);
* (a) numpy: numpy sampling + the numpy-vectorized solve of benches/numpy_baseline.py +
  numpy statistics (mean, std, quantiles), in chunks of 2**20 samples;
* (b) numpy + Rust batch: numpy sampling + crashmc.crash3 batch + numpy statistics.
* python: Python's random module + the scalar reference loop (crashmc.reference), on
  --python-samples samples.
Peak RSS of the fused engine is measured in a fresh subprocess per n. "steal" is the share of
the machine's CPU time the hypervisor gave to others during the fused runs (/proc/stat; see
benches/machine_check.py): on a shared VM it caps what two threads can show.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import crashmc
from crashmc import mc
from crashmc.mc.example import PROFILE_POSITIONS, example_inputs

sys.path.insert(0, str(Path(__file__).parent))
import numpy_baseline as nb  # noqa: E402
from machine_check import cpu_times, steal_share  # noqa: E402

D1 = np.array([0.12, 0.30, 0.42, 0.44, 0.33, 0.15])
D2 = np.array([0.20, 0.35, 0.38, 0.30, 0.18, 0.06])
W = np.array(PROFILE_POSITIONS)


def numpy_sample(rng: np.random.Generator, n: int) -> dict:
    """The example study's inputs sampled the way a numpy user would (same distributions)."""
    from scipy.stats import truncnorm

    def barrier(b0m, b1m):
        z1, z2 = rng.standard_normal(n), rng.standard_normal(n)
        b0 = b0m + 0.3 * z1
        b1 = b1m + 2.5 * (-0.3 * z1 + np.sqrt(1 - 0.09) * z2)
        return 1500 * b0 * b1 / 1.7, 1500 * b1 * b1 / 1.7

    A1, B1 = barrier(2.2, 22.0)
    A2, B2 = barrier(2.2, 24.0)
    prof = lambda mean: np.maximum(mean + 0.03 * rng.standard_normal((n, 6)) + 0.02 * rng.standard_normal((n, 1)), 0)  # noqa: E731
    return dict(
        m1=rng.normal(1650, 40, n),
        m2=rng.normal(1420, 35, n),
        k1=rng.normal(1.35, 0.05, n),
        k2=rng.normal(1.28, 0.05, n),
        A1=A1,
        B1=B1,
        A2=A2,
        B2=B2,
        theta_e=rng.normal(0.40, 0.087, n),
        theta=rng.normal(-2.40, 0.05, n),
        e=truncnorm.rvs(-2, 4, loc=0.1, scale=0.05, size=n, random_state=rng),
        depths1=prof(D1),
        depths2=prof(D2),
        omega2=rng.uniform(-0.1, 0.1, n),
    )


def numpy_stats(x: np.ndarray) -> tuple:
    x = x[np.isfinite(x)]
    return x.mean(), x.std(ddof=1), np.quantile(x, [0.05, 0.5, 0.95])


def run_numpy(n: int, rust_solve: bool, chunk: int = 1 << 20) -> float:
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    for s in range(0, n, chunk):
        m = min(chunk, n - s)
        x = numpy_sample(rng, m)
        kw = dict(
            m1=x["m1"],
            m2=x["m2"],
            k1=x["k1"],
            k2=x["k2"],
            width1=1.80,
            a1=1.85,
            width2=1.75,
            a2=1.75,
            A1=x["A1"],
            B1=x["B1"],
            A2=x["A2"],
            B2=x["B2"],
            theta_e=x["theta_e"],
            theta=x["theta"],
            e=x["e"],
        )
        if rust_solve:
            r = crashmc.crash3(
                x["depths1"], W, x["depths2"], W, face1="front", face2="front", b1=2.70, b2=2.55, omega2=x["omega2"], **kw
            )
            out = {"delta_v1": r.delta_v1, "delta_v2": r.delta_v2, "v1": r.v1, "v2": r.v2, "energy": r.energy}
        else:
            out = nb.crash3(x["depths1"], W, x["depths2"], W, **kw)
            out["energy"] = out["energy1"] + out["energy2"]
        for k in ("delta_v1", "delta_v2", "v1", "v2", "energy"):
            numpy_stats(out[k])
    return n / (time.perf_counter() - t0)


def fused_rate(n: int, threads=None) -> float:
    t0 = time.perf_counter()
    mc.run("crash3", example_inputs(), n=n, seed=1, threads=threads)
    return n / (time.perf_counter() - t0)


def peak_rss_mib() -> float:
    """VmHWM of this address space (ru_maxrss would include a forking parent's peak)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def rss_child(n: int) -> None:
    t0 = time.perf_counter()
    mc.run("crash3", example_inputs(), n=n, seed=1)
    print(json.dumps({"n": n, "peak_rss_mib": peak_rss_mib(), "seconds": time.perf_counter() - t0}))


def python_rate(m: int) -> float:
    """The pure-Python loop: Python's random module sampling the same distributions and the
    scalar reference (crashmc.reference.crash3) solving, one sample at a time."""
    import random
    import statistics

    from crashmc import reference

    rng = random.Random(1)
    out = []
    t0 = time.perf_counter()
    for _ in range(m):
        z1, z2, z3, z4 = (rng.gauss(0, 1) for _ in range(4))
        b0a, b1a = 2.2 + 0.3 * z1, 22.0 + 2.5 * (-0.3 * z1 + 0.9539392 * z2)
        b0b, b1b = 2.2 + 0.3 * z3, 24.0 + 2.5 * (-0.3 * z3 + 0.9539392 * z4)
        o1, o2 = rng.gauss(0, 0.02), rng.gauss(0, 0.02)
        e = -1.0
        while not 0.0 <= e <= 0.3:
            e = rng.gauss(0.10, 0.05)
        r = reference.crash3(
            m1=rng.gauss(1650, 40),
            m2=rng.gauss(1420, 35),
            k1=rng.gauss(1.35, 0.05),
            k2=rng.gauss(1.28, 0.05),
            width1=1.80,
            a1=1.85,
            b1=2.70,
            width2=1.75,
            a2=1.75,
            b2=2.55,
            depths1=[max(d + rng.gauss(0, 0.03) + o1, 0.0) for d in D1],
            positions1=list(W),
            face1="front",
            A1=1500 * b0a * b1a / 1.7,
            B1=1500 * b1a * b1a / 1.7,
            depths2=[max(d + rng.gauss(0, 0.03) + o2, 0.0) for d in D2],
            positions2=list(W),
            face2="front",
            A2=1500 * b0b * b1b / 1.7,
            B2=1500 * b1b * b1b / 1.7,
            theta_e=rng.gauss(0.40, 0.087),
            theta=rng.gauss(-2.40, 0.05),
            e=e,
            omega2=rng.uniform(-0.1, 0.1),
        )
        out.append(r.get("delta_v1", math.nan))
    ok = [x for x in out if math.isfinite(x)]
    statistics.fmean(ok), statistics.stdev(ok), statistics.quantiles(ok, n=20)
    return m / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e5, 1e6, 1e7])
    ap.add_argument("--n", type=float, help="one size only (same as --sizes N)")
    ap.add_argument("--rss-sizes", nargs="*", type=float, default=[1e6, 1e8])
    ap.add_argument("--python-samples", type=int, default=5000)
    ap.add_argument("--repeat", type=int, help="fused runs per size, the best kept (default: 2e6 / n, in 2..20)")
    ap.add_argument("--rss-child", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_child:
        return rss_child(int(args.rss_child))
    sizes = [args.n] if args.n else args.sizes
    fused_rate(100_000)  # warm-up
    py = python_rate(args.python_samples)
    print(f"crash3 example study, {crashmc._core.thread_count()} threads available (samples/s)")
    print(
        f"{'n':>7s} {'fused 1t':>10s} {'fused 2t':>10s} {'2t/1t':>6s} {'(a) numpy':>10s} {'(b) np+Rust':>11s} "
        f"{'python':>8s} {'2t/(a)':>7s} {'2t/(b)':>7s} {'2t/python':>10s} {'steal':>6s}"
    )
    for size in sizes:
        n = int(size)
        # Best of several: a 10^5 run takes 5 ms, about one scheduling hiccup of this VM.
        repeat = args.repeat or max(2, min(20, int(2e6 // n)))
        # 1 and 2 threads in turn, so that the VM's drifts of speed reach both alike
        f1 = f2 = 0.0
        before = cpu_times()
        for _ in range(repeat):
            f1 = max(f1, fused_rate(n, 1))
            f2 = max(f2, fused_rate(n, None))
        steal = steal_share(before, cpu_times())
        a = run_numpy(n, rust_solve=False)
        b = run_numpy(n, rust_solve=True)
        print(
            f"{n:7.0e} {f1:10.3e} {f2:10.3e} {f2 / f1:6.2f} {a:10.3e} {b:11.3e} {py:8.0f} "
            f"{f2 / a:7.1f} {f2 / b:7.1f} {f2 / py:10.0f} {steal:6.0%}"
        )
    for size in args.rss_sizes:
        out = subprocess.run([sys.executable, __file__, "--rss-child", str(size)], capture_output=True, text=True, check=True)
        r = json.loads(out.stdout)
        print(f"peak RSS, fused engine, n = {r['n']:.0e}: {r['peak_rss_mib']:.0f} MiB ({r['seconds']:.1f} s)")


if __name__ == "__main__":
    main()
