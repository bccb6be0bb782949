"""Result objects: small frozen records of numpy arrays (or floats, for scalar calls).

Every field is in SI units (m/s, rad, rad/s, J, kg, m, N s). ``status`` holds
:class:`crashmc.Status` codes; fields that a sample's status makes meaningless are NaN.
Fields left out by a call's ``outputs=`` selection are None.
The core owns the column layout: :func:`columns` reads a model result's names and order from
it; the fields are written out here for static types and completion, and the test suite checks
that they are the core's names.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Union

import numpy as np

from crashmc import _core
from crashmc.status import is_valid

Array = Union[np.ndarray, float]


def columns(cls: type) -> list[str]:
    """The output fields of a result type, in the core's order, ``status`` last (its
    ``warnings`` are no column): a model result's from the core's output names, another's
    from its fields."""
    core = CORE_OUTPUTS.get(cls)
    if core is not None:
        return [*core, "status"]
    return [f.name for f in fields(cls) if f.name != "warnings"]


@dataclass(frozen=True, slots=True, repr=False)
class _Result:
    #: the plausibility warnings of the call's scalar arguments (crashmc.PlausibilityWarning),
    #: also issued as warnings; not an output column
    warnings: tuple = field(default=(), kw_only=True, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """All output fields by name (the status included), but those an ``outputs=`` selection
        left out (None)."""
        return {n: getattr(self, n) for n in columns(type(self)) if getattr(self, n) is not None}

    @property
    def valid(self) -> Any:
        """True where the status carries a full result (OK or NEGATIVE_SPEED)."""
        return is_valid(self.status)  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v!r}" if np.ndim(v) == 0 else f"{k}=<{np.shape(v)}>" for k, v in self.to_dict().items())
        return f"{type(self).__name__}({body})"


@dataclass(frozen=True, slots=True, repr=False)
class MomentumResult(_Result):
    """Momentum-method result (docs/model.md §3)."""

    v1x_after: Array
    v1y_after: Array
    v2x_after: Array
    v2y_after: Array
    omega1_after: Array
    omega2_after: Array
    delta_v1: Array
    delta_v2: Array
    energy_loss: Array
    pdof_x: Array
    mu0: Array
    closing_speed_before: Array
    closing_speed_after: Array
    closing_vx: Array
    closing_vy: Array
    separation_vx: Array
    separation_vy: Array
    impulse_x: Array
    impulse_y: Array
    impulse_n: Array
    impulse_t: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class EnergyResult(_Result):
    """Energy-method result (docs/model.md §4)."""

    v1: Array
    v2: Array
    v1x_after: Array
    v1y_after: Array
    v2x_after: Array
    v2y_after: Array
    omega1_after: Array
    omega2_after: Array
    delta_v1: Array
    delta_v2: Array
    delta_v1p: Array
    delta_v2p: Array
    delta_v1_omega: Array
    delta_v2_omega: Array
    closing_speed_before: Array
    closing_speed_after: Array
    closing_vx: Array
    closing_vy: Array
    separation_vx: Array
    separation_vy: Array
    h1: Array
    h2: Array
    gamma1: Array
    gamma2: Array
    m_eff: Array
    impulse: Array
    pdof_x: Array
    energy_loss: Array
    speed_amplification: Array
    speed_consistency: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class Crash3Result(_Result):
    """CRASH3 result: crush energies and contact points (§6), then the energy method (§4)."""

    energy1: Array
    energy2: Array
    energy: Array
    x1: Array
    y1: Array
    x2: Array
    y2: Array
    alpha1: Array
    alpha2: Array
    v1: Array
    v2: Array
    v1x_after: Array
    v1y_after: Array
    v2x_after: Array
    v2y_after: Array
    omega1_after: Array
    omega2_after: Array
    delta_v1: Array
    delta_v2: Array
    delta_v1p: Array
    delta_v2p: Array
    delta_v1_omega: Array
    delta_v2_omega: Array
    closing_speed_before: Array
    closing_speed_after: Array
    closing_vx: Array
    closing_vy: Array
    separation_vx: Array
    separation_vy: Array
    h1: Array
    h2: Array
    gamma1: Array
    gamma2: Array
    m_eff: Array
    impulse: Array
    pdof_x: Array
    energy_loss: Array
    speed_amplification: Array
    speed_consistency: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class NondimResult(_Result):
    """Non-dimensional model (docs/model.md §8): velocities in units of s_before, masses of m1,
    energies of m1 s_before², impulse of m1 s_before."""

    gamma1: Array
    gamma2: Array
    m_eff: Array
    impulse: Array
    delta_v1p: Array
    delta_v2p: Array
    delta_v1: Array
    delta_v2: Array
    delta_v1_omega: Array
    delta_v2_omega: Array
    energy1p: Array
    energy2p: Array
    energy1: Array
    energy2: Array
    energy1_omega: Array
    energy2_omega: Array
    energy_loss: Array
    velocity1p: Array
    velocity2p: Array
    velocity1: Array
    velocity2: Array
    velocity1_omega: Array
    velocity2_omega: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class Centroid(_Result):
    """Crush-area centroid (§6): width coordinate w and depth c (m), area (m²)."""

    w: Array
    c: Array
    area: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class ContactPoint(_Result):
    """Contact point (x, y) in the vehicle's body frame (m, §6)."""

    x: Array
    y: Array
    status: Any


@dataclass(frozen=True, slots=True, repr=False)
class Stiffness(_Result):
    """Campbell stiffness: A (N/m), B (N/m²), G (N) (§7)."""

    A: Array
    B: Array
    G: Array
    status: Any

    def __iter__(self):
        """Unpacks as ``A, B, G = stiffness_from_...(...)``."""
        return iter((self.A, self.B, self.G))


#: each model result's output columns as the core names and orders them
CORE_OUTPUTS: dict[type, tuple[str, ...]] = {
    MomentumResult: tuple(_core.MOMENTUM_OUTPUTS),
    EnergyResult: tuple(_core.ENERGY_OUTPUTS),
    Crash3Result: tuple(_core.CRASH3_OUTPUTS),
    NondimResult: tuple(_core.NONDIM_OUTPUTS),
}
