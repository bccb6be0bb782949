"""Figures (matplotlib, Agg) and the report files the CLI writes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import crashmc  # noqa: E402
from crashmc import cli, mc, plots, workflow  # noqa: E402
from crashmc.mc.example import example_inputs  # noqa: E402


def _png_description(path):
    from PIL import Image

    with Image.open(path) as im:
        assert im.size[0] > 400 and im.size[1] > 300
        return im.info.get("Description", "")


def _check(paths, *expect):
    assert [p.suffix for p in paths] == [".png", ".svg"]
    desc = _png_description(paths[0])
    svg = paths[1].read_text()
    for text in (f"crashmc {crashmc.__version__}", *expect):
        assert text in desc and text in svg, text


def test_all_figures_render_with_provenance(tmp_path):
    r = mc.run("crash3", example_inputs(), n=50_000, seed=2)
    _check(plots.save(plots.mc_histograms(r), tmp_path, "hist", version=crashmc.__version__, case="ill", seed=2, samples=r.n),
           "case ill", "seed 2", "50,000 samples")
    case = cli.load_case("published_4_3")
    grid, s = workflow.sweep(case, points=91)
    _check(plots.save(plots.sweep(grid, s, theta_e=case.collision["theta_e"]), tmp_path, "sweep", version=crashmc.__version__, case="p41"))
    ill = cli.load_case("illustrative_crash3")
    g, _ = workflow.energy_geometry(ill)
    dims = [(v.values["width"], v.values["a"], v.values["b"]) for v in ill.vehicles]
    prof = [(v.crush["depths"], v.crush["positions"], v.crush["face"]) for v in ill.vehicles]
    _check(plots.save(plots.scene(g, workflow.solve(ill)["energy"], dims=dims, profiles=prof), tmp_path, "scene",
                      version=crashmc.__version__, case="ill"))
    _check(plots.save(plots.energy_partition(0.875, 0.3, 0.8, 0.1), tmp_path, "partition", version=crashmc.__version__, case="nd"))
    geo = dict(m1=1500.0, m2=1200.0, k1=1.3, k2=1.2, x1=0.4, y1=2.0, x2=-0.3, y2=2.1, theta=1.4)
    idx = mc.sobol_indices("energy", dict(geo, energy=mc.Uniform(4e4, 1.2e5), theta_e=mc.Normal(-0.6, 0.05), e=0.1), n=256, seed=1,
                           outputs=("delta_v1",))
    _check(plots.save(plots.sensitivity(idx, "delta_v1"), tmp_path, "sobol", version=crashmc.__version__, case="sens"))
    assert not list(tmp_path.glob(".*tmp*"))


def test_cli_reports_hold_figures_json_and_csv(tmp_path, capsys):
    out = tmp_path / "rep"
    assert cli.main(["demo", "--samples", "30000", "--out", str(out)]) == 0
    for name in ("summary.json", "summary.csv", "mc_histograms.png", "mc_histograms.svg"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.reader(l for l in (out / "summary.csv").read_text().splitlines() if not l.startswith("#")))
    assert rows[0][:3] == ["output", "label", "unit"] and rows[1][1] == "delta-V, vehicle 1" and len({len(r) for r in rows}) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert float(rows[1][7]) == pytest.approx(summary["statistics"]["delta_v1"]["p50"], rel=1e-12)  # column 7: p50
    assert "seed 1" in _png_description(out / "mc_histograms.png")
    assert cli.main(["sweep", "published_4_3", "--out", str(out), "--points", "19"]) == 0
    assert cli.main(["solve", "illustrative_crash3", "--out", str(out)]) == 0
    assert (out / "sweep.svg").exists() and (out / "scene.png").exists()
    assert cli.main(["solve", "illustrative_crash3", "--out", str(out)]) == 2  # never overwrite silently
    capsys.readouterr()


def test_energy_partition_branches_sum_to_the_dissipated_energy():
    fig = plots.energy_partition(1.2, 0.4, 0.9, 0.2, sigma1=np.linspace(-1, 0, 11))
    lines = {l.get_label(): l.get_ydata() for l in fig.axes[0].get_lines()}
    np.testing.assert_allclose(lines["vehicle 1, point P"] + lines["vehicle 2, point P"], lines["dissipated (sum of the P branches)"], rtol=1e-12)
