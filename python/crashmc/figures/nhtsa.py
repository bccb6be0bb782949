"""Figures of an NHTSA crash test (docs/model.md §12), as ``crashmc nhtsa --out`` and the
validation report draw them: filtered pulses per sensor, the barrier force against time and
against dynamic crush with the fitted stiffness lines, and the measured crush profiles.

The crash-test modules are imported when a figure is drawn, so that importing
:mod:`crashmc.figures` does not load :mod:`crashmc.nhtsa`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

import crashmc
from crashmc import units
from crashmc.figures._common import _plt, save

if TYPE_CHECKING:
    from crashmc.nhtsa.reader import CrashTest

__all__ = ["crash_test_figures"]


def crash_test_figures(test: CrashTest, res: dict, folder, *, system: str = "si", prefix: str = "") -> list:
    """The test's figures (PNG and SVG via :func:`crashmc.figures.save`): filtered acceleration and
    velocity pulses per sensor, barrier force against time and against dynamic crush with the
    fitted stiffness lines, the crush profiles. ``res`` is
    :func:`crashmc.nhtsa.analysis.analyze`'s result for ``test``."""
    from crashmc.nhtsa.analysis import frame_text
    from crashmc.nhtsa.case_export import DISPLAY
    from crashmc.nhtsa.reader import sae_to_model
    from crashmc.nhtsa.signals import cfc_filter

    plt = _plt()

    obj = res["_objects"]
    sp_f, sp_l = DISPLAY[system]["speed"]
    ln_f, ln_l = DISPLAY[system]["length"]
    fo_f, fo_l = DISPLAY[system]["force"]
    paths = []
    tag = f"NHTSA {test.number}"
    nveh = len(test.vehicles)
    fig, axes = plt.subplots(2, nveh, figsize=(6.2 * nveh, 6.4), squeeze=False, sharex=True)
    for j, veh in enumerate(test.vehicles):
        dv = obj["delta_v"][veh.number]
        for s in dv.sensors:
            # the SAE channels in crashmc's frame (x right = y_SAE, y forward = x_SAE), as the text and JSON
            dt = s.time[1] - s.time[0]
            acc_x, acc_y = sae_to_model(cfc_filter(s.ax, dt, 60.0) / units.G, cfc_filter(s.ay, dt, 60.0) / units.G)
            dv_x, dv_y = sae_to_model(s.dvx / sp_f, s.dvy / sp_f)
            axes[0, j].plot(s.time * 1e3, acc_y, lw=0.9, label=f"{s.label} y forward")
            axes[1, j].plot(s.time * 1e3, dv_y, lw=0.9, label=f"{s.label} y forward")
            if s.channels[1]:
                axes[0, j].plot(s.time * 1e3, acc_x, lw=0.8, ls="--", label=f"{s.label} x right")
                axes[1, j].plot(s.time * 1e3, dv_x, lw=0.8, ls="--", label=f"{s.label} x right")
        axes[0, j].set_title(f"vehicle {veh.number}: acceleration, CFC 60 (crashmc axes: x right, y forward)", fontsize=9)
        axes[0, j].set_ylabel("acceleration (g)")
        axes[1, j].set_title(f"vehicle {veh.number}: ΔV, CFC 180\n{frame_text(dv.frame, veh.number)}", fontsize=8)
        axes[1, j].set_ylabel(f"ΔV ({sp_l})")
        axes[1, j].set_xlabel("time from contact (ms)")
        for ax in axes[:, j]:
            ax.axvline(0, color="0.6", lw=0.6)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="best")
            ax.set_xlim(-10, dv.time[-1] * 1e3)
    fig.suptitle(f"{tag}: filtered pulses per sensor", fontsize=10)
    fig.tight_layout()
    paths += save(fig, folder, f"{prefix}nhtsa_{test.number}_pulses", version=crashmc.__version__, case=tag)
    bp = obj["barrier"]
    if bp is not None:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        a1.plot(bp.time * 1e3, bp.force / fo_f, lw=1.0)
        a1.set_xlabel("time from contact (ms)")
        a1.set_ylabel(f"barrier force ({fo_l})")
        a1.set_title(f"barrier force, {len(bp.cells)} load cells, CFC 60", fontsize=9)
        a1.set_xlim(-10, min(bp.time[-1], 0.2) * 1e3)
        a1.grid(alpha=0.3)
        k = int(np.argmax(bp.crush))
        after = np.nonzero((np.arange(bp.time.size) > k) & (bp.force < 0.02 * bp.peak_force))[0]
        end = int(after[0]) if after.size else bp.time.size - 1
        post = (bp.time >= 0) & (np.arange(bp.time.size) <= end)  # contact to separation
        a2.plot(
            bp.crush[post] / ln_f, bp.force[post] / fo_f, lw=1.0, color="k", label="measured (load cells), contact to separation"
        )
        L = test.vehicle(1).crush.width
        xs = np.linspace(0, bp.max_dynamic_crush, 50)
        shown = set()
        for s in obj["stiffness"].get(1, []):
            key = s.method
            if key in shown and s.method != "load_cell_fit":
                continue
            if (
                s.b0 is not None
                and abs(s.b0 - 5 * units.MPH) > 1e-9
                and any(abs(t.b0 - 5 * units.MPH) < 1e-9 for t in obj["stiffness"][1] if t.b0)
            ):
                continue
            shown.add(key)
            lab = s.method + (f" (b0 {s.b0 / units.MPH:.0f} mph)" if s.b0 is not None else "")
            a2.plot(xs / ln_f, L * (s.A + s.B * xs) / fo_f, lw=1.0, ls="--", label=f"L(A + B x): {lab}")
        cres = test.vehicle(1).crush
        if cres.average:
            a2.axvline(cres.average / ln_f, color="0.5", lw=0.8, ls=":", label="residual crush, average")
        a2.set_xlabel(f"dynamic crush ({ln_l})")
        a2.set_ylabel(f"barrier force ({fo_l})")
        a2.set_title("force against dynamic crush, with stiffness lines", fontsize=9)
        a2.grid(alpha=0.3)
        a2.legend(fontsize=6.5, loc="upper left")
        fig.suptitle(f"{tag}: barrier", fontsize=10)
        fig.tight_layout()
        paths += save(fig, folder, f"{prefix}nhtsa_{test.number}_barrier", version=crashmc.__version__, case=tag)
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for veh in test.vehicles:
        c = veh.crush
        if not c.complete:
            continue
        ax.plot(c.positions / ln_f, np.asarray(c.depths) / ln_f, marker="o", label=f"vehicle {veh.number} (C1 … C6)")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.invert_yaxis()
    ax.set_xlabel(f"position along the crush width, from C1 ({ln_l})")
    ax.set_ylabel(f"residual crush ({ln_l})")
    ax.set_title(f"{tag}: measured crush profiles", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths += save(fig, folder, f"{prefix}nhtsa_{test.number}_crush", version=crashmc.__version__, case=tag)
    return paths
