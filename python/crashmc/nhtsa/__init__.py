"""NHTSA crash tests (docs/model.md §12): reader, signal processing and stiffness.

Read a test with :func:`read_test` (its zip, folder or ``.EV5`` file), then::

    test = crashmc.nhtsa.read_test(crashmc.nhtsa.shipped_test(10146))
    dv = crashmc.nhtsa.delta_v(test, 1)              # measured ΔV, ground frame, CFC 180
    bp = crashmc.nhtsa.barrier_pulse(test)           # load cells: force, impulse, crush, energy
    table = crashmc.nhtsa.stiffness_table(test)      # A, B, G by every method, b0 swept

Two public-domain tests ship with the package: 10146 (NCAP frontal, load-cell barrier) and
7292 (oblique vehicle-to-vehicle); :func:`shipped_test` gives their paths, and
:func:`read_test` (like ``crashmc nhtsa``) also takes them by number or file name
(``read_test(7292)``, ``read_test("v10146.zip")``) where no such path exists.

Vectors (ΔV, its sensors, the momentum residual) are in crashmc's frame (§1: x to the
vehicle's right, y forward, yaw CCW positive, the vehicle's axes at contact); the files' SAE
J211 axes (x forward, y right, z down) are turned into it by :func:`sae_to_model`.
"""

from __future__ import annotations

from crashmc.nhtsa.reader import (
    NOT_RECORDED,
    UNIT_FACTORS,
    BarrierRecord,
    ChannelData,
    ChannelRecord,
    ChannelUnavailableError,
    CrashTest,
    CrashTestInfo,
    CrushProfile,
    CrushProfileWarning,
    DamageCode,
    FlaggedChannelWarning,
    NhtsaFormatError,
    NhtsaWarning,
    VehicleRecord,
    decode_damage_code,
    parse_channel,
    parse_header,
    read_test,
    sae_to_model,
)
from crashmc.nhtsa.shipped import SHIPPED_TESTS, shipped_test
from crashmc.nhtsa.signals import (
    CFC_DESIGN_FACTOR,
    DEFAULT_SILL_SPACING_FRACTION,
    STRUCTURE_LOCATIONS,
    BarrierPulse,
    DeltaV,
    ExcludedChannelWarning,
    NoUsableSensorError,
    SensorPulse,
    barrier_pulse,
    cfc_filter,
    cumulative_integral,
    delta_v,
    j211_coefficients,
    momentum_balance,
    remove_bias,
    restitution,
)
from crashmc.nhtsa.stiffness import (
    B0_RANGE,
    DEFAULT_B0,
    StiffnessEstimate,
    StiffnessSummary,
    barrier_equivalent_speed,
    campbell,
    energy_balance,
    load_cell_fit,
    multi_test_stiffness,
    stiffness_table,
    summarize,
)

__all__ = [
    "NOT_RECORDED",
    "UNIT_FACTORS",
    "BarrierRecord",
    "ChannelData",
    "ChannelRecord",
    "ChannelUnavailableError",
    "CrashTest",
    "CrashTestInfo",
    "CrushProfile",
    "CrushProfileWarning",
    "DamageCode",
    "FlaggedChannelWarning",
    "NhtsaFormatError",
    "NhtsaWarning",
    "VehicleRecord",
    "decode_damage_code",
    "parse_channel",
    "parse_header",
    "read_test",
    "sae_to_model",
    "CFC_DESIGN_FACTOR",
    "DEFAULT_SILL_SPACING_FRACTION",
    "STRUCTURE_LOCATIONS",
    "BarrierPulse",
    "DeltaV",
    "ExcludedChannelWarning",
    "NoUsableSensorError",
    "SensorPulse",
    "barrier_pulse",
    "cfc_filter",
    "cumulative_integral",
    "delta_v",
    "j211_coefficients",
    "momentum_balance",
    "remove_bias",
    "restitution",
    "B0_RANGE",
    "DEFAULT_B0",
    "StiffnessEstimate",
    "StiffnessSummary",
    "barrier_equivalent_speed",
    "campbell",
    "energy_balance",
    "load_cell_fit",
    "multi_test_stiffness",
    "stiffness_table",
    "summarize",
    "SHIPPED_TESTS",
    "shipped_test",
]
