"""``python -m crashmc``: the main job on the embedded examples.

1. The published collision solved by both methods, side by side (a check of the physics).
2. A Monte Carlo ΔV study of the illustrative crash3 example (``crashmc.mc.example``, about
   20 uncertain inputs, 10⁶ samples): p5 / p50 / p95 and mean of ΔV, speeds and energy.

The published case is the published pinned-joint collision of MODEL.md §11 (table 4-1/4-2: a 4000 lb
car at 20 mph struck by a 3500 lb car at 40 mph). The momentum method runs forward from the
speeds; its energy loss and force direction then drive the energy method, which recovers the
speeds (§5). Values print in US units next to the published ones.
"""

from __future__ import annotations

import sys

import crashmc
from crashmc import units as u

CASE = dict(
    m1=4000 * u.LB, m2=3500 * u.LB, k1=4.484 * u.FT, k2=4.288 * u.FT,
    x1=24 * u.IN, y1=60 * u.IN, x2=24 * u.IN, y2=60 * u.IN, theta=-150 * u.DEG,
)
SPEEDS = dict(v1=20 * u.MPH, v2=40 * u.MPH, theta_n=6.141 * u.DEG, e=0.0, mu_frac=1.0)
PUBLISHED = {  # table 4-1/4-2 (momentum) and 4-3/4-4 (energy), CCW-positive yaw rates
    "v1": 20.0, "v2": 40.0, "v1x_after": 2.813, "v1y_after": -2.686, "v2x_after": 16.786,
    "v2y_after": -8.714, "omega1_after": -248.378, "omega2_after": 12.697, "delta_v1": 22.86,
    "delta_v2": 26.126, "energy_loss": 173278.146, "closing_speed_before": 56.687,
}
ROWS = [
    ("v1", "pre-impact speed, vehicle 1", "mph", u.MPH),
    ("v2", "pre-impact speed, vehicle 2", "mph", u.MPH),
    ("v1x_after", "post-impact Vx, vehicle 1", "mph", u.MPH),
    ("v1y_after", "post-impact Vy, vehicle 1", "mph", u.MPH),
    ("v2x_after", "post-impact Vx, vehicle 2", "mph", u.MPH),
    ("v2y_after", "post-impact Vy, vehicle 2", "mph", u.MPH),
    ("omega1_after", "post-impact yaw rate 1", "deg/s", u.DEG),
    ("omega2_after", "post-impact yaw rate 2", "deg/s", u.DEG),
    ("delta_v1", "delta-V, vehicle 1", "mph", u.MPH),
    ("delta_v2", "delta-V, vehicle 2", "mph", u.MPH),
    ("energy_loss", "energy dissipated", "lbf*ft", u.LBF_FT),
    ("closing_speed_before", "closing speed on impulse line", "mph", u.MPH),
]


def main() -> int:
    mom = crashmc.momentum(**CASE, **SPEEDS)
    theta_e = u.pdof_x_to_theta_e(mom.pdof_x)
    en = crashmc.energy(**CASE, energy=mom.energy_loss, theta_e=theta_e, e=0.0)
    print(f"crashmc {crashmc.__version__}: published case table 4-1..4-4 (MODEL.md §11), both methods")
    print(f"force direction theta_e = {theta_e / u.DEG:.3f} deg "
          f"(PDOF {u.theta_e_to_pdof_cw_deg(theta_e):.1f} deg clockwise, {u.theta_e_to_clock(theta_e):.1f} o'clock)")
    print(f"{'quantity':32s} {'unit':>7s} {'momentum':>12s} {'energy':>12s} {'published':>12s}")
    worst = 0.0
    for field, label, unit, factor in ROWS:
        m = SPEEDS[field] / factor if field in ("v1", "v2") else getattr(mom, field) / factor
        e = getattr(en, field) / factor
        p = PUBLISHED[field]
        worst = max(worst, abs(m - e) / max(abs(p), 1.0))
        print(f"{label:32s} {unit:>7s} {m:12.3f} {e:12.3f} {p:12.3f}")
    print(f"status: momentum {mom.status.name}, energy {en.status.name}; "
          f"largest momentum/energy disagreement {worst:.1e} (relative)")
    agree = mom.status == en.status == crashmc.Status.OK and worst < 1e-9
    print()
    return 0 if agree and monte_carlo() else 1


def monte_carlo(n: int = 1_000_000, seed: int = 1) -> bool:
    """The shipped illustrative crash3 study (what ``crashmc demo`` runs), summarized in US units."""
    import time

    from crashmc import cli, workflow

    case = cli.load_case(cli.DEMO_CASE)
    t0 = time.perf_counter()
    r = workflow.run_mc(case, samples=n, seed=seed)
    print("Monte Carlo: ILLUSTRATIVE crash3 study (shipped case; not a real collision)")
    cli._print_mc(case, r, "us", time.perf_counter() - t0)
    return r.complete and r.status_counts["ok"] > 0


if __name__ == "__main__":
    sys.exit(main())
