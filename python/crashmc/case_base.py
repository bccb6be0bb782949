"""What the case-file modules share: the parsed records (:class:`Case`, :class:`Vehicle`),
:class:`CaseError`, the line of a field in the file, quantities with units, valid-range rules
and the ``[uncertainty]`` distributions.

The lowest of the case-file modules: :mod:`crashmc.case` (the file's layout and
:func:`~crashmc.case.loads`), :mod:`crashmc.case_evidence` (its ``[evidence]``) and
:mod:`crashmc.case_checks` (its plausibility warnings) import it; it imports none of them.
:mod:`crashmc.case` re-exports its public names, where they are documented.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Optional

from crashmc import fields as ft
from crashmc import units
from crashmc.errors import InputError
from crashmc.fields import suggest

__all__ = ["DISTS", "CENTER", "EXAMPLE_UNIT", "Case", "CaseError", "Vehicle", "case_value", "parse_quantity", "valid_rule"]

DISTS = {
    "normal": ("mean", "sd"),
    "truncnormal": ("mean", "sd", "lo", "hi"),
    "uniform": ("lo", "hi"),
    "triangular": ("lo", "mode", "hi"),
    "lognormal": ("median", "sigma"),
    "empirical": ("data",),
}


class CaseError(InputError):
    """A case file breaks a rule: names the file, field, line and rule."""

    def __init__(self, source: str, path: str, rule: str, line: Optional[int] = None):
        self.source, self.path, self.line = source, path, line
        where = f"{source}:{line}" if line else source
        ValueError.__init__(self, f"{where}: {path}: {rule}")
        self.arg, self.rule, self.value = path, rule, None


def _uncertainty_line(text: str, path: str) -> Optional[int]:
    """Line of the ``[uncertainty]`` entry that varies ``path`` (or the longest dotted prefix
    of it that has an entry: a parameter of an inline table is on its entry's line)."""
    lines = text.splitlines()
    start = next((i for i, l in enumerate(lines) if re.match(r"^\s*\[\s*uncertainty\s*\]", l)), None)
    if start is None:
        return None
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        quoted = re.compile(r'^\s*["\']' + re.escape(".".join(parts[:cut])) + r'["\']\s*=')
        for j in range(start + 1, len(lines)):
            if lines[j].lstrip().startswith("["):
                break
            if quoted.match(lines[j]):
                return j + 1
    return start + 1


def _line_of(text: str, path: str) -> Optional[int]:
    """Line of a dotted field in TOML text (tomllib keeps none): the key in its table, else
    the table's header, else the end of the file (where a missing section would go)."""
    lines = text.splitlines()
    whole = re.compile(r"^\s*\[\s*" + re.escape(path) + r"\s*\]")
    at = next((i for i, l in enumerate(lines, 1) if whole.match(l)), None)
    if at is not None:
        return at
    parts = path.split(".")
    for split in range(len(parts) - 1, 0, -1):
        table, key = ".".join(parts[:split]), parts[split]
        header = re.compile(r"^\s*\[\s*" + re.escape(table) + r"\s*\]")
        start = next((i for i, l in enumerate(lines) if header.match(l)), None)
        if start is None:
            continue
        keyre = re.compile(r"^\s*([\"']?)" + re.escape(key) + r"\1\s*=")
        for j in range(start + 1, len(lines)):
            if lines[j].lstrip().startswith("["):
                break
            if keyre.match(lines[j]):
                return j + 1
        return start + 1
    header = re.compile(r"^\s*\[\s*" + re.escape(path) + r"\s*\]")
    return next((i for i, l in enumerate(lines, 1) if header.match(l)), max(len(lines), 1))


@dataclass
class Vehicle:
    values: dict[str, float] = field(default_factory=dict)
    crush: Optional[dict[str, Any]] = None  # face, depths, positions (SI)
    stiffness: Optional[dict[str, float]] = None
    #: a rigid barrier (vehicle 2 only): infinite mass and yaw inertia, no crush, at rest (§2)
    barrier: bool = False


@dataclass
class Case:
    """A parsed, validated case in SI units."""

    source: str
    title: str
    vehicles: tuple[Vehicle, Vehicle]
    collision: dict[str, float]
    mc: dict[str, int]
    uncertainty: dict[str, Any]
    text: str = ""
    #: the [evidence] items of a reconstruction (crashmc.infer), parsed
    evidence: Any = None
    #: each field's value as written in the file (its unit included), by dotted path
    written: dict[str, Any] = field(default_factory=dict)
    #: the plausibility warnings of the case (crashmc.PlausibilityWarning), also issued on load
    warnings: list = field(default_factory=list)

    def error(self, path: str, rule: str) -> CaseError:
        return CaseError(self.source, path, rule, _line_of(self.text, path))

    def uncertainty_error(self, path: str, rule: str) -> CaseError:
        """An error in the ``[uncertainty]`` entry of ``path``, at that entry's line."""
        return CaseError(self.source, f"uncertainty.{path}", rule, _uncertainty_line(self.text, path))

    def need(self, path: str) -> float:
        """A required field's SI value, or CaseError."""
        section, _, key = path.partition(".")
        table = self.collision if section == "collision" else self.vehicles[int(section[-1]) - 1].values
        if key not in table:
            raise self.error(path, "is required for this calculation and missing")
        return table[key]


#: the unit shown in the fix of a bare number, per kind
EXAMPLE_UNIT = {
    "mass": "lb",
    "length": "in",
    "speed": "mph",
    "angle": "deg",
    "yaw_rate": "deg/s",
    "energy": "lbf*ft",
    "stiffness_a": "lbf/in",
    "stiffness_b": "lbf/in^2",
    "barrier_slope": "1/s",
    "energy_line_d0": "lbf**0.5",
    "energy_line_d1": "lbf**0.5/in",
}


def parse_quantity(value, kind: str, field: str) -> float:
    """A case-file value in SI: dimensional kinds need a quantity string with its unit (a
    bare number would be silently SI: 20 radians for an angle meant in degrees); dimensionless
    ones are bare numbers. Raises ValueError naming the rule and the fix."""
    if kind != "dimensionless" and isinstance(value, (int, float)) and not isinstance(value, bool):
        key = field.rsplit(".", 1)[-1]
        us, si = EXAMPLE_UNIT.get(kind, units.KINDS[kind][1]), units.KINDS[kind][0]
        if key.endswith("[]"):  # a point of a profile: every point carries its unit
            key = key[:-2]
            raise ValueError(f'{value!r} has no unit: write every point with its unit, e.g. {key} = ["{value!r} {si}", ...]')
        raise ValueError(f'{value!r} has no unit: write it with its unit, e.g. {key} = "{value!r} {us}" or "{value!r} {si}"')
    return units.parse(value, kind)


def valid_rule(path: str, si: float, written: Any) -> Optional[str]:
    """The valid-range rule that ``si`` (the SI value of ``path``, as ``written``) breaks, in
    the user's terms, or None."""
    f = ft.field(path)
    if f is None or f.kind is None or f.valid.contains(si):
        return None
    return f"{f.valid.rule(f.kind, written)}, got {written!r}"


#: the parameter of each distribution that a case's own value must equal (or that takes it)
CENTER = {"normal": "mean", "truncnormal": "mean", "triangular": "mode", "lognormal": "median"}


def case_value(case: Case, path: str) -> Optional[float]:
    """The SI value a case gives ``path`` (``vehicle1.mass``, ``vehicle2.stiffness.A``,
    ``collision.e``), or None."""
    parts = path.split(".")
    if parts[0] == "collision":
        return case.collision.get(parts[1])
    if parts[0] in ("vehicle1", "vehicle2"):
        v = case.vehicles[int(parts[0][-1]) - 1]
        table = v.values if len(parts) == 2 else (v.stiffness or {}) if parts[1] == "stiffness" else {}
        return table.get(parts[-1]) if not v.barrier else None
    return None


def _distribution(case: Case, path: str, spec: Any, kind: Optional[str], error: Optional[Callable[[str, str], CaseError]] = None):
    """The distribution a case table describes; ``error(path, rule)`` makes its errors (default:
    an [uncertainty] entry's). A field the case also gives a value: the distribution's
    mean (normal, truncnormal), mode (triangular) or median (lognormal) takes that value when
    left out and must equal it when given; a uniform or empirical range must contain it."""
    from crashmc import mc
    from crashmc.mc.plan import outside_rule

    error = error or case.uncertainty_error

    if not isinstance(spec, dict) or "dist" not in spec:
        raise error(path, f"must be a table with dist = one of {', '.join(DISTS)}")
    d = spec["dist"]
    if d not in DISTS:
        raise error(path, f"dist must be one of {', '.join(DISTS)}{suggest(str(d), DISTS)}, got {d!r}")
    nominal, written = case_value(case, path), case.written.get(path)
    center = CENTER.get(d)
    if center and center not in spec and nominal is not None:
        spec = dict(spec, **{center: written})
    params: dict[str, Any] = {}
    for key in DISTS[d]:
        if key not in spec:
            raise error(path, f"a {d} distribution needs {', '.join(DISTS[d])}; {key} is missing")
        if (key == "data") != isinstance(spec[key], list):
            shape_rule = "must be a list of values, each with its unit" if key == "data" else "must be a single value, not a list"
            raise error(f"{path}.{key}", f"{shape_rule}, got {spec[key]!r}")
        k = "dimensionless" if key == "sigma" or kind is None else kind
        try:
            params[key] = [parse_quantity(x, k, key) for x in spec[key]] if key == "data" else parse_quantity(spec[key], k, key)
        except ValueError as exc:
            raise error(f"{path}.{key}", str(exc)) from None
    extra = set(spec) - set(DISTS[d]) - {"dist"}
    if extra:
        raise error(path, f"unknown parameters {', '.join(sorted(extra))} for a {d} distribution")
    rule = _parameter_rule(d, params, spec)
    if rule:
        raise error(path, rule)
    dist: Any
    try:
        if d == "normal":
            dist = mc.Normal(params["mean"], params["sd"])
        elif d == "truncnormal":
            dist = mc.TruncatedNormal(params["mean"], params["sd"], params["lo"], params["hi"])
        elif d == "uniform":
            dist = mc.Uniform(params["lo"], params["hi"])
        elif d == "triangular":
            dist = mc.Triangular(params["lo"], params["mode"], params["hi"])
        elif d == "lognormal":
            dist = mc.LogNormal(math.log(params["median"]), params["sigma"])
        else:
            dist = mc.Empirical(params["data"])
    except (InputError, ValueError) as exc:
        raise error(path, str(exc)) from None
    if nominal is not None:
        if center and not math.isclose(params[center], nominal, rel_tol=1e-9, abs_tol=1e-12):
            raise error(
                f"{path}.{center}",
                f"is {spec[center]!r} but the case gives {path} = {written!r}: solve would use one and mc the other; "
                f"give the same value, or leave {center} out (it then takes the case's value)",
            )
        lo, hi = (params["lo"], params["hi"]) if d == "uniform" else (min(params.get("data", [0])), max(params.get("data", [0])))
        if not center and not lo <= nominal <= hi:
            raise error(path, f"does not contain the case's value {path} = {written!r}: solve would use a value mc never draws")
    broken = outside_rule(ft.field(path), dist, written or spec.get(center or "lo"))
    if broken:
        raise error(path, broken)
    return dist


def _parameter_rule(d: str, p: dict[str, Any], spec: dict) -> Optional[str]:
    """The rule a distribution's parameters break, in the user's terms (as written), or None."""
    if d in ("normal", "truncnormal") and not (p["sd"] > 0 if d == "truncnormal" else p["sd"] >= 0):
        return f"sd must be {'> 0' if d == 'truncnormal' else '>= 0'}, got {spec['sd']!r}"
    if d in ("truncnormal", "uniform") and not (p["lo"] < p["hi"] if d == "truncnormal" else p["lo"] <= p["hi"]):
        return f"lo = {spec['lo']!r} must be below hi = {spec['hi']!r}"
    if d == "triangular" and not p["lo"] <= p["mode"] <= p["hi"]:
        return f"needs lo <= mode <= hi, got lo = {spec['lo']!r}, mode = {spec['mode']!r}, hi = {spec['hi']!r}"
    if d == "lognormal" and not p["median"] > 0:
        return f"median must be > 0, got {spec['median']!r}"
    if d == "lognormal" and not p["sigma"] >= 0:
        return f"sigma must be >= 0, got {spec['sigma']!r}"
    return None
