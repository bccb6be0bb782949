"""Monte Carlo ΔV studies: uncertain inputs in, distributions of ΔV, speeds and energy out.

    from crashmc import mc
    result = mc.run("crash3", inputs, n=10**7, seed=1)
    print(result)                                  # summary table
    result.quantile("delta_v1", [0.05, 0.5, 0.95])

``inputs`` maps the batch function's argument names to constants or distributions
(:class:`Normal`, :class:`TruncatedNormal`, :class:`Uniform`, :class:`Triangular`,
:class:`LogNormal`, :class:`Empirical`); a pair of names maps to a jointly sampled pair
(:class:`Correlated`, or stiffness as :class:`BarrierLine` / :class:`EnergyLine`, docs/model.md §7);
crush profiles take a list or a :class:`Profile`.

The fused Rust engine samples, solves and reduces blocks of samples in parallel with the GIL
released, in memory that does not grow with n. Block b's random stream depends only on
(seed, b) and all statistics merge exactly, so the same seed gives bit-identical results for
any thread count, any chunking, a resumed checkpoint, and a run on a Dask cluster.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

from crashmc import _core, plausibility
from crashmc._arrays import threads_arg
from crashmc._drivers import CheckpointKind, client_arg, run_dask, run_local
from crashmc.errors import InputError
from crashmc.mc.distributions import (
    BarrierLine,
    Correlated,
    Distribution,
    Empirical,
    EnergyLine,
    LogNormal,
    Normal,
    Profile,
    Triangular,
    TruncatedNormal,
    Uniform,
)
from crashmc.mc.plan import DEFAULT_ACCEPT, DEFAULT_BLOCK_SIZE, DEFAULT_OUTPUTS, SPEED_OUTPUTS, Plan, make_plan
from crashmc.mc.qmc import run_qmc
from crashmc.mc.result import MCResult
from crashmc.mc.sensitivity import SobolIndices, sobol_indices

__all__ = [
    "BarrierLine",
    "Correlated",
    "DEFAULT_ACCEPT",
    "DEFAULT_OUTPUTS",
    "SPEED_OUTPUTS",
    "Distribution",
    "Empirical",
    "EnergyLine",
    "LogNormal",
    "MCResult",
    "Normal",
    "Plan",
    "Profile",
    "SobolIndices",
    "Triangular",
    "TruncatedNormal",
    "Uniform",
    "make_plan",
    "run",
    "sobol_indices",
]

#: The forward engine's checkpoints. The number names the random stream and the layout, so an
#: older file's blocks cannot be continued: format 1 held Box–Muller draws, 2 tiles of 128
#: samples (the tile size orders the draws), 3 the ziggurat stream in tiles of 256 without a
#: digest, 4 (current) the same stream in the digested container of crashmc._drivers.
FORWARD_CHECKPOINT = CheckpointKind(
    magic=b"CRASHMC-CHECKPOINT-4\n",
    older=(b"CRASHMC-CHECKPOINT-1\n", b"CRASHMC-CHECKPOINT-2\n", b"CRASHMC-CHECKPOINT-3\n"),
    run="study",
    covers="model, inputs, seed, n or options",
    older_why=" (another random stream or file layout)",
)


def run(
    model: str,
    inputs: Mapping[Any, Any],
    *,
    n: int,
    seed: int,
    threads: Optional[int] = None,
    client: Any = None,
    progress: bool = False,
    checkpoint=None,
    keep: int = 0,
    outputs=None,
    accept=DEFAULT_ACCEPT,
    ill_conditioned_speeds: bool = False,
    sampler: str = "random",
    block_size: int = DEFAULT_BLOCK_SIZE,
    bins: int = 8192,
    blocks_per_call: Optional[int] = None,
    engine: Any = None,
) -> MCResult:
    """Run a Monte Carlo study of ``model`` ("crash3", "energy" or "momentum").

    * ``n`` samples, ``seed`` (0 ≤ seed < 2**64): together they fix the result bit for bit.
    * ``threads``: rayon threads (None: all cores). ``client``: None for this machine, or a
      ``dask.distributed.Client`` to spread block ranges over its workers (``engine=`` is
      its deprecated name).
    * ``progress``: a tqdm progress bar. Ctrl-C stops between calls and returns the partial
      result with ``complete=False``. ``checkpoint``: a file updated atomically after every
      call; a run given an existing checkpoint of the same study resumes from it and ends with
      exactly the uninterrupted result.
    * ``keep``: also return the first K raw samples (inputs and outputs) as ``result.samples``.
    * ``outputs``: tracked output names (default per model; "all" for every column).
    * ``accept``: statuses whose samples enter the statistics (all are counted). By default
      OK and ILL_CONDITIONED: near head-on and rear-end headings ΔV is sound but the
      recovered speeds are not (§4), so ILL_CONDITIONED samples enter the statistics of
      every output but the speeds (``SPEED_OUTPUTS``) unless ``ill_conditioned_speeds``.
    * ``sampler``: "random" (the fused engine), or "sobol" / "lhs" quasi-Monte Carlo designs
      from scipy.stats.qmc, solved on the vectorized batch path.
    * ``block_size``, ``bins``: engine granularity and histogram resolution (they are part
      of the study: changing them changes the random streams or the quantile grid).
    """
    client = client_arg(client, engine)
    threads = threads_arg(threads)
    plan = make_plan(
        model,
        inputs,
        n=n,
        seed=seed,
        outputs=outputs,
        accept=accept,
        ill_conditioned_speeds=ill_conditioned_speeds,
        block_size=block_size,
        bins=bins,
    )
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
        raise InputError("keep", "must be a whole number >= 0", keep)
    doubtful = plausibility.screen_plan(plan)
    plausibility.warn_all(doubtful)
    study = plan.study()
    if sampler != "random":
        if client is not None or checkpoint is not None:
            raise InputError("sampler", "quasi-Monte Carlo designs run locally without checkpoints", sampler)
        acc, complete, runner = run_qmc(plan, study, sampler=sampler, threads=threads), True, sampler
    elif client is None:
        acc, complete, _ = run_local(
            plan,
            study,
            threads=threads,
            progress=progress,
            checkpoint=checkpoint,
            blocks_per_call=blocks_per_call,
            decode=_core.McAccumulator.from_bytes,
            kind=FORWARD_CHECKPOINT,
            desc=f"crashmc {plan.model}",
        )
        runner = "local"
    else:
        if checkpoint is not None:
            raise InputError("checkpoint", "is supported on this machine only (without client=)", checkpoint)
        acc, complete, runner = run_dask(plan, study, client, decode=_core.McAccumulator.from_bytes), True, "dask"
    samples = _samples(plan, study, keep) if keep and sampler == "random" else None
    result = MCResult(plan, acc, complete=complete, samples=samples, runner=runner)
    result.plausibility_warnings = list(doubtful)
    return result


def _samples(plan: Plan, study, keep: int) -> dict:
    inputs, profiles, outputs, status = study.samples(keep)
    out = dict(zip(plan.input_names, inputs))  # pair-mapped inputs hold their sampled values
    out.update(zip(("depths1", "positions1", "depths2", "positions2"), profiles))
    out.update(zip(study.output_names, outputs))
    out["status"] = status
    return out
