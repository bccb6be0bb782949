"""The plausibility envelope (crashmc.fields): inputs inside their valid range but outside the
range real vehicles and crashes take, reported as :class:`crashmc.PlausibilityWarning`.

Besides each field's own range (mass, speeds, stiffness, restitution, drag), inputs are held to
the relations of one vehicle's numbers: the yaw radius of gyration against its length, the
crush against the damaged face and the vehicle's size across it, and the contact point against
the outline. This module screens the Python API's scalar arguments, a study's inputs and a
reconstruction's evidence (arrays are left to their statuses); a case file's own screening,
built on the rules here, is :func:`crashmc.case.case_warnings` (:mod:`crashmc.case_checks`).
docs/case_files.md lists the numbers.

It imports only :mod:`crashmc.fields`, :mod:`crashmc.units` and :mod:`crashmc.errors`: the API
and the engines (``_arrays``, ``crush``, ``mc``, ``infer``) import it.
"""

from __future__ import annotations

import contextvars
import functools
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from crashmc import fields, units
from crashmc.errors import PlausibilityWarning

__all__ = [
    "check_arguments",
    "check_evidence",
    "check_inputs",
    "check_profiles",
    "screen_plan",
    "screened",
    "warn_all",
    "K_RATIO",
    "OUTLINE_MARGIN",
    "FACE_MARGIN",
    "DEPTH_SHARE",
]

#: k / (a + b) of real vehicles lies in about 0.25-0.40; beyond these ends it is flagged
K_RATIO = (0.2, 0.45)
#: how far (m) a contact point may lie outside the outline: x in (-width/2, width/2), y in (-b, a)
OUTLINE_MARGIN = 0.3
#: how far beyond the face (share of its length) crush positions may reach
FACE_MARGIN = 0.05
#: the deepest crush, as a share of the vehicle's size across the damaged face
DEPTH_SHARE = 0.5
#: without a, b and width, a contact point beyond this many radii of gyration from the CG
CONTACT_K = 3.5
#: a distribution is held to the envelope over its central 99.8 %
TAILS = (0.001, 0.999)


def _range_rule(f: fields.Field, written: Any) -> str:
    assert f.plausible is not None and f.kind is not None
    bounds = f.plausible.rule(f.kind, written).removeprefix("must be ").removeprefix("in ")
    return f"is outside the plausible range {bounds}" + (f" ({f.source})" if f.source else "")


def _face_sizes(values: Mapping[str, float], face: str) -> tuple[float, float]:
    """(length of the face, the vehicle's size across it) or NaN where a size is missing."""
    nan = float("nan")
    length = values.get("a", nan) + values.get("b", nan)
    width = values.get("width", nan)
    return (width, length) if face in ("front", "rear") else (length, width)


#: the envelope of an observed output's value and sd, by unit kind
OBSERVED = {"speed": fields._SPEED, "angle": fields._TURN}


def off_face(val: Mapping[str, float], face: str, depth: float, point: tuple[float, float]):
    """How far (m) a contact point lies from the undamaged line of the crushed ``face``, beyond
    the deepest crush ``depth`` and the outline margin (body frame §1: +y forward, +x right), or
    None when it lies within: a point given for the impulse should be in the damage."""
    x, y = point
    needed = {"front": "a", "rear": "b", "right": "width", "left": "width"}[face]
    if needed not in val:
        return None
    line = val[needed] * (0.5 if needed == "width" else 1.0)
    inward = {"front": line - y, "rear": line + y, "right": line - x, "left": line + x}[face]
    off = inward - depth - OUTLINE_MARGIN
    return off if off > 0 else None


def outline(val: Mapping[str, float], axis: str):
    """(lo, hi) of a contact point's coordinate ``axis`` on the vehicle of ``val`` (body frame
    §1: +y forward, +x right) with the margin, or None without the sizes it needs."""
    if axis == "y" and "a" in val and "b" in val:
        return -val["b"] - OUTLINE_MARGIN, val["a"] + OUTLINE_MARGIN
    if axis == "x" and "width" in val:
        return -0.5 * val["width"] - OUTLINE_MARGIN, 0.5 * val["width"] + OUTLINE_MARGIN
    if "k" in val:
        return -CONTACT_K * val["k"], CONTACT_K * val["k"]
    return None


def check_arguments(values: Mapping[str, Any]) -> list[PlausibilityWarning]:
    """The plausibility warnings of a Python API call's scalar arguments (arrays are left to
    their statuses: screening every sample would cost a batch call its speed)."""
    if SCREENED.get():
        return []
    out = []
    barrier = np.ndim(values.get("m2", 0.0)) == 0 and float(values.get("m2", 0.0)) == float("inf")
    for name, value in values.items():
        if barrier and name in ("k2", "x2", "y2", "width2", "a2", "b2", "A2", "B2"):
            continue  # a rigid barrier's size enters no result
        f = fields.api_field(name)
        if f is None or f.plausible is None or f.kind is None or np.ndim(value) != 0:
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            continue
        # a value outside the valid range is refused by the solver: no warning on top
        if f.valid.contains(x) and not f.plausible.contains(x):
            out.append(PlausibilityWarning(name, units.like(x, f.kind), _range_rule(f, None)))
    return out + _argument_relations(values)


def _argument_relations(values: Mapping[str, Any]) -> list[PlausibilityWarning]:
    """The relations of one vehicle's scalar arguments: k against a + b, the contact point
    against the outline, the dissipated energy against the reduced mass."""
    out = []
    scalar = {k: float(v) for k, v in values.items() if np.ndim(v) == 0 and np.isfinite(np.asarray(v, dtype=float))}
    for i in ("1", "2"):
        val = {name: scalar[name + i] for name in ("k", "a", "b", "width") if name + i in scalar}
        if (
            {"k", "a", "b"} <= set(val)
            and val["a"] + val["b"] > 0
            and not K_RATIO[0] <= val["k"] / (val["a"] + val["b"]) <= K_RATIO[1]
        ):
            out.append(
                PlausibilityWarning(
                    f"k{i}",
                    units.like(val["k"], "length"),
                    f"is {val['k'] / (val['a'] + val['b']):.3g} of a{i} + b{i}; real vehicles have 0.25-0.40",
                )
            )
        for axis in ("x", "y"):
            bounds = outline(val, axis)
            c = scalar.get(axis + i)
            if bounds is not None and c is not None and not bounds[0] <= c <= bounds[1]:
                shown = f"{units.like(bounds[0], 'length')} to {units.like(bounds[1], 'length')}"
                out.append(
                    PlausibilityWarning(axis + i, units.like(c, "length"), f"lies outside the vehicle's outline ({shown})")
                )
    m1, m2, energy = scalar.get("m1"), values.get("m2"), scalar.get("energy")
    if energy is not None and m1 is not None and m2 is not None and np.ndim(m2) == 0 and m1 > 0 and float(m2) > 0:
        m2 = float(m2)
        m_red = m1 if m2 == float("inf") else m1 * m2 / (m1 + m2)
        limit = 0.5 * m_red * (2 * fields.PLAUSIBLE_SPEED) ** 2
        if energy > limit:
            out.append(
                PlausibilityWarning(
                    "energy",
                    units.like(energy, "energy"),
                    f"exceeds {units.like(limit, 'energy')}, the kinetic energy of the reduced mass at a 500 km/h closing speed",
                )
            )
    return out


#: set while a case's own calculation runs: its fields were screened, by their case-file names,
#: when it was loaded, so the API calls it makes do not warn again under argument names
SCREENED: contextvars.ContextVar[bool] = contextvars.ContextVar("crashmc_plausibility_screened", default=False)


def screened(fn):
    """Runs ``fn`` (a case's calculation) with :data:`SCREENED` set."""

    @functools.wraps(fn)
    def run(*args, **kwargs):
        token = SCREENED.set(True)
        try:
            return fn(*args, **kwargs)
        finally:
            SCREENED.reset(token)

    return run


def check_inputs(inputs: Mapping[Any, Any]) -> list[PlausibilityWarning]:
    """The plausibility warnings of a Monte Carlo study's inputs (crashmc.mc.run): constants
    by value, distributions over their central 99.8 %."""
    if SCREENED.get():
        return []
    out = []
    for name, value in inputs.items():
        name = {"known_v1": "v1", "known_v2": "v2"}.get(name, name) if isinstance(name, str) else name
        f = fields.api_field(name) if isinstance(name, str) else None
        if f is None or f.plausible is None or f.kind is None:
            continue
        if hasattr(value, "ppf"):
            lo, hi = value.ppf(TAILS[0]), value.ppf(TAILS[1])
            if not (f.plausible.contains(lo) and f.plausible.contains(hi)):
                out.append(
                    PlausibilityWarning(
                        name,
                        f"{units.like(lo, f.kind)} to {units.like(hi, f.kind)} (central 99.8 %)",
                        _range_rule(f, None).replace("is outside", "leaves"),
                    )
                )
        elif np.ndim(value) == 0 and isinstance(value, (int, float)):
            out += check_arguments({name: value})
    return out


def screen_plan(plan: Any) -> list[PlausibilityWarning]:
    """:func:`check_inputs` of a Monte Carlo plan's own inputs (a pair's placeholders left out)."""
    paired = {k for key, _ in plan.pairs for k in key}
    return check_inputs({k: v for k, v in zip(plan.input_names, plan.scalars) if k not in paired})


def check_profiles(args: Mapping[str, Any], profiles: Mapping[str, Any]) -> list[PlausibilityWarning]:
    """The crush profiles of a crash3 call against their vehicles (scalar sizes, one profile
    each): positions within the face, the deepest crush at most DEPTH_SHARE of the vehicle's
    size across it."""
    out = []
    for i in ("1", "2"):
        face, d, p = args.get("face" + i), profiles.get("depths" + i), profiles.get("positions" + i)
        val: dict[str, Any] = {k: args.get(k + i) for k in ("width", "a", "b")}
        if face is None or d is None or p is None or any(v is None or np.ndim(v) != 0 for v in val.values()):
            continue
        m = args.get("m" + i)
        if np.ndim(d) != 1 or np.ndim(p) != 1 or m is None or np.ndim(m) != 0 or float(m) == float("inf"):
            continue
        along, across = _face_sizes({k: float(v) for k, v in val.items()}, face)
        if min(p) < -FACE_MARGIN * along or max(p) > (1 + FACE_MARGIN) * along:
            out.append(
                PlausibilityWarning(
                    f"positions{i}", f"{min(p):.4g} m to {max(p):.4g} m", f"reach beyond the {face} face, {along:.4g} m long"
                )
            )
        if max(d) > DEPTH_SHARE * across:
            out.append(
                PlausibilityWarning(
                    f"depths{i}",
                    f"{max(d):.4g} m",
                    f"is over {DEPTH_SHARE:.0%} of the vehicle's {across:.4g} m across the {face} face",
                )
            )
    return out


def check_evidence(items) -> list[PlausibilityWarning]:
    """The plausibility warnings of a reconstruction's evidence items (crashmc.infer): a
    run-out's distance, drag and error terms by crashmc.fields (distributions over their
    central 99.8 %), an observed speed or angle within the envelope of every speed and angle."""
    if SCREENED.get():
        return []
    out = []
    for k, item in enumerate(items):
        default = f"runout{item.vehicle}" if hasattr(item, "vehicle") else getattr(item, "output", type(item).__name__.lower())
        label = getattr(item, "label", None) or default
        name = f"evidence[{k}] ({label})"
        if hasattr(item, "distance") and hasattr(item, "speed_sd"):
            for part in ("distance", "drag", "direction_sd", "speed_sd"):
                f = fields.field(f"evidence.runout{item.vehicle}.{part}") if item.vehicle in (1, 2) else None
                value = getattr(item, part)
                if f is None or f.plausible is None or f.kind is None or value is None or isinstance(value, str):
                    continue
                ends = (value.ppf(TAILS[0]), value.ppf(TAILS[1])) if hasattr(value, "ppf") else (float(value),)
                if all(f.valid.contains(x) for x in ends) and not all(f.plausible.contains(x) for x in ends):
                    shown = " to ".join(units.like(x, f.kind) for x in ends)
                    out.append(PlausibilityWarning(f"{name}.{part}", shown, _range_rule(f, None)))
        elif hasattr(item, "output") and hasattr(item, "value"):
            rng = OBSERVED.get(fields.observable_kind(item.output))
            value = float(item.value)
            if rng is not None and np.isfinite(value) and not rng.contains(value):
                kind = fields.observable_kind(item.output)
                bounds = rng.rule(kind).removeprefix("must be in ")
                out.append(
                    PlausibilityWarning(f"{name}.value", units.like(value, kind), f"is outside the plausible range {bounds}")
                )
    return out


def warn_all(found: list[PlausibilityWarning], stacklevel: int = 3) -> None:
    """Issue each warning (``warnings.simplefilter("error", PlausibilityWarning)`` refuses)."""
    for w in found:
        warnings.warn(w, stacklevel=stacklevel)
