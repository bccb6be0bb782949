"""Simulation-based calibration of crashmc.infer (docs/model.md §13, docs/reconstruction.md).

    python tools/calibration.py [--truths 500] [--samples 200000] [--seed 11] [--out DIR]
                                        [--evidence dv|runout]

Draws crashes from the illustrative crash3 prior (``crashmc.mc.example``), simulates an event
data recorder's ΔV_1 (± 0.35 m/s) and ΔV_2 (± 0.5 m/s) from each drawn truth with those errors,
reconstructs each, and reports how often the 50/90/95 % central credible intervals of both
pre-impact speeds contain the truth, with the rank histogram (the posterior CDF at the truth,
uniform when the method is calibrated), and how many of the reconstructions were flagged
(each a false alarm: the evidence is the model's own).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Optional

import numpy as np

from crashmc.mc.example import example_inputs
from crashmc.mc.plan import DEFAULT_ACCEPT, make_plan, status_codes

SD1, SD2 = 0.35, 0.5
LEVELS = (0.5, 0.9, 0.95)


def draw_truths(k: int, seed: int) -> dict:
    """``k`` crashes drawn from the prior, admitted statuses only (the prior the posterior
    conditions on)."""
    plan = make_plan("crash3", example_inputs(), n=max(4 * k, 4096), seed=seed, outputs="all")
    study = plan.study()
    inputs, _, outputs, status = study.samples(plan.n)
    ok = np.isin(status, status_codes(DEFAULT_ACCEPT))
    names = list(study.output_names)
    out = {n: np.asarray(v)[ok][:k] for n, v in zip(names, outputs)}
    out.update({n: np.asarray(v)[ok][:k] for n, v in zip(plan.input_names, inputs)})
    if len(out["v1"]) < k:
        raise RuntimeError("too few admitted prior samples")
    return out


def runout_evidence(truths: dict, j: int, rng) -> list:
    """ΔV_1 and vehicle 2's run-out simulated from crash ``j``: drag f ~ N(0.7, 0.05), the
    distance d = s² / (2 f g) at the speed s = |V_2| + N(0, 0.5) m/s, measured with a 15 % sd
    (a truncated normal at 0), and the direction of travel with a 0.14 rad error."""
    from crashmc import infer, mc

    vx, vy = truths["v2x_after"][j], truths["v2y_after"][j]
    f = 0.7 + 0.05 * rng.standard_normal()
    s = max(0.05, math.hypot(vx, vy) + 0.5 * rng.standard_normal())
    d = s * s / (2 * f * 9.80665)
    sd = max(0.05, 0.15 * d)
    d0 = d + sd * rng.standard_normal()
    phi = math.atan2(-vx, vy) + 0.14 * rng.standard_normal()
    phi = (phi + math.pi) % (2 * math.pi) - math.pi
    d1 = truths["delta_v1"][j] + SD1 * rng.standard_normal()
    runout = infer.RunOut(
        2,
        distance=mc.TruncatedNormal(d0, sd, lo=0.0),
        drag=mc.Normal(0.7, 0.05),
        direction=phi,
        direction_sd=0.14,
        speed_sd=0.5,
    )
    return [infer.Observe("delta_v1", d1, SD1), runout]


def run_calibration(k: int, seed: int, *, n: int = 30_000, flags: Optional[list] = None, evidence: str = "dv") -> dict:
    """Posterior CDF at the truth of v1 and v2 for ``k`` synthetic crashes; each run's
    ``Posterior.flags()`` appended to ``flags``. ``evidence``: "dv" (the recorder's ΔV_1 and
    ΔV_2) or "runout" (ΔV_1 and vehicle 2's run-out, :func:`runout_evidence`)."""
    from crashmc import infer

    truths = draw_truths(k, seed)
    rng = np.random.default_rng(seed)
    ranks: dict[str, list[float]] = {"v1": [], "v2": []}
    for j in range(k):
        if evidence == "runout":
            ev = runout_evidence(truths, j, rng)
        else:
            d1 = truths["delta_v1"][j] + SD1 * rng.standard_normal()
            d2 = truths["delta_v2"][j] + SD2 * rng.standard_normal()
            ev = [infer.Observe("delta_v1", d1, SD1), infer.Observe("delta_v2", d2, SD2)]
        post = infer.run("crash3", example_inputs(), ev, n=n, seed=seed * 100_003 + j, warn=False)
        for name in ranks:
            ranks[name].append(post.cdf(name, truths[name][j]))
        if flags is not None:
            flags.append(post.flags())
    return {name: np.asarray(v) for name, v in ranks.items()}


def coverage(ranks: dict) -> dict:
    out = {}
    for name, u in ranks.items():
        for level in LEVELS:
            inside = float(np.mean(np.abs(u - 0.5) < level / 2))
            out[(name, level)] = (inside, math.sqrt(level * (1 - level) / len(u)))
    return out


def rank_figure(ranks: dict, bins: int = 20):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(ranks), figsize=(8, 3.2), constrained_layout=True)
    for ax, (name, u) in zip(np.atleast_1d(axes), ranks.items()):
        k = len(u)
        ax.hist(u, bins=bins, range=(0, 1), color="C0", alpha=0.8, edgecolor="white")
        mean = k / bins
        sd = math.sqrt(k * (1 / bins) * (1 - 1 / bins))
        ax.axhspan(mean - 3 * sd, mean + 3 * sd, color="0.85", zorder=0, label="uniform ± 3 sd")
        ax.axhline(mean, color="0.4", lw=1)
        ax.set_xlabel(f"posterior CDF of the true {name}")
        ax.set_ylabel("synthetic crashes")
        ax.set_title(f"rank histogram, {name} ({k} crashes)")
        ax.legend(loc="upper right", fontsize=7)
    from crashmc.figures import keep_footer_strip

    keep_footer_strip(fig)
    return fig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python tools/calibration.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--truths", type=int, default=500)
    p.add_argument("--samples", type=int, default=200_000, help="model evaluations per reconstruction")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--out", default=None, help="folder for the rank histogram figure")
    p.add_argument("--evidence", choices=("dv", "runout"), default="dv", help="ΔV_1 and ΔV_2, or ΔV_1 and vehicle 2's run-out")
    a = p.parse_args(argv)
    flags: list = []
    ranks = run_calibration(a.truths, a.seed, n=a.samples, flags=flags, evidence=a.evidence)
    what = f"ΔV_1 ± {SD1} m/s, ΔV_2 ± {SD2} m/s" if a.evidence == "dv" else f"ΔV_1 ± {SD1} m/s, vehicle 2's run-out"
    print(f"{a.truths} synthetic crashes (crash3 illustrative prior, {what}), {a.samples:,} evaluations each, seed {a.seed}")
    counts: dict = {}
    for f in flags:
        for name in f:
            counts[name] = counts.get(name, 0) + 1
    flagged = sum(1 for f in flags if set(f) - {"degenerate"})
    print(f"flagged (false alarms): {flagged} of {len(flags)}; flags set: {counts or 'none'}")
    print(f"{'speed':<6}{'interval':>10}{'coverage':>10}{'binomial sd':>13}{'|dev|/sd':>10}")
    for (name, level), (inside, sd) in coverage(ranks).items():
        print(f"{name:<6}{level:>10.0%}{inside:>10.3f}{sd:>13.3f}{abs(inside - level) / sd:>10.2f}")
    if a.out:
        from crashmc import __version__
        from crashmc.figures import save

        fig = rank_figure(ranks)
        for path in save(fig, a.out, "calibration_ranks", version=__version__, case="illustrative crash3 prior", seed=a.seed):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
