"""Both methods at once: crush profiles (the energy method's evidence) and run-out to rest
(the momentum method's) constraining the pre-impact speeds together.

ILLUSTRATIVE ONLY: the vehicles, profiles and stiffness are those of the illustrative crash3
study (``crashmc.mc.example``); the run-out evidence is simulated from a chosen "true" crash
whose energy loss equals the profiles' nominal crush energy. No real collision.

    python tools/infer_example.py [--samples 1000000] [--seed 1] [--out DIR]

prints prior and posterior of v1, v2 under crush energy alone, run-out alone and both, and
writes the side-by-side density figure.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Optional

import numpy as np

import crashmc
from crashmc import mc
from crashmc.mc.example import example_inputs
from crashmc.units import G

DRAG = 0.70
#: the true crash's speed ratio v2 / v1 (scaled so that its energy loss is the crush energy)
RATIO = 0.8


def prior() -> dict:
    ex = example_inputs()
    return dict(
        m1=ex["m1"],
        m2=ex["m2"],
        k1=ex["k1"],
        k2=ex["k2"],
        x1=0.0,
        y1=1.6,
        x2=0.1,
        y2=1.5,
        theta=ex["theta"],
        v1=mc.Uniform(2.0, 30.0),
        v2=mc.Uniform(2.0, 30.0),
        theta_n=mc.Normal(0.4, 0.1),
        e=ex["e"],
        omega2=ex["omega2"],
    )


def _centre(v) -> float:
    """A prior's nominal value: a normal's mean (truncated ones too) or the constant."""
    return float(v.mean) if isinstance(v, (mc.Normal, mc.TruncatedNormal)) else float(v)


def truth() -> dict:
    """The true crash: nominal inputs, speeds (v, RATIO v) with the energy loss of the nominal crush."""
    p, ex = prior(), example_inputs()
    nominal = {k: _centre(p[k]) for k in ("m1", "m2", "k1", "k2", "x1", "y1", "x2", "y2", "theta", "theta_n", "e")}
    stiffness = {}
    for i in (1, 2):
        line = ex[(f"A{i}", f"B{i}")]
        s = crashmc.stiffness_from_barrier(line.mass, _centre(line.first), _centre(line.second), line.width)
        stiffness.update({f"A{i}": float(s.A), f"B{i}": float(s.B)})
    kw: dict[str, Any] = {k: nominal[k] for k in ("m1", "m2", "k1", "k2", "theta", "e")}
    kw.update({k: _centre(ex[k]) for k in ("width1", "a1", "b1", "width2", "a2", "b2", "theta_e")}, **stiffness)
    c3 = crashmc.crash3(
        np.asarray(ex["depths1"].mean),
        np.asarray(ex["positions1"].mean),
        np.asarray(ex["depths2"].mean),
        np.asarray(ex["positions2"].mean),
        face1="front",
        face2="front",
        **kw,
    )
    target = float(c3.energy)

    def solve(v):
        return crashmc.momentum(
            nominal["m1"],
            nominal["m2"],
            nominal["k1"],
            nominal["k2"],
            nominal["x1"],
            nominal["y1"],
            nominal["x2"],
            nominal["y2"],
            nominal["theta"],
            v,
            RATIO * v,
            theta_n=nominal["theta_n"],
            e=nominal["e"],
        )

    v = 10.0 * math.sqrt(target / float(solve(10.0).energy_loss))
    r = solve(v)
    out = dict(nominal, v1=v, v2=RATIO * v, crush_energy=target)
    for i in (1, 2):
        vx, vy = float(getattr(r, f"v{i}x_after")), float(getattr(r, f"v{i}y_after"))
        out[f"speed{i}"] = math.hypot(vx, vy)
        out[f"direction{i}"] = math.atan2(-vx, vy)
        out[f"distance{i}"] = out[f"speed{i}"] ** 2 / (2 * DRAG * G)
    return out


def crush_evidence(label: Optional[str] = "crush profiles"):
    """Both illustrative profiles' crush energy with their barrier-test stiffness lines and a
    10 % model error (``label`` None: the item's default label)."""
    from crashmc import infer

    ex = example_inputs()
    return infer.CrushEnergy(
        ex["depths1"],
        ex["positions1"],
        ex["depths2"],
        ex["positions2"],
        {("A1", "B1"): ex[("A1", "B1")], ("A2", "B2"): ex[("A2", "B2")]},
        rel_sd=0.10,
        label=label,
    )


def evidence(t: dict) -> dict:
    crush = crush_evidence()
    runouts = [
        crashmc.infer.RunOut(
            i,
            distance=mc.TruncatedNormal(round(t[f"distance{i}"], 1), 0.5, lo=0.0, hi=50.0),
            drag=mc.Normal(DRAG, 0.05),
            direction=round(t[f"direction{i}"], 2),
            direction_sd=0.10,
            speed_sd=0.5,
            label=f"run-out {i}",
        )
        for i in (1, 2)
    ]
    return {"crush energy": [crush], "run-out": runouts, "both": [crush, *runouts]}


def run_all(n: int, seed: int):
    from crashmc import infer

    t = truth()
    return t, {name: infer.run("momentum", prior(), ev, n=n, seed=seed, warn=False) for name, ev in evidence(t).items()}


def figure(t, posts):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True)
    for ax, name in zip(axes, ("v1", "v2")):
        edges = np.linspace(0, 32, 129)
        ax.plot([2, 2, 30, 30], [0, 1 / 28, 1 / 28, 0], color="0.6", label="prior (uniform 2-30 m/s)")
        for (label, p), c in zip(posts.items(), ("C1", "C2", "C0")):
            s = p.samples(resample=False)
            ax.hist(
                s[name],
                bins=edges,
                weights=s["weight"],
                density=True,
                histtype="step" if label != "both" else "stepfilled",
                alpha=1.0 if label != "both" else 0.35,
                color=c,
                lw=1.4,
                label=label,
            )
        ax.axvline(t[name], color="k", ls="--", lw=1, label="true (simulated)")
        ax.set_xlabel(f"{name} (m/s)")
        ax.set_ylabel("density (1/(m/s))")
        ax.set_title(f"pre-impact speed {name}")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("crush energy (energy method) and run-out (momentum) together — illustrative", fontsize=10)
    from crashmc.figures import keep_footer_strip

    keep_footer_strip(fig)
    return fig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python tools/infer_example.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    t, posts = run_all(a.samples, a.seed)
    print(
        f"true (simulated) crash: v1 = {t['v1']:.2f} m/s, v2 = {t['v2']:.2f} m/s, crush energy {t['crush_energy'] / 1e3:.1f} kJ; "
        f"run-outs {t['distance1']:.1f} m and {t['distance2']:.1f} m at drag {DRAG}"
    )
    print(f"{'evidence':<14}{'speed':<6}{'5%':>8}{'50%':>8}{'95%':>8}{'90% width':>11}{'ESS':>9}{'log Z':>9}")
    for name, post in posts.items():
        for v in ("v1", "v2"):
            q = post.quantile(v, [0.05, 0.5, 0.95])
            print(
                f"{name:<14}{v:<6}"
                + "".join(f"{x:>8.2f}" for x in q)
                + f"{q[2] - q[0]:>11.2f}{post.ess:>9.0f}{post.log_evidence:>9.2f}"
            )
    if a.out:
        from crashmc import __version__
        from crashmc.figures import save

        for path in save(
            figure(t, posts),
            a.out,
            "both_methods",
            version=__version__,
            case="illustrative (tools/infer_example.py)",
            seed=a.seed,
            samples=a.samples,
        ):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
