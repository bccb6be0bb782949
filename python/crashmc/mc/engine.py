"""Running a study: local (chunks of blocks on rayon threads), Dask, or a QMC design.

The local engine calls the Rust core on a few blocks at a time, so that a progress bar can
advance, Ctrl-C can stop the run between calls (the partial result is returned, marked
incomplete) and a checkpoint can be written after every call. All engines merge exact
accumulators, so their results are bit-identical for the same plan.
"""

from __future__ import annotations

import os
import signal
import struct
import tempfile
import threading
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Optional

import numpy as np

from crashmc import _core
from crashmc.errors import InputError

# The number names the random stream too, so an older file's blocks cannot be continued:
# format 1 held Box–Muller draws, 2 tiles of 128 samples (the tile size orders the draws),
# 3 (current) the ziggurat stream in tiles of 256.
CHECKPOINT_MAGIC = b"CRASHMC-CHECKPOINT-3\n"
OLDER_CHECKPOINT_MAGICS = (b"CRASHMC-CHECKPOINT-1\n", b"CRASHMC-CHECKPOINT-2\n")


@contextmanager
def deferred_interrupt():
    """Turns the first Ctrl-C into a flag checked between calls (main thread only), so that a
    block result the core has returned is always merged before the run stops; a second
    Ctrl-C raises KeyboardInterrupt at once."""
    flag = {"hit": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    old = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        if flag["hit"]:
            raise KeyboardInterrupt
        flag["hit"] = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)


def _load_checkpoint(path: Path, plan, study, *, decode, magic: bytes):
    """The accumulator and next block of a checkpoint, after checking that it belongs to this
    study and is intact: a damaged file is refused with InputError, never trusted."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError("checkpoint", f"cannot be read ({exc.strerror})", str(path)) from None
    if data.startswith(OLDER_CHECKPOINT_MAGICS):
        raise InputError(
            "checkpoint",
            "was written by an older crashmc whose random stream differs; delete it to start the study over",
            str(path),
        )
    if not data.startswith(magic):
        raise InputError("checkpoint", "is not a crashmc checkpoint file of this kind of run", str(path))
    body = data[len(magic) :]
    corrupt = InputError("checkpoint", "is damaged (truncated or altered); delete it to start the study over", str(path))
    try:
        fp = body[:64].decode("ascii")
    except UnicodeDecodeError:
        raise corrupt from None
    if fp != plan.fingerprint:
        raise InputError("checkpoint", "belongs to a different study (model, inputs, seed, n or options differ)", str(path))
    try:
        (next_block,) = struct.unpack("<Q", body[64:72])
        acc = decode(body[72:])
        study.empty().merge(acc)  # the same outputs, shifts, ranges and bins as this study
    except (struct.error, ValueError):
        raise corrupt from None
    # Blocks [0, next_block) were merged: their samples, and no others.
    if next_block > study.n_blocks or acc.n != min(next_block * plan.block_size, plan.n):
        raise corrupt
    return acc, next_block


def _save_checkpoint(path: Path, plan, acc, next_block: int, magic: bytes) -> None:
    atomic_write(path, magic + plan.fingerprint.encode() + struct.pack("<Q", next_block) + acc.to_bytes())


def atomic_write(path: Path, payload: bytes) -> None:
    """Atomically replaces ``path`` with ``payload``: write a temporary file, fsync, rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _fsync_dir(folder: Path) -> None:
    """Makes a rename durable across a power loss, where the platform allows it."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


#: Samples each thread runs per engine call of the local engine.
SAMPLES_PER_THREAD_CALL = 1 << 18


def run_local(
    plan,
    study,
    *,
    threads: Optional[int],
    progress: bool,
    checkpoint,
    blocks_per_call: Optional[int],
    decode=_core.McAccumulator.from_bytes,
    magic: bytes = CHECKPOINT_MAGIC,
    run_blocks=None,
):
    """Runs ``study``'s blocks a few at a time (see the module's docstring); returns the
    accumulator and whether every block ran. ``plan`` gives n, block_size, model and
    fingerprint; ``decode`` and ``magic`` the accumulator's type and the checkpoint's kind
    (the forward engine's, or the weighted engine's); ``run_blocks(start, end)`` runs a call's
    blocks (default: ``study.run`` on this machine). Also returns the block a checkpoint
    resumed the run at (None without one)."""
    if run_blocks is None:

        def run_blocks(start: int, end: int):
            return study.run(start, end, threads)

    n_blocks = study.n_blocks
    acc, start, resumed = None, 0, None  # the first call's statistics start the sum (no empty one to merge into)
    path = Path(checkpoint) if checkpoint is not None else None
    if path is not None and path.exists():
        acc, start = _load_checkpoint(path, plan, study, decode=decode, magic=magic)
        resumed = start
    # 2^18 samples a thread per call (20 to 40 ms here), whatever the block size: each call's fold
    # starts fresh per-thread accumulators (12 outputs x 8192 bins to zero and merge), so few,
    # long calls; Ctrl-C, the progress bar and checkpoints still act within a fraction of a
    # second.
    per_call = blocks_per_call or _core.thread_count(threads) * max(1, SAMPLES_PER_THREAD_CALL // plan.block_size)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=plan.n, initial=acc.n if acc is not None else 0, unit="samples", unit_scale=True, desc=f"crashmc {plan.model}"
        )
    try:
        with deferred_interrupt() as interrupted:
            while start < n_blocks and not interrupted["hit"]:
                end = min(start + per_call, n_blocks)
                part = run_blocks(start, end)
                if acc is None:
                    acc = part
                else:
                    acc.merge(part)
                start = end
                if path is not None:
                    _save_checkpoint(path, plan, acc, start, magic)
                if bar is not None:
                    bar.update(part.n)
    finally:
        if bar is not None:
            bar.close()
    return (acc if acc is not None else study.empty()), start >= n_blocks, resumed


# ---- Dask ------------------------------------------------------------------------------------

#: studies built on a Dask worker, by plan fingerprint (building one runs its pilot block)
_WORKER_STUDIES: dict = {}


def _worker_study(plan):
    """One validated study per worker process and plan."""
    study = _WORKER_STUDIES.get(plan.fingerprint)
    if study is None:
        if len(_WORKER_STUDIES) >= 8:
            _WORKER_STUDIES.pop(next(iter(_WORKER_STUDIES)))
        study = _WORKER_STUDIES[plan.fingerprint] = plan.study()
    return study


def _dask_task(plan, start: int, end: int) -> bytes:
    """Runs blocks [start, end) on a worker with one rayon pool sized to its threads."""
    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        threads = None
    return _worker_study(plan).run(start, end, threads).to_bytes()


def run_dask(plan, study, client, *, tasks_per_worker: int = 4, decode=_core.McAccumulator.from_bytes, blocks=None):
    """Blocks ``blocks`` (default all) as tasks on ``client``'s workers, merged here in block
    order; ``decode`` reads a task's accumulator."""
    first, n_blocks = (0, study.n_blocks) if blocks is None else blocks
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    per_task = max(1, -(-(n_blocks - first) // (workers * tasks_per_worker)))
    starts = list(range(first, n_blocks, per_task))
    futures = [client.submit(_dask_task, plan, s, min(s + per_task, n_blocks), pure=False) for s in starts]
    acc = study.empty()
    for blob in client.gather(futures):  # in block order
        acc.merge(decode(blob))
    return acc


# ---- quasi-Monte Carlo ---------------------------------------------------------------------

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
        engine = qmc.Sobol(d, scramble=True, seed=plan.seed)
        if plan.n & (plan.n - 1):
            warnings.warn(f"The balance properties of Sobol' points require n to be a power of 2; n = {plan.n}.", stacklevel=3)
        done = 0
        while done < plan.n:
            m = min(chunk, plan.n - done)
            with warnings.catch_warnings():
                # the partial sums of a power-of-2 design are not powers of 2; n was checked above
                warnings.simplefilter("ignore", UserWarning)
                u = engine.random(m)
            acc.merge(study.run_uniforms(u, threads))
            done += m
    else:
        u_all = qmc.LatinHypercube(d, seed=plan.seed).random(plan.n)
        for s in range(0, plan.n, chunk):
            acc.merge(study.run_uniforms(np.ascontiguousarray(u_all[s : s + chunk]), threads))
    return acc
