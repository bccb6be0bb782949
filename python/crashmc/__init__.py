"""crashmc: the impact phase of two-vehicle planar collisions, Rust-accelerated.

Two methods from one physics (``docs/model.md``):

* :func:`momentum` — Brach's planar impulse-momentum method (§3): speeds in, ΔV out;
* :func:`energy` and :func:`crash3` — the generalized CRASH3 energy method (§4, §6):
  crush energy and force direction in, ΔV and pre-impact speeds out.

All functions take SI floats or numpy arrays that broadcast together, run in parallel in
the Rust core with the GIL released, and return frozen result records. US customary units
go through :mod:`crashmc.units`.
"""

from importlib import metadata as _metadata

from crashmc import mc, units
from crashmc.crush import (
    FACES,
    contact_point,
    crash3,
    crush_centroid,
    crush_energy,
    crush_energy_status,
    stiffness_from_barrier,
    stiffness_from_energy_line,
)
from crashmc.errors import InputError, InternalError, PlausibilityWarning, UnusedInputWarning
from crashmc.impact import energy, momentum, nondimensional
from crashmc.memory import ColumnCache, column_cache
from crashmc.pdof import PdofRoots, heading, pdof_from_evidence, pdof_from_speed_ratio, sweep_theta_e
from crashmc.results import (
    Centroid,
    ContactPoint,
    Crash3Result,
    EnergyResult,
    MomentumResult,
    NondimResult,
    Stiffness,
)
from crashmc.status import VALID_STATUSES, Status, is_valid

#: the installed distribution's version: Cargo.toml's [workspace.package] version, which
#: maturin writes into the package metadata
__version__ = _metadata.version("crashmc")

__all__ = [
    "Centroid",
    "ColumnCache",
    "ContactPoint",
    "Crash3Result",
    "EnergyResult",
    "FACES",
    "InputError",
    "PlausibilityWarning",
    "UnusedInputWarning",
    "InternalError",
    "MomentumResult",
    "NondimResult",
    "Status",
    "Stiffness",
    "VALID_STATUSES",
    "column_cache",
    "contact_point",
    "crash3",
    "crush_centroid",
    "crush_energy",
    "crush_energy_status",
    "energy",
    "PdofRoots",
    "heading",
    "is_valid",
    "momentum",
    "nondimensional",
    "pdof_from_evidence",
    "pdof_from_speed_ratio",
    "sweep_theta_e",
    "stiffness_from_barrier",
    "stiffness_from_energy_line",
    "mc",
    "units",
]
