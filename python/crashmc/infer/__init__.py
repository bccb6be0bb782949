"""Reconstruction from evidence (docs/model.md §13): the posterior of the pre-impact speeds (and
every other input and output) given what was found at the scene.

    from crashmc import infer, mc
    from crashmc.mc.example import example_inputs
    post = infer.run("crash3", example_inputs(),
                     [infer.Observe("delta_v1", 7.2, 0.36),
                      infer.RunOut(2, distance=mc.Normal(14.0, 0.5), drag=mc.Normal(0.7, 0.05),
                                   direction=-2.2, direction_sd=0.1, speed_sd=0.5)],
                     n=10**6, seed=1)
    print(post)                        # prior against posterior, ESS, log evidence, checks
    post.quantile("v1", [0.05, 0.5, 0.95])

``model`` and ``inputs`` are those of :func:`crashmc.mc.run` (the prior); ``evidence`` a list
of :class:`Observe`, :class:`Bounds`, :class:`RunOut` and :class:`CrushEnergy` items. The
Rust engine runs sequential Monte Carlo with likelihood tempering over the latent standard
normals of every uncertain input (docs/reconstruction.md); weak evidence ends in one step
(weighted prior proposals), tight evidence is reached through adaptive temperatures with
resampling and Metropolis moves. Failure (few effective samples, a dominant weight, evidence
that contradicts the model) is a warning and a flag on the :class:`Posterior`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from crashmc._arrays import threads_arg
from crashmc.errors import InputError
from crashmc.infer.engine import (
    MAX_PARTICLES,
    TARGET_ESS,
    build,
    core_problem,
    dask_sweeps,
    default_islands,
    default_particles,
    fingerprint,
    kept_sweeps,
    local_sweeps,
    rejuvenate,
    temper,
)
from crashmc.infer.evidence import Bounds, CrushEnergy, Observe, RunOut, compile_evidence
from crashmc.infer.posterior import CHECK_TAIL, Check, Posterior, weighted_quantile
from crashmc.mc.plan import DEFAULT_ACCEPT, MODELS, _status_codes, make_plan

__all__ = [
    "Bounds",
    "Check",
    "CrushEnergy",
    "Observe",
    "Posterior",
    "ReconstructionWarning",
    "RunOut",
    "run",
    "weighted_quantile",
]

#: Bounds whose prior probability is below this are flagged (the prior barely reaches them).
BOUNDS_PRIOR_MIN = 1e-3
ITEM_SLOTS = 6


class ReconstructionWarning(UserWarning):
    """A reconstruction whose result should not be trusted as it stands (see Posterior.warnings)."""


def run(
    model: str,
    inputs: Mapping[Any, Any],
    evidence,
    *,
    n: int,
    seed: int,
    threads: Optional[int] = None,
    engine: Any = None,
    progress: bool = False,
    checkpoint: Optional[Union[str, os.PathLike]] = None,
    particles: Optional[int] = None,
    islands: Optional[int] = None,
    accept=DEFAULT_ACCEPT,
    warn: bool = True,
) -> Posterior:
    """The posterior of ``model`` with prior ``inputs`` (as :func:`crashmc.mc.run`) given
    ``evidence``, spending about ``n`` model evaluations.

    * ``seed`` fixes the result bit for bit, whatever ``threads``.
    * ``engine``: None (this machine) or a ``dask.distributed.Client``: the Metropolis
      sweeps (nearly all of the model evaluations) run as tasks of whole tiles of particles on
      its workers; the prior draw, temperatures and resampling stay here. The same bits as a
      local run, also when a worker dies and its tasks run again.
    * ``checkpoint``: a file that receives the particle system after every tempering stage; a
      run that finds one (of the same reconstruction) continues from it to the same bits.
    * ``particles``: the size of the particle system (default n/64 in [512, 65536], a multiple
      of 256); ``islands``: independent particle systems it is split into (default 16), whose
      spread gives every Monte Carlo error. With weak evidence (the prior proposals keep half
      their ESS at the posterior) the budget goes into one large weighted prior sample.
    * ``accept``: statuses admitted to the posterior (default as mc.run: ok, ill_conditioned).
    * Ctrl-C stops between core calls with KeyboardInterrupt (a system short of β = 1 is not a
      posterior, so none is returned); with ``checkpoint`` the run resumes from the last stage.
    """
    if model not in MODELS:
        raise InputError("model", f"must be one of {', '.join(MODELS)}", model)
    client = None
    if engine is not None and engine != "local":
        if not (hasattr(engine, "submit") and hasattr(engine, "gather") and hasattr(engine, "scheduler_info")):
            raise InputError("engine", "must be None or a dask.distributed.Client", type(engine).__name__)
        client = engine
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1000 <= n <= 10**11:
        raise InputError("n", "must be a whole number of model evaluations in [1000, 1e11]", n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise InputError("seed", "must be a whole number in [0, 2**64)", seed)
    threads = threads_arg(threads)
    plan = make_plan(model, inputs, n=1, seed=0, outputs="all", accept=accept)
    input_names, output_names = list(plan.input_names), list(plan.outputs)
    compiled = compile_evidence(model, input_names, output_names, evidence)
    codes = _status_codes(accept)
    fixed = particles is not None
    if particles is None:
        particles = default_particles(int(n))
    if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) or not 64 <= particles <= MAX_PARTICLES:
        raise InputError("particles", f"must be a whole number in [64, {MAX_PARTICLES}]", particles)
    islands = default_islands(int(particles)) if islands is None else islands
    if not isinstance(islands, (int, np.integer)) or islands < 1 or particles % islands:
        raise InputError("islands", f"must divide particles ({particles})", islands)
    particles, islands, n, seed = int(particles), int(islands), int(n), int(seed)
    spec = (plan, compiled, tuple(codes))
    problem = core_problem(*spec)
    r = build(problem, particles=particles, islands=islands, seed=seed, threads=threads)
    spent = 0
    if not fixed and r.ess_fraction_at(1.0) >= TARGET_ESS and n >= 2 * particles + 256:
        # weak evidence: weighted prior proposals are enough; spend the budget on them
        big = min(MAX_PARTICLES, (n - r.evals) // 256 * 256)
        if big > particles:
            spent = r.evals  # the first system's evaluations, discarded
            particles, islands = big, default_islands(big)
            r = build(problem, particles=particles, islands=islands, seed=seed, threads=threads)
    prior = r.records()
    sweep = local_sweeps(threads) if client is None else dask_sweeps(client, spec)
    path = None if checkpoint is None else Path(checkpoint)
    fp = "" if path is None else fingerprint(spec, n=n, particles=particles, islands=islands, seed=seed, spent=spent)
    info = temper(r, n=n - spent, sweep=sweep, progress=progress, checkpoint=path, fp=fp)
    draws = None
    if info["moves"] and not info["budget_exhausted"]:
        k = kept_sweeps(r, n=n - spent)
        if k > 0:
            system_w = r.weights()
            draws = (*rejuvenate(r, sweeps=k, sweep=sweep, progress=progress), system_w)
            info["kept_sweeps"] = k
    post = _posterior(model, plan, compiled, r, prior, info, seed, spent, codes, input_names, output_names, draws)
    if warn:
        for w in post.warnings:
            warnings.warn(w, ReconstructionWarning, stacklevel=2)
    return post


def _posterior(model, plan, compiled, r, prior, info, seed, spent, codes, input_names, output_names, draws=None) -> Posterior:
    """The Posterior of the tempered system ``r`` or, when given, of its kept draws at β = 1
    (records, combined weights, within-island weights, the system's own weights)."""
    if draws is None:
        rec, w, island_w, system_w = r.records(), r.weights(), np.exp(r.island_log_weights()), None
    else:
        rec, w, island_w, system_w = draws
    ni, no, na = len(input_names), len(output_names), len(compiled.aux_names)
    at = ni + no + na
    k_items = len(compiled.items)
    names = input_names + output_names + list(compiled.aux_names)
    cols = list(range(at))
    for k, derived in enumerate(compiled.derived):
        for j, name in enumerate(derived):
            names.append(name)
            cols.append(at + 2 + k * ITEM_SLOTS + 3 + j)
    values = rec[:, cols]
    admitted = np.isin(prior[:, at + 1].astype(int), codes) & np.isfinite(prior[:, at])
    prior_values = prior[:, cols].copy()
    prior_values[~admitted] = np.nan
    ll0 = prior[:, at]
    lw = np.where(np.isfinite(ll0), ll0, -np.inf)
    if np.isfinite(lw).any():
        e = np.exp(lw - lw.max())
        prior_ess = float(e.sum() ** 2 / (e**2).sum())
    else:
        prior_ess = 0.0
    checks = []
    n_admit = max(1, int(admitted.sum()))
    for k in range(k_items):
        slot = at + 2 + k * ITEM_SLOTS
        kind = compiled.items[k][0]
        for j, quantity in enumerate(compiled.checks[k]):
            c_post = rec[:, slot + 1 + j]
            c_prior = prior[:, slot + 1 + j]
            if kind == "bounds":
                p_in = float(np.sum(np.exp(prior[admitted, slot])) / n_admit)
                checks.append(Check(compiled.labels[k], "P_prior(in bounds)", p_in, p_in, p_in < BOUNDS_PRIOR_MIN))
                continue
            ok = np.isfinite(c_post)
            q = float(np.sum(w[ok] * c_post[ok]) / max(np.sum(w[ok]), 1e-300))
            okp = admitted & np.isfinite(c_prior)
            qp = float(np.mean(c_prior[okp])) if okp.any() else float("nan")
            checks.append(Check(compiled.labels[k], quantity, q, qp, not CHECK_TAIL <= q <= 1 - CHECK_TAIL))
    return Posterior(
        model=model,
        names=names,
        values=values,
        weights=w,
        island_weights=island_w,
        islands=r.islands,
        log_z=np.asarray(r.log_z),
        checks=checks,
        info=info,
        prior_values=prior_values,
        evals=int(r.evals + spent),
        particles=r.particles,
        seed=seed,
        labels=compiled.labels,
        prior_ess=prior_ess,
        input_names=input_names,
        output_names=output_names,
        system_weights=system_w,
    )
