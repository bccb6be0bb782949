"""Figures of a reconstruction (:mod:`crashmc.infer`): prior and posterior densities of the
pre-impact speeds, a corner plot of the main quantities, and the evidence checks."""

from __future__ import annotations

import numpy as np

from crashmc.figures._common import _plt

__all__ = ["checks", "corner", "keep_footer_strip", "speeds"]


def keep_footer_strip(fig) -> None:
    """Keeps the bottom strip of a constrained-layout figure free for the provenance footer
    that :func:`crashmc.figures.save` writes."""
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.set(rect=(0, 0.035, 1, 0.965))


def _si(name: str):
    return "m/s", float


def speeds(post, names=("v1", "v2"), display=None):
    """Prior and posterior densities of both pre-impact speeds; ``display(name)`` gives the
    unit label and the map from SI (default m/s)."""
    display = display or _si
    plt = _plt()
    fig, axes = plt.subplots(1, len(names), figsize=(8.5, 3.6), constrained_layout=True)
    for ax, name in zip(np.atleast_1d(axes), names):
        unit, conv = display(name)
        f = np.vectorize(conv, otypes=[float])
        x_si, xp_si = post._column(name), post._prior[:, post._col[name]]
        lo, hi = np.nanpercentile(np.r_[xp_si, x_si], [0.5, 99.5])
        edges_si = np.linspace(lo, hi, 81)
        edges = f(edges_si)
        xp = f(xp_si)
        ax.hist(xp[np.isfinite(xp)], bins=edges, density=True, histtype="step", color="0.5", lw=1.3, label="prior")
        # the posterior's mass per bin from its cdf: the weighted engine's histograms of every
        # proposal where it follows the quantity, the weighted draws otherwise
        mass = np.diff([post.cdf(name, e) for e in edges_si])
        ax.stairs(mass / max(mass.sum(), 1e-300) / np.diff(edges), edges, fill=True, color="C0", alpha=0.45, label="posterior")
        q = f(post.quantile(name, [0.05, 0.5, 0.95]))
        for v, ls in zip(q, (":", "-", ":")):
            ax.axvline(v, color="C0", ls=ls, lw=1)
        ax.set_xlabel(f"{name} ({unit})")
        ax.set_ylabel(f"density (1/({unit}))")
        ax.set_title(f"{name}: posterior 5/50/95 % = {q[0]:.1f} / {q[1]:.1f} / {q[2]:.1f} {unit}", fontsize=9)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    keep_footer_strip(fig)
    return fig


def corner(post, names=None, k: int = 4000, seed: int = 0, display=None):
    """Pairwise posterior scatter (equally weighted resample of ``k``) and marginals;
    ``display(name)`` gives each quantity's unit label and map from SI (default SI)."""
    plt = _plt()
    if names is None:
        cand = ["v1", "v2", "delta_v1", "delta_v2", "pdof_x", "e", "theta_e", "theta_n", "energy_loss", "energy"]
        names = []
        for n in cand:
            if n in post._col and np.isfinite(post._column(n)).any() and np.nanstd(post._column(n)) > 0 and len(names) < 6:
                names.append(n)
    s = post.samples(k, seed=seed)
    labels = {n: n for n in names}
    if display is not None:
        for n in names:
            unit, conv = display(n)
            s[n] = np.vectorize(conv, otypes=[float])(s[n])
            labels[n] = f"{n} ({unit})" if unit else n
    d = len(names)
    fig, axes = plt.subplots(d, d, figsize=(1.7 * d + 1, 1.7 * d + 1), constrained_layout=True)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            ax = axes[i, j]
            if j > i:
                ax.axis("off")
                continue
            if i == j:
                ax.hist(s[a][np.isfinite(s[a])], bins=40, color="C0", alpha=0.7)
                ax.set_yticks([])
            else:
                ax.plot(s[b], s[a], ".", ms=1, alpha=0.3, color="C0")
            if i == d - 1:
                ax.set_xlabel(labels[b], fontsize=8)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(labels[a], fontsize=8)
            elif j > 0:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=6)
    fig.suptitle("posterior" if display is not None else "posterior (SI units: m/s, rad, J)", fontsize=9)
    keep_footer_strip(fig)
    return fig


def checks(post):
    """Where each observation falls in its posterior (and prior) predictive distribution."""
    plt = _plt()
    cs = post.checks
    fig, ax = plt.subplots(figsize=(7.5, 0.5 * len(cs) + 1.6), constrained_layout=True)
    y = np.arange(len(cs))
    ax.axvspan(0, 0.01, color="C3", alpha=0.15)
    ax.axvspan(0.99, 1, color="C3", alpha=0.15, label="contradiction (flagged)")
    ax.scatter([c.prior_quantile for c in cs], y, marker="o", facecolors="none", edgecolors="0.4", label="prior predictive")
    ax.scatter(
        [c.quantile for c in cs], y, marker="D", color=["C3" if c.flagged else "C0" for c in cs], label="posterior predictive"
    )
    ax.set_yticks(y, [f"{c.item}: {c.quantity}" for c in cs], fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.7, len(cs) - 0.3)
    ax.invert_yaxis()
    ax.set_xlabel("quantile of the observation in the predictive distribution")
    ax.set_title(
        f"evidence checks (ESS {post.ess:,.0f}, log evidence {post.log_evidence:.2f} ± {post.log_evidence_se:.2f})", fontsize=9
    )
    ax.legend(fontsize=7, loc="lower right")
    keep_footer_strip(fig)
    return fig
