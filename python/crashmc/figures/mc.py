"""Monte Carlo figures: distributions of a study's tracked outputs (:func:`mc_histograms`)
and Sobol' indices (:func:`sensitivity`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

import numpy as np

from crashmc.figures._common import COLORS, _plt, _unit
from crashmc.status import Status

__all__ = ["mc_histograms", "sensitivity"]

_SPEED_PAIRS = (("delta_v1", "delta_v2"), ("v1", "v2"))


def _output_kind(name: str) -> tuple[str, str]:
    """(display kind, description) of a tracked Monte Carlo output."""
    if name.startswith("delta_v"):
        return "speed", "ΔV"
    if name in ("v1", "v2"):
        return "speed", "pre-impact speed"
    if name.startswith("bes"):
        return "speed", "barrier equivalent speed"
    if name.startswith("closing_speed"):
        return "speed", "closing speed along the force line"
    if "_after" in name and name[:2] in ("v1", "v2"):
        return ("speed", "post-impact velocity, " + name[2:3] + " component") if name[2] in "xy" else ("speed", name)
    if name.startswith("omega"):
        return "yaw_rate", "post-impact yaw rate"
    if name.startswith("energy"):
        return "energy", {
            "energy_loss": "energy dissipated",
            "energy1": "crush energy, vehicle 1",
            "energy2": "crush energy, vehicle 2",
        }.get(name, "crush energy")
    if name.startswith("pdof"):
        return "angle", "PDOF_x (impulse direction on vehicle 1)"
    return "dimensionless", name


def _num(x: float) -> str:
    """Three or four significant figures, no exponent for ordinary values."""
    return f"{x:,.1f}" if abs(x) >= 10 else f"{x:.2f}"


def _vehicle(name: str) -> Optional[str]:
    for tag in ("1", "2"):
        if name.endswith(tag) or name.startswith(f"v{tag}") or f"{tag}_" in name:
            return tag
    return None


def _default_panels(result) -> list[tuple[str, ...]]:
    tracked = set(result.outputs)
    panels: list[tuple[str, ...]] = [p for p in _SPEED_PAIRS if set(p) <= tracked]
    if ("v1", "v2") not in panels:  # a momentum study: the speeds are inputs, show what it dissipates
        for extra in (("energy_loss",), ("energy",)):
            if set(extra) <= tracked:
                panels.append(extra)
                break
    if not panels:
        panels = [(o,) for o in result.outputs[:2]]
    return panels


def _status_line(result) -> str:
    """The statuses other than OK, with what happened to them."""
    plan = getattr(result, "_plan", None)
    accept = set(getattr(plan, "accept", (Status.OK, Status.ILL_CONDITIONED)))
    accept_speeds = set(getattr(plan, "accept_speeds", (Status.OK,)))
    parts = []
    for name, count in result.status_counts.items():
        if not count or name == "ok":
            continue
        code = Status[name.upper()]
        if code in accept and code not in accept_speeds:
            how = "in the ΔV histograms, left out of the speed statistics"
        elif code in accept:
            how = "in the histograms"
        else:
            how = "left out of the histograms"
        parts.append(f"{name} {count:,} ({how})")
    return "flagged: " + "; ".join(parts) if parts else "no sample flagged"


def mc_histograms(
    result, outputs: Optional[Sequence[Sequence[str]]] = None, system: str = "us", level: float = 0.90, bins: int = 80
):
    """One panel per group of outputs (vehicles 1 and 2 overlaid), the ``level`` credible
    interval shaded and the median dashed; the legend gives each output's median and
    interval. ``outputs`` (a sequence of pairs or single names) defaults to what the study
    tracks: the ΔV pair, the pre-impact speed pair where tracked (crash3, energy), and the
    dissipated energy of a momentum study (whose speeds are inputs).

    A histogram counts only the samples with a full result (``result.count(name)`` of
    ``result.n``); each panel's title says how many, and the figure's title lists the flagged
    statuses and whether they entered the histograms. Histograms are rebinned from the
    exact fine histograms of the run."""
    plt = _plt()
    panels = _default_panels(result) if outputs is None else [tuple([p] if isinstance(p, str) else p) for p in outputs]
    tracked = set(result.outputs)
    missing = [o for p in panels for o in p if o not in tracked]
    if missing:
        raise KeyError(f"{', '.join(map(repr, missing))} not tracked by this study; tracked: {', '.join(result.outputs)}")
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 5.0), squeeze=False)
    for ax, group in zip(axes[0], panels):
        kind, what = _output_kind(group[0])
        factor, label = _unit(kind, system)
        counts_txt = []
        points = []  # outputs without spread (constant inputs): drawn as a line, not a histogram
        for j, name in enumerate(group):
            color = COLORS[j % 2] if len(group) > 1 else "tab:green"
            veh = _vehicle(name) if len(group) > 1 else None
            tag = f"vehicle {veh}" if veh else what
            n_valid = result.count(name)
            counts_txt.append(f"{n_valid:,}")
            counts, edges = result.histogram(name)
            if counts.sum() == 0 or n_valid == 0:
                ax.plot([], [], color=color, label=f"{tag}: no sample with a full result")
                continue
            lo, hi = result.credible_interval(name, level)
            med = result.quantile(name, 0.5)
            if result.max(name) - result.min(name) <= 1e-6 * max(abs(med), 1e-300):
                ax.axvline(
                    med / factor, color=color, lw=2.5, label=f"{tag}: every sample {_num(med / factor)} {label} (no spread)"
                )
                points.append(med / factor)
                continue
            group_by = max(1, counts.size // bins)
            c = counts[: counts.size // group_by * group_by].reshape(-1, group_by).sum(1)
            e = edges[: c.size * group_by + 1 : group_by]
            keep = np.flatnonzero(c)
            lo_i, hi_i = keep[0], keep[-1] + 1
            widths = np.diff(e)[lo_i:hi_i] / factor
            dens = c[lo_i:hi_i] / c.sum() / widths
            ax.stairs(dens, e[lo_i : hi_i + 1] / factor, color=color, fill=True, alpha=0.30)
            ax.stairs(
                dens,
                e[lo_i : hi_i + 1] / factor,
                color=color,
                label=f"{tag}: median {_num(med / factor)}, {level:.0%} interval "
                f"{_num(lo / factor)} – {_num(hi / factor)} {label}",
            )
            ax.axvspan(lo / factor, hi / factor, color=color, alpha=0.10)
            ax.axvline(med / factor, color=color, lw=1.5, ls="--")
        if points and len(points) == len(group):
            mid, half = 0.5 * (min(points) + max(points)), max(0.5 * (max(points) - min(points)), 0.02 * abs(max(points)), 1e-9)
            ax.set_xlim(mid - 1.6 * half, mid + 1.6 * half)
            ax.set_yticks([])
        else:
            ax.set_ylim(0, ax.get_ylim()[1] * 1.05)
        ax.ticklabel_format(axis="x", useOffset=False, style="plain")
        ax.set_xlabel(f"{what} ({label})" if label else what)
        ax.set_ylabel(f"probability density (1/{label})" if label else "probability density")
        samples = counts_txt[0] if len(set(counts_txt)) == 1 else " and ".join(counts_txt)
        ax.set_title(f"{what}: {samples} of {result.n:,} samples with a full result", fontsize=10)
        ax.legend(fontsize=9, loc="upper center", bbox_to_anchor=(0.5, -0.15), frameon=False)
        ax.grid(alpha=0.25)
    fig.suptitle(
        f"{result.model} Monte Carlo, {result.n:,} samples: histograms count only the samples with a full "
        f"result; median dashed, {level:.0%} interval shaded\n{_status_line(result)}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def sensitivity(indices, output: str):
    """Sobol' first-order and total indices of ``output`` with their confidence intervals."""
    plt = _plt()
    order = np.argsort(-indices.ST[output])
    names = [indices.groups[i] for i in order]
    y = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(names) + 1.5))
    ax.barh(y - 0.2, indices.S1[output][order], 0.4, xerr=indices.S1_conf[output][order], label="first order S1")
    ax.barh(y + 0.2, indices.ST[output][order], 0.4, xerr=indices.ST_conf[output][order], label="total ST")
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set_xlabel("Sobol' index (share of variance)")
    ax.set_title(f"what drives {output}")
    ax.legend()
    fig.tight_layout()
    return fig
