"""A case file's plausibility warnings (:func:`case_warnings`): every field against its
plausible range (crashmc.fields), the relations of one vehicle's numbers (the yaw radius of
gyration against a + b, the crush against the damaged face and the vehicle's size across it,
the contact point against the outline and the crushed face, a barrier or energy line's A and
B), the dissipated energy against the reduced mass, and the ``[uncertainty]`` distributions
over their central 99.8 %, each warning naming the file and line.

The rules and their numbers are :mod:`crashmc.plausibility`'s; this module applies them to a
parsed :class:`crashmc.case.Case`. :func:`crashmc.case.loads` calls it, and
:mod:`crashmc.case` re-exports :func:`case_warnings`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from crashmc import fields, units
from crashmc.case_base import _line_of, _uncertainty_line
from crashmc.crush import stiffness_from_barrier
from crashmc.errors import PlausibilityWarning
from crashmc.plausibility import (
    DEPTH_SHARE,
    FACE_MARGIN,
    K_RATIO,
    OBSERVED,
    TAILS,
    _face_sizes,
    _range_rule,
    off_face,
    outline,
)

__all__ = ["case_warnings"]


def case_warnings(case: Any) -> list[PlausibilityWarning]:
    """The plausibility warnings of a parsed case (:class:`crashmc.case.Case`), each naming its
    field, the value as written and the file and line (:func:`crashmc.case.loads` issues them
    and keeps them in ``case.warnings``)."""
    out: list[PlausibilityWarning] = []

    def warn(path: str, rule: str, shown: Any = None) -> None:
        written = case.written.get(path) if shown is None else shown
        line = _line(case, path)
        out.append(PlausibilityWarning(path, _text(written), rule, f"{case.source}:{line}" if line else case.source))

    for path, written in case.written.items():
        f = fields.field(path) or _observation_field(path)
        if f is None or f.plausible is None or f.kind is None:
            continue
        values = written if isinstance(written, list) else [written]
        for w in values:
            si = units.parse(w, f.kind) if isinstance(w, str) else float(w)
            if math.isfinite(si) and not f.plausible.contains(si):  # an infinite bound is one-sided
                warn(path, _range_rule(f, w), w)
                break
    for i, v in enumerate(case.vehicles, 1):
        if v.barrier:
            continue
        _vehicle(case, i, v, warn)
    _energy(case, warn)
    varied = dict(case.uncertainty)
    for item in case.evidence or []:
        if item.get("kind") == "runout":
            varied.update({f"evidence.runout{item['vehicle']}.{k}": d for k, d in item.items() if hasattr(d, "ppf")})
    for path, d in varied.items():
        if isinstance(d, dict):  # a crush profile's spread: sd and offset_sd
            _profile_spread(case, path, d, warn)
            continue
        f = fields.field(path)
        if f is None or f.plausible is None or f.kind is None or not hasattr(d, "ppf"):
            continue
        where = path if path.startswith("evidence.") else f"uncertainty.{path}"
        written = case.written.get(path)
        envelope = f.plausible.rule(f.kind, written).removeprefix("must be in ")
        lo, hi = d.ppf(TAILS[0]), d.ppf(TAILS[1])
        if not (f.plausible.contains(lo) and f.plausible.contains(hi)):
            shown = f"{units.like(lo, f.kind, written)} to {units.like(hi, f.kind, written)}"
            warn(where, f"(its central 99.8 %) leaves the plausible range {envelope}", shown)
            continue
        for name, x, spread in _parameters(d):
            width = f.plausible.hi - f.plausible.lo
            if (spread and x > width) or (not spread and not f.plausible.contains(x)):
                shown = f"{name} {units.like(x, f.kind, written)}"
                warn(where, f"has a parameter beyond the plausible range {envelope}: a slip", shown)
                break
    return out


def _parameters(d: Any) -> list[tuple[str, float, bool]]:
    """(name, value, is a spread) of a distribution's finite parameters in the input's unit."""
    out = []
    for name in ("mean", "mode", "sd"):  # truncation bounds are limits, not values drawn
        x = getattr(d, name, None)
        if isinstance(x, float) and np.isfinite(x):
            out.append((name, x, name == "sd"))
    return out


def _observation_field(path: str):
    """A field for an [evidence] observation's value, sd or bounds (evidence.<output>.value):
    speeds and angles are held to the envelope of every speed and angle."""
    parts = path.split(".")
    if len(parts) != 3 or parts[0] != "evidence" or parts[2] not in ("value", "sd", "lo", "hi"):
        return None
    kind = fields.observable_kind(parts[1])
    rng = OBSERVED.get(kind)
    return None if rng is None else fields.Field(path, None, kind, "observed output", plausible=rng)


def _text(written: Any) -> str:
    if isinstance(written, list):
        return "[" + ", ".join(map(str, written)) + "]"
    return str(written)


def _line(case: Any, path: str):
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
                f"is {ratio:.3g} of the length a + b = {units.like(length, 'length', case.written.get(p + '.k'))}; "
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
        bounds = outline(val, axis)
        if axis not in val or bounds is None:
            continue
        lo, hi = bounds
        wc = case.written.get(f"{p}.{axis}")
        shown = case.uncertainty.get(f"{p}.{axis}")
        if not lo <= val[axis] <= hi:
            warn(
                f"{p}.{axis}",
                f"lies outside the vehicle's outline ({units.like(lo, 'length', wc)} to {units.like(hi, 'length', wc)})",
            )
        elif shown is not None and hasattr(shown, "ppf") and not lo <= shown.ppf(TAILS[0]) <= shown.ppf(TAILS[1]) <= hi:
            warn(
                f"uncertainty.{p}.{axis}",
                f"(its central 99.8 %) leaves the vehicle's outline ({units.like(lo, 'length', wc)} to {units.like(hi, 'length', wc)})",
                f"{units.like(shown.ppf(TAILS[0]), 'length', wc)} to {units.like(shown.ppf(TAILS[1]), 'length', wc)}",
            )
    if v.crush is not None and "x" in val and "y" in val:
        off = off_face(val, v.crush["face"], max(v.crush["depths"]), (val["x"], val["y"]))
        if off is not None:
            wc = case.written.get(f"{p}.x")
            warn(
                f"{p}.x",
                f"(with y = {case.written.get(p + '.y')}) lies {units.like(off, 'length', wc)} off the crushed "
                f"{v.crush['face']} face, beyond its deepest crush: the impulse would not act where the damage is",
            )
    derived = _derived_stiffness(v.stiffness or {})
    if derived is not None:
        A, B = derived
        s = v.stiffness
        for name, value in (("A", A), ("B", B)):
            f = fields.field(f"{p}.stiffness.{name}")
            assert f is not None and f.plausible is not None and f.kind is not None
            if not f.plausible.contains(float(value)):
                warn(
                    f"{p}.stiffness",
                    f"gives {name} = {units.like(float(value), f.kind, '1 lbf/in' if name == 'A' else '1 lbf/in^2')}, "
                    f"{_range_rule(f, '1 lbf/in' if name == 'A' else '1 lbf/in^2')}",
                    ", ".join(f"{k} {case.written.get(f'{p}.stiffness.{k}')}" for k in s if k not in ("A", "B")),
                )


def _profile_spread(case: Any, path: str, spread: Mapping[str, float], warn) -> None:
    """A crush profile's sd and offset_sd against the vehicle's size across (depths) or along
    (positions) the face: a spread as large as the vehicle is a slip."""
    v = case.vehicles[int(path[7]) - 1]
    if v.crush is None:
        return
    along, across = _face_sizes(v.values, v.crush["face"])
    limit = DEPTH_SHARE * across if path.endswith("depths") else along
    for k, x in spread.items():
        shown = case.written.get(f"uncertainty.{path}.{k}")
        if np.isfinite(limit) and x > limit:
            where = "across" if path.endswith("depths") else "along"
            warn(
                f"uncertainty.{path}",
                f"{k} exceeds {units.like(limit, 'length', shown)}, the vehicle's size {where} the face",
                shown,
            )


def _derived_stiffness(s: Mapping[str, float]):
    """(A, B) of a barrier line or an energy line (§7), or None for a given A, B."""
    if {"b0", "b1", "test_mass", "test_width"} <= set(s):
        A, B, _ = stiffness_from_barrier(s["test_mass"], s["b0"], s["b1"], s["test_width"])
        return float(A), float(B)
    if {"d0", "d1"} <= set(s):
        return s["d0"] * s["d1"], s["d1"] ** 2
    return None


def _energy(case: Any, warn) -> None:
    """The dissipated energy against the reduced mass at a 500 km/h closing speed."""
    m = [v.values.get("mass") for v in case.vehicles]
    if "energy" not in case.collision or None in m or min(m) <= 0:
        return
    m_red = m[0] if m[1] == float("inf") else m[0] * m[1] / (m[0] + m[1])
    limit = 0.5 * m_red * (2 * fields.PLAUSIBLE_SPEED) ** 2
    if case.collision["energy"] > limit:
        shown = case.written.get("collision.energy")
        warn(
            "collision.energy",
            f"exceeds {units.like(limit, 'energy', shown)}, the kinetic energy of the reduced mass at a 500 km/h closing speed",
        )
