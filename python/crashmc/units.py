"""Units at the boundary (docs/model.md §1): exact factors to SI and PDOF angle conventions.

Multiply a US-customary value by its factor to get SI, divide to get it back::

    m1 = 4000 * units.LB          # weight in lb taken as mass (kg)
    v1 = 20 * units.MPH           # m/s
    print(result.energy_loss / units.LBF_FT)

The core works only in SI; every conversion goes through this module.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from crashmc import _core

__all__ = [
    "LB",
    "FT",
    "IN",
    "MPH",
    "KPH",
    "LBF",
    "LBF_FT",
    "LBF_PER_IN",
    "LBF_PER_IN2",
    "G",
    "DEG",
    "theta_e_to_pdof_x",
    "pdof_x_to_theta_e",
    "theta_e_to_pdof_cw_deg",
    "pdof_cw_deg_to_theta_e",
    "theta_e_to_clock",
    "clock_to_theta_e",
]

#: pound (mass), kg; weights in lb are read as masses
LB = 0.45359237
#: foot, m
FT = 0.3048
#: inch, m
IN = 0.0254
#: mile per hour, m/s
MPH = 0.44704
#: kilometre per hour, m/s
KPH = 1000.0 / 3600.0
#: pound-force, N
LBF = 4.4482216152605
#: foot pound-force, J
LBF_FT = LBF * FT
#: stiffness A in lbf/in, N/m
LBF_PER_IN = LBF / IN
#: stiffness B in lbf/in², N/m²
LBF_PER_IN2 = LBF / IN**2
#: standard gravity, m/s² (the core's)
G: float = _core.G
#: degree, rad
DEG = math.pi / 180.0


def _wrap(angle):
    """Wrap radians to (-π, π]."""
    a = np.asarray(angle, dtype=float)
    w = -np.remainder(-a + math.pi, 2.0 * math.pi) + math.pi
    return w if w.ndim else float(w)


def theta_e_to_pdof_x(theta_e):
    """Momentum-method PDOF_x = theta_e - 90° (rad, §4)."""
    return _wrap(np.asarray(theta_e, dtype=float) - 0.5 * math.pi)


def pdof_x_to_theta_e(pdof_x):
    """theta_e = PDOF_x + 90° (rad, §4)."""
    return _wrap(np.asarray(pdof_x, dtype=float) + 0.5 * math.pi)


def theta_e_to_pdof_cw_deg(theta_e):
    """PDOF in the field-form convention: degrees clockwise from the vehicle's heading, [0, 360).

    theta_e is CCW positive (§1), so a force from the right side (theta_e = -90°) is 90° here.
    """
    d = np.remainder(-np.degrees(np.asarray(theta_e, dtype=float)), 360.0)
    d = np.where(d >= 360.0, 0.0, d)
    return d if d.ndim else float(d)


def pdof_cw_deg_to_theta_e(pdof_deg):
    """theta_e (rad, CCW, (-π, π]) from a clockwise field-form PDOF in degrees."""
    return _wrap(-np.radians(np.asarray(pdof_deg, dtype=float)))


def theta_e_to_clock(theta_e):
    """PDOF as a clock direction in hours, (0, 12]: 12 = from the front, 3 = from the right."""
    h = theta_e_to_pdof_cw_deg(theta_e) / 30.0
    h = np.where(np.asarray(h) == 0.0, 12.0, h)
    return h if h.ndim else float(h)


def clock_to_theta_e(hours):
    """theta_e (rad) from a clock direction in hours (12 = front, 3 = right)."""
    return pdof_cw_deg_to_theta_e(np.asarray(hours, dtype=float) * 30.0)


# ---- quantities with units (case files) -------------------------------------------------------

#: SI unit of each physical kind used in case files and printed tables, and its US unit.
KINDS = {
    "mass": ("kg", "lb", LB),
    "length": ("m", "in", IN),
    "crush": ("m", "in", IN),
    "speed": ("m/s", "mph", MPH),
    "angle": ("rad", "deg", DEG),
    "yaw_rate": ("rad/s", "deg/s", DEG),
    "energy": ("J", "lbf*ft", LBF_FT),
    "stiffness_a": ("N/m", "lbf/in", LBF_PER_IN),
    "stiffness_b": ("N/m^2", "lbf/in^2", LBF_PER_IN2),
    "stiffness_g": ("N", "lbf", LBF),
    "impulse": ("N*s", "lbf*s", LBF),
    "energy_line_d0": ("N**0.5", "lbf**0.5", math.sqrt(LBF)),
    "energy_line_d1": ("N**0.5/m", "lbf**0.5/in", math.sqrt(LBF) / IN),
    "barrier_slope": ("1/s", "1/s", 1.0),
    "dimensionless": ("", "", 1.0),
}

#: The metric display system (km/h, deg, kJ, kg, m, cm for crush): unit and factor to SI.
METRIC = {
    "mass": ("kg", 1.0),
    "length": ("m", 1.0),
    "crush": ("cm", 0.01),
    "speed": ("km/h", KPH),
    "angle": ("deg", DEG),
    "yaw_rate": ("deg/s", DEG),
    "energy": ("kJ", 1000.0),
    "stiffness_a": ("kN/m", 1000.0),
    "stiffness_b": ("kN/m^2", 1000.0),
    "stiffness_g": ("kN", 1000.0),
    "impulse": ("N*s", 1.0),
    "energy_line_d0": ("N**0.5", 1.0),
    "energy_line_d1": ("N**0.5/m", 1.0),
    "barrier_slope": ("1/s", 1.0),
    "dimensionless": ("", 1.0),
}

#: The display systems of printed tables and figures.
SYSTEMS = ("us", "si", "metric")


def display_unit(kind: str, system: str) -> tuple[float, str]:
    """(SI value of one display unit, its label) of ``kind`` in ``system`` (us, si, metric)."""
    if system not in SYSTEMS:
        raise ValueError(f"units must be one of {', '.join(SYSTEMS)}, got {system!r}")
    if system == "metric":
        label, factor = METRIC[kind]
        return factor, label
    si, us, factor = KINDS[kind]
    return (1.0, si) if system == "si" else (factor, us)


_UREG: Any = None  # a pint.UnitRegistry, made on first use


def _registry():
    global _UREG
    if _UREG is None:
        import pint  # optional: only case files with unit strings need it

        _UREG = pint.UnitRegistry()
    return _UREG


def parse(value, kind: str) -> float:
    """A case-file value in SI: a bare number is SI already; a string such as "4000 lb",
    "35 mph", "7.07 deg" or "173278 lbf*ft" is parsed with pint and converted to the SI unit
    of ``kind`` (a key of :data:`KINDS`). Raises ValueError naming the rule broken."""
    if isinstance(value, bool):
        raise ValueError("must be a number or a quantity string, not a boolean")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"must be a number or a quantity string, got {type(value).__name__}")
    si = KINDS[kind][0]
    ureg = _registry()
    try:
        q = ureg.Quantity(value)
    except Exception as exc:  # pint raises several types for unparsable text
        raise ValueError(f"cannot read {value!r} as a quantity ({exc})") from None
    # pint takes the radian as dimensionless, so "-120" or "22 %" would convert to radians and
    # "5 deg" to a pure number: only an explicit angle unit makes an angle, and only an angle.
    angular = dict(q.to_root_units().units._units).get("radian", 0) == 1
    if angular != (kind in ANGULAR):
        if angular:
            raise ValueError(f"{value!r} is an angle, not {_a(kind)}")
        raise ValueError(f"{value!r} has no angle unit: an angle needs deg or rad (e.g. {_example(value, kind)})")
    try:
        if kind == "dimensionless":
            return float(q.to("dimensionless").magnitude)
        return float(q.to(si).magnitude)
    except Exception:
        raise ValueError(f"{value!r} is not {_a(kind)} (expected units convertible to {si or 'a pure number'})") from None


#: Kinds measured in angles: their values need an explicit angle unit (deg, rad).
ANGULAR = ("angle", "yaw_rate")


def _a(kind: str) -> str:
    """A kind in words with its article: "a mass", "an energy", "a pure number"."""
    name = "pure number" if kind == "dimensionless" else kind.replace("_", " ")
    return ("an " if name[0] in "aeiou" else "a ") + name


def _example(value: str, kind: str) -> str:
    number = value.split()[0] if value.split() else value
    return f'"{number} deg/s"' if kind == "yaw_rate" else f'"{number} deg"'


def like(si: float, kind: str, written: Any = None) -> str:
    """``si`` (a value of ``kind`` in SI) as text in the unit of ``written``, a value as the user
    wrote it ("1480 g": 150 kg is "1.5e+05 g"); in SI when ``written`` has no unit."""
    if not math.isfinite(si) or kind == "dimensionless":
        return f"{si:.4g}"
    unit = KINDS[kind][0]
    if isinstance(written, str):
        try:
            ureg = _registry()
            q = ureg.Quantity(written)
            if not q.unitless:
                # the unit as the user spelled it ("lbf/in^2"), else pint's short form
                m = re.fullmatch(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*(\S.*?)\s*", written)
                label = m.group(1) if m and ureg.Quantity(1, m.group(1)).units == q.units else f"{q.units:~C}"
                return f"{ureg.Quantity(si, unit).to(q.units).magnitude:.4g} {label}"
        except Exception:  # noqa: BLE001 - an unreadable unit falls back to SI
            pass
    return f"{si:.4g} {unit}"


def to_display(value, kind: str, system: str):
    """SI value(s) of ``kind`` in the display system "us", "si" or "metric": (value, unit label)."""
    factor, label = display_unit(kind, system)
    if factor == 1.0:
        return value, label
    return (np.asarray(value) / factor if np.ndim(value) else value / factor), label
