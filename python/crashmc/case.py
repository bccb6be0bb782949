"""Case files: a collision written down once, in TOML, with units.

Every dimensional value is a quantity string with its unit, parsed with pint ("4000 lb",
"4.484 ft", "35 mph", "7.07 deg", "173278 lbf*ft"); a bare number is refused (is 20 an angle in
degrees or radians?). Dimensionless fields (e, mu_frac, mu, mu_max, rho) are bare numbers. A
wrong or missing field, a unit of the wrong dimension or a value out of range raises
:class:`CaseError`, which names the file, the line of the offending value, the field and the
rule, before anything runs. The layout::

    title = "..."
    [vehicle1]                 # and [vehicle2]
    mass = "4000 lb"           # required
    k = "4.484 ft"             # yaw radius of gyration, required
    width = "80 in"            # W_L, a, b: needed with a crush profile
    a = "80 in"
    b = "60 in"
    x = "24 in"                # contact point in the body frame (else the crush centroid)
    y = "60 in"
    v = "20 mph"               # pre-impact speed: both for the momentum method; one for the
                               # energy method (known speed, e.g. from an event data recorder)
    # [vehicle2] barrier = true: a rigid barrier (infinite mass, at rest, no crush; §2)
    omega = "0 deg/s"          # pre-impact yaw rate
    [vehicle1.crush]
    face = "front"             # front, right, rear, left (docs/model.md §6)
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
    separation_vx = "3 mph"    # energy method, sideswipe: the separation velocity (e = 0)
    separation_vy = "-1 mph"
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
import sys
from pathlib import Path
from typing import Any, Optional

from crashmc.case_base import (
    CENTER,
    DISTS,
    EXAMPLE_UNIT,
    Case,
    CaseError,
    Vehicle,
    _distribution,
    _line_of,
    case_value,
    parse_quantity,
    valid_rule,
)
from crashmc.case_checks import case_warnings
from crashmc.case_evidence import evidence
from crashmc.crush import FACES
from crashmc.fields import FIELDS, suggest
from crashmc.plausibility import warn_all

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - 3.10
    import tomli as tomllib


def _schema(prefix: str) -> dict[str, Optional[str]]:
    """{key: unit kind} of the case-file table ``prefix`` (crashmc.fields)."""
    return {f.path[len(prefix) + 1 :]: f.kind for f in FIELDS if f.path.rsplit(".", 1)[0] == prefix}


VEHICLE = _schema("vehicle{i}")
CRUSH = _schema("vehicle{i}.crush")
STIFFNESS = _schema("vehicle{i}.stiffness")
COLLISION = _schema("collision")
#: the three ways to give a vehicle's stiffness (§7)
STIFFNESS_FORMS = ({"A", "B"}, {"b0", "b1", "test_mass", "test_width"}, {"d0", "d1"})
MC = {"samples": int, "seed": int}
TOP = {"title", "vehicle1", "vehicle2", "collision", "mc", "uncertainty", "evidence"}

__all__ = [
    "CENTER",
    "DISTS",
    "EXAMPLE_UNIT",
    "Case",
    "CaseError",
    "Vehicle",
    "case_value",
    "case_warnings",
    "load",
    "loads",
    "parse_quantity",
    "valid_rule",
]


def _parse_value(ctx, path: str, value, kind: Optional[str]):
    source, text, written = ctx
    try:
        if kind is None:
            return value
        profile = path.rsplit(".", 1)[-1] in ("depths", "positions")
        if profile != isinstance(value, list):
            raise ValueError(
                f'must be a list of at least 2 points, each with its unit (e.g. ["0.1 m", "0.3 m"]), got {value!r}'
                if profile
                else f"must be a single value, not a list, got {value!r}"
            )
        items = value if isinstance(value, list) else [value]
        parsed = [parse_quantity(v, kind, path + ("[]" if profile else "")) for v in items]
        for si, v in zip(parsed, items):
            rule = valid_rule(path, si, v)
            if rule:
                raise ValueError(rule)
        written[path] = value
        return parsed if isinstance(value, list) else parsed[0]
    except ValueError as exc:
        raise CaseError(source, path, str(exc), _line_of(text, path)) from None


def _table(ctx, path: str, raw: Any, schema: dict) -> dict:
    source, text, _ = ctx
    if not isinstance(raw, dict):
        raise CaseError(source, path, "must be a table", _line_of(text, path))
    out = {}
    for key, value in raw.items():
        sub = f"{path}.{key}"
        if key not in schema:
            rule = f"is not a known field{suggest(key, schema)} (known: {', '.join(schema)})"
            raise CaseError(source, sub, rule, _line_of(text, sub))
        out[key] = _parse_value(ctx, sub, value, schema[key]) if not isinstance(schema[key], type) else raw[key]
    return out


def _check(case: Case) -> None:
    for i, v in enumerate(case.vehicles, 1):
        if v.barrier:
            continue
        for key in ("mass", "k"):
            if key not in v.values:
                raise case.error(f"vehicle{i}.{key}", "is required and missing")
        if v.crush is not None:
            c = v.crush
            for key in ("face", "depths", "positions"):
                if key not in c:
                    raise case.error(f"vehicle{i}.crush.{key}", "is required in a crush table")
            if c["face"] not in FACES:
                raise case.error(f"vehicle{i}.crush.face", f"must be one of {', '.join(FACES)}, got {c['face']!r}")
            if len(c["depths"]) != len(c["positions"]) or len(c["depths"]) < 2:
                raise case.error(
                    f"vehicle{i}.crush.depths",
                    f"needs as many points as positions, at least 2: got {len(c['depths'])} depths and "
                    f"{len(c['positions'])} positions",
                )
            for key in ("width", "a", "b"):
                if key not in v.values:
                    raise case.error(f"vehicle{i}.{key}", "is required with a crush profile")
            pos = c["positions"]
            for j in range(1, len(pos)):
                if not pos[j] > pos[j - 1]:
                    shown = case.written.get(f"vehicle{i}.crush.positions", pos)
                    raise case.error(
                        f"vehicle{i}.crush.positions",
                        f"must increase strictly along the face, got {shown[j - 1]!r} then {shown[j]!r} (points {j} and {j + 1})",
                    )
        if v.stiffness is not None:
            given = set(v.stiffness)
            matching = [f for f in STIFFNESS_FORMS if f & given]
            if len(matching) != 1 or matching[0] != given:
                shown = ", ".join(sorted(given))
                raise case.error(
                    f"vehicle{i}.stiffness",
                    f"give one form: A and B, or b0, b1, test_mass and test_width, or d0 and d1 (got {shown})",
                )
    crushed = [v.crush is not None for v in case.vehicles]
    if crushed[0] != crushed[1] and not case.vehicles[1].barrier:
        i = crushed.index(False) + 1
        raise case.error(
            f"vehicle{i}",
            f"has no [vehicle{i}.crush] profile while vehicle{3 - i} has one: the energy method "
            "from crush needs both profiles (or drop both and give collision.energy)",
        )
    e = case.collision.get("e", 0.0)
    if e == 1.0 and "theta_e" in case.collision:
        raise case.error(
            "collision.e", "must be below 1 for the energy method (theta_e is given): at e = 1 no energy is dissipated"
        )
    separation = [k for k in ("separation_vx", "separation_vy") if k in case.collision]
    if len(separation) == 1:
        other = ({"separation_vx", "separation_vy"} - set(separation)).pop()
        raise case.error(
            f"collision.{separation[0]}",
            f"a sideswipe needs both components of the separation velocity; collision.{other} is missing",
        )
    if separation and e != 0.0:
        raise case.error(
            "collision.e", "must be 0 with a separation velocity (a sideswipe: the separation velocity holds the rebound)"
        )
    if separation and any(v.crush is not None for v in case.vehicles):
        raise case.error(
            "collision.separation_vx",
            "a sideswipe is solved from the dissipated energy (collision.energy); "
            "crash3 from crush profiles is a pinned contact with restitution e",
        )
    forms = [f for f in ("mu_frac", "mu", "mu_max") if f in case.collision]
    if len(forms) > 1:
        raise case.error(f"collision.{forms[1]}", "give at most one of mu_frac, mu, mu_max")
    for key in ("samples", "seed"):
        count: Any = case.mc.get(key)
        if isinstance(count, float) and count.is_integer():
            case.mc[key] = count = int(count)  # 1e6
        if key in case.mc and (isinstance(count, bool) or not isinstance(count, int) or count < (1 if key == "samples" else 0)):
            raise case.error(f"mc.{key}", "must be a whole number" + (" >= 1" if key == "samples" else " >= 0"))


def loads(text: str, source: str = "<case>") -> Case:
    """Parse and validate case-file text."""
    written: dict[str, Any] = {}
    ctx = (source, text, written)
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
            raise CaseError(source, name, "section is required and missing", _line_of(text, name))
        rv = dict(raw[name])
        crush = rv.pop("crush", None)
        stiff = rv.pop("stiffness", None)
        wall = rv.pop("barrier", False)
        if wall is not False:
            if i != 2 or wall is not True:
                raise CaseError(
                    source,
                    f"{name}.barrier",
                    f"may only be true (TOML's true, unquoted), and only on vehicle2: barrier = true makes vehicle2 a "
                    f"rigid barrier (vehicle1 is the vehicle); got {wall!r} on {name}",
                    _line_of(text, f"{name}.barrier"),
                )
            if rv or crush is not None or stiff is not None:
                extra = sorted(rv) + (["crush"] if crush is not None else []) + (["stiffness"] if stiff is not None else [])
                raise CaseError(
                    source,
                    f"{name}.{extra[0]}",
                    "a rigid barrier has no other fields (infinite mass, at rest, no crush)",
                    _line_of(text, f"{name}.{extra[0]}"),
                )
        vehicles.append(
            Vehicle(
                _table(ctx, name, rv, VEHICLE),
                _table(ctx, f"{name}.crush", crush, CRUSH) if crush is not None else None,
                _table(ctx, f"{name}.stiffness", stiff, STIFFNESS) if stiff is not None else None,
                barrier=wall is True,
            )
        )
        if wall is True:
            # infinite mass and yaw inertia: k and the contact point do not enter any result
            vehicles[-1].values.update(mass=math.inf, k=1.0, x=0.0, y=0.0, v=0.0)
    collision = _table(ctx, "collision", raw.get("collision", {}), COLLISION)
    mc = _table(ctx, "mc", raw.get("mc", {}), MC)
    case = Case(source, str(raw.get("title", "")), (vehicles[0], vehicles[1]), collision, mc, {}, text, written=written)
    _check(case)
    case.uncertainty = _uncertainty(case, raw.get("uncertainty", {}))
    case.evidence = evidence(case, raw.get("evidence", {}))
    case.warnings = case_warnings(case)
    warn_all(case.warnings)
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


def _uncertainty(case: Case, raw: dict) -> dict:
    out: dict[str, Any] = {}
    for path, spec in raw.items():
        parts = path.split(".")
        if len(parts) == 3 and parts[1] == "crush" and parts[2] in ("depths", "positions"):
            v = case.vehicles[int(parts[0][-1]) - 1] if parts[0] in ("vehicle1", "vehicle2") else None
            if v is None or v.crush is None:
                raise case.uncertainty_error(path, "has no crush profile to vary")
            unknown = set(spec) - {"sd", "offset_sd"} if isinstance(spec, dict) else {"?"}
            if unknown:
                raise case.uncertainty_error(path, "takes sd and offset_sd (lengths)")
            try:
                out[path] = {k: parse_quantity(spec[k], "length", k) if k in spec else 0.0 for k in ("sd", "offset_sd")}
            except ValueError as exc:
                raise case.uncertainty_error(path, str(exc)) from None
            for k, x in out[path].items():
                if not (math.isfinite(x) and x >= 0):
                    raise case.uncertainty_error(f"{path}.{k}", f"must be finite and >= 0, got {spec[k]!r}")
                if k in spec:
                    case.written[f"uncertainty.{path}.{k}"] = spec[k]
            if parts[2] == "positions":
                from crashmc.mc import Profile
                from crashmc.mc.plan import profile_order_rule

                rule = profile_order_rule(Profile(v.crush["positions"], out[path]["sd"], out[path]["offset_sd"]))
                if rule:
                    raise case.uncertainty_error(path, f"{rule} (sd = {spec.get('sd', '0')!r})")
            continue
        if len(parts) == 2 and parts[1] == "stiffness" and parts[0] in ("vehicle1", "vehicle2"):
            if not isinstance(spec, dict):
                raise case.uncertainty_error(path, "must be a table of the stiffness pair's distributions and rho")
            pair = [k for k in spec if k != "rho"]
            if sorted(pair) not in (["A", "B"], ["b0", "b1"], ["d0", "d1"]):
                raise case.uncertainty_error(path, "vary A and B, or b0 and b1, or d0 and d1 (plus an optional rho)")
            first, second = sorted(pair, key=lambda k: ("A", "b0", "d0", "B", "b1", "d1").index(k))
            rho = spec.get("rho", 0.0)
            if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not -1.0 <= rho <= 1.0:
                raise case.uncertainty_error(f"{path}.rho", f"must be a number in [-1, 1] (a correlation), got {rho!r}")
            out[path] = (
                first,
                second,
                _distribution(case, f"{path}.{first}", spec[first], STIFFNESS[first]),
                _distribution(case, f"{path}.{second}", spec[second], STIFFNESS[second]),
                float(rho),
            )
            continue
        kind = _kind_of(case, path)
        if kind is None:
            raise case.uncertainty_error(path, "is not a field that can be uncertain")
        out[path] = _distribution(case, path, spec, kind)
    return out
