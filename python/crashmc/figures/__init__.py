"""Figures for reports (matplotlib, the optional ``crashmc[plot]`` extra), one module per family.

* :func:`mc_histograms` (:mod:`.mc`): distributions of a Monte Carlo study's tracked outputs
  (ΔV, and the pre-impact speeds where the study has them), median and credible interval in the
  legend, the number of samples behind each histogram and the flagged statuses in the titles;
  :func:`sensitivity`: Sobol' first-order and total indices;
* :func:`sweep` (:mod:`.sweep`): magnitudes, pre- and post-impact speeds and post-impact headings
  against the force direction theta_e (or the approach angle theta), with the physical band
  shaded and the ill-conditioned, force-from-inside and force-parallel-to-a-face regions marked
  (docs/model.md §9);
* :func:`scene` (:mod:`.scene`): vehicle outlines at impact, crush profiles, contact point,
  impulse line, n-t axes (momentum), labelled velocity arrows before and after with a scale bar;
* :func:`crush_profile` (:mod:`.crush`): one vehicle's crush profile in its body frame,
  crush-area centroid, contact point and the force line at the vehicle's own force angle α (§6);
* :func:`stiffness` (:mod:`.stiffness`): a barrier-test line or crash-energy line with its
  A, B, G (§7);
* :func:`energy_partition` and :func:`energy_partition_thesis_example` (:mod:`.partition`): the
  §8 branch energies against sigma1, scaled so that the dissipated energy is E_R;
* :mod:`.infer`: a reconstruction's prior and posterior speeds, corner plot and evidence checks;
* :func:`crash_test_figures` (:mod:`.nhtsa`): an NHTSA test's pulses, barrier force and crush
  profiles (§12).

Every function takes ``system`` ("us", "si" or "metric") for its axis units
(:func:`crashmc.units.display_unit`) and returns a matplotlib Figure; :func:`save` writes it
as PNG and SVG with the crashmc version, case, seed and sample count in the files' metadata
and in a footer. matplotlib is imported when a figure is drawn, not with this package.
"""

from __future__ import annotations

from crashmc.figures import infer, nhtsa
from crashmc.figures._common import COLORS, save
from crashmc.figures._common import _plt as _plt  # the CLI's report checks with it that matplotlib is installed
from crashmc.figures.crush import crush_profile
from crashmc.figures.infer import keep_footer_strip
from crashmc.figures.mc import mc_histograms, sensitivity
from crashmc.figures.nhtsa import crash_test_figures
from crashmc.figures.partition import THESIS_EXAMPLE, energy_partition, energy_partition_thesis_example
from crashmc.figures.scene import scene
from crashmc.figures.stiffness import stiffness
from crashmc.figures.sweep import BAND_ILL, BAND_INSIDE, BAND_PHYSICAL, BAND_POLE, sweep

__all__ = [
    "BAND_ILL",
    "BAND_INSIDE",
    "BAND_PHYSICAL",
    "BAND_POLE",
    "COLORS",
    "THESIS_EXAMPLE",
    "crash_test_figures",
    "crush_profile",
    "energy_partition",
    "energy_partition_thesis_example",
    "infer",
    "keep_footer_strip",
    "mc_histograms",
    "nhtsa",
    "save",
    "scene",
    "sensitivity",
    "stiffness",
    "sweep",
]
