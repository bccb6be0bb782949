"""Case files: a collision written down once, in TOML, with units.

Every value is a bare number (SI) or a quantity string parsed with pint ("4000 lb",
"4.484 ft", "35 mph", "7.07 deg", "173278 lbf*ft"). A wrong or missing field, a unit of the
wrong dimension or a value out of range raises :class:`CaseError`, which names the file, the
field, its line and the rule, before anything runs. The layout::

    title = "..."
    [vehicle1]                 # and [vehicle2]
    mass = "4000 lb"           # required
    k = "4.484 ft"             # yaw radius of gyration, required
    width = "80 in"            # W_L, a, b: needed with a crush profile
    a = "80 in"
    b = "60 in"
    x = "24 in"                # contact point in the body frame (or from the crush profile)
    y = "60 in"
    v = "20 mph"               # pre-impact speed (momentum method)
    omega = "0 deg/s"          # pre-impact yaw rate
    [vehicle1.crush]
    face = "front"             # front, right, rear, left (MODEL.md §6)
    depths = ["4 in", "9 in", "11 in", "9 in", "4 in", "1 in"]
    positions = ["0 in", "13 in", "27 in", "40 in", "54 in", "67 in"]
    [vehicle1.stiffness]       # A and B, or b0 and b1 (with test_mass and test_width), or d0 and d1 (§7)
    b0 = "5 mph"
    b1 = "22 1/s"
    test_mass = "3300 lb"
    test_width = "67 in"
    [collision]
    theta = "-150 deg"         # vehicle 2's heading, CCW from vehicle 1's
    theta_n = "6.141 deg"      # momentum method n-t axes
    theta_e = "7.067 deg"      # force direction on vehicle 1 (energy method)
    e = 0.0
    mu_frac = 1.0              # or mu, or mu_max
    energy = "173278 lbf*ft"   # energy method without crush profiles
    [mc]
    samples = 1000000
    seed = 1
    [uncertainty]              # any field above: a distribution of values in its units
    "vehicle1.mass" = { dist = "normal", mean = "4000 lb", sd = "50 lb" }
    "collision.theta_e" = { dist = "normal", mean = "7 deg", sd = "5 deg" }
    "vehicle1.crush.depths" = { sd = "1 in", offset_sd = "0.5 in" }
    "vehicle1.stiffness" = { b0 = { dist = "normal", mean = "5 mph", sd = "1 mph" }, b1 = { ... }, rho = -0.3 }
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from crashmc import units
from crashmc.crush import FACES
from crashmc.errors import InputError

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - 3.10
    import tomli as tomllib

VEHICLE = {"mass": "mass", "k": "length", "width": "length", "a": "length", "b": "length",
           "x": "length", "y": "length", "v": "speed", "omega": "yaw_rate"}
CRUSH = {"face": None, "depths": "length", "positions": "length"}
STIFFNESS = {"A": "stiffness_a", "B": "stiffness_b", "b0": "speed", "b1": "barrier_slope",
             "test_mass": "mass", "test_width": "length", "d0": "energy_line_d0", "d1": "energy_line_d1"}
COLLISION = {"theta": "angle", "theta_n": "angle", "theta_e": "angle", "e": "dimensionless",
             "mu_frac": "dimensionless", "mu": "dimensionless", "mu_max": "dimensionless",
             "energy": "energy", "separation_vx": "speed", "separation_vy": "speed"}
MC = {"samples": int, "seed": int}
TOP = {"title", "vehicle1", "vehicle2", "collision", "mc", "uncertainty"}
DISTS = {"normal": ("mean", "sd"), "truncnormal": ("mean", "sd", "lo", "hi"), "uniform": ("lo", "hi"),
         "triangular": ("lo", "mode", "hi"), "lognormal": ("median", "sigma"), "empirical": ("data",)}


class CaseError(InputError):
    """A case file breaks a rule: names the file, field, line and rule."""

    def __init__(self, source: str, path: str, rule: str, line: Optional[int] = None):
        self.source, self.path, self.line = source, path, line
        where = f"{source}:{line}" if line else source
        ValueError.__init__(self, f"{where}: {path}: {rule}")
        self.arg, self.rule, self.value = path, rule, None


def _line_of(text: str, path: str) -> Optional[int]:
    """Best-effort line number of a dotted field in TOML text (tomllib keeps none)."""
    lines = text.splitlines()
    quoted = re.compile(r'^\s*["\']' + re.escape(path) + r'["\']\s*=')
    for i, line in enumerate(lines, 1):
        if quoted.match(line):
            return i
    parts = path.split(".")
    for split in range(len(parts) - 1, 0, -1):
        table, key = ".".join(parts[:split]), parts[split]
        header = re.compile(r"^\s*\[\s*" + re.escape(table) + r"\s*\]")
        start = next((i for i, l in enumerate(lines) if header.match(l)), None)
        if start is None:
            continue
        keyre = re.compile(r"^\s*" + re.escape(key) + r"\s*=")
        for j in range(start + 1, len(lines)):
            if lines[j].lstrip().startswith("["):
                break
            if keyre.match(lines[j]):
                return j + 1
        return start + 1
    header = re.compile(r"^\s*\[\s*" + re.escape(path) + r"\s*\]")
    return next((i for i, l in enumerate(lines, 1) if header.match(l)), None)


@dataclass
class Vehicle:
    values: dict[str, float] = field(default_factory=dict)
    crush: Optional[dict[str, Any]] = None      # face, depths, positions (SI)
    stiffness: Optional[dict[str, float]] = None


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

    def error(self, path: str, rule: str) -> CaseError:
        return CaseError(self.source, path, rule, _line_of(self.text, path))

    def need(self, path: str) -> float:
        """A required field's SI value, or CaseError."""
        section, _, key = path.partition(".")
        table = self.collision if section == "collision" else self.vehicles[int(section[-1]) - 1].values
        if key not in table:
            raise self.error(path, "is required for this calculation and missing")
        return table[key]


def _parse_value(ctx, path: str, value, kind: Optional[str]):
    source, text = ctx
    try:
        if kind is None:
            return value
        if isinstance(value, list):
            return [units.parse(v, kind) for v in value]
        return units.parse(value, kind)
    except ValueError as exc:
        raise CaseError(source, path, str(exc), _line_of(text, path)) from None


def _table(ctx, path: str, raw: Any, schema: dict) -> dict:
    source, text = ctx
    if not isinstance(raw, dict):
        raise CaseError(source, path, "must be a table", _line_of(text, path))
    out = {}
    for key, value in raw.items():
        sub = f"{path}.{key}"
        if key not in schema:
            raise CaseError(source, sub, f"is not a known field (known: {', '.join(schema)})", _line_of(text, sub))
        out[key] = _parse_value(ctx, sub, value, schema[key]) if not isinstance(schema[key], type) else raw[key]
    return out


def _check(case: Case) -> None:
    for i, v in enumerate(case.vehicles, 1):
        for key in ("mass", "k"):
            if key not in v.values:
                raise case.error(f"vehicle{i}.{key}", "is required and missing")
        for key in ("mass", "k", "width", "a", "b"):
            if key in v.values and not (math.isfinite(v.values[key]) and v.values[key] > 0):
                raise case.error(f"vehicle{i}.{key}", f"must be finite and > 0, got {v.values[key]!r} (SI)")
        if v.crush is not None:
            c = v.crush
            for key in ("face", "depths", "positions"):
                if key not in c:
                    raise case.error(f"vehicle{i}.crush.{key}", "is required in a crush table")
            if c["face"] not in FACES:
                raise case.error(f"vehicle{i}.crush.face", f"must be one of {', '.join(FACES)}, got {c['face']!r}")
            if len(c["depths"]) != len(c["positions"]) or len(c["depths"]) < 2:
                raise case.error(f"vehicle{i}.crush.depths", "needs as many points as positions, at least 2")
            for key in ("width", "a", "b"):
                if key not in v.values:
                    raise case.error(f"vehicle{i}.{key}", "is required with a crush profile")
        if v.stiffness is not None:
            s = set(v.stiffness)
            if not ({"A", "B"} <= s or {"b0", "b1", "test_mass", "test_width"} <= s or {"d0", "d1"} <= s):
                raise case.error(f"vehicle{i}.stiffness", "give A and B, or b0, b1, test_mass and test_width, or d0 and d1")
    e = case.collision.get("e", 0.0)
    if not 0.0 <= e <= 1.0:
        raise case.error("collision.e", f"must be in [0, 1], got {e}")
    forms = [f for f in ("mu_frac", "mu", "mu_max") if f in case.collision]
    if len(forms) > 1:
        raise case.error(f"collision.{forms[1]}", "give at most one of mu_frac, mu, mu_max")
    for key in ("samples", "seed"):
        if key in case.mc and (isinstance(case.mc[key], bool) or not isinstance(case.mc[key], int) or case.mc[key] < (1 if key == "samples" else 0)):
            raise case.error(f"mc.{key}", "must be a whole number" + (" >= 1" if key == "samples" else " >= 0"))


def loads(text: str, source: str = "<case>") -> Case:
    """Parse and validate case-file text."""
    ctx = (source, text)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise CaseError(source, "TOML", f"is malformed: {exc}", int(m.group(1)) if m else None) from None
    for key in raw:
        if key not in TOP:
            raise CaseError(source, key, f"is not a known section (known: {', '.join(sorted(TOP))})", _line_of(text, key))
    vehicles = []
    for i in (1, 2):
        name = f"vehicle{i}"
        if name not in raw:
            raise CaseError(source, name, "section is required and missing")
        rv = dict(raw[name])
        crush = rv.pop("crush", None)
        stiff = rv.pop("stiffness", None)
        vehicles.append(Vehicle(
            _table(ctx, name, rv, VEHICLE),
            _table(ctx, f"{name}.crush", crush, CRUSH) if crush is not None else None,
            _table(ctx, f"{name}.stiffness", stiff, STIFFNESS) if stiff is not None else None,
        ))
    collision = _table(ctx, "collision", raw.get("collision", {}), COLLISION)
    mc = _table(ctx, "mc", raw.get("mc", {}), MC)
    case = Case(source, str(raw.get("title", "")), (vehicles[0], vehicles[1]), collision, mc, {}, text)
    _check(case)
    case.uncertainty = _uncertainty(case, raw.get("uncertainty", {}))
    return case


def load(path) -> Case:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise CaseError(str(p), "file", f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise CaseError(str(p), "file", f"is not UTF-8 text, as TOML requires (byte {exc.start})") from None
    return loads(text, str(p))


def _kind_of(case: Case, path: str) -> Optional[str]:
    parts = path.split(".")
    if parts[0] == "collision" and len(parts) == 2:
        return COLLISION.get(parts[1])
    if parts[0] in ("vehicle1", "vehicle2"):
        if len(parts) == 2:
            return VEHICLE.get(parts[1])
        if len(parts) == 3 and parts[1] == "stiffness":
            return STIFFNESS.get(parts[2])
    return None


def _distribution(case: Case, path: str, spec: Any, kind: str):
    from crashmc import mc

    if not isinstance(spec, dict) or "dist" not in spec:
        raise case.error(path, f"must be a table with dist = one of {', '.join(DISTS)}")
    d = spec["dist"]
    if d not in DISTS:
        raise case.error(path, f"dist must be one of {', '.join(DISTS)}, got {d!r}")
    params = {}
    for key in DISTS[d]:
        if key not in spec:
            raise case.error(path, f"a {d} distribution needs {', '.join(DISTS[d])}; {key} is missing")
        k = "dimensionless" if key == "sigma" else kind
        try:
            params[key] = [units.parse(x, k) for x in spec[key]] if key == "data" else units.parse(spec[key], k)
        except ValueError as exc:
            raise case.error(f"{path}.{key}", str(exc)) from None
    extra = set(spec) - set(DISTS[d]) - {"dist"}
    if extra:
        raise case.error(path, f"unknown parameters {', '.join(sorted(extra))} for a {d} distribution")
    try:
        if d == "normal":
            return mc.Normal(params["mean"], params["sd"])
        if d == "truncnormal":
            return mc.TruncatedNormal(params["mean"], params["sd"], params["lo"], params["hi"])
        if d == "uniform":
            return mc.Uniform(params["lo"], params["hi"])
        if d == "triangular":
            return mc.Triangular(params["lo"], params["mode"], params["hi"])
        if d == "lognormal":
            return mc.LogNormal(math.log(params["median"]), params["sigma"])
        return mc.Empirical(params["data"])
    except (InputError, ValueError) as exc:
        raise case.error(path, str(exc)) from None


def _uncertainty(case: Case, raw: dict) -> dict:
    out = {}
    for path, spec in raw.items():
        parts = path.split(".")
        if len(parts) == 3 and parts[1] == "crush" and parts[2] in ("depths", "positions"):
            v = case.vehicles[int(parts[0][-1]) - 1] if parts[0] in ("vehicle1", "vehicle2") else None
            if v is None or v.crush is None:
                raise case.error(path, "has no crush profile to vary")
            unknown = set(spec) - {"sd", "offset_sd"} if isinstance(spec, dict) else {"?"}
            if unknown:
                raise case.error(path, "takes sd and offset_sd (lengths)")
            try:
                out[path] = {k: units.parse(spec.get(k, 0.0), "length") for k in ("sd", "offset_sd")}
            except ValueError as exc:
                raise case.error(path, str(exc)) from None
            continue
        if len(parts) == 2 and parts[1] == "stiffness" and parts[0] in ("vehicle1", "vehicle2"):
            if not isinstance(spec, dict):
                raise case.error(path, "must be a table of the stiffness pair's distributions and rho")
            pair = [k for k in spec if k != "rho"]
            if sorted(pair) not in (["A", "B"], ["b0", "b1"], ["d0", "d1"]):
                raise case.error(path, "vary A and B, or b0 and b1, or d0 and d1 (plus an optional rho)")
            first, second = sorted(pair, key=lambda k: ("A", "b0", "d0", "B", "b1", "d1").index(k))
            out[path] = (first, second, _distribution(case, f"{path}.{first}", spec[first], STIFFNESS[first]),
                         _distribution(case, f"{path}.{second}", spec[second], STIFFNESS[second]), float(spec.get("rho", 0.0)))
            continue
        kind = _kind_of(case, path)
        if kind is None:
            raise case.error(path, "is not a field that can be uncertain")
        out[path] = _distribution(case, path, spec, kind)
    return out
