"""Batch throughput: crashmc vs the numpy baseline vs the pure-Python reference, in one run.

    python benches/bench_batch.py                 # 1e5, 1e6, 1e7 samples
    python benches/bench_batch.py --sizes 1e6 --repeat 5

Prints samples/s for crashmc's batch API on 1 and 2 threads, and the ratios to the
numpy-vectorized implementation of the same equations (benches/numpy_baseline.py) and to the
scalar reference loop (crashmc.reference, timed on a subset):

* "2 threads": fresh result arrays each call (from 2**19 samples their columns come from the
  column cache of crashmc.memory after the first call);
* "cold": that cache and the C heap's free memory emptied before each call, as in a
  process's first call, against "numpy cold", numpy with the C heap emptied the same way;
* "out=": refilling an earlier result, the same arrays each call;
* "sel": that with ``outputs=`` four ΔV/speed fields, which also saves the memory traffic of
  the other fields (the numpy baseline still computes all of them), and "sel, cold" the same
  fields as a fresh result with the caches emptied;

and the process's peak RSS of one 2-thread call per kernel and size (a fresh child process
each). Timings are
the best of --repeat runs (at least 10^6 samples' worth) on identical input arrays, the
variants of a kernel and size timed in turn within each round (so that the VM's drifts of
speed reach them alike): numpy's two first, with crashmc's column cache emptied, then
crashmc's.
"""

from __future__ import annotations

import argparse
import functools
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import crashmc
from crashmc import reference

sys.path.insert(0, str(Path(__file__).parent))
import numpy_baseline as nb  # noqa: E402

PROFILE_D = np.array([0.05, 0.25, 0.40, 0.42, 0.30, 0.10])
PROFILE_W = np.linspace(0.0, 1.7, 6)


def inputs(n: int, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    u = lambda lo, hi: rng.uniform(lo, hi, n)  # noqa: E731
    return dict(
        m1=u(800, 2500),
        m2=u(800, 2500),
        k1=u(1.0, 1.6),
        k2=u(1.0, 1.6),
        x1=u(-0.9, 0.9),
        y1=u(1.5, 2.3),
        x2=u(-0.9, 0.9),
        y2=u(1.5, 2.3),
        theta=u(-3, 3),
        v1=u(5, 30),
        v2=u(5, 30),
        omega1=np.zeros(n),
        omega2=np.zeros(n),
        theta_n=u(-1, 1),
        e=u(0, 0.3),
        mu_frac=np.ones(n),
        energy=u(1e4, 3e5),
        theta_e=u(-1, 1),
        depth_scale=u(0.5, 1.5),
    )


def best_interleaved(variants: dict, repeat: int, warm=None) -> dict:
    """The best time of each variant (name -> (fn, setup or None)), timed round-robin, a
    round at a time, so that the VM's changes of speed reach every variant alike; ``warm``
    runs untimed at the start of each round (after the cold variants emptied the caches)."""
    times = {k: [] for k in variants}
    for _ in range(repeat):
        if warm is not None:
            warm()
        for k, (fn, setup) in variants.items():
            if setup is not None:
                setup()
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: min(v) for k, v in times.items()}


GEO = ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta")
#: the outputs= selection of the "sel" column: what a ΔV study keeps
SELECTION = {
    "momentum": ["delta_v1", "delta_v2", "energy_loss", "pdof_x"],
    "energy": ["delta_v1", "delta_v2", "v1", "v2"],
    "crash3": ["delta_v1", "delta_v2", "v1", "v2"],
}


@functools.cache
def _malloc_trim():
    """glibc's malloc_trim, or None (found once: find_library runs ldconfig)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    return getattr(ctypes.CDLL(name), "malloc_trim", None) if name else None


def cold_heap() -> None:
    """Gives the C heap's free memory back to the OS (glibc's malloc_trim), so that the next
    call's arrays are fresh pages, as in a process's first call: numpy's temporaries, and
    crashmc's columns below the column cache's size."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def cold_columns() -> None:
    """Empties the column cache (crashmc.memory) and the C heap's free memory, so that the
    next call's columns are fresh pages, as in a process's first call."""
    limit = crashmc.column_cache().limit
    crashmc.column_cache(0)
    crashmc.column_cache(limit)
    cold_heap()


def cases(s: dict):
    mom = {k: s[k] for k in GEO + ("v1", "v2", "omega1", "omega2", "theta_n", "e", "mu_frac")}
    en = {k: s[k] for k in GEO} | dict(energy=s["energy"], theta_e=s["theta_e"], e=s["e"])
    d1 = PROFILE_D * s["depth_scale"][:, None]
    c3 = dict(
        m1=s["m1"],
        m2=s["m2"],
        k1=s["k1"],
        k2=s["k2"],
        width1=1.8,
        a1=1.9,
        width2=1.75,
        a2=1.7,
        A1=5.2e4,
        B1=1.1e6,
        A2=4e4,
        B2=8.5e5,
        theta_e=0.3 * s["theta_e"],
        theta=-2.6,
        e=s["e"],
    )
    return {
        "momentum": (
            lambda t, out=None, outputs=None: crashmc.momentum(
                **{k: v for k, v in mom.items() if k != "mu_frac"}, mu_frac=mom["mu_frac"], threads=t, out=out, outputs=outputs
            ),
            lambda: nb.momentum(**mom),
            lambda i: reference.momentum(**{k: float(v[i]) for k, v in mom.items()}),
        ),
        "energy": (
            lambda t, out=None, outputs=None: crashmc.energy(
                **{k: v for k, v in en.items() if k not in GEO}, **{k: en[k] for k in GEO}, threads=t, out=out, outputs=outputs
            ),
            lambda: nb.energy(**en),
            lambda i: reference.energy(**{k: float(v[i]) for k, v in en.items()}),
        ),
        "crash3": (
            lambda t, out=None, outputs=None: crashmc.crash3(
                d1,
                PROFILE_W,
                PROFILE_D,
                PROFILE_W,
                face1="front",
                face2="front",
                b1=2.6,
                b2=2.4,
                **c3,
                threads=t,
                out=out,
                outputs=outputs,
            ),
            lambda: nb.crash3(d1, PROFILE_W, PROFILE_D, PROFILE_W, **c3),
            lambda i: reference.crash3(
                depths1=list(d1[i]),
                positions1=list(PROFILE_W),
                face1="front",
                depths2=list(PROFILE_D),
                positions2=list(PROFILE_W),
                face2="front",
                b1=2.6,
                b2=2.4,
                **{k: float(np.broadcast_to(v, (len(d1),))[i]) for k, v in c3.items()},
            ),
        ),
    }


def peak_rss_mib() -> float:
    """VmHWM of this process (a fresh child per measurement, so peaks do not carry over)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def rss_child(name: str, n: int) -> None:
    """Peak RSS of building the inputs and one 2-thread call: inputs + outputs, no more."""
    s = inputs(n)
    base = peak_rss_mib()
    cases(s)[name][0](2)
    print(json.dumps({"inputs_mib": base, "peak_mib": peak_rss_mib()}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e5, 1e6, 1e7])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ref-samples", type=int, default=20_000)
    ap.add_argument("--no-rss", action="store_true", help="skip the per-size peak-RSS children")
    ap.add_argument("--rss-child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_child:
        return rss_child(args.rss_child[0], int(float(args.rss_child[1])))
    print(
        f"crashmc {crashmc.__version__}, numpy {np.__version__}, {crashmc._core.thread_count()} threads available, "
        f"lane kernels on {crashmc._core.ISA}"
    )
    print(
        f"{'kernel':9s} {'n':>9s} {'1 thread':>11s} {'2 threads':>11s} {'2t, cold':>11s} {'2t, out=':>11s} {'2t, sel':>11s} {'sel, cold':>11s} {'numpy':>11s} {'numpy cold':>11s} {'python':>11s} "
        f"{'1t/numpy':>9s} {'2t/numpy':>9s} {'cold/numpy':>10s} {'cold/np cold':>12s} {'out/numpy':>9s} {'sel/numpy':>9s} {'sel cold/np cold':>16s} {'2t/1t':>6s} {'2t/python':>10s} {'peak MiB':>9s}   (samples/s)"
    )
    ref_rate = {}
    for size in args.sizes:
        n = int(size)
        s = inputs(n)
        # at least 10^6 samples of each timing: a 10^5-sample call takes 2 ms, about one
        # scheduling hiccup of this VM
        reps = max(args.repeat, int(1e6 // n))
        for name, (rust, numpy_fn, ref_fn) in cases(s).items():
            # numpy first, alone: crashmc's cached columns and refilled results would take the
            # huge pages its temporaries fault in (10^7 samples: 30 % slower interleaved)
            cold_columns()
            tn_ = best_interleaved({"numpy": (numpy_fn, None), "numpy cold": (numpy_fn, cold_heap)}, reps)
            sel = SELECTION[name]
            reuse, reuse_sel = rust(2), rust(2, outputs=sel)
            # Warm variants first, the cold ones (which empty the caches) last in each round;
            # the 2-thread calls right after the untimed warm-up call, as in a loop of calls:
            # after a few idle milliseconds the pool's second worker joins late (benches/wake.rs).
            t = best_interleaved(
                {
                    "2t": (lambda: rust(2), None),
                    "out": (lambda: rust(2, out=reuse), None),  # noqa: B023 - called at once
                    "sel": (lambda: rust(2, out=reuse_sel, outputs=sel), None),  # noqa: B023
                    "1t": (lambda: rust(1), None),
                    "cold": (lambda: rust(2), cold_columns),
                    "sel cold": (lambda: rust(2, outputs=sel), cold_columns),  # noqa: B023
                },
                reps,
                warm=lambda: rust(2),
            )
            del reuse, reuse_sel
            t1, t2, t2c, t2o, t2s, t2sc = (t[k] for k in ("1t", "2t", "cold", "out", "sel", "sel cold"))
            tn, tnc = tn_["numpy"], tn_["numpy cold"]
            if name not in ref_rate:
                m = min(args.ref_samples, n)
                t0 = time.perf_counter()
                for i in range(m):
                    ref_fn(i)
                ref_rate[name] = m / (time.perf_counter() - t0)
            r1, r2, r2c, r2o, r2s, r2sc, rn, rnc, rp = (
                n / t1,
                n / t2,
                n / t2c,
                n / t2o,
                n / t2s,
                n / t2sc,
                n / tn,
                n / tnc,
                ref_rate[name],
            )
            peak = "" if args.no_rss else f"{_child_peak(name, n):9.0f}"
            print(
                f"{name:9s} {n:9.0e} {r1:11.3e} {r2:11.3e} {r2c:11.3e} {r2o:11.3e} {r2s:11.3e} {r2sc:11.3e} {rn:11.3e} {rnc:11.3e} {rp:11.3e} "
                f"{r1 / rn:9.1f} {r2 / rn:9.1f} {r2c / rn:10.1f} {r2c / rnc:12.1f} {r2o / rn:9.1f} {r2s / rn:9.1f} {r2sc / rnc:16.1f} {r2 / r1:6.2f} {r2 / rp:10.0f} {peak}"
            )
        del s
    print("peak MiB: VmHWM of a fresh process that builds the inputs and makes one 2-thread call")
    print(
        "cold: the column cache and the C heap's free memory emptied before each call (a process's first call: fresh pages for every column);"
    )
    print("numpy cold: the C heap's free memory emptied before each call (fresh pages for every temporary)")
    print(
        f"sel: outputs= {SELECTION} refilled with out=; sel, cold: the same fields as a fresh result, caches emptied as for cold"
    )


def _child_peak(name: str, n: int) -> float:
    out = subprocess.run([sys.executable, __file__, "--rss-child", name, str(n)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["peak_mib"]


if __name__ == "__main__":
    main()
