"""The plausibility envelope (crashmc.fields): inputs inside their valid range but outside the
range real vehicles and crashes take, reported as :class:`crashmc.PlausibilityWarning`.

Besides each field's own range (mass, speeds, stiffness, restitution, drag), a case is held to
the relations of one vehicle's numbers: the yaw radius of gyration against its length, the
crush width against the damaged face, the crush depth against the vehicle's size across the
face, and the contact point against the outline. docs/case_files.md lists the numbers.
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
    "case_warnings",
    "check_arguments",
    "check_inputs",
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


def case_warnings(case: Any) -> list[PlausibilityWarning]:
    """The plausibility warnings of a parsed case (crashmc.case.Case), each naming its field,
    the value as written and the file and line."""
    out: list[PlausibilityWarning] = []

    def warn(path: str, rule: str, shown: Any = None) -> None:
        written = case.written.get(path) if shown is None else shown
        line = _line(case, path)
        out.append(PlausibilityWarning(path, _text(written), rule, f"{case.source}:{line}" if line else case.source))

    for path, written in case.written.items():
        f = fields.field(path)
        if f is None or f.plausible is None or f.kind is None or path.startswith("evidence."):
            continue
        values = written if isinstance(written, list) else [written]
        for w in values:
            si = units.parse(w, f.kind) if isinstance(w, str) else float(w)
            if not f.plausible.contains(si):
                warn(path, _range_rule(f, w), w)
                break
    for i, v in enumerate(case.vehicles, 1):
        if v.barrier:
            continue
        _vehicle(case, i, v, warn)
    for path, d in case.uncertainty.items():
        f = fields.field(path)
        if f is None or f.plausible is None or f.kind is None or not hasattr(d, "ppf"):
            continue
        lo, hi = d.ppf(TAILS[0]), d.ppf(TAILS[1])
        if not (f.plausible.contains(lo) and f.plausible.contains(hi)):
            shown = f"{units.like(lo, f.kind, case.written.get(path))} to {units.like(hi, f.kind, case.written.get(path))}"
            warn(
                f"uncertainty.{path}",
                f"(its central 99.8 %) leaves the plausible range {f.plausible.rule(f.kind, case.written.get(path)).removeprefix('must be in ')}",
                shown,
            )
    return out


def _text(written: Any) -> str:
    if isinstance(written, list):
        return "[" + ", ".join(map(str, written)) + "]"
    return str(written)


def _line(case: Any, path: str):
    from crashmc.case import _line_of, _uncertainty_line

    if path.startswith("uncertainty."):
        return _uncertainty_line(case.text, path.removeprefix("uncertainty."))
    return _line_of(case.text, path)


def _vehicle(case: Any, i: int, v: Any, warn) -> None:
    val = v.values
    p = f"vehicle{i}"
    length = val.get("a", np.nan) + val.get("b", np.nan)
    if "k" in val and np.isfinite(length):
        ratio = val["k"] / length
        if not K_RATIO[0] <= ratio <= K_RATIO[1]:
            warn(
                f"{p}.k",
                f"is {ratio:.2f} of the length a + b = {units.like(length, 'length', case.written.get(p + '.k'))}; "
                f"real vehicles have 0.25-0.40 (flagged outside {K_RATIO[0]}-{K_RATIO[1]})",
            )
    if v.crush is not None:
        face = v.crush["face"]
        along, across = _face_sizes(val, face)
        pos, depth = v.crush["positions"], v.crush["depths"]
        wp = case.written.get(f"{p}.crush.positions", [None])[0]
        if np.isfinite(along) and (min(pos) < -FACE_MARGIN * along or max(pos) > (1 + FACE_MARGIN) * along):
            warn(
                f"{p}.crush.positions",
                f"reach {units.like(min(pos), 'length', wp)} to {units.like(max(pos), 'length', wp)} along a {face} face "
                f"{units.like(along, 'length', wp)} long ({'the width' if face in ('front', 'rear') else 'a + b'})",
            )
        wd = case.written.get(f"{p}.crush.depths", [None])[0]
        if np.isfinite(across) and max(depth) > DEPTH_SHARE * across:
            warn(
                f"{p}.crush.depths",
                f"reach {units.like(max(depth), 'crush', wd)}, over {DEPTH_SHARE:.0%} of the vehicle's "
                f"{units.like(across, 'length', wd)} across the {face} face",
            )
    for axis in ("x", "y"):
        if axis not in val:
            continue
        c = val[axis]
        wc = case.written.get(f"{p}.{axis}")
        # the body frame (§1): +y forward, +x right
        if axis == "y" and "a" in val and "b" in val:
            lo, hi = -val["b"] - OUTLINE_MARGIN, val["a"] + OUTLINE_MARGIN
        elif axis == "x" and "width" in val:
            lo, hi = -0.5 * val["width"] - OUTLINE_MARGIN, 0.5 * val["width"] + OUTLINE_MARGIN
        elif "k" in val:
            lo, hi = -CONTACT_K * val["k"], CONTACT_K * val["k"]
        else:
            continue
        if not lo <= c <= hi:
            warn(
                f"{p}.{axis}",
                f"lies outside the vehicle's outline ({units.like(lo, 'length', wc)} to {units.like(hi, 'length', wc)})",
            )
    if v.stiffness is not None and {"b0", "b1", "test_mass", "test_width"} <= set(v.stiffness):
        s = v.stiffness
        from crashmc.crush import stiffness_from_barrier

        A, B, _ = stiffness_from_barrier(s["test_mass"], s["b0"], s["b1"], s["test_width"])
        for name, value in (("A", A), ("B", B)):
            f = fields.field(f"{p}.stiffness.{name}")
            assert f is not None and f.plausible is not None and f.kind is not None
            if not f.plausible.contains(float(value)):
                warn(
                    f"{p}.stiffness",
                    f"gives {name} = {units.like(float(value), f.kind, '1 lbf/in' if name == 'A' else '1 lbf/in^2')}, "
                    f"{_range_rule(f, '1 lbf/in' if name == 'A' else '1 lbf/in^2')}",
                    f"b0 {case.written.get(p + '.stiffness.b0')}, b1 {case.written.get(p + '.stiffness.b1')}",
                )


def check_arguments(values: Mapping[str, Any]) -> list[PlausibilityWarning]:
    """The plausibility warnings of a Python API call's scalar arguments (arrays are left to
    their statuses: screening every sample would cost a batch call its speed)."""
    if SCREENED.get():
        return []
    out = []
    for name, value in values.items():
        f = fields.api_field(name)
        if f is None or f.plausible is None or f.kind is None or np.ndim(value) != 0:
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            continue
        if np.isfinite(x) and not f.plausible.contains(x):
            out.append(PlausibilityWarning(name, units.like(x, f.kind), _range_rule(f, None)))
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


def warn_all(found: list[PlausibilityWarning], stacklevel: int = 3) -> None:
    """Issue each warning (``warnings.simplefilter("error", PlausibilityWarning)`` refuses)."""
    for w in found:
        warnings.warn(w, stacklevel=stacklevel)
