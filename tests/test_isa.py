"""The lane kernels give the same bits on every vector instruction set (AVX-512, AVX2, the
x86-64 baseline), chosen per process by CRASHMC_ISA: batch results of all three solvers,
odd samples included, and a whole Monte Carlo study."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import crashmc

SCRIPT = r"""
import hashlib, math
import numpy as np
import crashmc
from crashmc import mc
from crashmc._arrays import KNOWN_SPEED_ARGS
from crashmc.mc.example import example_inputs

rng = np.random.default_rng(4)
n = 30_001
def odd(a):
    # about 2% odd values: invalid, overflowing, huge angles
    a = np.array(a, dtype=float)
    pick = rng.random(a.shape) < 0.02
    a[pick] = rng.choice([np.nan, np.inf, -1.0, 0.0, 1e300, 1e-300, 1e7], pick.sum())
    return a
m = dict(m1=odd(rng.uniform(400, 4000, n)), m2=rng.uniform(400, 4000, n), k1=rng.uniform(0.6, 2.2, n),
         k2=rng.uniform(0.6, 2.2, n), x1=rng.uniform(-1.2, 1.2, n), y1=rng.uniform(-3, 3, n),
         x2=rng.uniform(-1.2, 1.2, n), y2=rng.uniform(-3, 3, n), theta=odd(rng.uniform(-math.pi, math.pi, n)))
h = hashlib.sha256()
def feed(r):
    for name, v in r.to_dict().items():
        h.update(name.encode() + np.ascontiguousarray(v).tobytes())
feed(crashmc.momentum(**m, v1=odd(rng.uniform(-5, 40, n)), v2=rng.uniform(-5, 40, n),
                      theta_n=rng.uniform(-math.pi, math.pi, n), e=rng.uniform(0, 1, n), mu_frac=rng.uniform(0, 1, n)))
feed(crashmc.energy(**m, energy=odd(rng.uniform(0, 3e5, n)), theta_e=rng.uniform(-4, 4, n), e=rng.uniform(0, 0.5, n)))
known = np.where(rng.random(n) < 0.3, rng.uniform(-5, 40, n), np.nan)
feed(crashmc.energy(**m, energy=rng.uniform(0, 3e5, n), theta_e=rng.uniform(-4, 4, n), e=rng.uniform(0, 0.5, n), v2=known))
r = mc.run("crash3", example_inputs(), n=100_000, seed=5, keep=20_000, outputs="all")
for name in r.outputs:
    h.update(repr((r.count(name), r.mean(name).hex(), r.std(name).hex(), r.histogram(name)[0].tobytes())).encode())
s = r.samples
feed(crashmc.crash3(s["depths1"], s["positions1"], s["depths2"], s["positions2"], face1="front", face2="front",
                    **{KNOWN_SPEED_ARGS.get(k, k): odd(s[k]) if k == "theta_e" else s[k] for k in crashmc._core.CRASH3_INPUTS}))
print(crashmc._core.ISA, h.hexdigest())
"""


def _run(isa: str | None) -> tuple[str, str]:
    env = dict(os.environ)
    env.pop("CRASHMC_ISA", None)
    if isa is not None:
        env["CRASHMC_ISA"] = isa
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    got, digest = out.stdout.split()
    return got, digest


def test_isa_constant_names_the_instruction_set():
    assert crashmc._core.ISA in ("avx512", "avx2", "baseline")


@pytest.mark.parametrize("isa", ["avx2", "baseline"])
def test_every_instruction_set_gives_the_same_bits(isa):
    default_isa, default_digest = _run(None)
    got, digest = _run(isa)
    # The variable is honoured when this CPU has the set (baseline: always).
    assert got == isa or (isa != "baseline" and got == "baseline")
    if got == default_isa:
        pytest.skip(f"this CPU's best set is {isa}: nothing to compare")
    assert digest == default_digest
