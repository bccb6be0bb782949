"""Quasi-Monte Carlo designs of a study: Sobol' points or a Latin hypercube (scipy.stats.qmc)
of uniforms, which the core maps to inputs, solves and folds on the vectorized batch path."""

from __future__ import annotations

import warnings
from typing import Optional

import numpy as np

from crashmc.errors import InputError

#: Design rows generated and handed to the core per call: the design's memory, whatever n.
QMC_CHUNK = 1 << 16


def run_qmc(plan, study, *, sampler: str, threads: Optional[int], chunk: int = QMC_CHUNK):
    """A Sobol' or Latin-hypercube design (scipy.stats.qmc) of uniforms, which the core maps to
    inputs (the same map as the random stream's draws), solves and folds.

    Sobol' points are generated ``chunk`` rows at a time (the first n points of one scrambled
    sequence, in order), so memory does not grow with n. A Latin hypercube is one design over
    all n rows (its strata span the whole design), so it is generated at once, n × d values,
    and handed to the core in chunks. Rows are folded in blocks of ``block_size``; chunks hold
    whole blocks (when a block is smaller than a chunk), so the result does not depend on the
    chunk size.
    """
    from scipy.stats import qmc

    dims = study.dimensions
    if not dims:
        raise InputError("inputs", "a quasi-Monte Carlo design needs at least one uncertain input", show_value=False)
    d = len(dims)
    if sampler not in ("sobol", "lhs"):
        raise InputError("sampler", "must be 'random', 'sobol' or 'lhs'", sampler)
    chunk = max(1, chunk // plan.block_size) * plan.block_size
    acc = study.empty()
    if sampler == "sobol":
        sobol = qmc.Sobol(d, scramble=True, seed=plan.seed)
        if plan.n & (plan.n - 1):
            warnings.warn(f"The balance properties of Sobol' points require n to be a power of 2; n = {plan.n}.", stacklevel=3)
        done = 0
        while done < plan.n:
            m = min(chunk, plan.n - done)
            with warnings.catch_warnings():
                # the partial sums of a power-of-2 design are not powers of 2; n was checked above
                warnings.simplefilter("ignore", UserWarning)
                u = sobol.random(m)
            acc.merge(study.run_uniforms(u, threads))
            done += m
    else:
        u_all = qmc.LatinHypercube(d, seed=plan.seed).random(plan.n)
        for s in range(0, plan.n, chunk):
            acc.merge(study.run_uniforms(np.ascontiguousarray(u_all[s : s + chunk]), threads))
    return acc
