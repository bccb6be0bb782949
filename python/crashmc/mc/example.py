"""An illustrative crash3 Monte Carlo study (about 20 uncertain inputs).

ILLUSTRATIVE ONLY: the vehicles, crush profiles and uncertainties are made up to exercise the
engine; they describe no real collision. Stiffness is derived from stated barrier-test lines
(docs/model.md §7), impact speed = b0 + b1 · crush, for a 1500 kg test vehicle with 1.7 m crush
width: b0 ≈ 2.2 m/s (no-damage speed) and b1 ≈ 22 1/s (13.4 m/s barrier impact leaving 0.5 m
of crush). These are not published stiffness values of any vehicle class.
"""

from __future__ import annotations

from crashmc.mc.distributions import BarrierLine, Normal, Profile, TruncatedNormal, Uniform

PROFILE_POSITIONS = (0.0, 0.34, 0.68, 1.02, 1.36, 1.70)


def example_inputs() -> dict:
    """Inputs of the illustrative front-to-front crash3 study, SI units."""
    return {
        "m1": Normal(1650.0, 40.0),
        "m2": Normal(1420.0, 35.0),
        "k1": Normal(1.35, 0.05),
        "k2": Normal(1.28, 0.05),
        "width1": 1.80,
        "a1": 1.85,
        "b1": 2.70,
        "width2": 1.75,
        "a2": 1.75,
        "b2": 2.55,
        ("A1", "B1"): BarrierLine(Normal(2.2, 0.3), Normal(22.0, 2.5), mass=1500.0, width=1.7, rho=-0.3),
        ("A2", "B2"): BarrierLine(Normal(2.2, 0.3), Normal(24.0, 2.5), mass=1500.0, width=1.7, rho=-0.3),
        "theta_e": Normal(0.40, 0.087),  # force from about 23° left of ahead, ± 5°
        "theta": Normal(-2.40, 0.05),  # vehicle 2 heading about -138°
        "e": TruncatedNormal(0.10, 0.05, 0.0, 0.3),
        "depths1": Profile([0.12, 0.30, 0.42, 0.44, 0.33, 0.15], sd=0.03, offset_sd=0.02),
        "positions1": Profile(PROFILE_POSITIONS),
        "depths2": Profile([0.20, 0.35, 0.38, 0.30, 0.18, 0.06], sd=0.03, offset_sd=0.02),
        "positions2": Profile(PROFILE_POSITIONS),
        "face1": "front",
        "face2": "front",
        "omega1": 0.0,
        "omega2": Uniform(-0.1, 0.1),
    }
