"""The case file that ``crashmc nhtsa TEST --case FILE`` writes from a crash test: every
measured value with its unit and every assumed one with a comment saying what was assumed, and
the warnings for crush data the test itself makes doubtful (it is exported, never repaired)."""

from __future__ import annotations

import math
import os
import re
import tempfile
import textwrap
from pathlib import Path
from typing import Optional

import numpy as np

from crashmc import units
from crashmc.errors import InputError, PlausibilityWarning
from crashmc.nhtsa.analysis import vtv_theta, yaw_radius
from crashmc.nhtsa.reader import CrashTest

#: display units per system: kind -> (SI per display unit, label)
DISPLAY = {
    "si": {
        "speed": (1.0, "m/s"),
        "length": (1.0, "m"),
        "mass": (1.0, "kg"),
        "force": (1.0, "N"),
        "energy": (1.0, "J"),
        "impulse": (1.0, "N*s"),
        "A": (1.0, "N/m"),
        "B": (1.0, "N/m^2"),
        "G": (1.0, "J/m"),
    },
    "metric": {
        "speed": (units.KPH, "km/h"),
        "length": (1e-3, "mm"),
        "mass": (1.0, "kg"),
        "force": (1e3, "kN"),
        "energy": (1e3, "kJ"),
        "impulse": (1.0, "N*s"),
        "A": (1e3, "kN/m"),
        "B": (1e3, "kN/m^2"),
        "G": (1.0, "J/m"),
    },
    "us": {
        "speed": (units.MPH, "mph"),
        "length": (units.IN, "in"),
        "mass": (units.LB, "lb"),
        "force": (units.LBF, "lbf"),
        "energy": (units.LBF_FT, "lbf*ft"),
        "impulse": (units.LBF, "lbf*s"),
        "A": (units.LBF_PER_IN, "lbf/in"),
        "B": (units.LBF_PER_IN2, "lbf/in^2"),
        "G": (units.LBF, "lbf"),
    },
}


_LD = {"si": 3, "metric": 0, "us": 1}


def _case_target(spec, force: bool) -> Path:
    """The --case file to write: refused (:class:`crashmc.InputError`, exit 2) when it exists
    and ``force`` is not given, when it is a folder, and when its folder does not exist (it is
    never created) or cannot be written."""
    if not str(spec).strip():
        raise InputError("--case", "must name a file (OUT.toml)", str(spec))
    p = Path(spec)
    if p.is_dir():
        raise InputError("--case", "is a folder: give the case file's name (OUT.toml)", str(p))
    if p.exists() and not force:
        raise InputError("--case", "already exists; use --force to replace it", str(p))
    parent = p.parent
    if not parent.is_dir():
        raise InputError("--case", f"is in a folder that does not exist ({parent}): create it first, it is not created", str(p))
    if not os.access(parent, os.W_OK):
        raise InputError("--case", f"is in a folder that is not writable ({parent})", str(p))
    return p


def _q(v: float, unit: str, digits: int = 4) -> str:
    return f'"{v:.{digits}g} {unit}"' if abs(v) >= 1e-12 else f'"0 {unit}"'


def _recorded(v: Optional[float], what: str) -> float:
    if v is None:
        raise InputError(what, "is not recorded in the test file, and the case file needs it", show_value=False)
    return v


def _length(v: float, system: str) -> str:
    """A length as the text report prints it (--units)."""
    f, label = DISPLAY[system]["length"]
    return f"{v / f:.{_LD[system]}f} {label}"


def _points(items, system: str) -> str:
    """``C1 = -1.3 in`` / ``C5 = 19.0 in and C6 = 21.5 in`` of (point number, depth) pairs."""
    parts = [f"C{j} = {_length(d, system)}" for j, d in items]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _exported_profile(veh) -> bool:
    """Whether :func:`write_case` writes the vehicle's crush profile."""
    return bool(veh.crush.complete and veh.width and veh.crush.width is not None)


def crush_warning(test: CrashTest, veh, system: str = "si") -> Optional[PlausibilityWarning]:
    """A :class:`crashmc.PlausibilityWarning` when the vehicle's crush depths (DPD1-6) are
    inconsistent with the test's own numbers: negative (beyond the undeformed line), deeper
    than its listed maximum crush (CRHDST), or spread over a crush width (LENCNT) wider than
    the vehicle; it says what is inconsistent and what the case file of :func:`write_case`
    does about it (lengths in ``system``'s units). None when they are consistent."""
    c = veh.crush
    depths = [(j, d) for j, d in enumerate(c.depths, 1) if d is not None]
    if not depths:
        return None
    problems = []
    negative = [(j, d) for j, d in depths if d < 0]
    if negative:
        problems.append(
            f"{_points(negative, system)} {'is' if len(negative) == 1 else 'are'} negative (beyond the undeformed line)"
        )
    over = []
    if c.max_crush is not None:
        over = [(j, d) for j, d in depths if d > c.max_crush + 0.5e-3]  # the files give whole mm
        if over:
            problems.append(
                f"{_points(over, system)} {'exceeds' if len(over) == 1 else 'exceed'} the test's listed maximum crush "
                f"(CRHDST) of {_length(c.max_crush, system)}"
            )
    wide = c.width is not None and veh.width is not None and c.width > veh.width + 0.5e-3
    if wide:
        problems.append(
            f"the crush width (LENCNT) of {_length(c.width, system)} exceeds the vehicle's width of {_length(veh.width, system)}"
        )
    if not problems:
        return None
    label = veh.comment.strip()
    if "CMM" in label.upper().split() or "CMM" in re.split(r"[^A-Z]+", label.upper()):
        problems.append(
            "the test labels them coordinate-measuring-machine (CMM) readings: they look like coordinates of the part, "
            "not crush measured from the undeformed line"
        )
    if _exported_profile(veh):
        done = []
        if negative:
            done.append(f"sets {', '.join(f'C{j}' for j, _ in negative)} to 0 (crush must be >= 0)")
        if over:
            done.append(f"keeps {', '.join(f'C{j}' for j, _ in over)} as the test gives {'it' if len(over) == 1 else 'them'}")
        if wide:
            done.append("keeps the crush width, so the profile's ends lie outside the vehicle")
        done.append("lists the depths C6 first (C1 taken on the vehicle's right)")
        export = (
            "the exported case (--case) "
            + (", ".join(done[:-1]) + " and " + done[-1] if len(done) > 1 else done[0])
            + ": it does not repair the data; check the profile before solving with it"
        )
    else:
        export = "the exported case (--case) has no crush profile (the test does not record every depth and the widths)"
    value = "[" + ", ".join("n/a" if d is None else f"{d / DISPLAY[system]['length'][0]:.{_LD[system]}f}" for d in c.depths) + "]"
    where = f" (labelled {label!r})" if label else ""
    return PlausibilityWarning(
        f"nhtsa {test.number} vehicle {veh.number} crush DPD1-6",
        f"{value} {DISPLAY[system]['length'][1]}",
        f"is inconsistent{where}: " + "; ".join(problems) + "; " + export,
    )


def _comment(text: str) -> list[str]:
    """``text`` as TOML comment lines."""
    return ["# " + line for line in textwrap.wrap(text, 110, break_on_hyphens=False)]


def _cdc_theta_e(test: CrashTest, theta: float) -> list[tuple[int, int, float]]:
    """(vehicle, CDC clock, theta_e in deg that puts the vehicle's force at the centre of the
    clock's 30 deg sector) per vehicle with a CDC clock; vehicle 2's own force direction is
    theta_e + 180 deg - theta (§4)."""
    out = []
    for veh in test.vehicles:
        clock = veh.damage.clock if veh.damage else None
        if clock is None:
            continue
        own = math.degrees(float(units.clock_to_theta_e(clock)))
        centre = own if veh.number == 1 else own - 180.0 + math.degrees(theta)
        out.append((veh.number, clock, math.remainder(centre, 360.0)))
    return out


def _theta_e_comment(test: CrashTest, theta: float) -> str:
    """What theta_e = 0 assumes, and whether the CDC clocks contradict it."""
    if test.configuration == "VTB":
        head = "assumed: the force from straight ahead (a frontal barrier test)"
    else:
        head = "assumed: the force along vehicle 1's axis, from straight ahead (the test measures no force direction)"
    cdc = _cdc_theta_e(test, theta)
    if not cdc:
        return head + "; the test records no CDC clock to check it against"
    sector = {i: f"vehicle {i}'s CDC ({clock} o'clock) puts theta_e at {c - 15:.0f} to {c + 15:.0f} deg" for i, clock, c in cdc}
    against = [i for i, _, c in cdc if abs(math.remainder(c, 360.0)) > 15.0 + 1e-9]
    if not against:
        return head + "; the CDC does not contradict it: " + "; ".join(sector.values())
    agree = [sector[i] for i, _, _ in cdc if i not in against]
    text = head + "; " + "; ".join(f"{sector[i]}: it contradicts 0 deg" for i in against)
    if agree:
        text += "; " + "; ".join(agree)
    if len(cdc) == 2:
        (_, _, c1), (_, _, c2) = cdc
        d = math.remainder(c2 - c1, 360.0)
        if abs(d) < 30.0:
            lo, hi = max(c1, c1 + d) - 15.0, min(c1, c1 + d) + 15.0
            text += f"; both CDCs allow {lo:.0f} to {hi:.0f} deg"
        else:
            text += "; no theta_e satisfies both CDCs"
    return text + ": choose theta_e (or its uncertainty) before solving"


def _theta_comment(test: CrashTest, theta: float) -> str:
    if test.configuration == "VTB":
        return "the rigid barrier faces vehicle 1 head-on"
    ang = test.info.impact_angle or 0.0
    off = abs(math.degrees(math.remainder(ang, 2 * math.pi)))
    dmg = test.vehicle(2).damage if len(test.vehicles) > 1 else None
    clock = dmg.clock if dmg else None
    if clock is not None and clock not in (6, 12):
        sense = f"the sense of the turn from vehicle 2's CDC ({clock} o'clock)"
    else:
        sense = "the sense of the turn assumed (vehicle 2's CDC does not tell it)"
    return f"head-on turned by the test's impact angle (IMPANG {math.degrees(ang):.0f} deg: {off:.0f} deg off head-on); {sense}"


def write_case(test: CrashTest, res: dict, path, *, system: str = "si") -> Path:
    """A case file (TOML, quantities with units) of the test: vehicles, their crush profiles
    and stiffness (for a barrier test, the Campbell line with V at the first b0), the
    collision geometry. A barrier test's vehicle 2 is the rigid barrier (``barrier = true``:
    infinite mass, at rest, no crush; §2). Every value the test does not measure carries an
    inline comment saying what was assumed and why; crush depths inconsistent with the test
    (:func:`crush_warning`, lengths in ``system``'s units) carry the warning's text as a
    comment. Checked with :func:`crashmc.case.loads` before it is written (atomically: a
    temporary file renamed); the folder is never created."""
    from crashmc import case as case_mod

    lines = [f'title = "NHTSA test {test.number}: {test.info.title.replace(chr(34), chr(39))}"', ""]
    theta = math.pi if test.configuration == "VTB" else vtv_theta(test)
    faces = {}
    for i in (1, 2):
        veh = test.vehicles[i - 1] if i <= len(test.vehicles) else None
        lines.append(f"[vehicle{i}]")
        if veh is None:
            lines += ["barrier = true  # the rigid barrier: infinite mass, at rest, no crush", ""]
            continue
        k = yaw_radius(veh)
        lines.append(f"mass = {_q(_recorded(veh.mass, f'vehicle {i} mass'), 'kg')}")
        if k is not None:
            lines.append(f"k = {_q(k, 'm')}  # assumed: sqrt(a' b') from the axle distances (the test gives no yaw inertia)")
        else:
            lines.append(f"k = {_q(1.3, 'm')}  # assumed: a typical car's; the test records no axle distances or yaw inertia")
        if veh.width and veh.length and veh.wheelbase and veh.cg_behind_front_axle:
            a = veh.cg_behind_front_axle + 0.5 * (veh.length - veh.wheelbase)
            lines.append(f"width = {_q(veh.width, 'm')}")
            lines.append(f"a = {_q(a, 'm')}  # assumed: front and rear overhangs taken as equal (the test gives neither)")
            lines.append(f"b = {_q(veh.length - a, 'm')}  # the length less a (so assumed with it)")
        if veh.speed is None:
            lines.append(f"v = {_q(0.0, 'km/h')}  # assumed: at rest; the test records no speed for this vehicle")
        else:
            lines.append(f'v = "{veh.speed / units.KPH:.2f} km/h"')
        if _exported_profile(veh) and veh.width is not None and veh.crush.width is not None:
            c = veh.crush
            faces[i] = c.face or "front"
            d = np.clip(np.asarray(c.depths, dtype=float), 0, None)
            # C1 is taken on the vehicle's right (facing the damaged front): §6 runs from the front-left corner
            d = d[::-1]
            off = 0.5 * (veh.width - veh.crush.width)
            pos = off + c.positions
            lines.append(f"[vehicle{i}.crush]")
            warning = crush_warning(test, veh, system)
            if warning is not None:
                lines += _comment(f"crashmc: warning: {warning}")
            dmg = veh.damage
            face_note = f"from the CDC {dmg.text}" if c.face and dmg is not None else "assumed: the test records no CDC face"
            lines.append(f'face = "{faces[i]}"  # {face_note}')
            lines.append(
                "depths = ["
                + ", ".join(f'"{x * 1e3:.0f} mm"' for x in d)
                + "]  # the test's C1-C6 in reverse order: assumed C1 on the vehicle's right"
            )
            where = (
                f"its damage offset DAMDST of {c.offset * 1e3:.0f} mm is not applied"
                if c.offset
                else "the test's damage offset DAMDST is 0"
                if c.offset is not None
                else "the test records no damage offset"
            )
            lines.append(
                "positions = ["
                + ", ".join(f'"{x * 1e3:.0f} mm"' for x in pos)
                + f"]  # assumed: the crush width centred on the vehicle, points equally spaced ({where})"
            )
        elif veh.crush.depths and any(x is not None for x in veh.crush.depths):
            lines += _comment(f"no [vehicle{i}.crush]: the test does not record every depth and the widths")
        stiff = next((s for s in res["vehicles"][i - 1]["stiffness"] if s["method"] == "campbell_impact_speed"), None)
        if stiff:
            lines.append(f"[vehicle{i}.stiffness]  # Campbell with V, {stiff['note']}")
            lines.append(f'b0 = "{stiff["b0"] / units.KPH:.3f} km/h"  # assumed: the no-damage speed (--b0); no test gives it')
            lines.append(f'b1 = "{stiff["b1"]:.4f} 1/s"  # from the impact speed, b0 and the average crush')
            lines.append(f"test_mass = {_q(_recorded(veh.mass, f'vehicle {i} mass'), 'kg')}")
            lines.append(f"test_width = {_q(_recorded(veh.crush.width, f'vehicle {i} crush width'), 'm')}")
        elif i in faces:
            lines += _comment(f"no [vehicle{i}.stiffness]: only a barrier test gives one; add it before solving from the crush")
        lines.append("")
    lines.append("[collision]")
    lines.append(f'theta = "{math.degrees(theta):.2f} deg"  # {_theta_comment(test, theta)}')
    if test.configuration == "VTB":
        normal = "assumed: the normal along vehicle 1's axis, square to the barrier face (a frontal barrier test)"
    else:
        normal = "assumed: the normal along vehicle 1's axis" + (
            " (the normal of its crushed front)"
            if faces.get(1, "front") == "front"
            else f" (check it: its crushed face is its {faces[1]})"
        )
    ang = test.info.impact_angle or 0.0
    if test.configuration == "VTB" and abs(math.remainder(ang, 2 * math.pi)) > 1e-9:
        normal += f"; the test's impact angle (IMPANG {math.degrees(ang):.0f} deg) is not applied"
    lines.append(f'theta_n = "0 deg"  # {normal}')
    lines.append(f'theta_e = "0 deg"  # {_theta_e_comment(test, theta)}')
    e = res["vehicles"][0]["restitution"]
    if e is not None:
        ec = max(0.0, min(1.0, e))
        clipped = f" ({e:.3f} clipped to [0, 1])" if ec != e else ""
        lines.append(f"e = {ec:.3f}  # measured: e = ΔV/V - 1 from the accelerometers{clipped}")
    else:
        lines.append(
            "e = 0.0  # assumed: a fully plastic impact; the test measures no restitution "
            "(docs/validation.md takes 0.1 for a high-speed frontal impact)"
        )
    lines.append("mu_frac = 1.0  # assumed: a common velocity at the contact (full engagement, no sliding)")
    text = "\n".join(lines) + "\n"
    p = Path(path)
    case_mod.loads(text, str(p))
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a case file is meant to be shared
        os.replace(tmp, p)
    except OSError as exc:
        raise InputError("case file", f"cannot be written ({exc.strerror})", str(p)) from None
    return p


# ---- figures ------------------------------------------------------------------------------------
