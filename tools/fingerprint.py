"""Fingerprints of crashmc's results, to show that a refactor changes no bit.

Hashes Monte Carlo studies (every statistic of their accumulators), reconstructions of both
engines (draws, weights, log evidence, schedule), batch solves, and ``crashmc solve --json``
of every shipped case. Run it before and after a change and compare:

    python tools/fingerprint.py > before.json
    ... change ...
    python tools/fingerprint.py | diff before.json -

Only public API is used, so the script survives internal renames.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
import sys
import warnings

import infer_example  # tools/, beside this script: the both-methods reconstruction's prior
import numpy as np

import crashmc
from crashmc import infer, mc
from crashmc.mc.example import example_inputs
from crashmc.units import G


def digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(np.ascontiguousarray(p, dtype=float).tobytes())
        elif isinstance(p, (bytes, bytearray)):
            h.update(p)
        else:
            h.update(json.dumps(p, sort_keys=True, default=repr).encode())
    return h.hexdigest()[:24]


def study(r) -> str:
    qs = np.linspace(0.01, 0.99, 25)
    parts = [r.n, r.status_counts]
    for name in r.outputs:
        parts += [r.count(name), r.mean(name), r.std(name), r.min(name), r.max(name), r.quantile(name, qs).tolist()]
        parts += list(r.histogram(name))
    return digest(*parts)


def posterior(p) -> str:
    qs = np.array([0.05, 0.25, 0.5, 0.75, 0.95])
    parts = [p.evals, p.ess, p.log_evidence, p.draws, np.asarray(p.weights)]
    for name in ("v1", "v2", "delta_v1", "energy_loss"):
        parts += [p.mean(name), p.std(name), p.quantile(name, qs).tolist(), p.mean_se(name)]
    s = p.samples(resample=False)
    parts += [np.asarray(s[k]) for k in sorted(s)]
    return digest(*parts)


def momentum_prior() -> dict:
    return dict(
        m1=1500.0,
        m2=mc.Normal(1300.0, 30.0),
        k1=1.2,
        k2=1.1,
        x1=1.0,
        y1=0.4,
        x2=-1.2,
        y2=0.3,
        theta=mc.Normal(1.2, 0.05),
        v1=mc.Normal(13.0, 3.0),
        v2=mc.Normal(11.0, 3.0),
        theta_n=mc.Normal(0.3, 0.1),
        e=mc.Uniform(0.0, 0.3),
    )


def energy_prior() -> dict:
    return dict(
        m1=mc.Normal(1500.0, 30.0),
        m2=1300.0,
        k1=1.2,
        k2=1.1,
        x1=1.0,
        y1=0.4,
        x2=-1.2,
        y2=0.3,
        theta=1.2,
        energy=mc.Normal(90e3, 9e3),
        theta_e=mc.Normal(0.5, 0.1),
        e=mc.Uniform(0.0, 0.2),
    )


def studies() -> dict:
    out = {}
    out["momentum"] = study(mc.run("momentum", momentum_prior(), n=300_000, seed=11))
    out["momentum_threads1"] = study(mc.run("momentum", momentum_prior(), n=300_000, seed=11, threads=1))
    out["energy"] = study(mc.run("energy", energy_prior(), n=300_000, seed=12))
    out["crash3"] = study(mc.run("crash3", example_inputs(), n=200_000, seed=13))
    out["crash3_all"] = study(mc.run("crash3", example_inputs(), n=50_000, seed=14, outputs="all"))
    kept = mc.run("momentum", momentum_prior(), n=20_000, seed=15, keep=500)
    out["momentum_keep"] = digest(study(kept), *[np.asarray(v) for _, v in sorted(kept.samples.items())])
    barrier = dict(momentum_prior(), m2=math.inf, v2=0.0, k2=1.0)
    out["barrier"] = study(mc.run("momentum", barrier, n=100_000, seed=16))
    return out


def tight_items(ev):
    return [
        infer.Observe("delta_v1", ev["dv1"], 0.25),
        infer.RunOut(
            2,
            distance=mc.TruncatedNormal(ev["d"], 0.3, 0.0, math.inf),
            drag=mc.Normal(0.7, 0.05),
            direction=ev["phi"],
            direction_sd=0.05,
            speed_sd=0.3,
        ),
    ]


def reconstructions() -> dict:
    prior = momentum_prior()
    r = crashmc.momentum(1500.0, 1300.0, 1.2, 1.1, 1.0, 0.4, -1.2, 0.3, 1.2, 14.5, 9.0, theta_n=0.32, e=0.15)
    vx, vy = float(r.v2x_after), float(r.v2y_after)
    s = math.hypot(vx, vy)
    ev = dict(dv1=float(r.delta_v1), d=s * s / (2 * 0.7 * G), phi=math.atan2(-vx, vy))
    weak = [
        infer.Observe("delta_v1", ev["dv1"], 1.0),
        infer.RunOut(2, distance=mc.TruncatedNormal(ev["d"], 0.5, 0.0, math.inf), drag=mc.Normal(0.7, 0.08), speed_sd=1.5),
    ]
    bounded = [infer.Observe("delta_v1", ev["dv1"], 0.5), infer.Bounds("v2", 5.0, 12.0), infer.Observe("e", 0.15, 0.05)]
    out = {
        "tempered": posterior(infer.run("momentum", prior, tight_items(ev), n=400_000, seed=21, warn=False)),
        "tempered_threads1": posterior(infer.run("momentum", prior, tight_items(ev), n=400_000, seed=21, threads=1, warn=False)),
        "weighted": posterior(infer.run("momentum", prior, weak, n=2_000_000, seed=22, warn=False)),
        "bounds": posterior(infer.run("momentum", prior, bounded, n=400_000, seed=23, warn=False)),
    }
    crush = infer_example.crush_evidence(label=None)
    out["crush_energy"] = posterior(infer.run("momentum", infer_example.prior(), [crush], n=400_000, seed=24, warn=False))
    return out


def batch() -> dict:
    rng = np.random.default_rng(5)
    n = 4096
    v1, v2, tn = rng.uniform(5, 25, n), rng.uniform(0, 20, n), rng.uniform(-1, 1, n)
    m = crashmc.momentum(1500.0, 1300.0, 1.2, 1.1, 1.0, 0.4, -1.2, 0.3, 1.2, v1, v2, theta_n=tn, e=0.2)
    en = crashmc.energy(
        1500.0, 1300.0, 1.2, 1.1, 1.0, 0.4, -1.2, 0.3, 1.2, energy=rng.uniform(1e4, 2e5, n), theta_e=tn + 1.2, e=0.2
    )
    res = {}
    for name, r in (("momentum", m), ("energy", en)):
        cols = {f.name: getattr(r, f.name) for f in dataclasses.fields(r)}
        cols = {k: np.asarray(v) for k, v in cols.items() if isinstance(v, np.ndarray)}
        res[name] = digest(*[cols[k] for k in sorted(cols)], sorted(cols))
    return res


def cases() -> dict:
    listing = subprocess.run([sys.executable, "-m", "crashmc", "cases", "--json"], capture_output=True, text=True, check=True)
    names = [c["name"] if isinstance(c, dict) else c for c in json.loads(listing.stdout)["cases"]]
    out = {}
    for name in names:
        p = subprocess.run([sys.executable, "-m", "crashmc", "solve", name, "--json"], capture_output=True, text=True)
        out[name] = digest(p.returncode, p.stdout)
    p = subprocess.run(
        [sys.executable, "-m", "crashmc", "reconstruct", "illustrative_reconstruction", "--json", "--samples", "400000"],
        capture_output=True,
        text=True,
    )
    body = json.loads(p.stdout) if p.stdout.strip() else {}
    for k in ("elapsed", "seconds", "time"):
        body.pop(k, None)
    out["reconstruct_illustrative"] = digest(p.returncode, body)
    return out


def main() -> None:
    warnings.simplefilter("ignore")
    report = {"studies": studies(), "reconstructions": reconstructions(), "batch": batch(), "cases": cases()}
    json.dump(report, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
