"""One definition of every input field: dimension, valid range, plausible range, default.

The case loader, its ``[uncertainty]`` and ``[evidence]`` tables, the Python API (quantities
with units, plausibility of scalar arguments) and the Monte Carlo input checks all read this
table, and docs/case_files.md's field reference is generated from it (docs/tools).

* **valid**: outside it the input makes no physical sense (a negative mass, e > 1): an error.
* **plausible**: the range real road vehicles and crashes take (the envelope below, with its
  sources in docs/case_files.md): outside it the result is still computed, with a
  :class:`crashmc.PlausibilityWarning` naming the field.

Angles are a dimension of their own: only a value with an explicit angle unit (``deg``,
``rad``) is an angle, so a dimensionless number is never read as radians.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace
from typing import Optional

from crashmc import units

__all__ = [
    "Field",
    "Range",
    "FIELDS",
    "field",
    "api_field",
    "case_path",
    "observable_kind",
    "suggest",
    "PLAUSIBLE_SPEED",
]

INF = math.inf


@dataclass(frozen=True)
class Range:
    """An interval; ``lo_open``/``hi_open`` exclude the end."""

    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def rule(self, kind: str, written: object = None) -> str:
        """The rule in words, its ends in the unit of ``written`` (the value as the user wrote
        it; SI without one): "must be > 0 lb", "must be in [0, 1)"."""

        def num(x: float) -> str:
            return units.like(x, kind, written)

        if self.lo == -INF and self.hi == INF:
            return "must be finite"
        if self.hi == INF:
            return f"must be finite and {'>' if self.lo_open else '>='} {num(self.lo)}"
        if self.lo == -INF:
            return f"must be finite and {'<' if self.hi_open else '<='} {num(self.hi)}"
        lo, hi = num(self.lo), num(self.hi)
        if lo.split(" ", 1)[1:] == hi.split(" ", 1)[1:] and " " in lo:
            lo = lo.split(" ", 1)[0]
        return f"must be in {'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"


FINITE = Range()
POSITIVE = Range(0.0, INF, lo_open=True)
NONNEGATIVE = Range(0.0)


@dataclass(frozen=True)
class Field:
    """One input: ``path`` as written in a case file (``vehicle{i}`` for either vehicle),
    ``api`` the argument name of the Python API (``{i}`` for the vehicle's number), ``kind``
    a unit kind of :data:`crashmc.units.KINDS`, its valid and plausible ranges, and the
    documented default (None: required wherever the model uses it), and the models that
    require it."""

    path: str
    api: Optional[str]
    kind: Optional[str]
    doc: str
    valid: Range = FINITE
    plausible: Optional[Range] = None
    default: Optional[str] = None
    source: str = ""
    #: the models (momentum, energy, crash3) whose solver requires it: left out, it is refused
    required: tuple[str, ...] = ()


#: Speeds beyond any road crash (250 km/h): the plausible bound on every speed.
PLAUSIBLE_SPEED = 250.0 * units.KPH

_SPEED = Range(-PLAUSIBLE_SPEED, PLAUSIBLE_SPEED)
_TURN = Range(-2 * math.pi, 2 * math.pi)
_VEHICLE_SRC = "a motorcycle with rider to a loaded 40 t truck (EU 96/53/EC; US 80,000 lb)"

FIELDS: tuple[Field, ...] = (
    Field(
        "vehicle{i}.mass",
        "m{i}",
        "mass",
        "mass (weight in lb is read as mass)",
        POSITIVE,
        Range(150.0, 45000.0),
        None,
        _VEHICLE_SRC,
    ),
    Field(
        "vehicle{i}.k",
        "k{i}",
        "length",
        "yaw radius of gyration",
        POSITIVE,
        Range(0.3, 8.0),
        None,
        "k is 0.25-0.40 of the wheelbase-plus-overhangs length a + b (checked against a + b when given)",
    ),
    Field(
        "vehicle{i}.width",
        "width{i}",
        "length",
        "width W_L (crush profiles)",
        POSITIVE,
        Range(0.5, 2.6),
        None,
        "legal width limit 2.55 m (EU) / 102 in (US)",
    ),
    Field(
        "vehicle{i}.a", "a{i}", "length", "CG to front", POSITIVE, Range(0.2, 15.0), None, "a + b is the overall length: 2-25 m"
    ),
    Field(
        "vehicle{i}.b", "b{i}", "length", "CG to rear", POSITIVE, Range(0.2, 15.0), None, "a + b is the overall length: 2-25 m"
    ),
    Field(
        "vehicle{i}.x",
        "x{i}",
        "length",
        "contact point x, body frame (+x right, §1)",
        FINITE,
        None,
        "the crush centroid",
        "within the outline ±width/2, 0.3 m margin",
    ),
    Field(
        "vehicle{i}.y",
        "y{i}",
        "length",
        "contact point y, body frame (+y forward, §1)",
        FINITE,
        None,
        "the crush centroid",
        "within the outline (-b, a), 0.3 m margin",
    ),
    Field("vehicle{i}.v", "v{i}", "speed", "pre-impact speed, signed along the heading", FINITE, _SPEED, None, "250 km/h"),
    Field(
        "vehicle{i}.omega",
        "omega{i}",
        "yaw_rate",
        "pre-impact yaw rate",
        FINITE,
        Range(-math.pi, math.pi),
        "0 (not yawing before the impact)",
        "180 deg/s",
    ),
    Field("vehicle{i}.crush.face", None, None, "damaged face: front, right, rear or left (§6)"),
    Field(
        "vehicle{i}.crush.depths",
        "depths{i}",
        "crush",
        "crush depths C_j",
        NONNEGATIVE,
        None,
        None,
        "at most half the vehicle's size across the face (a + b for front and rear, the width for the sides)",
    ),
    Field(
        "vehicle{i}.crush.positions",
        "positions{i}",
        "length",
        "positions w_j along the face, strictly increasing, from the corner (§6)",
        FINITE,
        None,
        None,
        "within the face (the width for front and rear, a + b for the sides), 5 % margin",
    ),
    Field(
        "vehicle{i}.stiffness.A",
        "A{i}",
        "stiffness_a",
        "stiffness A",
        NONNEGATIVE,
        Range(10 * units.LBF_PER_IN, 3000 * units.LBF_PER_IN),
        None,
        "published CRASH3 coefficients lie in about 50-1000 lbf/in",
    ),
    Field(
        "vehicle{i}.stiffness.B",
        "B{i}",
        "stiffness_b",
        "stiffness B",
        POSITIVE,
        Range(3 * units.LBF_PER_IN2, 3000 * units.LBF_PER_IN2),
        None,
        "published CRASH3 coefficients lie in about 10-500 lbf/in^2",
    ),
    Field(
        "vehicle{i}.stiffness.b0",
        None,
        "speed",
        "barrier line: no-damage speed",
        NONNEGATIVE,
        Range(0.0, 15 * units.MPH),
        None,
        "0-15 mph (typically 3-8)",
    ),
    Field(
        "vehicle{i}.stiffness.b1",
        None,
        "barrier_slope",
        "barrier line: slope",
        POSITIVE,
        Range(5.0, 100.0),
        None,
        "5-100 1/s (typically 15-40)",
    ),
    Field(
        "vehicle{i}.stiffness.test_mass",
        None,
        "mass",
        "barrier test vehicle's mass",
        POSITIVE,
        Range(150.0, 45000.0),
        None,
        _VEHICLE_SRC,
    ),
    Field(
        "vehicle{i}.stiffness.test_width",
        None,
        "length",
        "barrier test crush width",
        POSITIVE,
        Range(0.5, 2.6),
        None,
        "the vehicle width limit",
    ),
    Field("vehicle{i}.stiffness.d0", None, "energy_line_d0", "energy line: intercept", NONNEGATIVE),
    Field("vehicle{i}.stiffness.d1", None, "energy_line_d1", "energy line: slope", POSITIVE),
    Field(
        "collision.theta",
        "theta",
        "angle",
        "vehicle 2's heading, CCW from vehicle 1's",
        FINITE,
        _TURN,
        None,
        "one turn either way: a larger angle is a slip",
    ),
    Field(
        "collision.theta_n",
        "theta_n",
        "angle",
        "momentum method: the n-t axes",
        FINITE,
        _TURN,
        None,
        "one turn either way: a larger angle is a slip",
    ),
    Field(
        "collision.theta_e",
        "theta_e",
        "angle",
        "energy method: direction the force on vehicle 1 comes from",
        FINITE,
        _TURN,
        None,
        "one turn either way: a larger angle is a slip",
    ),
    Field(
        "collision.e",
        "e",
        "dimensionless",
        "restitution (the energy method needs e < 1: at e = 1 no energy is dissipated)",
        Range(0.0, 1.0),
        Range(0.0, 0.5),
        None,
        "vehicle-to-vehicle restitution rarely exceeds 0.3 beyond low speeds",
    ),
    Field(
        "collision.mu_frac",
        "mu_frac",
        "dimensionless",
        "impulse ratio as a fraction of the critical ratio",
        Range(0.0, 1.0),
        None,
        "1 (no sliding at the contact)",
    ),
    Field(
        "collision.mu",
        "mu",
        "dimensionless",
        "impulse ratio, absolute and signed",
        FINITE,
        Range(-1.5, 1.5),
        None,
        "abs(mu) <= 1.5",
    ),
    Field(
        "collision.mu_max",
        "mu_max",
        "dimensionless",
        "friction limit of the impulse ratio",
        NONNEGATIVE,
        Range(0.0, 1.5),
        None,
        "<= 1.5",
    ),
    Field(
        "collision.energy",
        "energy",
        "energy",
        "energy dissipated in the crush",
        NONNEGATIVE,
        None,
        None,
        "at most the kinetic energy of the reduced mass at a 500 km/h closing speed",
    ),
    Field("collision.separation_vx", "separation_vx", "speed", "sideswipe: separation velocity x", FINITE, _SPEED),
    Field("collision.separation_vy", "separation_vy", "speed", "sideswipe: separation velocity y", FINITE, _SPEED),
    Field(
        "evidence.runout{i}.distance",
        "distance",
        "length",
        "run-out distance to rest",
        NONNEGATIVE,
        Range(0.0, 200.0),
        None,
        "200 m",
    ),
    Field(
        "evidence.runout{i}.drag",
        "drag",
        "dimensionless",
        "drag factor f",
        POSITIVE,
        Range(0.05, 1.2),
        None,
        "ice about 0.1, dry asphalt 0.7-0.9",
    ),
    Field(
        "evidence.runout{i}.direction",
        "direction",
        "angle",
        "run-out direction in vehicle 1's pre-impact frame (one turn either way)",
        _TURN,
    ),
    Field(
        "evidence.runout{i}.direction_sd",
        "direction_sd",
        "angle",
        "its standard deviation",
        POSITIVE,
        Range(0.0, 0.5 * math.pi),
        None,
        "90 deg",
    ),
    Field(
        "evidence.runout{i}.speed_sd",
        "speed_sd",
        "speed",
        "model error of the run-out speed",
        POSITIVE,
        Range(0.0, 20 * units.KPH),
        None,
        "20 km/h",
    ),
)

_ALL = ("momentum", "energy", "crash3")
_REQUIRED = {
    "vehicle{i}.mass": _ALL,
    "vehicle{i}.k": _ALL,
    "vehicle{i}.x": ("momentum", "energy"),
    "vehicle{i}.y": ("momentum", "energy"),
    "vehicle{i}.v": ("momentum",),
    "vehicle{i}.width": ("crash3",),
    "vehicle{i}.a": ("crash3",),
    "vehicle{i}.b": ("crash3",),
    "vehicle{i}.crush.face": ("crash3",),
    "vehicle{i}.crush.depths": ("crash3",),
    "vehicle{i}.crush.positions": ("crash3",),
    "vehicle{i}.stiffness.A": ("crash3",),
    "vehicle{i}.stiffness.B": ("crash3",),
    "collision.theta": ("momentum", "energy"),  # crash3: theta or vehicle 2's own force direction
    "collision.theta_n": ("momentum",),
    "collision.theta_e": ("energy", "crash3"),
    "collision.e": _ALL,  # the energy method's sideswipe holds the rebound in its separation velocity
    "collision.energy": ("energy",),
}
FIELDS = tuple(replace(f, required=_REQUIRED.get(f.path, ())) for f in FIELDS)

_BY_PATH = {f.path: f for f in FIELDS}
_BY_API = {f.api: f for f in FIELDS if f.api is not None and "{i}" in f.api}
_BY_API.update({f.api: f for f in FIELDS if f.api is not None and "{i}" not in f.api and f.path.startswith("collision.")})


def _template(name: str) -> tuple[str, str]:
    """(template, vehicle digit) of a path or argument: vehicle2.mass -> (vehicle{i}.mass, 2)."""
    for pre in ("vehicle", "evidence.runout"):
        if name.startswith(pre) and len(name) > len(pre) and name[len(pre)] in "12":
            return pre + "{i}" + name[len(pre) + 1 :], name[len(pre)]
    if name[-1:] in "12" and name[:-1] + "{i}" in _BY_API:
        return name[:-1] + "{i}", name[-1]
    return name, ""


def field(path: str) -> Optional[Field]:
    """The field of a case-file path (``vehicle2.crush.depths``), or None."""
    return _BY_PATH.get(_template(path)[0])


def api_field(arg: str) -> Optional[Field]:
    """The field of a Python API argument (``m2``, ``theta_e``), or None."""
    t, _ = _template(arg)
    return _BY_API.get(t) or _BY_API.get(arg)


def observable_kind(name: str) -> str:
    """The unit kind of an observable name (an ``[evidence]`` observation, an
    :mod:`crashmc.infer` evidence item): an input's from its field, an output's by the quantity
    it is (docs/model.md §3-§4); ``dimensionless`` for the rest."""
    f = api_field({"known_v1": "v1", "known_v2": "v2"}.get(name, name))
    if f is not None and f.kind is not None:
        return f.kind
    if name.startswith(("omega",)):
        return "yaw_rate"
    if name.startswith(("energy",)):
        return "energy"
    if name.startswith("impulse"):
        return "impulse"
    if name in ("pdof_x", "alpha1", "alpha2"):
        return "angle"
    if name.startswith(("v1", "v2", "delta_v", "closing_", "separation_", "bes", "speed_consistency")):
        return "speed"
    if name in ("h1", "h2"):
        return "length"
    if name == "m_eff":
        return "mass"
    return "dimensionless"


def case_path(arg: str) -> str:
    """The case-file path of an API argument (``B1`` -> ``vehicle1.stiffness.B``); the argument
    itself when it has none."""
    f = api_field(arg)
    if f is None:
        return arg
    return f.path.replace("{i}", _template(arg)[1])


def suggest(name: str, known) -> str:
    """ ", did you mean x?" for the closest known names, or ""."""
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(close)}?" if close else ""
