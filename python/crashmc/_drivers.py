"""What every engine's Python driver shares: running blocks locally a few at a time or as Dask
tasks, checkpoint files, the worker-side cache of built objects, the progress bar with
Ctrl-C deferred to the next call, and the deprecated ``engine=`` name of ``client=``.

The local runner calls the core on a few blocks at a time, so that a progress bar can
advance, Ctrl-C can stop the run between calls (the partial result is returned, marked
incomplete) and a checkpoint can be written after every call. The accumulators merge
exactly, so a local, resumed or Dask run of the same plan gives the same bits.

A checkpoint file is ``magic + fingerprint (64 ASCII hex) + sha256(body) + body``: the magic
names the kind of run and its layout (each kind lists the older magics it refuses), the
fingerprint the run it belongs to, the digest catches any damage before the body is read.
"""

from __future__ import annotations

import hashlib
import math
import os
import signal
import struct
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, TypeVar

from crashmc import _core
from crashmc.errors import InputError

T = TypeVar("T")


# ---- the Dask client argument --------------------------------------------------------------


def client_arg(client: Any, engine: Any, *, stacklevel: int = 3) -> Any:
    """The Dask client of ``mc.run`` / ``infer.run``: ``client``, or the deprecated ``engine=``
    spelling of it (a DeprecationWarning; both at once are refused). "local" and None mean
    this machine (None is returned); anything else must be a ``dask.distributed.Client``."""
    if engine is not None:
        if client is not None:
            raise InputError("engine", "is the deprecated name of client=: pass client= alone", show_value=False)
        warnings.warn(
            "engine= (a Dask client) is deprecated: pass client= (engine names the tempered, weighted or forward engine)",
            DeprecationWarning,
            stacklevel=stacklevel,
        )
        client = engine
    if client is None or (isinstance(client, str) and client == "local"):
        return None
    if not (hasattr(client, "submit") and hasattr(client, "gather") and hasattr(client, "scheduler_info")):
        raise InputError("client", "must be None or a dask.distributed.Client", type(client).__name__)
    return client


# ---- files ---------------------------------------------------------------------------------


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


@dataclass(frozen=True)
class CheckpointKind:
    """One kind of checkpoint file: its ``magic`` (the kind and its layout), the ``older``
    magics of the same kind it refuses (``older_why``: what an older file lacks), what it
    checkpoints (``run``: "study", "reconstruction") and what its fingerprint covers."""

    magic: bytes
    older: tuple[bytes, ...]
    run: str
    covers: str
    older_why: str = ""

    def save(self, path: Path, fingerprint: str, body: bytes) -> None:
        atomic_write(path, self.magic + fingerprint.encode() + hashlib.sha256(body).digest() + body)

    def damaged(self, path: Path) -> InputError:
        return InputError("checkpoint", f"is damaged (truncated or altered); delete it to start the {self.run} over", str(path))

    def load(self, path: Path, fingerprint: str) -> bytes:
        """The body of the checkpoint at ``path``, after checking that it is of this kind, of the
        run ``fingerprint`` and intact: any other file is refused with InputError."""
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InputError("checkpoint", f"cannot be read ({exc.strerror})", str(path)) from None
        if data.startswith(self.older):
            raise InputError(
                "checkpoint",
                f"was written by an older crashmc{self.older_why}; delete it to start the {self.run} over",
                str(path),
            )
        if not data.startswith(self.magic):
            raise InputError("checkpoint", f"is not a crashmc checkpoint file of this kind of run (a {self.run})", str(path))
        head = data[len(self.magic) :]
        if head[:64] != fingerprint.encode():
            raise InputError("checkpoint", f"belongs to a different {self.run} ({self.covers} differ)", str(path))
        digest, body = head[64:96], head[96:]
        if hashlib.sha256(body).digest() != digest:
            raise self.damaged(path)
        return body


# ---- progress and Ctrl-C -------------------------------------------------------------------


@contextmanager
def deferred_interrupt() -> Iterator[dict]:
    """Turns the first Ctrl-C into a flag checked between calls (main thread only), so that a
    result the core has returned is always merged before the run stops; a second Ctrl-C
    raises KeyboardInterrupt at once."""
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


class Progress:
    """A loop's progress bar (or none) and its deferred Ctrl-C (see :func:`progress_loop`)."""

    def __init__(self, bar, flag: dict):
        self._bar, self._flag = bar, flag

    @property
    def interrupted(self) -> bool:
        """True once Ctrl-C was pressed: the loop stops before its next call."""
        return self._flag["hit"]

    def check(self) -> None:
        """Raises KeyboardInterrupt if Ctrl-C was pressed (for loops whose partial result is no result)."""
        if self._flag["hit"]:
            raise KeyboardInterrupt

    def update(self, k: int) -> None:
        if self._bar is not None:
            self._bar.update(k)


@contextmanager
def progress_loop(show: bool, *, total: int, unit: str, desc: str, initial: int = 0) -> Iterator[Progress]:
    """The context of a loop of core calls: a tqdm bar when ``show`` (closed on the way out)
    and Ctrl-C deferred to a flag checked between calls."""
    bar = None
    if show:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, initial=initial, unit=unit, unit_scale=True, desc=desc)
    try:
        with deferred_interrupt() as flag:
            yield Progress(bar, flag)
    finally:
        if bar is not None:
            bar.close()


# ---- running blocks on this machine ----------------------------------------------------------

#: Samples each thread runs per core call of the local runner.
SAMPLES_PER_THREAD_CALL = 1 << 18


def _load_blocks(path: Path, kind: CheckpointKind, plan, study, decode):
    """The accumulator and next block of a block checkpoint (body: next block, u64 LE, then
    the accumulator's bytes) of this study."""
    body = kind.load(path, plan.fingerprint)
    try:
        (next_block,) = struct.unpack("<Q", body[:8])
        acc = decode(body[8:])
        study.empty().merge(acc)  # the same outputs, shifts, ranges and bins as this study
    except (struct.error, ValueError):
        raise kind.damaged(path) from None
    # Blocks [0, next_block) were merged: their samples, and no others.
    if next_block > study.n_blocks or acc.n != min(next_block * plan.block_size, plan.n):
        raise kind.damaged(path)
    return acc, next_block


def run_local(
    plan,
    study,
    *,
    threads: Optional[int],
    progress: bool,
    checkpoint,
    blocks_per_call: Optional[int],
    decode: Callable[[bytes], Any],
    kind: CheckpointKind,
    desc: str,
    run_blocks: Optional[Callable[[int, int], Any]] = None,
    until: Optional[Callable[[Any], bool]] = None,
):
    """Runs ``study``'s blocks a few at a time (see the module's docstring). ``plan`` gives n,
    block_size and fingerprint; ``decode`` reads the accumulator's bytes, ``kind`` is the
    checkpoint's, ``desc`` the progress bar's label; ``run_blocks(start, end)`` runs a call's
    blocks (default: ``study.run`` on this machine). With ``until``, the run stops at the first
    of :func:`stop_blocks`' boundaries where ``until(accumulator)`` is true: boundaries that
    depend on the number of blocks alone, so where it stops does not depend on the threads or
    the calls. Returns the accumulator, whether the run is complete (every block ran, or
    ``until`` stopped it), and the block a checkpoint resumed the run at (None without one)."""
    if run_blocks is None:

        def run_blocks(start: int, end: int):
            return study.run(start, end, threads)

    n_blocks = study.n_blocks
    acc, start, resumed = None, 0, None  # the first call's statistics start the sum (no empty one to merge into)
    path = Path(checkpoint) if checkpoint is not None else None
    if path is not None and path.exists():
        acc, start = _load_blocks(path, kind, plan, study, decode)
        resumed = start
    # 2^18 samples a thread per call (20 to 40 ms here), whatever the block size: each call's fold
    # starts fresh per-thread accumulators (12 outputs x 8192 bins to zero and merge), so few,
    # long calls; Ctrl-C, the progress bar and checkpoints still act within a fraction of a
    # second.
    per_call = blocks_per_call or _core.thread_count(threads) * max(1, SAMPLES_PER_THREAD_CALL // plan.block_size)
    initial = acc.n if acc is not None else 0
    stops = [b for b in stop_blocks(n_blocks) if b >= start] if until is not None else []
    # a run resumed at a boundary (it may have stopped there) checks the rule before going on
    stopped = until is not None and bool(stops) and stops[0] == start and acc is not None and bool(until(acc))
    if stops and stops[0] == start:
        stops.pop(0)
    with progress_loop(progress, total=plan.n, initial=initial, unit="samples", desc=desc) as loop:
        while start < n_blocks and not loop.interrupted and not stopped:
            end = min(start + per_call, n_blocks, *stops[:1])
            part = run_blocks(start, end)
            if acc is None:
                acc = part
            else:
                acc.merge(part)
            start = end
            if path is not None:
                kind.save(path, plan.fingerprint, struct.pack("<Q", start) + acc.to_bytes())
            loop.update(part.n)
            if stops and end == stops[0]:
                stops.pop(0)
                stopped = until is not None and bool(until(acc))
    return (acc if acc is not None else study.empty()), start >= n_blocks or stopped, resumed


#: Growth between two blocks at which a run with a stopping rule checks it, and the first.
STOP_GROWTH = 1.19
STOP_FIRST = 16


def stop_blocks(n_blocks: int) -> list:
    """The blocks after which a run with a stopping rule checks it: :data:`STOP_FIRST`, then
    growing by :data:`STOP_GROWTH` (so a run stops at most about 19 % beyond the first block
    count that meets the rule), and the last."""
    out, b = [], STOP_FIRST
    while b < n_blocks:
        out.append(b)
        b = max(b + 1, math.ceil(b * STOP_GROWTH))
    return out + [n_blocks]


# ---- Dask ------------------------------------------------------------------------------------

#: objects built on a Dask worker (a study runs its pilot block, a problem validates its
#: inputs), by a digest of what fixes them: built once per worker process
_WORKER_CACHE: dict = {}
_WORKER_CACHE_LOCK = threading.Lock()
#: built objects a worker keeps (the oldest goes first)
WORKER_CACHE_SIZE = 8


def worker_cached(key: tuple, build: Callable[[], T]) -> T:
    """The object this worker built for ``key`` (a kind and a digest), built by ``build`` the
    first time; tasks on a worker's threads share it."""
    with _WORKER_CACHE_LOCK:
        obj = _WORKER_CACHE.get(key)
        if obj is None:
            if len(_WORKER_CACHE) >= WORKER_CACHE_SIZE:
                _WORKER_CACHE.pop(next(iter(_WORKER_CACHE)))
            obj = _WORKER_CACHE[key] = build()
    return obj


def worker_threads() -> Optional[int]:
    """The threads of the Dask worker running this task (None outside one): one rayon pool sized to them."""
    try:
        from distributed import get_worker

        return get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        return None


def _blocks_task(plan, start: int, end: int) -> bytes:
    """Runs blocks [start, end) of ``plan.study()`` on a worker."""
    study = worker_cached(("study", plan.fingerprint), plan.study)
    return study.run(start, end, worker_threads()).to_bytes()


def run_dask(plan, study, client, *, decode: Callable[[bytes], Any], tasks_per_worker: int = 4, blocks=None):
    """Blocks ``blocks`` = (first, end) (default all) of ``study`` as tasks on ``client``'s
    workers, each building the study from ``plan`` (``plan.study()``, picklable), merged here
    in block order; ``decode`` reads a task's accumulator."""
    first, n_blocks = (0, study.n_blocks) if blocks is None else blocks
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    per_task = max(1, -(-(n_blocks - first) // (workers * tasks_per_worker)))
    starts = list(range(first, n_blocks, per_task))
    futures = [client.submit(_blocks_task, plan, s, min(s + per_task, n_blocks), pure=False) for s in starts]
    acc = study.empty()
    for blob in client.gather(futures):  # in block order
        acc.merge(decode(blob))
    return acc
