"""Crash-test signal processing (docs/model.md §12): J211 filters, bias, ΔV, restitution, barrier force.

**Filter.** SAE J211-1 channel frequency classes (CFC) are implemented by
:func:`cfc_filter` with ``scipy.signal.butter`` (a 2-pole low-pass Butterworth, bilinear
transform with pre-warping) run forward and backward by ``scipy.signal.filtfilt``: the
phaseless 4-pole filter of J211-1 Appendix C. The design relation used: the 2-pole corner
frequency is f_design = 2.0775 × CFC (:data:`CFC_DESIGN_FACTOR`). Why 2.0775: the
forward-backward pass squares the 2-pole magnitude, |H(f)| = 1 / (1 + (f/f_design)⁴); its −3 dB
point (|H| = 1/√2) is at f_design (√2 − 1)^(1/4) = 0.80225 f_design, and J211 puts the −3 dB
frequency of a class at F_H = (5/3) CFC (100 Hz for CFC 60, 300 Hz for CFC 180, 1667 Hz for
CFC 1000, printed as 1650 Hz in the standard's table). Hence f_design = (5/3) / 0.80225 CFC =
2.0775 CFC. scipy's pre-warped bilinear design equals the standard's coefficient formulas
(ω_a = tan(π f_design T), a0 = ω_a²/(1 + √2 ω_a + ω_a²), …), which the tests check.

**Frames.** Accelerations are in the files' SAE axes (x forward, y right); results that leave
this module in crashmc's frame (§1: x right, y forward) go through :func:`crashmc.nhtsa.reader.sae_to_model`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np

from crashmc.errors import InputError
from crashmc.nhtsa.reader import ChannelRecord, CrashTest, NhtsaWarning, sae_to_model

__all__ = [
    "CFC_DESIGN_FACTOR",
    "STRUCTURE_LOCATIONS",
    "DEFAULT_SILL_SPACING_FRACTION",
    "NoUsableSensorError",
    "ExcludedChannelWarning",
    "j211_coefficients",
    "cfc_filter",
    "remove_bias",
    "cumulative_integral",
    "SensorPulse",
    "DeltaV",
    "delta_v",
    "restitution",
    "BarrierPulse",
    "barrier_pulse",
    "momentum_balance",
    "AXES",
    "frame_text",
]

#: 2-pole Butterworth corner frequency of J211 CFC filters, in units of the CFC
CFC_DESIGN_FACTOR = (5.0 / 3.0) / (math.sqrt(2.0) - 1.0) ** 0.25  # = 2.0775

#: structure accelerometer locations that measure the vehicle's rigid motion: CG, left and
#: right sills (front, rear), left and right floor / rear-seat crossmember
STRUCTURE_LOCATIONS = {
    "VECG": "cg",
    "DSLF": "left",
    "DSLR": "left",
    "DSRF": "right",
    "DSRR": "right",
    "FLLR": "left",
    "FLRR": "right",
    "FLLF": "left",
    "FLRF": "right",
}

#: default lateral spacing of a left/right accelerometer pair, as a fraction of the vehicle's
#: width (the files do not give sensor coordinates; it is an assumption to state and vary)
DEFAULT_SILL_SPACING_FRACTION = 0.75


class NoUsableSensorError(InputError):
    """A vehicle has no usable accelerometer (or a barrier no usable load cell)."""


class ExcludedChannelWarning(NhtsaWarning):
    """Channels that could have entered a calculation were left out (flagged or without a file)."""


def j211_coefficients(cfc: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the 2-pole Butterworth low-pass of class ``cfc`` at sample interval ``dt`` (s),
    corner f_design = 2.0775 · CFC, from ``scipy.signal.butter``."""
    from scipy.signal import butter

    if not (math.isfinite(cfc) and cfc > 0):
        raise InputError("cfc", "must be finite and > 0", cfc)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError("dt", "must be finite and > 0", dt)
    fs = 1.0 / dt
    fd = CFC_DESIGN_FACTOR * cfc
    if not fd < 0.5 * fs:
        raise InputError("cfc", f"needs 2.0775·CFC below the Nyquist frequency {0.5 * fs:g} Hz", cfc)
    b, a = butter(2, fd, btype="low", fs=fs)
    return np.asarray(b), np.asarray(a)


def cfc_filter(values: np.ndarray, dt: float, cfc: float) -> np.ndarray:
    """J211-1 CFC filter: ``scipy.signal.filtfilt`` of the 2-pole Butterworth of
    :func:`j211_coefficients` (forward and backward: phaseless, 4-pole magnitude). The record is
    extended at both ends by odd reflection over about one period of the CFC."""
    from scipy.signal import filtfilt

    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size < 16:
        raise InputError("values", "must be a 1-D record of at least 16 samples", x.shape)
    if not np.isfinite(x).all():
        raise InputError("values", "must be finite", "NaN/inf in record")
    b, a = j211_coefficients(cfc, dt)
    padlen = int(min(x.size - 1, max(9, round(1.0 / (cfc * dt)))))
    return filtfilt(b, a, x, padlen=padlen)


def remove_bias(time: np.ndarray, values: np.ndarray, *, min_samples: int = 10) -> tuple[np.ndarray, float]:
    """Subtract the pre-impact mean (t < 0, §12). Returns (values − bias, bias)."""
    t, x = np.asarray(time, dtype=float), np.asarray(values, dtype=float)
    pre = t < 0
    if pre.sum() < min_samples:
        raise InputError("time", f"needs at least {min_samples} pre-impact samples (t < 0) to find the bias", int(pre.sum()))
    bias = float(x[pre].mean())
    return x - bias, bias


def cumulative_integral(time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """∫₀ᵗ values dt by the trapezoid rule, zero at t = 0 (negative before contact)."""
    from scipy.integrate import cumulative_trapezoid

    t, x = np.asarray(time, dtype=float), np.asarray(values, dtype=float)
    c = cumulative_trapezoid(x, t, initial=0.0)
    return c - np.interp(0.0, t, c)


def _processed(test: CrashTest, rec: ChannelRecord, cfc: float) -> tuple[np.ndarray, np.ndarray]:
    d = test.channel_data(rec.number)
    x, _ = remove_bias(d.time, d.values)
    return d.time, cfc_filter(x, d.dt, cfc)


#: the axes of every vector of a result (ΔV, its sensors, the momentum residual)
AXES = "crashmc (docs/model.md §1): x to the vehicle's right, y forward, yaw CCW positive"


def frame_text(frame: str, vehicle: int) -> str:
    """The frame of a vehicle's ΔV in words: ``frame`` ("ground" or "body") and its axes."""
    if frame == "ground":
        return f"ground frame: vehicle {vehicle}'s axes at contact, x right, y forward (crashmc, §1)"
    return f"body frame: vehicle {vehicle}'s axes, turning with it, x right, y forward (crashmc, §1)"


@dataclass(frozen=True)
class SensorPulse:
    """One accelerometer position of a vehicle: filtered, bias-free acceleration (SAE body
    axes, m/s²) and its ΔV (body frame and ground frame, SAE axes, m/s) against ``time``."""

    location: str
    side: str
    primary: bool
    channels: tuple[int, Optional[int]]
    time: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    dvx_body: np.ndarray
    dvy_body: np.ndarray
    dvx: np.ndarray
    dvy: np.ndarray

    @property
    def label(self) -> str:
        return f"{self.location}{'' if self.primary else ' (R)'} ch {self.channels[0]}" + (
            f"/{self.channels[1]}" if self.channels[1] else ""
        )


@dataclass(frozen=True)
class DeltaV:
    """Measured ΔV of a vehicle (§12), in crashmc's frame (§1: x right, y forward of the
    vehicle at contact).

    ``x``, ``y``, ``magnitude``: final (end-of-record) ΔV, mean over the sensors; ``peak_*``:
    the largest |ΔV(t)| of the sensors' mean pulse and its components; ``spread``: max − min
    of the final magnitudes over the sensors (the measurement's uncertainty), ``sd`` their
    standard deviation. ``frame`` is "ground" (rotated by the yaw found from a left/right pair
    ``sill_spacing`` apart) or "body". ``yaw``, ``yaw_rate``: the vehicle's yaw angle and rate
    (rad, rad/s, CCW) against ``time`` (zeros in the body frame)."""

    vehicle: int
    frame: str
    cfc: float
    sensors: tuple[SensorPulse, ...]
    time: np.ndarray
    x: float
    y: float
    magnitude: float
    peak_magnitude: float
    peak_x: float
    peak_y: float
    peak_time: float
    spread: float
    sd: float
    yaw: np.ndarray
    yaw_rate: np.ndarray
    sill_spacing: Optional[float]
    yaw_pair: Optional[tuple[int, int]]
    excluded: tuple[tuple[int, str], ...]
    notes: tuple[str, ...]

    def __str__(self) -> str:
        return (
            f"vehicle {self.vehicle} ΔV, CFC {self.cfc:g}, {frame_text(self.frame, self.vehicle)}:\n"
            f"  final {self.magnitude:.2f} m/s (x right {self.x:+.2f}, y forward {self.y:+.2f} m/s), peak "
            f"{self.peak_magnitude:.2f} m/s at {self.peak_time * 1e3:.0f} ms, spread over {len(self.sensors)} sensors "
            f"{self.spread:.2f} m/s"
        )

    @property
    def final_yaw(self) -> float:
        return float(self.yaw[-1])

    @property
    def final_yaw_rate(self) -> float:
        return float(self.yaw_rate[-1])


def _structure_channels(test: CrashTest, vehicle: int):
    """Usable structure accelerometer X/Y channels grouped by (location, primary), and the
    excluded candidates with reasons."""
    groups: dict[tuple[str, bool], dict[str, ChannelRecord]] = {}
    excluded: list[tuple[int, str]] = []
    for c in test.select(vehicle=vehicle, sensor="AC"):
        if c.axis not in ("XG", "YG", "XL", "YL") or c.position not in ("NA", ""):
            continue
        if c.location not in STRUCTURE_LOCATIONS:
            excluded.append((c.number, f"{c.location} is not a structure location measuring the vehicle's rigid motion"))
            continue
        if not c.has_file:
            excluded.append((c.number, "listed in the header without a file"))
            continue
        if c.flagged:
            excluded.append((c.number, f"flagged {c.status} ({c.comment})"))
            continue
        if c.unit != "G'S":
            raise InputError(f"channel {c.number}", "an accelerometer must be in G'S", c.unit)
        groups.setdefault((c.location, c.primary), {})[c.axis[0]] = c
    return groups, excluded


def delta_v(
    test: CrashTest, vehicle: int, *, cfc: float = 180.0, frame: str = "ground", sill_spacing: Optional[float] = None
) -> DeltaV:
    """Measured ΔV of ``vehicle`` (§12): structure accelerations (CG, left and right sills or
    floor), bias removed, J211 class ``cfc`` (180 for integration), integrated from contact.

    ``frame="ground"`` rotates each sensor's acceleration by the yaw angle found from the
    primary left/right X pair: yaw acceleration (SAE) = (a_x,left − a_x,right) / d with
    d = ``sill_spacing`` (m; default :data:`DEFAULT_SILL_SPACING_FRACTION` × vehicle width, an
    assumption). Without such a pair, or with ``frame="body"``, the body-frame integral is
    returned (``frame`` says which). A missing Y channel is taken as zero and noted.
    Raises :class:`NoUsableSensorError` when no usable accelerometer is left."""
    if frame not in ("ground", "body"):
        raise InputError("frame", "must be 'ground' or 'body'", frame)
    veh = test.vehicle(vehicle)
    groups, excluded = _structure_channels(test, vehicle)
    groups = {k: v for k, v in groups.items() if "X" in v}
    if not groups:
        raise NoUsableSensorError(
            f"test {test.number} vehicle {vehicle}",
            "has no usable structure accelerometer (CG, sill or floor X)",
            [e[0] for e in excluded],
        )
    if excluded:
        warnings.warn(
            f"test {test.number} vehicle {vehicle}: channels left out of ΔV: " + "; ".join(f"{n}: {r}" for n, r in excluded),
            ExcludedChannelWarning,
            stacklevel=2,
        )
    notes: list[str] = []
    raw = {}
    time = None
    for key, chans in sorted(groups.items(), key=lambda kv: (not kv[0][1], kv[0][0])):
        t, ax = _processed(test, chans["X"], cfc)
        if "Y" in chans:
            t2, ay = _processed(test, chans["Y"], cfc)
            if t2.shape != t.shape or not np.allclose(t2, t):
                raise InputError(f"channel {chans['Y'].number}", f"must share the time base of channel {chans['X'].number}", None)
        else:
            ay = np.zeros_like(ax)
            notes.append(f"{key[0]}: no Y channel, lateral acceleration taken as 0")
        if time is None:
            time = t
        elif t.shape != time.shape or not np.allclose(t, time):
            raise InputError(f"channel {chans['X'].number}", "must share the time base of the vehicle's other sensors", None)
        raw[key] = (chans, ax, ay)
    assert time is not None
    psi = np.zeros_like(time)
    omega = np.zeros_like(time)
    pair = None
    d = None
    if frame == "ground":
        left = next((k for k in raw if STRUCTURE_LOCATIONS[k[0]] == "left" and k[1]), None)
        right = next((k for k in raw if STRUCTURE_LOCATIONS[k[0]] == "right" and k[1]), None)
        if left is None or right is None:
            frame = "body"
            notes.append("no primary left/right X pair: body-frame integral (wrong if the vehicle yaws)")
        else:
            if sill_spacing is None:
                if veh.width is None:
                    raise InputError("sill_spacing", "must be given: the vehicle's width is not recorded", None)
                d = DEFAULT_SILL_SPACING_FRACTION * veh.width
            else:
                d = float(sill_spacing)
            if not (math.isfinite(d) and d > 0):
                raise InputError("sill_spacing", "must be finite and > 0", sill_spacing)
            alpha = (raw[left][1] - raw[right][1]) / d  # SAE yaw acceleration
            alpha = np.where(time >= 0, alpha, 0.0)
            omega_sae = cumulative_integral(time, alpha)
            psi_sae = cumulative_integral(time, omega_sae)
            pair = (raw[left][0]["X"].number, raw[right][0]["X"].number)
            _, _, omega = sae_to_model(0.0, 0.0, omega_sae)
            _, _, psi = sae_to_model(0.0, 0.0, psi_sae)
            notes.append(f"ground frame: yaw from channels {pair[0]} - {pair[1]}, assumed {d:.3f} m apart")
    sensors = []
    post = time >= 0
    for key, (chans, ax, ay) in raw.items():
        axp, ayp = np.where(post, ax, 0.0), np.where(post, ay, 0.0)
        if frame == "ground":
            ps = -psi  # back to SAE yaw
            gx = np.cos(ps) * axp - np.sin(ps) * ayp
            gy = np.sin(ps) * axp + np.cos(ps) * ayp
        else:
            gx, gy = axp, ayp
        sensors.append(
            SensorPulse(
                location=key[0],
                side=STRUCTURE_LOCATIONS[key[0]],
                primary=key[1],
                channels=(chans["X"].number, chans["Y"].number if "Y" in chans else None),
                time=time,
                ax=ax,
                ay=ay,
                dvx_body=cumulative_integral(time, axp),
                dvy_body=cumulative_integral(time, ayp),
                dvx=cumulative_integral(time, gx),
                dvy=cumulative_integral(time, gy),
            )
        )
    # crashmc's frame (§1) via the one conversion
    mx, my = sae_to_model(np.mean([s.dvx for s in sensors], axis=0), np.mean([s.dvy for s in sensors], axis=0))
    mag = np.hypot(mx, my)
    k = int(np.argmax(np.where(post, mag, -1.0)))
    finals = np.array([math.hypot(s.dvx[-1], s.dvy[-1]) for s in sensors])
    return DeltaV(
        vehicle=vehicle,
        frame=frame,
        cfc=cfc,
        sensors=tuple(sensors),
        time=time,
        x=float(mx[-1]),
        y=float(my[-1]),
        magnitude=float(mag[-1]),
        peak_magnitude=float(mag[k]),
        peak_x=float(mx[k]),
        peak_y=float(my[k]),
        peak_time=float(time[k]),
        spread=float(finals.max() - finals.min()),
        sd=float(finals.std(ddof=1)) if finals.size > 1 else 0.0,
        yaw=psi,
        yaw_rate=omega,
        sill_spacing=d,
        yaw_pair=pair,
        excluded=tuple(excluded),
        notes=tuple(notes),
    )


def restitution(dv: DeltaV, impact_speed: float) -> tuple[float, float]:
    """Barrier-test restitution e = ΔV / V − 1 (§12), ΔV the peak ΔV along the impact direction
    (the vehicle's backward axis at contact, −y of crashmc's frame), rebound included; returns
    (e, its spread from the sensors' spread of ΔV)."""
    if not (math.isfinite(impact_speed) and impact_speed > 0):
        raise InputError("impact_speed", "must be finite and > 0", impact_speed)
    along = -dv.peak_y
    return along / impact_speed - 1.0, dv.spread / impact_speed


@dataclass(frozen=True)
class BarrierPulse:
    """Barrier force and crush (§12). ``force`` (N) is the compressive barrier force, the
    negative of the sum of the load cells' x forces (the files' Fx is negative in compression),
    CFC ``cfc``, bias removed. ``velocity`` v = V − (1/m) ∫₀ᵗ F dt and ``crush``
    x = ∫₀ᵗ v dt from contact. ``impulse`` ∫F dt to the record's end; ``absorbed_energy``
    ∫F dx to the end (the energy not returned by rebound); ``energy_at_max_crush`` ∫F dx up
    to the maximum dynamic crush; ``rebound_speed`` −v at the record's end."""

    time: np.ndarray
    force: np.ndarray
    velocity: np.ndarray
    crush: np.ndarray
    mass: float
    speed: float
    cfc: float
    impulse: float
    peak_force: float
    peak_force_time: float
    max_dynamic_crush: float
    time_of_max_crush: float
    absorbed_energy: float
    energy_at_max_crush: float
    rebound_speed: float
    restitution: float
    cells: tuple[int, ...]
    excluded: tuple[tuple[int, str], ...]

    def __str__(self) -> str:
        return (
            f"barrier, {len(self.cells)} load cells, CFC {self.cfc:g}: impulse {self.impulse:.0f} N·s "
            f"(m × {self.impulse_delta_v:.2f} m/s), peak force {self.peak_force / 1e3:.1f} kN at "
            f"{self.peak_force_time * 1e3:.0f} ms\n  max dynamic crush {self.max_dynamic_crush * 1e3:.0f} mm at "
            f"{self.time_of_max_crush * 1e3:.0f} ms, absorbed energy {self.absorbed_energy / 1e3:.1f} kJ, rebound "
            f"{self.rebound_speed:.2f} m/s (e = {self.restitution:.3f})"
        )

    @property
    def impulse_delta_v(self) -> float:
        """Impulse / m: the ΔV the load cells imply (m/s)."""
        return self.impulse / self.mass

    def loading(self) -> tuple[np.ndarray, np.ndarray]:
        """(crush, force) from contact to the maximum dynamic crush (the loading phase)."""
        i0 = int(np.searchsorted(self.time, 0.0))
        i1 = int(np.argmax(self.crush))
        return self.crush[i0 : i1 + 1], self.force[i0 : i1 + 1]


def barrier_pulse(test: CrashTest, *, vehicle: int = 1, cfc: float = 60.0) -> BarrierPulse:
    """Barrier force, impulse, dynamic crush and absorbed energy of a barrier test (§12), from
    the usable load cells' x forces (class ``cfc``, 60 per §12). Flagged cells or cells listed
    without a file are left out and reported (with an :class:`ExcludedChannelWarning`)."""
    veh = test.vehicle(vehicle)
    if veh.mass is None or veh.speed is None or not veh.speed > 0:
        raise InputError(
            f"test {test.number} vehicle {vehicle}",
            "needs its test mass and a speed > 0 for the barrier analysis",
            (veh.mass, veh.speed),
        )
    cands = [c for c in test.select(vehicle=0, sensor="LC", unit="NWT") if c.axis in ("XG", "XL")]
    excluded = [
        (c.number, "listed without a file" if not c.has_file else f"flagged {c.status} ({c.comment})")
        for c in cands
        if not c.usable
    ]
    cells = [c for c in cands if c.usable]
    if not cells:
        raise NoUsableSensorError(f"test {test.number} barrier", "has no usable load-cell x force", [c.number for c in cands])
    if excluded:
        warnings.warn(
            f"test {test.number}: load cells left out of the barrier force: " + "; ".join(f"{n}: {r}" for n, r in excluded),
            ExcludedChannelWarning,
            stacklevel=2,
        )
    time = None
    total = None
    for c in cells:
        d = test.channel_data(c.number)
        if time is None:
            time, total = d.time, np.zeros_like(d.values)
        elif d.time.shape != time.shape or not np.allclose(d.time, time):
            raise InputError(f"channel {c.number}", f"must share the time base of channel {cells[0].number}", None)
        x, _ = remove_bias(d.time, d.values)
        total = total + x
    assert time is not None and total is not None
    force = -cfc_filter(total, cells[0].interval, cfc)
    post = time >= 0
    f = np.where(post, force, 0.0)
    m, V = float(veh.mass), float(veh.speed)
    J = cumulative_integral(time, f)
    v = np.where(post, V - J / m, V)
    x = cumulative_integral(time, np.where(post, v, 0.0))
    W = cumulative_integral(time, f * v)  # ∫F dx = ∫F v dt
    k = int(np.argmax(x))
    kp = int(np.argmax(f))
    return BarrierPulse(
        time=time,
        force=force,
        velocity=v,
        crush=x,
        mass=m,
        speed=V,
        cfc=cfc,
        impulse=float(J[-1]),
        peak_force=float(f[kp]),
        peak_force_time=float(time[kp]),
        max_dynamic_crush=float(x[k]),
        time_of_max_crush=float(time[k]),
        absorbed_energy=float(W[-1]),
        energy_at_max_crush=float(W[k]),
        rebound_speed=float(-v[-1]),
        restitution=float(-v[-1] / V),
        cells=tuple(c.number for c in cells),
        excluded=tuple(excluded),
    )


def momentum_balance(test: CrashTest, dv1: DeltaV, dv2: DeltaV, *, theta: float) -> dict:
    """Momentum balance of a vehicle-to-vehicle test (§12): m1 ΔV1 + m2 ΔV2 = 0 in the ground
    frame. ``theta`` is vehicle 2's heading CCW from vehicle 1's (rad, §1); vehicle 2's ΔV is
    rotated by it into vehicle 1's frame. Returns the residual vector (N·s), its magnitude
    relative to the mean of |m1 ΔV1| and |m2 ΔV2| (``relative``), and the ΔV2 implied by
    vehicle 1's measurement (−m1 ΔV1 / m2, in vehicle 1's frame)."""
    m1 = test.vehicle(dv1.vehicle).mass
    m2 = test.vehicle(dv2.vehicle).mass
    if m1 is None or m2 is None:
        raise InputError("mass", "both vehicles' test masses are needed", (m1, m2))
    c, s = math.cos(theta), math.sin(theta)
    p1 = np.array([dv1.x, dv1.y]) * m1
    d2 = np.array([c * dv2.x - s * dv2.y, s * dv2.x + c * dv2.y])
    p2 = d2 * m2
    r = p1 + p2
    scale = 0.5 * (np.linalg.norm(p1) + np.linalg.norm(p2))
    return dict(
        residual=r,
        relative=float(np.linalg.norm(r) / scale),
        p1=p1,
        p2=p2,
        dv2_in_frame1=d2,
        magnitude_ratio=float(np.linalg.norm(p2) / np.linalg.norm(p1)),
    )
