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
adaptive temperatures with resampling and Metropolis moves, and the rest of the budget buys
importance samples from a mixture fitted to the tempered particles; weak evidence goes to the
forward engine's own proposals weighted in place. Either way every evaluation of ``n`` is
spent (or a ``precision`` stops the run), in memory flat in n. Failure (few effective samples, a dominant weight, evidence
that contradicts the model in a check, evidence less likely than any the model itself
simulates, a posterior pressed against a bound of its prior) is a warning and a flag on the
:class:`Posterior` naming the item that pulls.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from crashmc import _core, plausibility
from crashmc._arrays import _from_quantity, threads_arg
from crashmc._drivers import client_arg
from crashmc.errors import InputError
from crashmc.fields import observable_kind
from crashmc.infer import evidence as _evidence
from crashmc.infer.draws import Draws, IslandDraws, WeightedDraws, WeightedStats
from crashmc.infer.evidence import *  # noqa: F403 (every kind of evidence: evidence.__all__)
from crashmc.infer.evidence import compile_evidence, evidence_list
from crashmc.infer.posterior import CHECK_TAIL, Check, Posterior, weighted_quantile
from crashmc.infer.tempered import (
    MAX_PARTICLES,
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
from crashmc.infer.tension import TEST_ROWS, Tension, assess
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
    precision: Optional[Mapping[str, float]] = None,
    proposals: str = "auto",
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
    * ``particles``: the size of the tempered particle system (default n/512 in [512, 16384],
      n/64 in [512, 65536] for ``proposals="moves"``; a multiple of 256); ``islands``:
      independent particle systems it is split into (default 16), whose spread gives the
      tempered engine's Monte Carlo errors.
    * ``proposals``: what the budget left at β = 1 is spent on: ``"prior"`` (the forward
      engine's proposals weighted in place, without tempering), ``"fitted"`` (importance
      sampling from a defensive Gaussian mixture fitted to the tempered particles),
      ``"moves"`` (Metropolis sweeps of the tempered system) or ``"auto"`` (default: the one of
      the largest predicted effective samples per second, docs/reconstruction.md). The
      weighted engines' statistics are ``Posterior.weighted``.
    * ``precision``: ``{name: se}`` (SI, as every value here) stops a weighted run (fitted or
      prior proposals) once the standard errors of each named quantity's 5, 50 and 95 %
      quantiles and mean are at most ``se`` (checked at block counts fixed in advance, so the
      bits do not depend on the threads); kept sweeps spend ``n`` and are judged at the end.
      A run that does not reach it warns. A value may be a pint quantity (converted by the
      quantity's kind; another dimension is refused); a target not below the quantity's
      posterior sd (any run meets it: a value in other units?) warns. ``Posterior.evals`` says what was spent, and
      ``info["precision_reached"]`` whether it was reached. Without it, a run spends ``n``.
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
    if proposals not in PROPOSALS:
        raise InputError("proposals", f"must be one of {', '.join(PROPOSALS)}", proposals)
    targets = precision_targets(precision, input_names + output_names + list(compiled.aux_names))
    followed = tuple(followed) + tuple(k for k in targets if k in output_names and k not in followed)
    if particles is None:
        particles = default_particles(int(n), moves=proposals == "moves")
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
    ctx = _Context(spec, problem, followed, targets, n=n, seed=seed, threads=threads, client=client, progress=progress)
    # the prior draw's effective fraction at β = 1 (over all its particles: an island's ESS
    # of 1 would be a fraction of 1/island size, not an efficiency)
    prior_draw = r.records()
    prior_fraction = _ess_of_log(prior_draw[:, problem.layout.log_likelihood]) / particles
    # the fitted proposals' best case: every proposal but the defensive share effective
    best_fitted = _core.predicted_rates(prior_fraction, 1.0 - _core.DEFENSIVE, r.dim, 0.0)
    weighted_room = n >= 4 * particles
    if weighted_room and (proposals == "prior" or (proposals == "auto" and best_fitted["prior"] >= best_fitted["fitted"])):
        post = _weighted(ctx, r, checkpoint=path, choice={"choice": "prior", "prior_fraction": prior_fraction})
    else:
        post = _tempered(ctx, r, prior_draw, proposals=proposals, prior_fraction=prior_fraction, checkpoint=path)
    if targets:
        post.warnings.extend(_precision_warnings(post, targets))
        errors = {k: _worst_error(post, k) for k in targets}
        post.info["precision_reached"] = reached = all(errors[k] <= v for k, v in targets.items())
        if not reached:
            worst = max(targets, key=lambda k: errors[k] / targets[k])
            post.warnings.append(
                f"the precision asked for was not reached within n = {n:,} evaluations: {worst}'s largest "
                f"standard error is {errors[worst]:.4g} against {targets[worst]:.4g}; increase n"
            )
    post.plausibility_warnings = list(doubtful)
    if warn:
        for w in post.warnings:
            warnings.warn(w, ReconstructionWarning, stacklevel=2)
    return post


#: What the budget left at β = 1 can be spent on (``run``'s ``proposals``).
PROPOSALS = ("auto", "prior", "fitted", "moves")
#: The quantiles whose standard errors ``precision`` bounds (with the mean's).
PRECISION_QUANTILES = (0.05, 0.5, 0.95)
#: A fitted proposal whose kept proposals' effective fraction is below this is not used, as a
#: fit that poor (under 1 effective proposal in 10^4) is not a reliable measure of itself.
MIN_FITTED_FRACTION = 1e-4


def precision_targets(precision, names: list) -> dict:
    """``precision`` checked: a mapping of quantity names to positive finite standard errors."""
    if precision is None:
        return {}
    if not isinstance(precision, Mapping) or not precision:
        raise InputError("precision", "must be a mapping of quantity names to standard errors, e.g. {'v1': 0.05}", precision)
    out = {}
    for k, v in precision.items():
        arg = f"precision[{k!r}]"
        if k not in names:
            raise InputError(arg, f"is not an input, output or evidence input ({', '.join(names)})", show_value=False)
        if hasattr(v, "magnitude") and hasattr(v, "units") and hasattr(v, "to"):
            # a pint quantity, in the SI unit of the quantity's kind (an evidence input's parts
            # have no field: they take plain SI numbers)
            kind = observable_kind(k)
            v = _from_quantity(arg, v, None if kind == "dimensionless" and "." in k else kind)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not (math.isfinite(v) and v > 0):
            raise InputError(arg, "must be a finite standard error > 0 (SI units)", v)
        out[k] = float(v)
    return out


def _precision_warnings(post, targets: dict) -> list:
    """A target at least as large as its quantity's posterior sd is met by a handful of
    effective samples: most likely a value in other units than SI."""
    out = []
    for k, v in targets.items():
        sd = float(post.std(k))
        if math.isfinite(sd) and sd > 0 and v >= sd:
            out.append(
                f"precision[{k!r}] = {v:.4g} (SI) is not below {k}'s posterior sd ({sd:.4g}): any run meets "
                "it; was it meant in other units?"
            )
    return out


def _worst_error(post, name: str) -> float:
    """The largest standard error of ``name``'s mean and :data:`PRECISION_QUANTILES` (inf when
    one is not finite)."""
    e = [float(post.mean_se(name)), *np.atleast_1d(post.quantile_se(name, PRECISION_QUANTILES)).tolist()]
    return math.inf if any(not math.isfinite(x) for x in e) else max(e)


class _Context:
    """What every engine of one run shares: the problem (``spec`` = plan, compiled evidence,
    admitted codes; ``problem`` the core's), the followed outputs, the precision targets, the
    budget, seed and how to run."""

    def __init__(self, spec, problem, followed, targets, *, n, seed, threads, client, progress):
        self.spec, self.problem, self.followed, self.targets = spec, problem, followed, targets
        self.n, self.seed, self.threads, self.client, self.progress = n, seed, threads, client, progress


def _tempered(ctx: _Context, r, prior, *, proposals: str, prior_fraction: float, checkpoint) -> Posterior:
    """Tempers the particle system ``r`` to the posterior, then spends what is left of ``n`` on
    fitted proposals, the prior's proposals or kept sweeps at β = 1: the one ``proposals``
    names or (auto) the one predicted to give the most effective samples per second. The fit's
    kept proposals are evaluated before the choice and count against ``n`` whatever it is.
    ``prior``: the records of ``r``'s prior draw."""
    spec, n, seed = ctx.spec, ctx.n, ctx.seed
    sweep = local_sweeps(ctx.threads) if ctx.client is None else dask_sweeps(ctx.client, spec)
    fp = "" if checkpoint is None else fingerprint(spec, n=n, particles=r.particles, islands=r.islands, seed=seed)
    info = temper(r, n=n, sweep=sweep, progress=ctx.progress, checkpoint=checkpoint, fp=fp)
    acceptance = info["acceptance"][-1] if info["acceptance"] else 0.0
    choice: dict[str, Any] = {"prior_fraction": prior_fraction}
    # the simulated-evidence test's prior draw, completed to TEST_ROWS within an eighth of the rest
    extra = max(0, min(TEST_ROWS - r.particles, (n - r.evals) // 8))
    left = n - r.evals - extra
    pilot = 0  # the fit's kept proposals, evaluated whatever is chosen
    best = "moves"
    if info["budget_exhausted"]:
        best = "tempered"
    elif proposals in ("auto", "fitted", "prior") and left >= 4 * MIN_KEEP:
        q = None if proposals == "prior" else r.fit_proposal(ctx.threads)
        fraction = None
        if q is not None:
            fitted = _fitted_run(ctx, q, left)
            kept_lw = fitted[1].kept_log_weights()
            pilot, fraction = len(kept_lw), _ess_of_log(kept_lw) / len(kept_lw)
            choice.update(fitted_fraction=fraction, components=len(q.weights))
        rates = _core.predicted_rates(prior_fraction, fraction, r.dim, acceptance)
        choice["rates"] = rates
        best = proposals if proposals != "auto" else max(rates, key=rates.__getitem__)
        if best == "fitted" and not (fraction is not None and (proposals == "fitted" or fraction >= MIN_FITTED_FRACTION)):
            best = "moves"
        if best == "fitted":
            choice["choice"] = "fitted"
            if extra:
                more = build(ctx.problem, particles=extra, islands=1, seed=_prior_seed(seed), threads=ctx.threads)
                prior = np.concatenate([prior, more.records()])
            wpath = None if checkpoint is None else checkpoint.with_name(checkpoint.name + ".fitted")
            return _weighted_posterior(ctx, fitted, info, choice, prior=prior, r=r, checkpoint=wpath, extra=extra)
        if best == "prior":
            choice["choice"] = "prior"
            wpath = None if checkpoint is None else checkpoint.with_name(checkpoint.name + ".weighted")
            return _weighted(ctx, r, checkpoint=wpath, choice=choice, info=info, spent=pilot)
    if best == "moves":
        sweeps, thin = kept_sweeps(r, n=n - pilot)
        if sweeps >= thin:
            choice["choice"] = "moves"
            system_w = r.weights()
            rec, w, island_w = rejuvenate(r, sweeps=sweeps, thin=thin, sweep=sweep, progress=ctx.progress)
            info.update(kept_sweeps=sweeps // thin, sweeps_at_posterior=sweeps, thin=thin, **choice)
            post = _posterior(spec, rec, w, island_w, prior, info, seed=seed, r=r, system_w=system_w, evals=r.evals + pilot)
            if proposals not in ("auto", "moves"):
                post.warnings.append(f'proposals="{proposals}" could not be used here; the budget went to Metropolis sweeps')
            return post
    # the budget ran out in tempering (or cannot pay for a sweep): the tempered system as it is
    choice["choice"] = "tempered"
    info.update(choice)
    return _posterior(
        spec, r.records(), r.weights(), np.exp(r.island_log_weights()), prior, info, seed=seed, r=r, evals=r.evals + pilot
    )


#: Proposals after tempering need a budget of at least 4 × this left: they keep at least
#: 2 × this whole (half the budget, at most WEIGHTED_KEEP) and run as many more.
MIN_KEEP = 1024


def _prior_seed(seed: int) -> int:
    """The seed of the prior draw that completes a small tempered system's to
    :data:`TEST_ROWS` crashes (a stream of its own, whatever the system's size)."""
    return (seed * 0x9E37_79B9_7F4A_7C15 + 0xA24B_AED4_963E_E407) % 2**64


def _ess_of_log(lw: np.ndarray) -> float:
    """(Σw)²/Σw² of weights given as logs (a value that is not finite weighs 0; 0 for none)."""
    lw = np.where(np.isfinite(lw), lw, -np.inf)
    if not np.isfinite(lw).any():
        return 0.0
    w = np.exp(lw - lw.max())
    return float(w.sum() ** 2 / (w**2).sum())


def _columns(ctx: _Context) -> tuple:
    """The record columns a weighted run follows: the inputs, the followed outputs, those the
    evidence reads, and the evidence inputs a precision names."""
    plan, compiled, _ = ctx.spec
    ni, outputs, layout = len(plan.input_names), list(plan.outputs), ctx.problem.layout
    read = set(ctx.problem.outputs_read) | {outputs.index(o) for o in ctx.followed}
    aux = [layout.aux(k) for k, name in enumerate(compiled.aux_names) if name in ctx.targets]
    return tuple([layout.input(i) for i in range(ni)] + [layout.output(k) for k in sorted(read)] + aux)


def _fitted_run(ctx: _Context, q, left: int):
    """The plan and core run of ``left`` evaluations of fitted proposals from ``q``: the first
    ``keep`` kept whole (evaluated here, the fit's pilot), the rest in blocks."""
    keep = int(min(WEIGHTED_KEEP, left // 2))
    wp = WeightedPlan(ctx.spec, _columns(ctx), n=left - keep, seed=ctx.seed, keep=keep, proposal=bytes(q.to_bytes()))
    return wp, wp.study(ctx.problem, ctx.threads)


def _weighted(ctx: _Context, r, *, checkpoint, choice, info=None, spent: int = 0) -> Posterior:
    """The weighted engine on the forward engine's proposals for the rest of the budget
    (``spent`` evaluations beside ``r``'s already made)."""
    keep = int(min(WEIGHTED_KEEP, (ctx.n - r.evals - spent) // 2))
    wp = WeightedPlan(ctx.spec, _columns(ctx), n=ctx.n - r.evals - spent - keep, seed=ctx.seed, keep=keep)
    if info is None:
        info = {"betas": [0.0, 1.0], "acceptance": [], "moves": [], "budget_exhausted": False}
    planned = (wp, wp.study(ctx.problem, ctx.threads))
    return _weighted_posterior(ctx, planned, info, choice, prior=None, r=r, checkpoint=checkpoint, extra=spent)


def _weighted_posterior(ctx: _Context, planned, info, choice, *, prior, r, checkpoint, extra=0) -> Posterior:
    """Runs a weighted run (``planned`` = plan, core run) and makes its Posterior: the kept
    proposals are the draws (the checks, and every quantity it does not follow), every
    proposal folds into the statistics of the followed ones. ``prior`` is the prior draw's
    records (None: the kept proposals are the prior's own), ``extra`` evaluations beside
    ``r``'s that drew them."""
    wp, weighted = planned
    plan, compiled, _ = ctx.spec
    outputs = list(plan.outputs)
    kept = weighted.kept()
    lw = weighted.kept_log_weights()
    w = np.where(np.isfinite(lw), np.exp(np.minimum(lw - weighted.ll_ref, 700.0)), 0.0)
    names = list(plan.input_names) + outputs + list(compiled.aux_names)
    columns = {names[c]: k for k, c in enumerate(weighted.columns)}
    engine = "fitted" if weighted.fitted else "weighted"
    at = _record_columns(ctx.problem.layout, len(plan.input_names), len(outputs), len(compiled.aux_names))
    draws_of = _draws_factory(names, kept, w, columns, weighted.ll_ref, at, engine=engine)
    until = None
    if ctx.targets:

        def until(acc) -> bool:
            d = draws_of(acc)
            return all(_worst_error(d, k) <= v for k, v in ctx.targets.items())

    acc, resumed = run_weighted(
        wp, weighted, threads=ctx.threads, client=ctx.client, progress=ctx.progress, checkpoint=checkpoint, until=until
    )
    info = dict(info, n_proposals=int(acc.n), kept=wp.keep, **choice)
    if resumed is not None:
        info["resumed_at_block"] = resumed
    evals = r.evals + extra + wp.keep + int(acc.n)
    stats = WeightedStats(acc, columns, weighted.ll_ref)
    return _posterior(
        ctx.spec,
        kept,
        w,
        w,
        kept if prior is None else prior,
        info,
        seed=ctx.seed,
        weighted=stats,
        evals=evals,
        engine=engine,
        prior_is_kept=prior is None,
    )


def _draws_factory(names, kept, w, columns, ll_ref, values_at, *, engine):
    """The draws a stopping rule reads: the kept proposals' values (record columns
    ``values_at``) and weights, and the statistics so far."""
    values = kept[:, values_at]

    def draws_of(acc):
        return WeightedDraws(names, values, w, stats=WeightedStats(acc, columns, ll_ref), engine=engine)

    return draws_of


def _record_columns(layout, ni: int, no: int, na: int) -> list:
    """The record columns of the ``ni`` inputs, ``no`` outputs and ``na`` evidence inputs, in
    that order."""
    return [layout.input(i) for i in range(ni)] + [layout.output(i) for i in range(no)] + [layout.aux(i) for i in range(na)]


def _posterior(
    spec,
    rec,
    w,
    island_w,
    prior,
    info,
    *,
    seed,
    r=None,
    system_w=None,
    weighted=None,
    evals=None,
    engine="weighted",
    prior_is_kept=False,
) -> Posterior:
    """The Posterior of records ``rec`` with weights ``w``, ``prior`` the prior sample's
    records: the tempered engine's (``island_w`` the weights within each of ``r``'s islands,
    ``system_w`` the system's at β = 1 when ``rec`` holds kept sweeps) or, with ``weighted``
    (its statistics), a weighted engine's kept proposals (``engine`` "weighted" or "fitted";
    ``prior_is_kept`` when they are the prior's own draws)."""
    plan, compiled, codes = spec
    model, input_names, output_names = plan.model, list(plan.input_names), list(plan.outputs)
    ni, no, na = len(input_names), len(output_names), len(compiled.aux_names)
    k_items = len(compiled.items)
    layout = _core.RecordLayout(ni, no, na, k_items)
    names = input_names + output_names + list(compiled.aux_names)
    cols = _record_columns(layout, ni, no, na)
    for k, derived in enumerate(compiled.derived):
        for j, name in enumerate(derived):
            names.append(name)
            cols.append(layout.item_derived(k, j))
    values = rec[:, cols]
    admitted = np.isin(prior[:, layout.status].astype(int), codes) & np.isfinite(prior[:, layout.log_likelihood])
    if prior_is_kept:
        # the weighted engine's kept proposals are prior and posterior draws at once: the
        # rows not admitted weigh 0 in the posterior, so one array serves both
        values[~admitted] = np.nan
        prior_values = values
    else:
        prior_values = prior[:, cols]
        prior_values[~admitted] = np.nan
    prior_ess = _ess_of_log(prior[:, layout.log_likelihood])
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
        draws = WeightedDraws(names, values, w, stats=weighted, engine=engine)
        if prior_is_kept:
            prior_ess = draws.ess  # the proposals are the prior's: their ESS is the run's
    post = Posterior(
        model=model,
        draws=draws,
        particles=len(w) if r is None or weighted is not None else r.particles,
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
