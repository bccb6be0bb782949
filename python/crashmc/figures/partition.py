"""The §8 energy partition: the six branch energies and the dissipated energy against sigma1
(docs/model.md §8), and the thesis's example of it."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from crashmc import units
from crashmc.figures._common import COLORS, _plt, _unit
from crashmc.impact import nondimensional, partition_scale

__all__ = ["THESIS_EXAMPLE", "energy_partition", "energy_partition_thesis_example"]

#: The thesis's example of the energy partition (its Fig 3-1): identical 3500 lb vehicles with
#: k = h = 4 ft (h̄ = 1), dissipated energy E_R = 10,000 lbf·ft, sigma1 from -2 to 1.
THESIS_EXAMPLE: dict[str, Any] = dict(weight_lb=3500.0, k_ft=4.0, h_ft=4.0, energy_lbfft=10_000.0, sigma1=(-2.0, 1.0))

_BRANCHES = (
    ("energy1p", "vehicle 1, point P", COLORS[0], "-"),
    ("energy2p", "vehicle 2, point P", COLORS[1], "-"),
    ("energy1", "vehicle 1, translation", COLORS[0], "--"),
    ("energy2", "vehicle 2, translation", COLORS[1], "--"),
    ("energy1_omega", "vehicle 1, rotation", COLORS[0], ":"),
    ("energy2_omega", "vehicle 2, rotation", COLORS[1], ":"),
)


def energy_partition(
    m2_over_m1: float,
    hbar1: float,
    hbar2: float,
    e: float,
    sigma1=None,
    *,
    energy: Optional[float] = None,
    system: str = "us",
    title: Optional[str] = None,
):
    """The six §8 branch energies and the dissipated energy against sigma1.

    Normalization: every energy is divided by the dissipated energy E_R, so the dissipated
    line is 1; given ``energy`` = E_R (J), they are multiplied by it and drawn in the display
    unit of ``system``, the dissipated line then being E_R. With ΔĒ the values of
    :func:`crashmc.nondimensional` (units of m1 s_before²), the plotted quantity is

        ΔE / E_R = ΔĒ / (½ M̄eff (1 - e²))

    because E_R = ½ M_eff (1 - e²) s_before² (§4). (In units of ½ m1 s_before², the kinetic
    energy of vehicle 1 at the closing speed, the same energies are 2 ΔĒ.) With e = 1 nothing
    is dissipated and the energies are drawn in units of m1 s_before² instead.

    ``sigma1``: vehicle 1's P velocity along f before impact in units of the closing speed
    (default -2..1, the thesis's range)."""
    plt = _plt()
    s = np.linspace(-2.0, 1.0, 301) if sigma1 is None else np.asarray(sigma1, dtype=float)
    r = nondimensional(m2_over_m1, hbar1, hbar2, e, s)
    scale = partition_scale(m2_over_m1, hbar1, hbar2, e)
    if scale > 0:
        if energy is None:
            mult, ylabel = 1.0 / scale, "energy given up / dissipated energy E_R\n(= ΔĒ / (½ M̄eff (1 − e²)), ΔĒ in m1 s_before²)"
        else:
            efac, elab = _unit("energy", system)
            mult = energy / efac / scale
            ylabel = f"energy given up ({elab})\n(= E_R · ΔĒ / (½ M̄eff (1 − e²)), ΔĒ in m1 s_before²)"
    else:
        mult, ylabel = 1.0, "energy given up (units of m1 s_before²)"
    from matplotlib.ticker import StrMethodFormatter

    fig, ax = plt.subplots(figsize=(11.5, 5.4))
    for name, lab, col, ls in _BRANCHES:
        # vehicle 1 drawn wider underneath: where the two vehicles' branches coincide
        # (identical vehicles) both colours stay visible
        ax.plot(s, np.asarray(getattr(r, name)) * mult, label=lab, color=col, ls=ls, lw=3.0 if "1" in name else 1.4)
    ax.plot(s, np.asarray(r.energy_loss) * mult, "k", lw=2.2, label="dissipated (sum of the P branches)")
    ax.yaxis.set_major_formatter(StrMethodFormatter("{x:,.6g}"))
    legend_at = 1.01
    if scale > 0 and energy is not None:
        er = energy / _unit("energy", system)[0]
        sec = ax.secondary_yaxis("right", functions=(lambda y: y / er, lambda y: y * er))
        sec.set_ylabel("/ E_R")
        legend_at = 1.09
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlim(s.min(), s.max())
    ax.set_xlabel("sigma1: vehicle 1's P velocity along f before impact (units of the closing speed; vehicle 2's is sigma1 + 1)")
    ax.set_ylabel(ylabel)
    ax.set_title(title or f"§8 energy partition: M̄2 = {m2_over_m1:g}, h̄1 = {hbar1:g}, h̄2 = {hbar2:g}, e = {e:g}", fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(legend_at, 0.5), frameon=False)  # outside: the lines cross
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def energy_partition_thesis_example(system: str = "us", e: float = 0.0):
    """The thesis's energy-partition figure (its Fig 3-1): identical 3500 lb vehicles,
    k = h = 4 ft (h̄1 = h̄2 = h²/k² = 1), E_R = 10,000 lbf·ft dissipated, sigma1 from -2 to 1;
    energies in the display unit of ``system``, the dissipated line at E_R
    (:func:`energy_partition` states the normalization)."""
    ex = THESIS_EXAMPLE
    hbar = (ex["h_ft"] / ex["k_ft"]) ** 2
    lo, hi = ex["sigma1"]
    s = np.linspace(lo, hi, 301)
    m = ex["weight_lb"]
    title = (
        f"energy partition, the thesis's example: identical {m:,.0f} lb vehicles, k = h = {ex['k_ft']:g} ft "
        f"(h̄ = {hbar:g}), e = {e:g}, E_R = {ex['energy_lbfft']:,.0f} lbf·ft"
    )
    return energy_partition(1.0, hbar, hbar, e, s, energy=ex["energy_lbfft"] * units.LBF_FT, system=system, title=title)
