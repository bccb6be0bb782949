"""Driving the tempered engine a call at a time: the core's problem (shared with the weighted
engine, crashmc.infer.weighted) and its particle system (``_core.TemperedRun``).

Each step (the prior draw, a stage's temperature and resampling, one Metropolis sweep) is one
core call, the sweeps and the prior draw with the GIL released; Ctrl-C is turned into a flag
checked between calls, and the run
then raises KeyboardInterrupt cleanly (a tempered system that has not reached β = 1 is not a
posterior). The schedule depends only on the particles, so the same seed gives the same bits
for any thread count. The sweeps can run on a Dask cluster (each task moves whole tiles of
particles, whose random streams are keyed by their tile) and the state can be checkpointed
after every stage; both give the same bits as an undisturbed local run.
"""

from __future__ import annotations

import hashlib
import pickle
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

import numpy as np

from crashmc import _core
from crashmc._drivers import CheckpointKind, progress_loop, worker_cached, worker_threads
from crashmc.mc.distributions import core_dist

#: Target ESS fraction of each tempering step (the core's schedule keeps it).
TARGET_ESS = _core.TARGET_ESS
#: Largest particle system: the memory of a run, whatever n.
MAX_PARTICLES = 1 << 16
MIN_PARTICLES = 512


def default_particles(n: int, *, moves: bool = False) -> int:
    """The tempered system's particles, a multiple of 256: n / 512 in [512, 2^14] when the
    budget after tempering goes to importance sampling (tempering then costs about a tenth of
    n or less, and 2^14 particles fit the proposal well); n / 64 in [512, 2^16] when it goes to
    Metropolis moves (a tight-evidence reconstruction spends 40–60 evaluations a particle)."""
    lo, hi, per = (MIN_PARTICLES, MAX_PARTICLES, 64) if moves else (MIN_PARTICLES, MAX_PARTICLES // 4, 512)
    p = max(lo, min(hi, n // per))
    return max(lo, p // 256 * 256)


def default_islands(particles: int) -> int:
    for g in (16, 8, 4, 2):
        if particles % g == 0 and particles // g >= 128:
            return g
    return 1


def core_problem(plan, compiled, accept) -> _core.InferProblem:
    """The core's validated problem: the plan's typed study, the evidence inputs the same way,
    the items (errors are InputError)."""
    model, inputs, pairs, profiles = plan.core_parts()
    paired = {k for key, _ in compiled.aux_pairs for k in key}
    aux_inputs = {n: core_dist(v) for n, v in zip(compiled.aux_names, compiled.aux_scalars) if n not in paired}
    return _core.InferProblem(
        model,
        inputs,
        pairs,
        profiles,
        list(compiled.aux_names),
        aux_inputs,
        [p.core(a, b) for (a, b), p in compiled.aux_pairs],
        list(compiled.aux_profile_names),
        [p.core(clip) for p, clip in compiled.aux_profiles],
        list(compiled.items),
        [int(c) for c in accept],
    )


def build(problem: _core.InferProblem, *, particles: int, islands: int, seed: int, threads) -> _core.TemperedRun:
    """The core's particle system on ``problem``: the prior draw evaluated."""
    return _core.TemperedRun(problem, particles=particles, islands=islands, seed=seed, threads=threads)


# ---- sweeps: local or on a Dask cluster --------------------------------------------------------

#: Particles per tile of the core: the unit a sweep can be split at.
TILE = _core.TILE


def problem_digest(spec: tuple) -> str:
    """A digest of (plan, compiled evidence, admitted codes): what fixes the problem."""
    return hashlib.sha256(pickle.dumps(spec)).hexdigest()


def _sweep_task(digest: str, spec: tuple, sweep, first_tile: int, z, rec):
    """One Metropolis step of particles z, rec (whole tiles from ``first_tile``) on a worker.
    Tasks on a worker's threads share one problem and take turns with its lock: a sweep
    borrows it mutably (and uses all the worker's threads through rayon anyway)."""
    threads = worker_threads()
    z, rec = np.array(z, dtype=float, order="C"), np.array(rec, dtype=float, order="C")
    problem, lock = worker_cached(("problem", digest), lambda: (core_problem(*spec), threading.Lock()))
    with lock:
        accepted = problem.sweep(sweep, first_tile, z, rec, threads)
    return z, rec, accepted


def local_sweeps(threads: Optional[int]) -> Callable[[Any], float]:
    return lambda run: run.moves(1, threads)


def dask_sweeps(client, spec: tuple, *, tasks_per_worker: int = 2) -> Callable[[Any], float]:
    """Sweeps whose tiles run as tasks on ``client``'s workers, each building the problem from
    ``spec`` = (plan, compiled evidence, admitted codes) once. A task is a pure function of its
    inputs, so one lost with its worker is run again elsewhere with the same result."""
    digest = problem_digest(spec)

    def sweep(run) -> float:
        s = run.begin_sweep()
        tiles = -(-run.particles // TILE)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        per = max(1, -(-tiles // (workers * tasks_per_worker)))
        starts = list(range(0, tiles, per))
        futures = []
        for t0 in starts:
            a, b = t0 * TILE, min((t0 + per) * TILE, run.particles)
            futures.append(
                client.submit(_sweep_task, digest, spec, s, t0, run.latent_rows(a, b), run.record_rows(a, b), pure=False)
            )
        accepted = 0
        for t0, (z, rec, acc) in zip(starts, client.gather(futures)):
            # a copy: arrays unpickled from out-of-band buffers may be unaligned
            run.set_rows(t0 * TILE, np.array(z, dtype=float), np.array(rec, dtype=float))
            accepted += int(acc)
        return run.end_sweep(accepted)

    return sweep


# ---- draws at β = 1 ---------------------------------------------------------------------------


def kept_sweeps(run, *, n: int) -> tuple[int, int]:
    """Sweeps at β = 1 that the rest of the budget ``n`` pays for, and the thinning that keeps
    at most :data:`MAX_PARTICLES` records in all (every ``thin``-th sweep's)."""
    sweeps = int(max(0, (n - run.evals) // run.particles))
    room = max(1, MAX_PARTICLES // run.particles)
    return sweeps, max(1, -(-sweeps // room))


def rejuvenate(
    run, *, sweeps: int, thin: int = 1, sweep: Callable[[Any], float], progress: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resamples the tempered system at β = 1 and keeps the particles after every ``thin``-th
    of ``sweeps`` Metropolis sweeps: every state is a draw of the posterior, so the budget left
    after tempering becomes more draws. Returns (records, combined weights, within-island
    weights), island-major (island g's draws of every kept sweep together, as the islands'
    standard errors need)."""
    g, per = run.islands, run.particles // run.islands
    kept = sweeps // thin
    run.resample()  # equal weights within each island; islands keep theirs (∝ Ẑ_g)
    w, within_w = run.weights(), np.exp(run.island_log_weights())
    out = np.empty((g, kept, per, run.record_len))  # island-major, filled in place
    with progress_loop(progress, total=sweeps * run.particles, unit="draws", desc="crashmc infer, draws at β = 1") as loop:
        for s in range(sweeps):
            loop.check()
            sweep(run)
            if (s + 1) % thin == 0 and (s + 1) // thin <= kept:
                out[:, (s + 1) // thin - 1] = run.records().reshape(g, per, -1)
            loop.update(run.particles)
    rec = out.reshape(g * kept * per, -1)

    def per_draw(x):  # a particle's weight shared by its island's draws of every kept sweep
        return np.broadcast_to(x.reshape(g, 1, per), (g, kept, per)).ravel() / kept

    return rec, per_draw(w), per_draw(within_w)


# ---- checkpoints --------------------------------------------------------------------------------

#: The tempered engine's checkpoints (body: the core's state). The number changes with what the
#: fingerprint covers or the state's layout: format 2 held the schedule beside the core's
#: state, format 1's fingerprint also the evaluations of a discarded first system.
TEMPERED_CHECKPOINT = CheckpointKind(
    magic=b"CRASHMC-INFER-CHECKPOINT-3\n",
    older=(b"CRASHMC-INFER-CHECKPOINT-1\n", b"CRASHMC-INFER-CHECKPOINT-2\n"),
    run="reconstruction",
    covers="model, inputs, evidence, seed or n",
)


def fingerprint(spec: tuple, *, n: int, particles: int, islands: int, seed: int) -> str:
    """What fixes a tempered reconstruction's bits: its problem, budget, particle system and seed."""
    return hashlib.sha256(pickle.dumps((problem_digest(spec), n, particles, islands, seed))).hexdigest()


def temper(
    run,
    *,
    n: int,
    sweep: Callable[[Any], float],
    progress: bool = False,
    checkpoint: Optional[Path] = None,
    fp: str = "",
) -> dict:
    """Tempers ``run`` from β = 0 to 1 within about ``n`` model evaluations. The core's
    schedule chooses each stage's temperature and sweeps (``begin_stage``); they run here, a
    sweep at a time through ``sweep``, so that Ctrl-C and checkpoints act between calls. With
    ``checkpoint``, the state after every stage is saved there and a run that finds one
    continues from it. Returns the schedule's diagnostics."""
    resumed = None
    if checkpoint is not None and checkpoint.exists():
        body = TEMPERED_CHECKPOINT.load(checkpoint, fp)
        try:
            run.restore(body)
        except ValueError:
            raise TEMPERED_CHECKPOINT.damaged(checkpoint) from None
        resumed = len(run.schedule["betas"]) - 1
    with progress_loop(progress, total=n, initial=run.evals, unit="evals", desc="crashmc infer") as loop:
        while run.beta < 1.0:
            loop.check()
            k = run.begin_stage(n)
            if run.beta >= 1.0:
                break
            rates = []
            for _ in range(k):
                loop.check()
                rates.append(sweep(run))
                loop.update(run.particles)
            run.end_stage(rates)
            if checkpoint is not None:
                TEMPERED_CHECKPOINT.save(checkpoint, fp, run.state_bytes())
    info: dict[str, Any] = dict(run.schedule)
    if resumed is not None:
        info["resumed_at_stage"] = resumed
    return info
