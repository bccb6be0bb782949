"""Shared helpers: the published cases (docs/model.md §11) and random physical inputs."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from crashmc import units as u
from crashmc import _core
from crashmc.results import Crash3Result, EnergyResult, MomentumResult, NondimResult

#: each result class and the core's output names its columns must be
RESULT_OUTPUTS = [
    (MomentumResult, _core.MOMENTUM_OUTPUTS),
    (EnergyResult, _core.ENERGY_OUTPUTS),
    (Crash3Result, _core.CRASH3_OUTPUTS),
    (NondimResult, _core.NONDIM_OUTPUTS),
]

#: the repository's tools/: scripts kept outside the package (calibration, the both-methods
#: example, the validation report) that tests import to check them
TOOLS = Path(__file__).resolve().parents[1] / "tools"
if str(TOOLS) not in sys.path:
    sys.path.append(str(TOOLS))

DATA = Path(__file__).parent / "data" / "published_cases.json"
#: the fingerprint (size, SHA-256) of DATA's original, which is not shipped with the project
ORIGINAL = Path(__file__).parent / "data" / "published_cases.original.json"
#: where the original lies in a checkout beside the project's shared material (optional)
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "validation" / "published_cases.json"

# published output key -> (result field, unit factor to SI)
OUTPUT_MAP = {
    "V1x_mph": ("v1x_after", u.MPH),
    "V1y_mph": ("v1y_after", u.MPH),
    "V2x_mph": ("v2x_after", u.MPH),
    "V2y_mph": ("v2y_after", u.MPH),
    "w1_degps": ("omega1_after", u.DEG),
    "w2_degps": ("omega2_after", u.DEG),
    "dV1_mph": ("delta_v1", u.MPH),
    "dV2_mph": ("delta_v2", u.MPH),
    "energy_loss_lbfft": ("energy_loss", u.LBF_FT),
    "pdof_x_deg": ("pdof_x", u.DEG),
    "s_before_mph": ("closing_speed_before", u.MPH),
    "CVx_mph": ("closing_vx", u.MPH),
    "CVy_mph": ("closing_vy", u.MPH),
    "v1_mph": ("v1", u.MPH),
    "v2_mph": ("v2", u.MPH),
}


def load_cases() -> list[dict]:
    return json.loads(DATA.read_text())["cases"]


def geometry_si(i: dict) -> dict:
    """The vehicle and contact geometry of a published case, in SI through crashmc.units."""
    return dict(
        m1=i["W1_lb"] * u.LB,
        m2=i["W2_lb"] * u.LB,
        k1=i["k1_ft"] * u.FT,
        k2=i["k2_ft"] * u.FT,
        x1=i["x1_in"] * u.IN,
        y1=i["y1_in"] * u.IN,
        x2=i["x2_in"] * u.IN,
        y2=i["y2_in"] * u.IN,
        theta=i["theta_deg"] * u.DEG,
    )


#: A crash3 test impact (SI): the two vehicles with stated stiffness, vehicle 2's heading;
#: tests add the force direction, restitution and yaw rates they need.
CRASH3_VEHICLES = dict(
    m1=1800.0,
    m2=1450.0,
    k1=1.35,
    k2=1.25,
    width1=1.8,
    a1=1.9,
    b1=2.6,
    width2=1.75,
    a2=1.7,
    b2=2.4,
    A1=52_000.0,
    B1=1.1e6,
    A2=40_000.0,
    B2=8.5e5,
    theta=-2.6,
    face1="front",
    face2="front",
)
#: CRASH3_VEHICLES with a force direction and restitution: a complete crash3 call
CRASH3_KW = dict(CRASH3_VEHICLES, theta_e=0.25, e=0.1)
#: a crush profile (depths, positions) both vehicles can carry (m)
PROFILE = ([0.05, 0.25, 0.40, 0.42, 0.30, 0.10], [0.0, 0.34, 0.68, 1.02, 1.36, 1.70])


def published_tolerance(value: float) -> float:
    """validation/published_cases.json: 0.1 % relative, 0.02 absolute near zero."""
    return max(1e-3 * abs(value), 0.02)


def random_momentum_inputs(rng: np.random.Generator, n: int) -> dict:
    """Wide physical ranges of passenger-car impacts (SI)."""
    return dict(
        m1=rng.uniform(400, 4000, n),
        m2=rng.uniform(400, 4000, n),
        k1=rng.uniform(0.6, 2.2, n),
        k2=rng.uniform(0.6, 2.2, n),
        x1=rng.uniform(-1.2, 1.2, n),
        y1=rng.uniform(-3, 3, n),
        x2=rng.uniform(-1.2, 1.2, n),
        y2=rng.uniform(-3, 3, n),
        theta=rng.uniform(-math.pi, math.pi, n),
        v1=rng.uniform(-5, 40, n),
        v2=rng.uniform(-5, 40, n),
        omega1=rng.uniform(-1.5, 1.5, n),
        omega2=rng.uniform(-1.5, 1.5, n),
        theta_n=rng.uniform(-math.pi, math.pi, n),
        e=rng.uniform(0, 1, n),
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20031)


# CI runs hypothesis derandomized so that a landing is never decided by a lucky draw; local
# runs keep exploring new examples.
from hypothesis import settings as _hyp_settings  # noqa: E402
import os as _os  # noqa: E402

_hyp_settings.register_profile("ci", derandomize=True, print_blob=True)
if _os.environ.get("CI"):
    _hyp_settings.load_profile("ci")


#: lines a test reports for the end of the run (the mutation test's counts of each outcome)
REPORT: list[str] = []


def pytest_terminal_summary(terminalreporter):
    for line in REPORT:
        terminalreporter.write_line(line)


def replace_once(text: str, old: str, new: str) -> str:
    """``text`` with its first ``old`` replaced (which must be there: a case edit that misses
    its target would test nothing)."""
    assert old in text, old
    return text.replace(old, new, 1)


def case_refused(text: str, field: str, *words: str) -> str:
    """The CaseError message of loading ``text`` as case.toml: it names file:line and
    ``field`` and holds every one of ``words``."""
    import warnings

    import crashmc
    from crashmc.case import CaseError, loads

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", crashmc.PlausibilityWarning)
        with pytest.raises(CaseError) as exc:
            loads(text, "case.toml")
    msg = str(exc.value)
    assert re.match(r"case\.toml:\d+: ", msg) and field in msg, msg
    for w in words:
        assert w in msg, msg
    return msg
