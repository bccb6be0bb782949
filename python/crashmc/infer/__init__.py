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
normals of every uncertain input (docs/reconstruction.md): tight evidence is reached through
adaptive temperatures with resampling and Metropolis moves; weak evidence goes to the weighted
engine, the forward engine's own proposals weighted in place (all of the budget, memory flat
in n). Failure (few effective samples, a dominant weight, evidence
that contradicts the model in a check, evidence less likely than any the model itself
simulates, a posterior pressed against a bound of its prior) is a warning and a flag on the
:class:`Posterior` naming the item that pulls.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from crashmc import _core, plausibility
from crashmc._arrays import threads_arg
from crashmc._drivers import client_arg
from crashmc.errors import InputError
from crashmc.infer import evidence as _evidence
from crashmc.infer.draws import Draws, IslandDraws, WeightedDraws, WeightedStats
from crashmc.infer.evidence import *  # noqa: F403 (every kind of evidence: evidence.__all__)
from crashmc.infer.evidence import compile_evidence, evidence_list
from crashmc.infer.posterior import CHECK_TAIL, Check, Posterior, weighted_quantile
from crashmc.infer.tempered import (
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
from crashmc.infer.tension import Tension, assess
from crashmc.infer.weighted import WEIGHTED_KEEP, WeightedPlan, run_weighted
from crashmc.mc.plan import DEFAULT_ACCEPT, MODELS, RECONSTRUCTION_OUTPUTS, make_plan, status_codes

__all__ = [
    *_evidence.__all__,
    "Check",
    "Posterior",
    "ReconstructionWarning",
    "Tension",
    "run",
    "weighted_quantile",
]

#: Bounds whose prior probability is below this are flagged (the prior barely reaches them).
BOUNDS_PRIOR_MIN = 1e-3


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
    client: Any = None,
    progress: bool = False,
    checkpoint: Optional[Union[str, os.PathLike]] = None,
    particles: Optional[int] = None,
    islands: Optional[int] = None,
    accept=DEFAULT_ACCEPT,
    outputs=None,
    warn: bool = True,
    engine: Any = None,
) -> Posterior:
    """The posterior of ``model`` with prior ``inputs`` (as :func:`crashmc.mc.run`) given
    ``evidence``, spending about ``n`` model evaluations.

    * ``seed`` fixes the result bit for bit, whatever ``threads``.
    * ``client``: None (this machine) or a ``dask.distributed.Client`` (``engine=`` is its
      deprecated name): the Metropolis
      sweeps (nearly all of the model evaluations) run as tasks of whole tiles of particles on
      its workers, the prior draw, temperatures and resampling stay here; the weighted engine
      runs its blocks as tasks. The same bits as a local run, also when a worker dies and its
      tasks run again.
    * ``checkpoint``: a file that receives the particle system after every tempering stage
      (the weighted engine: its statistics after every call, or round of Dask tasks); a run
      that finds one (of the same reconstruction) continues from it to the same bits.
    * ``particles``: the size of the particle system (default n/64 in [512, 65536], a multiple
      of 256); ``islands``: independent particle systems it is split into (default 16), whose
      spread gives every Monte Carlo error. With weak evidence (the prior proposals keep half
      their ESS at the posterior) the rest of the budget goes to the weighted engine
      (``Posterior.weighted``); fixing ``particles`` keeps the tempered engine.
    * ``accept``: statuses admitted to the posterior (default as mc.run: ok, ill_conditioned).
    * ``outputs``: the outputs the weighted engine follows over every proposal, besides the
      uncertain inputs and the outputs the evidence reads (default
      :data:`RECONSTRUCTION_OUTPUTS`: ΔV, PDOF, energies and speeds; ``"all"``: every output);
      the others come from its kept proposals. The tempered engine keeps every quantity.
    * Ctrl-C stops between core calls with KeyboardInterrupt (a system short of β = 1 is not a
      posterior, so none is returned); with ``checkpoint`` the run resumes from the last stage
      (the weighted engine: from the last call's blocks).
    """
    if model not in MODELS:
        raise InputError("model", f"must be one of {', '.join(MODELS)}", model)
    client = client_arg(client, engine)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1000 <= n <= 10**11:
        raise InputError("n", "must be a whole number of model evaluations in [1000, 1e11]", n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise InputError("seed", "must be a whole number in [0, 2**64)", seed)
    threads = threads_arg(threads)
    plan = make_plan(model, inputs, n=1, seed=0, outputs="all", accept=accept)
    evidence = evidence_list(evidence)
    doubtful = plausibility.screen_plan(plan) + plausibility.check_evidence(evidence)
    plausibility.warn_all(doubtful)
    input_names, output_names = list(plan.input_names), list(plan.outputs)
    compiled = compile_evidence(model, input_names, output_names, evidence)
    if outputs is None:
        followed = RECONSTRUCTION_OUTPUTS[model]
    elif isinstance(outputs, str) and outputs == "all":
        followed = tuple(output_names)
    else:
        try:
            followed = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        except TypeError:
            raise InputError("outputs", "must be None, 'all' or a list of output names", outputs) from None
        unknown = [o for o in followed if o not in output_names]
        if unknown:
            raise InputError(
                "outputs", f"{unknown[0]!r} is not an output of {model} ({', '.join(output_names)})", show_value=False
            )
    codes = status_codes(accept)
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
    path = None if checkpoint is None else Path(checkpoint)
    if not fixed and r.ess_fraction_at(1.0) >= TARGET_ESS and n >= 4 * particles:
        # weak evidence: the forward engine's proposals weighted in place carry it
        post = _weighted(
            spec, problem, r, followed, n=n, seed=seed, threads=threads, client=client, progress=progress, checkpoint=path
        )
    else:
        post = _tempered(spec, r, n=n, seed=seed, client=client, threads=threads, progress=progress, checkpoint=path)
    post.plausibility_warnings = list(doubtful)
    if warn:
        for w in post.warnings:
            warnings.warn(w, ReconstructionWarning, stacklevel=2)
    return post


def _tempered(spec, r, *, n, seed, client, threads, progress, checkpoint) -> Posterior:
    """Tempers the particle system ``r`` to the posterior, then spends what is left of ``n`` on
    kept sweeps at β = 1."""
    prior = r.records()
    sweep = local_sweeps(threads) if client is None else dask_sweeps(client, spec)
    fp = "" if checkpoint is None else fingerprint(spec, n=n, particles=r.particles, islands=r.islands, seed=seed)
    info = temper(r, n=n, sweep=sweep, progress=progress, checkpoint=checkpoint, fp=fp)
    if info["moves"] and not info["budget_exhausted"]:
        k = kept_sweeps(r, n=n)
        if k > 0:
            system_w = r.weights()
            rec, w, island_w = rejuvenate(r, sweeps=k, sweep=sweep, progress=progress)
            info["kept_sweeps"] = k
            return _posterior(spec, rec, w, island_w, prior, info, seed=seed, r=r, system_w=system_w)
    return _posterior(spec, r.records(), r.weights(), np.exp(r.island_log_weights()), prior, info, seed=seed, r=r)


def _weighted(spec, problem, r, followed, *, n, seed, threads, client, progress, checkpoint) -> Posterior:
    """The weighted engine on the rest of the budget: the first proposals kept whole (the
    draws, the checks, the prior sample and every other quantity), every proposal folded into
    the statistics of the uncertain inputs, the ``followed`` outputs and those the evidence
    reads."""
    plan, compiled, _ = spec
    ni, outputs, layout = len(plan.input_names), list(plan.outputs), problem.layout
    read = set(problem.outputs_read) | {outputs.index(o) for o in followed}
    columns = [layout.input(i) for i in range(ni)] + [layout.output(k) for k in sorted(read)]
    keep = int(min(WEIGHTED_KEEP, (n - r.evals) // 2))
    wp = WeightedPlan(spec, tuple(columns), n=n - r.evals - keep, seed=seed, keep=keep)
    weighted = wp.study(problem, threads)
    acc, resumed = run_weighted(wp, weighted, threads=threads, client=client, progress=progress, checkpoint=checkpoint)
    kept = weighted.kept()
    ll = kept[:, layout.log_likelihood]
    w = np.where(np.isfinite(ll), np.exp(np.minimum(ll - weighted.ll_ref, 700.0)), 0.0)
    info = {"betas": [0.0, 1.0], "acceptance": [], "moves": [], "budget_exhausted": False}
    info.update(proposals=wp.n, kept=keep)
    if resumed is not None:
        info["resumed_at_block"] = resumed
    names = list(plan.input_names) + outputs + list(compiled.aux_names)
    stats = WeightedStats(acc, {names[c]: k for k, c in enumerate(weighted.columns)}, weighted.ll_ref)
    evals = r.evals + keep + wp.n
    return _posterior(spec, kept, w, w, kept, info, seed=seed, weighted=stats, evals=evals)


def _posterior(spec, rec, w, island_w, prior, info, *, seed, r=None, system_w=None, weighted=None, evals=None) -> Posterior:
    """The Posterior of records ``rec`` with weights ``w``, ``prior`` the prior sample's
    records: the tempered engine's (``island_w`` the weights within each of ``r``'s islands,
    ``system_w`` the system's at β = 1 when ``rec`` holds kept sweeps) or, with ``weighted``
    (its statistics), the weighted engine's kept proposals."""
    plan, compiled, codes = spec
    model, input_names, output_names = plan.model, list(plan.input_names), list(plan.outputs)
    ni, no, na = len(input_names), len(output_names), len(compiled.aux_names)
    k_items = len(compiled.items)
    layout = _core.RecordLayout(ni, no, na, k_items)
    names = input_names + output_names + list(compiled.aux_names)
    cols = [layout.input(i) for i in range(ni)] + [layout.output(i) for i in range(no)] + [layout.aux(i) for i in range(na)]
    for k, derived in enumerate(compiled.derived):
        for j, name in enumerate(derived):
            names.append(name)
            cols.append(layout.item_derived(k, j))
    values = rec[:, cols]
    admitted = np.isin(prior[:, layout.status].astype(int), codes) & np.isfinite(prior[:, layout.log_likelihood])
    if weighted is not None:
        # the weighted engine's kept proposals are prior and posterior draws at once: the
        # rows not admitted weigh 0 in the posterior, so one array serves both
        values[~admitted] = np.nan
        prior_values = values
    else:
        prior_values = prior[:, cols]
        prior_values[~admitted] = np.nan
    ll0 = prior[:, layout.log_likelihood]
    lw = np.where(np.isfinite(ll0), ll0, -np.inf)
    if np.isfinite(lw).any():
        e = np.exp(lw - lw.max())
        prior_ess = float(e.sum() ** 2 / (e**2).sum())
    else:
        prior_ess = 0.0
    checks = []
    n_admit = max(1, int(admitted.sum()))
    for k in range(k_items):
        for j, quantity in enumerate(compiled.checks[k]):
            c_post = rec[:, layout.item_check(k, j)]
            c_prior = prior[:, layout.item_check(k, j)]
            if compiled.sources[k].check_kind == "inside":
                p_in = float(np.sum(np.exp(prior[admitted, layout.item_log_likelihood(k)])) / n_admit)
                checks.append(Check(compiled.labels[k], "P_prior(in bounds)", p_in, p_in, p_in < BOUNDS_PRIOR_MIN))
                continue
            ok = np.isfinite(c_post)
            q = float(np.sum(w[ok] * c_post[ok]) / max(np.sum(w[ok]), 1e-300))
            okp = admitted & np.isfinite(c_prior)
            qp = float(np.mean(c_prior[okp])) if okp.any() else float("nan")
            checks.append(Check(compiled.labels[k], quantity, q, qp, not CHECK_TAIL <= q <= 1 - CHECK_TAIL))
    draws: Draws
    if weighted is None:
        assert r is not None
        draws = IslandDraws(
            names, values, w, island_weights=island_w, islands=r.islands, log_z=np.asarray(r.log_z), system_weights=system_w
        )
    else:
        draws = WeightedDraws(names, values, w, stats=weighted)
        prior_ess = draws.ess  # the proposals are the prior's: their ESS is the run's
    post = Posterior(
        model=model,
        draws=draws,
        particles=len(w) if r is None else r.particles,
        prior_values=prior_values,
        prior_ess=prior_ess,
        checks=checks,
        info=info,
        evals=int(r.evals if evals is None else evals),
        seed=seed,
        labels=compiled.labels,
        input_names=input_names,
        output_names=output_names,
    )
    dists = dict(zip(input_names, plan.scalars))
    dists.update(zip(compiled.aux_names, compiled.aux_scalars))
    post.set_tension(
        assess(
            compiled,
            prior,
            admitted,
            layout=layout,
            seed=seed,
            distributions={k: v for k, v in dists.items() if k in post.names},
            median=lambda name: float(post.quantile(name, 0.5)),
            labels=compiled.labels,
        )
    )
    return post
