"""Driving the weighted engine (``_core.WeightedRun``): importance sampling with the forward
engine's own proposals (weak evidence) or with a mixture fitted to the tempered posterior
(``_core.Proposal``), run by the shared drivers (crashmc._drivers) a few blocks a call on this
machine or as Dask tasks, with the same progress, checkpoints and Ctrl-C as mc.run."""

from __future__ import annotations

import hashlib
import pickle
from dataclasses import dataclass
from functools import cached_property
from typing import Optional

from crashmc import _core
from crashmc._drivers import CheckpointKind, run_dask, run_local
from crashmc.infer.tempered import core_problem, problem_digest
from crashmc.mc.plan import DEFAULT_BLOCK_SIZE

#: Histogram bins of each column the weighted engine follows (as mc.run's).
WEIGHTED_BINS = 8192
#: Proposals the weighted engine keeps whole (draws, checks, prior sample): few enough that
#: their records (about 0.5 kB each) stay small beside the engine's time.
WEIGHTED_KEEP = 1 << 14
#: The weighted engine's checkpoints (body: the next block, u64 LE, and the accumulator).
#: Format 1 (``CRASHMC-INFER-STREAM-1``) had no digest.
WEIGHTED_CHECKPOINT = CheckpointKind(
    magic=b"CRASHMC-INFER-WEIGHTED-2\n",
    older=(b"CRASHMC-INFER-STREAM-1\n",),
    run="reconstruction",
    covers="model, inputs, evidence, seed, n, outputs followed or fitted proposal",
)
#: Rounds of tasks a checkpointed run on Dask is split into (a checkpoint after each).
DASK_ROUNDS = 16


@dataclass(frozen=True)
class WeightedPlan:
    """What fixes a weighted run's bits: the problem (``spec`` = plan, compiled evidence,
    admitted codes), the record columns it follows, its proposals (n of them, from the prior
    or from the fitted mixture ``proposal``, its bytes), seed, block size, bins and kept
    proposals. Picklable: a Dask worker builds the run from it."""

    spec: tuple
    columns: tuple
    n: int
    seed: int
    keep: int
    block_size: int = DEFAULT_BLOCK_SIZE
    bins: int = WEIGHTED_BINS
    proposal: Optional[bytes] = None

    @cached_property
    def fingerprint(self) -> str:
        fields: tuple = (problem_digest(self.spec), self.columns, self.n, self.seed, self.keep, self.block_size, self.bins)
        if self.proposal is not None:
            fields += (self.proposal,)
        return hashlib.sha256(pickle.dumps(fields)).hexdigest()

    def study(self, problem: Optional[_core.InferProblem] = None, threads: Optional[int] = None) -> _core.WeightedRun:
        """The core's weighted run (draws and evaluates the kept proposals)."""
        return _core.WeightedRun(
            core_problem(*self.spec) if problem is None else problem,
            list(self.columns),
            seed=self.seed,
            n=self.n,
            block_size=self.block_size,
            bins=self.bins,
            keep=self.keep,
            proposal=None if self.proposal is None else _core.Proposal.from_bytes(self.proposal),
            threads=threads,
        )


def run_weighted(plan: WeightedPlan, weighted, *, threads, client=None, progress: bool = False, checkpoint=None, until=None):
    """All of ``weighted``'s proposals, locally (a few blocks a call) or on ``client``'s workers;
    with ``checkpoint``, the statistics are saved after every call (locally) or round of
    tasks (on Dask) and a run that finds them continues from them; with ``until`` (a function
    of the statistics so far), the run stops at the first of the drivers' fixed block counts
    where it is true. Returns the accumulator and the block a checkpoint resumed at (None);
    KeyboardInterrupt if Ctrl-C stopped it."""
    decode = _core.WeightedAccumulator.from_bytes
    if client is not None and checkpoint is None and until is None:
        return run_dask(plan, weighted, client, decode=decode), None
    run_blocks, per_call = None, None
    if client is not None:  # rounds of Dask tasks, a checkpoint after each

        def run_blocks(start: int, end: int):
            return run_dask(plan, weighted, client, decode=decode, blocks=(start, end))

        per_call, progress = max(1, -(-weighted.n_blocks // DASK_ROUNDS)), False
    acc, complete, resumed = run_local(
        plan,
        weighted,
        threads=threads,
        progress=progress,
        checkpoint=checkpoint,
        blocks_per_call=per_call,
        decode=decode,
        kind=WEIGHTED_CHECKPOINT,
        desc="crashmc infer",
        run_blocks=run_blocks,
        until=until,
    )
    if not complete:
        raise KeyboardInterrupt
    return acc, resumed
