"""Per-sample status codes (MODEL.md §10).

Batch calls never raise for a bad sample: each sample gets a :class:`Status` and the outputs
that its status makes meaningless are NaN.
"""

from __future__ import annotations

import enum

import numpy as np

from crashmc import _core

__all__ = ["Status", "VALID_STATUSES", "is_valid"]


class Status(enum.IntEnum):
    """Outcome of one sample; batch results hold these codes as ``uint8``.

    * ``OK``: a valid, physical result.
    * ``INVALID_INPUT``: an input is non-finite or out of range; every output is NaN.
    * ``SEPARATING_CONTACT``: the contact points separate along n (u_n ≥ 0, §3): no impact;
      only the closing velocity is reported.
    * ``NON_PHYSICAL_IMPULSE``: this restitution and impulse ratio give a pulling normal
      impulse or create energy (§3); only mu0 and the closing velocity are reported.
    * ``SINGULAR_HEADING``: |sin theta| < ``SIN_THETA_MIN``: pre-impact speeds and post-impact
      velocities are NaN, ΔV, yaw rates and closing speeds are valid (§4).
    * ``NEGATIVE_SPEED``: a recovered pre-impact speed is negative; values are kept (§10).
    * ``ZERO_CRUSH_AREA``: a crush profile has zero area: no contact point (§6).
    * ``FORCE_PARALLEL_TO_FACE``: |cos α| < ``COS_ALPHA_MIN``, the tan² α crush correction
      explodes (§6); energy-method outputs are NaN.
    """

    OK = 0
    INVALID_INPUT = 1
    SEPARATING_CONTACT = 2
    NON_PHYSICAL_IMPULSE = 3
    SINGULAR_HEADING = 4
    NEGATIVE_SPEED = 5
    ZERO_CRUSH_AREA = 6
    FORCE_PARALLEL_TO_FACE = 7


# The Rust core is the source of the codes; fail at import if the two ever diverge.
if [s.name.lower() for s in Status] != list(_core.STATUS_NAMES):  # pragma: no cover
    raise ImportError(f"crashmc.Status does not match the core's statuses {_core.STATUS_NAMES}")

#: Statuses whose samples carry a full result.
VALID_STATUSES = (Status.OK, Status.NEGATIVE_SPEED)


def is_valid(status) -> np.ndarray:
    """Boolean mask of samples whose status carries a full result (OK or NEGATIVE_SPEED)."""
    s = np.asarray(status)
    return (s == Status.OK) | (s == Status.NEGATIVE_SPEED)
