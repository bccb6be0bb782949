"""The records of an NHTSA crash test (docs/model.md §12) as frozen dataclasses in SI units
(kg, m, m/s, rad), the errors and warnings of reading and using them, and :func:`sae_to_model`,
the one place where the files' SAE J211 axes (x forward, y right, z down) are turned into this
project's frame (§1). :mod:`crashmc.nhtsa.reader` parses the files into these records.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np

from crashmc import units
from crashmc.errors import InputError

__all__ = [
    "NhtsaFormatError",
    "ChannelUnavailableError",
    "NhtsaWarning",
    "FlaggedChannelWarning",
    "CrushProfileWarning",
    "CrashTestInfo",
    "DamageCode",
    "CrushProfile",
    "VehicleRecord",
    "BarrierRecord",
    "ChannelRecord",
    "ChannelData",
    "decode_damage_code",
    "sae_to_model",
    "NOT_RECORDED",
    "UNIT_FACTORS",
]

#: the header's "not recorded" marker (an empty field means the same)
NOT_RECORDED = 9999.0

#: channel units of the files and their factor to SI (value_SI = value * factor) and SI label
UNIT_FACTORS: dict[str, tuple[float, str]] = {
    "G'S": (units.G, "m/s^2"),
    "NWT": (1.0, "N"),
    "NWM": (1.0, "N*m"),
    "MM": (1e-3, "m"),
    "DEG": (units.DEG, "rad"),
    "DPS": (units.DEG, "rad/s"),
    "KPH": (units.KPH, "m/s"),
    "VOL": (1.0, "V"),
    "RP2": (1.0, "rad/s^2"),
}


class NhtsaFormatError(InputError):
    """A test file breaks a rule of the format: names the file, the record (or line), the field
    and the rule."""

    def __init__(self, file: str, where: str, field_name: str, rule: str, value: object = None):
        self.file, self.where, self.field = file, where, field_name
        arg = f"{file}: {where}: {field_name}" if where else f"{file}: {field_name}"
        super().__init__(arg, rule, value, show_value=value is not None)


class ChannelUnavailableError(InputError):
    """A channel asked for is flagged bad, listed without a file, or not in the header."""


class NhtsaWarning(UserWarning):
    """Base of the NHTSA reader's and processing's warnings."""


class FlaggedChannelWarning(NhtsaWarning):
    """A channel flagged bad (data status other than "AM") was used because the caller asked."""


class CrushProfileWarning(NhtsaWarning):
    """A crush profile has values outside the model's range (negative depths, §6) that were
    changed to be usable (clipped to zero)."""


# ---- records ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CrashTestInfo:
    """The TEST record, SI. ``closing_speed`` m/s; ``impact_angle`` rad (the file's IMPANG,
    degrees clockwise in SAE axes, unchanged in meaning); None where not recorded."""

    number: int
    title: str
    purpose: str
    date: str
    configuration: str
    closing_speed: Optional[float]
    impact_angle: Optional[float]
    offset: Optional[float]
    impact_point: Optional[float]
    n_channels: Optional[int]
    comment: str = ""


@dataclass(frozen=True)
class DamageCode:
    """A VDI/CDC damage code (SAE J224), kept as text and decoded.

    ``clock`` is the principal force direction in clock hours (12 = from ahead, 3 = from the
    right; 0 or None: none/unknown); ``face`` the damaged area ("front", "right", "back",
    "left", "top", "undercarriage"); the remaining letters are kept as the code's columns 4-7:
    horizontal location, vertical location, type of damage distribution, and extent (1-9)."""

    text: str
    clock: Optional[int]
    face: Optional[str]
    horizontal: Optional[str] = None
    vertical: Optional[str] = None
    distribution: Optional[str] = None
    extent: Optional[int] = None

    @property
    def theta_e(self) -> Optional[float]:
        """The clock direction as the force direction theta_e (rad, CCW from heading, §4)."""
        if not self.clock:
            return None
        return float(units.clock_to_theta_e(self.clock))


_FACE_CODES = {"F": "front", "R": "right", "L": "left", "B": "back", "T": "top", "U": "undercarriage"}
#: the model's face name (§6) of each CDC face
_MODEL_FACE = {"front": "front", "right": "right", "left": "left", "back": "rear"}


def decode_damage_code(text: Optional[str]) -> Optional[DamageCode]:
    """Decode a CDC such as "12FDEW2" (None for an empty field). Raises InputError when the
    text is not a CDC (two clock digits, then a face letter)."""
    if text is None:
        return None
    t = text.strip().upper()
    if not t:
        return None
    m = re.fullmatch(r"(\d{2})([FRLBTU])([A-Z])?([A-Z])?([A-Z])?(\d)?", t)
    if m is None:
        raise InputError(
            "damage code", "must be a CDC: two clock digits, a face letter (F R L B T U) and up to four columns", text
        )
    clock = int(m.group(1))
    if clock > 12:
        raise InputError("damage code", "clock direction must be 00-12", text)
    return DamageCode(
        text=t,
        clock=clock or None,
        face=_FACE_CODES[m.group(2)],
        horizontal=m.group(3),
        vertical=m.group(4),
        distribution=m.group(5),
        extent=int(m.group(6)) if m.group(6) else None,
    )


@dataclass(frozen=True)
class CrushProfile:
    """A measured crush profile (DPD1-6), SI. ``depths`` m (None where not recorded) at
    equally spaced points over the crush ``width`` (LENCNT); ``offset`` (DAMDST) is the
    distance of the damage centre from the vehicle's centre line; ``max_crush`` (CRHDST)."""

    depths: tuple[Optional[float], ...]
    width: Optional[float]
    offset: Optional[float]
    max_crush: Optional[float]
    face: Optional[str] = "front"

    @property
    def complete(self) -> bool:
        """All depths and the width recorded."""
        return self.width is not None and self.width > 0 and all(d is not None for d in self.depths)

    @property
    def positions(self) -> np.ndarray:
        """Positions of the points along the face (m), 0 … width, equally spaced."""
        if self.width is None:
            raise InputError("crush width", "is not recorded: positions are unknown", None)
        return np.linspace(0.0, self.width, len(self.depths))

    def usable_depths(self, name: str = "crush profile") -> np.ndarray:
        """Depths as an array the §6 energy accepts: requires every point; negative depths
        (a measurement beyond the undeformed line) become 0 with a :class:`CrushProfileWarning`."""
        if not self.complete:
            raise InputError(name, "needs every depth and the crush width recorded", self.depths)
        d = np.asarray(self.depths, dtype=float)
        if (d < 0).any():
            warnings.warn(
                f"{name}: negative depths {d[d < 0].tolist()} m set to 0 (§6 needs C >= 0)", CrushProfileWarning, stacklevel=2
            )
            d = np.clip(d, 0.0, None)
        return d

    @property
    def average(self) -> Optional[float]:
        """Trapezoid average depth of the equally spaced profile (§12; for six points
        (C1/2 + C2 + C3 + C4 + C5 + C6/2) / 5), negative depths taken as 0."""
        if not self.complete:
            return None
        d = np.clip(np.asarray(self.depths, dtype=float), 0.0, None)
        return float((d[0] / 2 + d[1:-1].sum() + d[-1] / 2) / (len(d) - 1))


@dataclass(frozen=True)
class VehicleRecord:
    """A VEHICLE record, SI: ``mass`` kg (test mass), lengths m, ``speed`` m/s,
    ``crab_angle`` and ``pdof`` rad (the file's degrees, SAE clockwise), ``cg_behind_front_axle``
    m (VEHCG). None where not recorded."""

    number: int
    year: Optional[int]
    mass: Optional[float]
    wheelbase: Optional[float]
    length: Optional[float]
    width: Optional[float]
    cg_behind_front_axle: Optional[float]
    speed: Optional[float]
    crab_angle: Optional[float]
    pdof: Optional[float]
    crush: CrushProfile
    damage: Optional[DamageCode]
    comment: str = ""


@dataclass(frozen=True)
class BarrierRecord:
    """The BARRIER record: shape code ("R" rigid, …), type (e.g. "LCB" load-cell barrier) and
    its description."""

    shape: str
    kind: str
    description: str
    fields: tuple[str, ...] = ()

    @property
    def rigid(self) -> bool:
        return self.shape.upper() == "R"


@dataclass(frozen=True)
class ChannelRecord:
    """An INSTRUMENTATION record. ``vehicle`` 0 is the barrier. ``interval`` s; ``first`` and
    ``last`` sample indices (time = index × interval); ``initial_velocity`` m/s; ``unit`` as in
    the file (G'S, NWT, …); ``status`` "AM" = as measured, anything else flags the data."""

    vehicle: int
    number: int
    sensor: str
    position: str
    location: str
    axis: str
    unit: str
    prefilter: Optional[float]
    sensor_range: Optional[float]
    initial_velocity: Optional[float]
    first: int
    last: int
    interval: float
    status: str
    primary: bool
    comment: str
    has_file: bool

    @property
    def flagged(self) -> bool:
        return self.status.upper() != "AM"

    @property
    def n_samples(self) -> int:
        return self.last - self.first + 1

    @property
    def usable(self) -> bool:
        return self.has_file and not self.flagged


@dataclass(frozen=True)
class ChannelData:
    """A channel's samples in SI: ``time`` s (0 = first contact), ``values`` in ``unit``."""

    record: ChannelRecord
    time: np.ndarray
    values: np.ndarray
    unit: str

    @property
    def status(self) -> str:
        return self.record.status

    @property
    def dt(self) -> float:
        return self.record.interval


# ---- axes ---------------------------------------------------------------------------------------


def sae_to_model(x_sae, y_sae, yaw_sae=None):
    """SAE J211 vehicle axes (x forward, y right, z down; yaw clockwise from above) to this
    project's frame (§1: x right, y forward, CCW positive), §12:
    x_model = y_SAE, y_model = x_SAE, yaw_model = −yaw_SAE.

    Returns (x, y) or (x, y, yaw); works on floats and arrays."""
    x = np.asarray(y_sae, dtype=float) if np.ndim(y_sae) else float(y_sae)
    y = np.asarray(x_sae, dtype=float) if np.ndim(x_sae) else float(x_sae)
    if yaw_sae is None:
        return x, y
    return x, y, -np.asarray(yaw_sae, dtype=float) if np.ndim(yaw_sae) else -float(yaw_sae)
