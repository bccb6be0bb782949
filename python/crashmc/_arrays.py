"""Turning user arguments into the core's columns, and the core's columns into results.

The Rust core takes each scalar input as a contiguous float64 column of length 1 (broadcast)
or n, and each crush profile as a contiguous (1 or n, points) block. This module owns that
conversion: dtype checks, broadcasting, reshaping results, and the scalar-call error rule
(docs/model.md §10: a call whose every input is a scalar raises :class:`InputError` for invalid
input; batch calls report a status per sample instead).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from numpy.typing import ArrayLike

from crashmc import plausibility
from crashmc.errors import InputError
from crashmc.results import columns
from crashmc.status import Status

__all__ = [
    "ArrayLike",
    "Prepared",
    "Profile",
    "as_float_array",
    "as_profile",
    "finish",
    "out_buffers",
    "output_indices",
    "prepare",
    "solve",
    "threads_arg",
    "Barrier",
    "barrier_speeds",
]


def as_float_array(name: str, value: Any, kind: Optional[str] = None) -> np.ndarray:
    """``value`` as a float64 array, or TypeError naming ``name``; a pint quantity converts to
    SI by ``kind`` (a units.KINDS key; default: the kind crashmc.fields gives ``name``)."""
    if type(value) is float:
        # the common scalar argument, without the checks below (a fifth of a scalar call)
        return np.array(value)
    if hasattr(value, "magnitude") and hasattr(value, "units") and hasattr(value, "to"):
        return np.asarray(_from_quantity(name, value, kind), dtype=np.float64)
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise TypeError(f"{name} must be a real number or an array of real numbers, got {type(value).__name__}")
    if isinstance(value, np.ma.MaskedArray):
        # Masked entries are missing data: they become NaN, so their samples are invalid.
        value = np.ma.filled(np.ma.asarray(value, dtype=np.float64), np.nan)
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as err:
        raise TypeError(f"{name} must be a real number or a rectangular array of them (ragged shape?): {err}") from None
    kind = arr.dtype.kind
    if kind in "iuf":
        return arr.astype(np.float64, copy=False)
    # Object arrays (e.g. lists mixing ints and floats) convert only if every element is a
    # real number: numpy itself would turn None into NaN and "1.5" into 1.5.
    if kind == "O" and all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in arr.flat):
        try:
            return arr.astype(np.float64)
        except OverflowError:
            raise InputError(name, "is out of the float64 range (|x| > 1.8e308)", show_value=False) from None
    raise TypeError(f"{name} must be a real number or an array of real numbers, got dtype {arr.dtype}")


def _from_quantity(name: str, q: Any, kind: Optional[str] = None) -> Any:
    """A pint Quantity argument in the SI unit of the argument's kind (crashmc.fields); a
    quantity of another dimension, or one for an argument without a kind, is refused (numpy
    would silently drop its unit)."""
    from crashmc import fields, units

    f = fields.api_field(name)
    kind = kind or (f.kind if f is not None else None)
    if kind is None:
        raise InputError(name, "takes a plain number (SI), not a quantity with units", f"{q:~}")
    angular = dict(q.to_root_units().units._units).get("radian", 0) == 1
    try:
        if angular != (kind in units.ANGULAR):
            raise ValueError
        return q.to(units.KINDS[kind][0] or "dimensionless").magnitude
    except Exception:  # noqa: BLE001 - pint's DimensionalityError and the angle rule alike
        si = units.KINDS[kind][0] or "a pure number"
        raise InputError(name, f"must be {units._a(kind)} (convertible to {si})", f"{q:~}") from None


#: Upper bound of ``threads``: more would only exhaust the machine.
MAX_THREADS = 1024


def threads_arg(threads: Any) -> Optional[int]:
    """Checks a ``threads`` argument: None or 0 (every core), or 1 to :data:`MAX_THREADS`."""
    if threads is None:
        return None
    if isinstance(threads, (bool, np.bool_)) or not isinstance(threads, numbers.Integral):
        raise TypeError(f"threads must be an integer or None, got {type(threads).__name__}")
    if not 0 <= int(threads) <= MAX_THREADS:
        raise InputError("threads", f"must be in [0, {MAX_THREADS}] (0 or None: every core)", threads)
    return int(threads)


def broadcast_shape(shapes: Mapping[str, tuple[int, ...]]) -> tuple[int, ...]:
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError:
        listing = ", ".join(f"{k}{v}" for k, v in shapes.items() if v != ())
        raise InputError("arguments", f"do not broadcast together: {listing}", show_value=False) from None


def column(arr: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """A contiguous 1-D column: length 1 for a broadcast value, else prod(shape)."""
    if arr.ndim == 0 and arr.dtype == np.float64:
        return arr.reshape(1)  # a view; a 0-d array is contiguous
    if arr.size == 1:
        return np.ascontiguousarray(arr, dtype=np.float64).reshape(1)
    if arr.shape != shape:
        arr = np.broadcast_to(arr, shape)
    return np.ascontiguousarray(arr, dtype=np.float64).reshape(-1)


@dataclass(frozen=True)
class Profile:
    """A crush profile argument: leading (batch) shape and point count."""

    name: str
    values: np.ndarray

    @property
    def lead(self) -> tuple[int, ...]:
        return self.values.shape[:-1]

    @property
    def points(self) -> int:
        return self.values.shape[-1]

    def block(self, shape: tuple[int, ...]) -> np.ndarray:
        """Contiguous (1 or prod(shape), points) block."""
        v = self.values
        if int(np.prod(v.shape[:-1], dtype=np.int64)) == 1:
            return np.ascontiguousarray(v.reshape(1, self.points))
        if v.shape[:-1] != shape:
            v = np.broadcast_to(v, shape + (self.points,))
        return np.ascontiguousarray(v).reshape(-1, self.points)


def as_profile(name: str, value: Any) -> Profile:
    arr = as_float_array(name, value)
    if arr.ndim == 0:
        raise InputError(name, "must be an array of profile points, shape (..., n) with n >= 2", value)
    if arr.shape[-1] < 2:
        # The core's rule too; checked here because a (k, 0) block has no row to report on.
        raise InputError(name, f"must have at least 2 points, got shape {arr.shape}", show_value=False)
    return Profile(name, arr)


def pair_profiles(depths: Profile, positions: Profile) -> None:
    if depths.points != positions.points:
        raise InputError(
            depths.name,
            f"has {depths.points} points per profile but {positions.name} has {positions.points}",
            show_value=False,
        )


@dataclass(frozen=True)
class Prepared:
    """Arguments ready for a core call."""

    shape: tuple[int, ...]
    n: int
    columns: list[np.ndarray]
    values: dict[str, Any]
    #: the plausibility warnings of the scalar arguments (issued already)
    warnings: tuple = ()

    @property
    def scalar(self) -> bool:
        return self.shape == ()


def prepare(
    args: Mapping[str, Any],
    profiles: tuple[Profile, ...] = (),
    *,
    screen: bool = True,
    skip=(),
    extra: tuple = (),
    kinds: Optional[Mapping[str, str]] = None,
) -> Prepared:
    """Convert and broadcast scalar arguments (in order) together with profiles' leading shapes;
    with ``screen``, scalar arguments outside the plausibility envelope warn (crashmc.plausibility:
    for arguments named as in the impact solvers), but those in ``skip`` (values the library
    filled in, not the user); ``extra`` warnings of the caller's own checks join them; ``kinds``
    gives the unit kind of arguments whose name means something else in the field table."""
    arrays = {name: as_float_array(name, v, (kinds or {}).get(name)) for name, v in args.items()}
    doubtful: list = []
    if screen:
        doubtful = plausibility.check_arguments({k: a for k, a in arrays.items() if a.ndim == 0 and k not in skip})
        doubtful += [w for w in extra if not plausibility.SCREENED.get()]
        plausibility.warn_all(doubtful, stacklevel=4)
    shapes = {name: a.shape for name, a in arrays.items()}
    shapes.update({p.name: p.lead for p in profiles})
    shape = broadcast_shape(shapes)
    n = int(np.prod(shape, dtype=np.int64))
    cols = [column(a, shape) for a in arrays.values()]
    values = dict(args)
    values.update({p.name: p.values.tolist() if p.values.ndim == 1 else p.values for p in profiles})
    return Prepared(shape, n, cols, values, tuple(doubtful))


def finish(prep: Prepared, raw: tuple[dict, np.ndarray, tuple[str, str] | None]) -> tuple[dict[str, Any], Any]:
    """Reshape core output; for a scalar call, raise InputError on invalid input."""
    cols, status, reason = raw
    if prep.scalar:
        if reason is not None:
            arg, rule = reason
            if arg == "inputs":
                raise InputError(_extreme_arguments(prep.values), rule, show_value=False)
            if arg == "ratio":  # the core's name of the impulse-ratio column: the form given
                arg = next((k for k in ("mu_frac", "mu", "mu_max") if k in prep.values), arg)
            raise InputError(KNOWN_SPEED_ARGS.get(arg, arg), rule, prep.values.get(arg))
        return {k: float(v[0]) for k, v in cols.items()}, Status(int(status[0]))
    return {k: v.reshape(prep.shape) for k, v in cols.items()}, status.reshape(prep.shape)


def _extreme_arguments(values: Mapping[str, Any]) -> str:
    """The arguments whose magnitudes can overflow a result (for the §10 overflow guard's error)."""

    def extreme(v: Any) -> bool:
        try:
            a = np.abs(np.asarray(v, dtype=np.float64))
        except (TypeError, ValueError):
            return False
        return bool(np.any((a > 1e100) | ((a > 0) & (a < 1e-100))))

    return ", ".join(k for k, v in values.items() if extreme(v)) or "inputs"


def output_indices(outputs: Optional[Sequence[str]], cls: type) -> Optional[list[int]]:
    """The core's view of an ``outputs=`` argument: the sorted indices of the wanted fields of
    ``cls`` (its fields but ``status``, in the core's output order). None: every output."""
    if outputs is None:
        return None
    if isinstance(outputs, str):
        outputs = [outputs]
    names = [n for n in columns(cls) if n != "status"]
    wanted = set()
    for o in outputs:
        if o not in names:
            raise InputError("outputs", f"has no output {o!r}; the outputs are {', '.join(names)}", show_value=False)
        wanted.add(names.index(o))
    return sorted(wanted)


def out_buffers(
    out: Any, cls: type, prep: Prepared, selected: Optional[list[int]] = None
) -> Optional[tuple[list[np.ndarray], np.ndarray]]:
    """The core's view of an ``out=`` argument: a result record of type ``cls`` from an earlier
    call of the same shape and the same ``outputs=`` selection, whose arrays are filled again
    in place (no fresh memory, so no first-touch page faults). None when ``out`` is None."""
    if out is None:
        return None
    if prep.scalar:
        raise InputError("out", "is for batch calls (array arguments), not scalar ones", show_value=False)
    if not isinstance(out, cls):
        raise TypeError(f"out must be a {cls.__name__} from an earlier call, got {type(out).__name__}")
    names = columns(cls)
    present = [i for i, n in enumerate(names[:-1]) if getattr(out, n) is not None]
    if present != (list(range(len(names) - 1)) if selected is None else selected):
        raise InputError("out", "must come from a call with the same outputs= selection", show_value=False)
    views = []
    for f in names:
        a = getattr(out, f)
        if a is None:
            continue
        dtype = np.uint8 if f == "status" else np.float64
        if not (
            isinstance(a, np.ndarray)
            and a.dtype == dtype
            and a.shape == prep.shape
            and a.flags.c_contiguous
            and a.flags.writeable
        ):
            raise InputError(
                "out", f"{f} must be a writeable C-contiguous {np.dtype(dtype)} array of shape {prep.shape}", show_value=False
            )
        views.append(a.reshape(-1))
    return views[:-1], views[-1]


def solve(cls: type, prep: Prepared, out: Any, outputs: Optional[Sequence[str]], core: Callable[..., Any]) -> Any:
    """Runs a batch solver: ``core(buffers, selected)`` calls the Rust function with the
    ``out=`` buffers and the ``outputs=`` indices; the result is ``out`` filled again, or a new
    ``cls`` whose unselected fields are None."""
    selected = output_indices(outputs, cls)
    buffers = out_buffers(out, cls, prep, selected)
    cols, status = finish(prep, core(buffers, selected))
    if buffers:
        object.__setattr__(out, "warnings", prep.warnings)  # this call's, not the earlier one's
        return out
    return cls(**{n: cols.get(n) for n in columns(cls) if n != "status"}, status=status, warnings=prep.warnings)


#: The core's known-speed columns and the energy methods' arguments that fill them (§4).
KNOWN_SPEED_ARGS = {"known_v1": "v1", "known_v2": "v2"}


@dataclass(frozen=True)
class Barrier:
    """What a rigid barrier (``m2 = inf``, at rest by definition) makes of the energy methods'
    speed arguments: the core's known-speed columns, vehicle 1's measured speed (a given ``v1``
    against a barrier is compared with the crush's, not used), and the samples whose barrier
    moves or turns (``v2`` or ``omega2`` other than 0: refused in a scalar call, INVALID_INPUT
    per sample in a batch, §10)."""

    known: dict
    measured: Any = None
    moving: Any = None

    def finish(self, result: Any) -> Any:
        """``result`` with the barrier's samples settled (arrays written in place, so an
        ``out=`` record is filled too)."""
        if self.measured is not None and result.speed_consistency is not None:
            if result.v1 is None:
                raise InputError(
                    "outputs", "with a measured v1 against a barrier, speed_consistency needs v1 too", show_value=False
                )
            d = np.where(np.isnan(self.measured), result.speed_consistency, self.measured - np.asarray(result.v1))
            if np.ndim(result.speed_consistency) == 0:
                result = dataclasses.replace(result, speed_consistency=float(d))
            else:
                result.speed_consistency[...] = d.reshape(np.shape(result.speed_consistency))
        if self.moving is not None and np.any(self.moving):
            mask = np.broadcast_to(self.moving, np.shape(result.status))
            for name in columns(type(result)):
                column = getattr(result, name)
                if name != "status" and isinstance(column, np.ndarray):
                    column[mask] = np.nan
            result.status[mask] = Status.INVALID_INPUT
        return result


def barrier_speeds(m2: ArrayLike, v1: Optional[ArrayLike], v2: Optional[ArrayLike], omega2: ArrayLike) -> Barrier:
    """The :class:`Barrier` of an energy-method call (the core allows at most one known speed
    per sample; with no barrier, ``v1`` and ``v2`` are the known speeds as given)."""
    nan = float("nan")
    speed1 = None if v1 is None else as_float_array("v1", v1)
    speed2 = None if v2 is None else as_float_array("v2", v2)
    wall = as_float_array("m2", m2) == math.inf
    if not np.any(wall):
        if speed1 is not None and speed2 is not None and speed1.ndim == 0 and speed2.ndim == 0:
            if math.isfinite(float(speed1)) and math.isfinite(float(speed2)):
                rule = "are both given: the energy method takes at most one known speed and finds the other"
                raise InputError("v1/v2", rule, show_value=False)
        return Barrier(dict(known_v1=nan if speed1 is None else speed1, known_v2=nan if speed2 is None else speed2))
    turn = as_float_array("omega2", omega2)
    moving = wall & (turn != 0.0) if speed2 is None else wall & (((speed2 != 0.0) & ~np.isnan(speed2)) | (turn != 0.0))
    if np.ndim(moving) == 0 and bool(moving):  # a scalar call refuses; a batch flags the sample
        arg, value = ("v2", v2) if speed2 is not None and speed2 != 0.0 else ("omega2", omega2)
        raise InputError(arg, "must be 0 where m2 = inf: a rigid barrier is at rest", value)
    known = dict(
        known_v1=nan if speed1 is None else np.where(wall, nan, speed1),
        known_v2=np.where(wall, 0.0, nan if speed2 is None else speed2),
    )
    measured = None if speed1 is None else np.where(wall, speed1, nan)
    return Barrier(known, measured, moving)
