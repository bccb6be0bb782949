"""What every figure shares: matplotlib on the Agg backend, the vehicles' colours, unit labels
as they read on a figure, and :func:`save` (PNG and SVG with the provenance)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crashmc import units

#: vehicle 1's and vehicle 2's colours on every figure
COLORS = ("tab:blue", "tab:orange")


def _plt():
    """pyplot, on the file-only Agg backend unless a backend was already chosen (pyplot
    imported, as in a notebook's inline backend, or MPLBACKEND set): figures are written to
    files by default and still show inline in Jupyter."""
    import os
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _pretty(label: str) -> str:
    """A unit label as it reads on a figure: lbf·ft, in², √N."""
    label = label.replace("*", "·").replace("^2", "²")
    if "··0.5" in label:
        unit, _, rest = label.partition("··0.5")
        label = f"√{unit}{rest}"
    return label


def _unit(kind: str, system: str) -> tuple[float, str]:
    """(SI value of one display unit, its label as printed on figures)."""
    factor, label = units.display_unit(kind, system)
    return factor, _pretty(label)


def _f(x) -> float:
    """A scalar from a scalar or a one-element array (result records hold arrays)."""
    return float(np.asarray(x, dtype=float).reshape(-1)[0])


def _outline(width, a, b):
    return np.array([[-width / 2, -b], [width / 2, -b], [width / 2, a], [-width / 2, a], [-width / 2, -b]])


def save(fig, folder, name: str, *, version: str, case: str, seed=None, samples=None) -> list[Path]:
    """Writes ``name``.png and ``name``.svg with the provenance in a footer and metadata."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    prov = (
        f"crashmc {version} | case {case}"
        + (f" | seed {seed}" if seed is not None else "")
        + (f" | {samples:,} samples" if samples is not None else "")
    )
    fig.text(0.995, 0.003, prov, ha="right", va="bottom", fontsize=6, color="0.4")
    paths = []
    for ext, meta in (
        ("png", {"Software": f"crashmc {version}", "Description": prov}),
        ("svg", {"Creator": f"crashmc {version}", "Description": prov}),
    ):
        p = d / f"{name}.{ext}"
        tmp = d / f".{name}.tmp.{ext}"
        try:
            fig.savefig(tmp, format=ext, dpi=130, metadata=meta)
            tmp.replace(p)
        finally:
            tmp.unlink(missing_ok=True)  # left only if saving failed
        paths.append(p)
    _plt().close(fig)
    return paths
