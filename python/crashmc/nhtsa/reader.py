"""Reader of NHTSA crash-test files (EV5 header and channel files), docs/model.md §12.

A test is read from its zip (the database's download), its folder, or its ``.EV5`` header
with the channel files ``vNNNNN.CCC`` beside it. The header's records become frozen
dataclasses in SI units (kg, m, m/s, rad); channel data are read only when asked for
(:meth:`CrashTest.channel_data`) and come back as numpy arrays in SI with their time, unit and
status.

Rules the reader holds to:

* a value of 9999 or an empty field means "not recorded" and becomes None;
* a channel whose data status is not "AM" (as measured), or which the header lists without a
  file, is reported (:attr:`CrashTest.flagged`, :attr:`CrashTest.missing`) and never used silently:
  :meth:`CrashTest.channel_data` refuses it unless ``accept_flagged=True``, and then warns;
* a malformed header or channel file raises :class:`NhtsaFormatError` (an
  :class:`crashmc.InputError`) naming the file, the record or line, the field and the rule.

The records, their errors and warnings and :func:`sae_to_model` (the files' SAE J211 axes, x
forward, y right, z down, turned into this project's frame, §1) are defined in
:mod:`crashmc.nhtsa.records` and importable from here.
"""

from __future__ import annotations

import math
import re
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import numpy as np

from crashmc import units
from crashmc.errors import InputError
from crashmc.nhtsa import records
from crashmc.nhtsa.records import (
    _MODEL_FACE,
    NOT_RECORDED,
    UNIT_FACTORS,
    BarrierRecord,
    ChannelData,
    ChannelRecord,
    ChannelUnavailableError,
    CrashTestInfo,
    CrushProfile,
    CrushProfileWarning,
    DamageCode,
    FlaggedChannelWarning,
    NhtsaFormatError,
    NhtsaWarning,
    VehicleRecord,
    decode_damage_code,
    sae_to_model,
)
from crashmc.nhtsa.shipped import resolve

# the records' names (crashmc.nhtsa.records) are importable from here too
__all__ = ["CrashTest", "read_test", "parse_header", "parse_channel"]
__all__ += records.__all__

_SECTIONS = ("EV5", "TEST", "VEHICLE", "BARRIER", "OCCUPANT", "RESTRAINT", "INSTRUMENTATION", "END")
_SECTION_RE = re.compile(r"^-{3,}\s*([A-Z0-9]+)\s*-{3,}\s*$")
# minimum number of fields each record must have (the fields read, counted from 1)
_MIN_FIELDS = {"TEST": 19, "VEHICLE": 57, "BARRIER": 2, "INSTRUMENTATION": 19}


# ---- parsing ----------------------------------------------------------------------------------


def _num(
    file: str, where: str, name: str, text: str, *, kind: type = float, factor: float = 1.0, missing_zero: bool = False
) -> Optional[float]:
    """A numeric field in SI, None for empty or 9999 (and for 0 when ``missing_zero``)."""
    s = text.strip()
    if not s:
        return None
    try:
        v = float(s)
    except ValueError:
        raise NhtsaFormatError(file, where, name, "must be a number (or empty / 9999: not recorded)", text) from None
    if not math.isfinite(v):
        raise NhtsaFormatError(file, where, name, "must be finite", text)
    if v == NOT_RECORDED or (missing_zero and v == 0.0):
        return None
    if kind is int:
        if v != int(v):
            raise NhtsaFormatError(file, where, name, "must be a whole number", text)
        return int(v)
    return v * factor


def _int(file: str, where: str, name: str, text: str) -> Optional[int]:
    """A whole-number field, None for empty or 9999."""
    v = _num(file, where, name, text, kind=int)
    return None if v is None else int(v)


def _req_int(file: str, where: str, name: str, text: str) -> int:
    v = _num(file, where, name, text, kind=int)
    if v is None:
        raise NhtsaFormatError(file, where, name, "is required (a whole number)", text)
    return int(v)


def _fields(file: str, section: str, lineno: int, line: str) -> list[str]:
    parts = line.rstrip("\r\n").split("|")
    need = _MIN_FIELDS.get(section, 1)
    if len(parts) < need:
        raise NhtsaFormatError(
            file,
            f"{section} record at line {lineno}",
            f"field {len(parts) + 1}",
            f"has {len(parts)} fields, needs at least {need}",
        )
    return parts


def _test_record(file: str, lineno: int, p: list[str]) -> CrashTestInfo:
    w = f"TEST record at line {lineno}"
    num = re.search(r"(\d+)", Path(file).stem)
    return CrashTestInfo(
        number=int(num.group(1)) if num else 0,
        title=p[1].strip(),
        purpose=p[2].strip(),
        date=p[3].strip(),
        configuration=p[8].strip().upper(),
        closing_speed=_num(file, w, "field 15 (closing speed, km/h)", p[14], factor=units.KPH),
        impact_angle=_num(file, w, "field 16 (impact angle, deg)", p[15], factor=units.DEG),
        offset=_num(file, w, "field 17 (offset, mm)", p[16], factor=1e-3),
        impact_point=_num(file, w, "field 18 (impact point, mm)", p[17], factor=1e-3),
        n_channels=_int(file, w, "field 19 (number of channels)", p[18]),
        comment=p[19].strip() if len(p) > 19 else "",
    )


def _vehicle_record(file: str, lineno: int, p: list[str]) -> VehicleRecord:
    w = f"VEHICLE record at line {lineno}"
    n = _req_int(file, w, "field 1 (vehicle number)", p[0])
    mm = 1e-3
    depths = tuple(_num(file, w, f"field {48 + j} (crush C{j + 1}, mm)", p[47 + j], factor=mm) for j in range(6))
    try:
        damage = decode_damage_code(p[53])
    except InputError as exc:
        raise NhtsaFormatError(file, w, "field 54 (VDI/CDC)", exc.rule, p[53]) from None
    face = _MODEL_FACE.get(damage.face) if damage and damage.face else "front"
    crush = CrushProfile(
        depths=depths,
        width=_num(file, w, "field 55 (crush width LENCNT, mm)", p[54], factor=mm, missing_zero=True),
        offset=_num(file, w, "field 56 (damage offset DAMDST, mm)", p[55], factor=mm),
        max_crush=_num(file, w, "field 57 (maximum crush CRHDST, mm)", p[56], factor=mm),
        face=face,
    )
    mass = _num(file, w, "field 11 (test mass, kg)", p[10], missing_zero=True)
    if mass is not None and mass <= 0:
        raise NhtsaFormatError(file, w, "field 11 (test mass, kg)", "must be > 0", p[10])
    return VehicleRecord(
        number=n,
        year=_int(file, w, "field 4 (model year)", p[3]),
        mass=mass,
        wheelbase=_num(file, w, "field 13 (wheelbase, mm)", p[12], factor=mm, missing_zero=True),
        length=_num(file, w, "field 14 (length, mm)", p[13], factor=mm, missing_zero=True),
        width=_num(file, w, "field 15 (width, mm)", p[14], factor=mm, missing_zero=True),
        cg_behind_front_axle=_num(file, w, "field 16 (CG behind front axle, mm)", p[15], factor=mm, missing_zero=True),
        speed=_num(file, w, "field 42 (speed, km/h)", p[41], factor=units.KPH),
        crab_angle=_num(file, w, "field 43 (crab angle, deg)", p[42], factor=units.DEG),
        pdof=_num(file, w, "field 44 (PDOF, deg)", p[43], factor=units.DEG),
        crush=crush,
        damage=damage,
        comment=p[-1].strip() if len(p) > 57 else "",
    )


def _channel_record(file: str, lineno: int, p: list[str], files: set[int]) -> ChannelRecord:
    w = f"INSTRUMENTATION record at line {lineno}"
    number = _req_int(file, w, "field 2 (channel number)", p[1])
    w = f"INSTRUMENTATION record of channel {number} (line {lineno})"
    first = _req_int(file, w, "field 15 (first sample index)", p[14])
    last = _req_int(file, w, "field 16 (last sample index)", p[15])
    if last < first:
        raise NhtsaFormatError(file, w, "field 16 (last sample index)", f"must be >= the first ({first})", p[15])
    interval = _num(file, w, "field 17 (sample interval, µs)", p[16], factor=1e-6)
    if interval is None or not interval > 0:
        raise NhtsaFormatError(file, w, "field 17 (sample interval, µs)", "must be > 0", p[16])
    return ChannelRecord(
        vehicle=_req_int(file, w, "field 1 (vehicle number)", p[0]),
        number=number,
        sensor=p[2].strip().upper(),
        position=p[3].strip().upper(),
        location=p[4].strip().upper(),
        axis=p[5].strip().upper(),
        unit=p[7].strip().upper(),
        prefilter=_num(file, w, "field 9 (prefilter, Hz)", p[8]),
        sensor_range=_num(file, w, "field 12 (sensor range)", p[11]),
        initial_velocity=_num(file, w, "field 14 (initial velocity, km/h)", p[13], factor=units.KPH),
        first=first,
        last=last,
        interval=interval,
        status=p[17].strip().upper(),
        primary=p[18].strip().upper() != "R",
        comment=p[19].strip() if len(p) > 19 else "",
        has_file=number in files,
    )


def parse_header(text: str, *, file: str = "header", channel_files: Optional[set[int]] = None) -> dict:
    """Parse an EV5 header's text into its records: a dict with ``test`` (CrashTestInfo),
    ``vehicles`` (tuple of VehicleRecord), ``barrier`` (BarrierRecord or None) and
    ``channels`` (dict number → ChannelRecord). ``channel_files``: the channel numbers that
    have a file (None: assume all do). Raises :class:`NhtsaFormatError` for any breach."""
    section: Optional[str] = None
    seen: list[str] = []
    test: Optional[CrashTestInfo] = None
    vehicles: list[VehicleRecord] = []
    barrier: Optional[BarrierRecord] = None
    channels: dict[int, ChannelRecord] = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip("\r\n")
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = _SECTION_RE.match(line.strip())
        if m:
            section = m.group(1)
            if section not in _SECTIONS:
                raise NhtsaFormatError(file, f"line {lineno}", "section", f"is not one of {', '.join(_SECTIONS)}", section)
            seen.append(section)
            continue
        if section is None:
            raise NhtsaFormatError(file, f"line {lineno}", "record", "comes before any '----- SECTION -----' line", line[:40])
        if section == "END":
            raise NhtsaFormatError(file, f"line {lineno}", "record", "follows the END line", line[:40])
        if section == "TEST":
            if test is not None:
                raise NhtsaFormatError(file, f"TEST record at line {lineno}", "record", "must be the only TEST record")
            test = _test_record(file, lineno, _fields(file, section, lineno, line))
        elif section == "VEHICLE":
            vehicles.append(_vehicle_record(file, lineno, _fields(file, section, lineno, line)))
        elif section == "BARRIER":
            p = _fields(file, section, lineno, line)
            barrier = BarrierRecord(
                shape=p[0].strip(),
                kind=p[1].strip(),
                description=p[-1].strip() if len(p) > 2 else "",
                fields=tuple(x.strip() for x in p),
            )
        elif section == "INSTRUMENTATION":
            rec = _channel_record(
                file,
                lineno,
                _fields(file, section, lineno, line),
                channel_files if channel_files is not None else {_chan_no(line)},
            )
            if rec.number in channels:
                raise NhtsaFormatError(
                    file, f"INSTRUMENTATION record at line {lineno}", "field 2 (channel number)", "must be unique", rec.number
                )
            channels[rec.number] = rec
    for need in ("TEST", "VEHICLE", "INSTRUMENTATION"):
        if need not in seen:
            raise NhtsaFormatError(file, "", f"{need} section", "is missing (truncated or not an EV5 header?)")
    if "END" not in seen:
        raise NhtsaFormatError(file, "", "END section", "is missing: the header is truncated")
    if test is None:
        raise NhtsaFormatError(file, "TEST section", "record", "is missing")
    if not vehicles:
        raise NhtsaFormatError(file, "VEHICLE section", "record", "has no vehicle")
    numbers = [v.number for v in vehicles]
    if len(set(numbers)) != len(numbers):
        raise NhtsaFormatError(file, "VEHICLE section", "field 1 (vehicle number)", "must be unique", numbers)
    return dict(test=test, vehicles=tuple(sorted(vehicles, key=lambda v: v.number)), barrier=barrier, channels=channels)


def _chan_no(line: str) -> int:
    try:
        return int(line.split("|")[1])
    except (IndexError, ValueError):
        return -1


def parse_channel(text: str, record: ChannelRecord, *, file: str = "channel") -> ChannelData:
    """Parse a channel file (two tab-separated columns: time s, value in the record's unit)
    against its instrumentation record, into SI.

    Rules: every line has two numeric, finite columns; the number of samples is the record's
    last − first + 1; time increases strictly, with the record's sample interval (within 1 %),
    starting at first × interval; the unit is one of :data:`UNIT_FACTORS`."""
    where = f"channel {record.number}"
    if record.unit not in UNIT_FACTORS:
        raise NhtsaFormatError(file, where, "unit (field 8)", f"is not a known unit ({', '.join(UNIT_FACTORS)})", record.unit)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    cols = [ln.split() for ln in lines]
    for i, c in enumerate(cols, 1):
        if len(c) != 2:
            raise NhtsaFormatError(file, f"{where}, line {i}", "columns", "must be two: time and value", lines[i - 1][:60])
    try:
        arr = np.array(cols, dtype=float).reshape(-1, 2) if cols else np.empty((0, 2))
    except ValueError:
        for i, c in enumerate(cols, 1):
            for j, s in enumerate(c):
                try:
                    float(s)
                except ValueError:
                    raise NhtsaFormatError(file, f"{where}, line {i}", ("time", "value")[j], "must be a number", s) from None
        raise  # pragma: no cover - unreachable
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise NhtsaFormatError(
            file, f"{where}, line {i + 1}", ("time", "value")[j], "must be finite (no NaN or inf)", lines[i][:60]
        )
    n = record.n_samples
    if len(arr) != n:
        raise NhtsaFormatError(
            file, where, "length", f"must be {n} samples (fields 15-16: {record.first}..{record.last})", len(arr)
        )
    t, v = arr[:, 0], arr[:, 1]
    dt = np.diff(t)
    if n > 1 and not (dt > 0).all():
        i = int(np.argmax(dt <= 0)) + 2
        raise NhtsaFormatError(file, f"{where}, line {i}", "time", "must increase strictly", float(t[i - 1]))
    h = record.interval
    if n > 1 and not np.allclose(dt, h, rtol=0.01, atol=0.0):
        i = int(np.argmax(~np.isclose(dt, h, rtol=0.01, atol=0.0))) + 2
        raise NhtsaFormatError(
            file, f"{where}, line {i}", "time", f"must step by the sample interval {h:g} s (field 17)", float(dt[i - 2])
        )
    if n and abs(t[0] - record.first * h) > 0.5 * h:
        raise NhtsaFormatError(
            file, f"{where}, line 1", "time", f"must start at first index × interval = {record.first * h:g} s", float(t[0])
        )
    factor, unit = UNIT_FACTORS[record.unit]
    return ChannelData(record=record, time=t.copy(), values=v * factor, unit=unit)


# ---- sources ----------------------------------------------------------------------------------


class _Source:
    """Where a test's files live: a zip or a folder."""

    def __init__(self, path: Path):
        self.path = path
        self.zip: Optional[zipfile.ZipFile] = None
        self.folder: Optional[Path] = None
        if path.is_dir():
            self.folder = path
            names = [p.name for p in path.iterdir() if p.is_file()]
        elif zipfile.is_zipfile(path):
            self.zip = zipfile.ZipFile(path)
            names = [n for n in self.zip.namelist() if not n.endswith("/")]
        elif path.is_file():
            self.folder = path.parent
            names = [p.name for p in self.folder.iterdir() if p.is_file()]
        else:
            raise InputError("test file", "must be a zip, a folder or an .EV5 file that exists", str(path))
        self.names = {Path(n).name.lower(): n for n in names}
        if path.is_file() and not zipfile.is_zipfile(path):
            if not path.name.lower().endswith(".ev5"):
                raise InputError("test file", "must be a zip, a folder or an .EV5 file", str(path))
            self.header = path.name.lower()
        else:
            ev5 = sorted(n for n in self.names if n.endswith(".ev5"))
            if not ev5:
                raise NhtsaFormatError(str(path), "", "EV5 header", "is missing: no .EV5 file in it")
            if len(ev5) > 1:
                raise NhtsaFormatError(str(path), "", "EV5 header", "must be a single .EV5 file", ev5)
            self.header = ev5[0]
        self.stem = self.header[:-4]

    def _dir(self) -> Path:
        assert self.folder is not None, "a source is a zip or a folder"
        return self.folder

    def read(self, lower_name: str) -> str:
        real = self.names[lower_name]
        if self.zip is not None:
            raw = self.zip.read(real)
        else:
            raw = (self._dir() / real).read_bytes()
        return raw.decode("latin-1")

    def channel_files(self) -> set[int]:
        out = set()
        for n in self.names:
            if n.startswith(self.stem + ".") and n[len(self.stem) + 1 :].isdigit():
                out.add(int(n[len(self.stem) + 1 :]))
        return out

    def channel_name(self, number: int) -> Optional[str]:
        for n in self.names:
            if n.startswith(self.stem + ".") and n[len(self.stem) + 1 :].isdigit() and int(n[len(self.stem) + 1 :]) == number:
                return n
        return None

    def label(self, name: str) -> str:
        return (
            f"{self.path.name}:{self.names.get(name, name)}"
            if self.zip is not None
            else str(self._dir() / self.names.get(name, name))
        )


@dataclass(frozen=True)
class CrashTest:
    """A crash test: its records (SI) and lazily loaded channels.

    ``channels`` holds every instrumentation record of the header; ``flagged`` the numbers of
    channels whose data status flags them, ``missing`` those listed without a file."""

    info: CrashTestInfo
    vehicles: tuple[VehicleRecord, ...]
    barrier: Optional[BarrierRecord]
    channels: dict[int, ChannelRecord]
    source: str
    _src: object = field(repr=False, compare=False, default=None)
    _cache: dict = field(repr=False, compare=False, default_factory=dict)

    @property
    def number(self) -> int:
        return self.info.number

    @property
    def configuration(self) -> str:
        return self.info.configuration

    @property
    def flagged(self) -> tuple[int, ...]:
        return tuple(n for n, c in self.channels.items() if c.flagged)

    @property
    def missing(self) -> tuple[int, ...]:
        return tuple(n for n, c in self.channels.items() if not c.has_file)

    def vehicle(self, number: int) -> VehicleRecord:
        for v in self.vehicles:
            if v.number == number:
                return v
        raise InputError("vehicle", f"is not in test {self.number} (vehicles {[v.number for v in self.vehicles]})", number)

    def select(
        self,
        *,
        vehicle: Optional[int] = None,
        sensor: Optional[str] = None,
        location: Optional[str] = None,
        axis: Optional[str] = None,
        unit: Optional[str] = None,
        usable: Optional[bool] = None,
    ) -> list[ChannelRecord]:
        """Instrumentation records matching every given field (location may be a prefix)."""
        out = []
        for c in self.channels.values():
            if vehicle is not None and c.vehicle != vehicle:
                continue
            if sensor is not None and c.sensor != sensor:
                continue
            if location is not None and not c.location.startswith(location):
                continue
            if axis is not None and c.axis != axis:
                continue
            if unit is not None and c.unit != unit:
                continue
            if usable is not None and c.usable != usable:
                continue
            out.append(c)
        return sorted(out, key=lambda c: c.number)

    def channel_data(self, number: int, *, accept_flagged: bool = False) -> ChannelData:
        """The channel's samples in SI, read on first use and cached.

        Raises :class:`ChannelUnavailableError` for a channel not in the header, listed
        without a file, or flagged bad (unless ``accept_flagged``, which warns with
        :class:`FlaggedChannelWarning`), and :class:`NhtsaFormatError` for a malformed file."""
        rec = self.channels.get(number)
        if rec is None:
            raise ChannelUnavailableError("channel", f"is not listed in test {self.number}'s header", number)
        if not rec.has_file:
            raise ChannelUnavailableError("channel", f"is listed in test {self.number}'s header but has no file", number)
        if rec.flagged:
            if not accept_flagged:
                raise ChannelUnavailableError(
                    "channel", f"is flagged {rec.status!r} ({rec.comment}): not used unless accept_flagged=True", number
                )
            warnings.warn(
                f"test {self.number}: channel {number} flagged {rec.status!r} ({rec.comment}) used on request",
                FlaggedChannelWarning,
                stacklevel=2,
            )
        if number not in self._cache:
            src: _Source = self._src  # type: ignore[assignment]
            name = src.channel_name(number)
            if name is None:
                raise ChannelUnavailableError("channel", f"is listed in test {self.number}'s header but has no file", number)
            self._cache[number] = parse_channel(src.read(name), rec, file=src.label(name))
        return self._cache[number]


def read_test(path: Union[str, Path, int]) -> CrashTest:
    """Read a test from its zip, its folder, or its .EV5 header (channel files beside it); a
    shipped test also by number or file name (``7292``, ``"v10146.zip"``) where no such path
    exists (:func:`crashmc.nhtsa.shipped.resolve`).

    Only the header is parsed here; channels are read by :meth:`CrashTest.channel_data`."""
    path = resolve(path)
    src = _Source(path)
    text = src.read(src.header)
    rec = parse_header(text, file=src.label(src.header), channel_files=src.channel_files())
    info = rec["test"]
    if info.number == 0:
        m = re.search(r"(\d+)", src.stem)
        if m:
            info = CrashTestInfo(**{**info.__dict__, "number": int(m.group(1))})
    return CrashTest(
        info=info, vehicles=rec["vehicles"], barrier=rec["barrier"], channels=rec["channels"], source=str(path), _src=src
    )
