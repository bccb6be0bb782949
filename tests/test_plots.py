"""Figures (matplotlib, Agg) and the report files the CLI writes.

Inputs are built directly with crashmc.momentum / energy / crash3 from the published cases
(tests/data/published_cases.json) and the illustrative crash3 study, so these tests exercise
the figures and nothing else."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import crashmc  # noqa: E402
from crashmc import figures, mc, units  # noqa: E402
from crashmc.impact import partition_scale  # noqa: E402
from crashmc.mc.example import example_inputs  # noqa: E402
from crashmc.pdof import heading  # noqa: E402

from conftest import geometry_si, load_cases  # noqa: E402

CASES = {c["id"]: c["inputs"] for c in load_cases()}
GEO = dict(m1=1500.0, m2=1200.0, k1=1.3, k2=1.2, x1=0.4, y1=2.0, x2=-0.3, y2=2.1, theta=1.4)
LINEAR = dict(GEO, v2=12.0, theta_n=-1.0, e=0.0, mu_frac=1.0)  # a momentum study (tests/test_mc.py)

# the illustrative crash3 study (python/crashmc/cases/illustrative_crash3.toml), in SI
ILL = dict(
    depths1=[0.12, 0.30, 0.42, 0.44, 0.33, 0.15],
    positions1=[0.0, 0.34, 0.68, 1.02, 1.36, 1.70],
    depths2=[0.20, 0.35, 0.38, 0.30, 0.18, 0.06],
    positions2=[0.0, 0.34, 0.68, 1.02, 1.36, 1.70],
    m1=1650.0,
    m2=1420.0,
    k1=1.35,
    k2=1.28,
    width1=1.80,
    a1=1.85,
    b1=2.70,
    width2=1.75,
    a2=1.75,
    b2=2.55,
    theta=-2.40,
    theta_e=0.40,
    e=0.10,
)


def _ill_stiffness():
    A1, B1, _ = crashmc.stiffness_from_barrier(1500.0, 2.2, 22.0, 1.7)
    A2, B2, _ = crashmc.stiffness_from_barrier(1500.0, 2.2, 24.0, 1.7)
    return dict(A1=float(A1), B1=float(B1), A2=float(A2), B2=float(B2))


def _crash3(theta_e=ILL["theta_e"]):
    kw = dict(ILL, **_ill_stiffness(), theta_e=theta_e, face1="front", face2="front")
    return crashmc.crash3(kw.pop("depths1"), kw.pop("positions1"), kw.pop("depths2"), kw.pop("positions2"), **kw)


def _published_momentum(case="table-4-1/4-2"):
    i = CASES[case]
    geo = geometry_si(i)
    v1, v2 = i["v1_mph"] * units.MPH, i["v2_mph"] * units.MPH
    theta_n = i["theta_n_deg"] * units.DEG
    r = crashmc.momentum(**geo, v1=v1, v2=v2, theta_n=theta_n, e=i["e"], mu_frac=i["mu_fraction_of_critical"])
    dims = [(i[f"WL{k}_in"] * units.IN, i[f"a{k}_in"] * units.IN, i[f"b{k}_in"] * units.IN) for k in (1, 2)]
    return geo, r, dims, (v1, v2), theta_n


def _published_energy(case="table-4-3/4-4"):
    i = CASES[case]
    return geometry_si(i), i["energy_lbfft"] * units.LBF_FT, i["theta_E_deg"] * units.DEG, i["e"]


def _texts(fig):
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [t.get_text() for t in ax.texts] + [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        leg = ax.get_legend()
        if leg is not None:
            out += [t.get_text() for t in leg.get_texts()]
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    return out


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


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


# ---- every figure, saved with its provenance ----------------------------------------------------


def test_figures_are_saved_with_provenance(tmp_path):
    v = crashmc.__version__
    r = mc.run("crash3", example_inputs(), n=20_000, seed=2)
    _check(
        figures.save(figures.mc_histograms(r), tmp_path, "hist", version=v, case="ill", seed=2, samples=r.n),
        "case ill",
        "seed 2",
        "20,000 samples",
    )
    c3 = _crash3()
    g = dict(x1=float(c3.x1), y1=float(c3.y1), x2=float(c3.x2), y2=float(c3.y2), theta=ILL["theta"])
    dims = [(ILL["width1"], ILL["a1"], ILL["b1"]), (ILL["width2"], ILL["a2"], ILL["b2"])]
    prof = [(ILL["depths1"], ILL["positions1"], "front"), (ILL["depths2"], ILL["positions2"], "front")]
    _check(
        figures.save(figures.scene(g, c3, dims=dims, profiles=prof, system="metric"), tmp_path, "scene", version=v, case="ill")
    )
    idx = mc.sobol_indices(
        "energy",
        dict(GEO, energy=mc.Uniform(4e4, 1.2e5), theta_e=mc.Normal(-0.6, 0.05), e=0.1),
        n=64,
        seed=1,
        outputs=("delta_v1",),
    )
    fig = figures.sensitivity(idx, "delta_v1")
    assert fig.axes[0].get_title() == "what drives delta_v1"
    figures.save(fig, tmp_path, "sobol", version=v, case="sens")
    assert not list(tmp_path.glob(".*tmp*"))


# ---- Monte Carlo histograms ---------------------------------------------------------------------


def test_mc_histograms_of_a_momentum_study():
    """A momentum study tracks no pre-impact speeds (they are inputs): the default panels are
    the ones it tracks (this used to raise KeyError 'v1')."""
    r = mc.run("momentum", dict(LINEAR, v1=mc.Normal(15, 1), e=mc.Uniform(0.0, 0.3)), n=2000, seed=1)
    assert "v1" not in r.outputs
    fig = figures.mc_histograms(r, system="metric")
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 2 and titles[0].startswith("ΔV") and "energy dissipated" in titles[1]
    assert all(f"{r.count('delta_v1'):,} of 2,000 samples" in t for t in titles)
    assert fig.axes[0].get_xlabel() == "ΔV (km/h)" and fig.axes[1].get_xlabel() == "energy dissipated (kJ)"
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    med = r.quantile("delta_v1", 0.5) / units.KPH
    assert legend[0].startswith(f"vehicle 1: median {med:,.1f}") and legend[0].endswith("km/h")
    with pytest.raises(KeyError, match="v1"):
        figures.mc_histograms(r, outputs=[("v1", "v2")])


def test_mc_histograms_of_constant_inputs_draw_a_line_not_a_histogram():
    """A study without uncertainty (e.g. `crashmc mc published_4_1`): every sample is the same."""
    geo, r0, _, (v1, v2), theta_n = _published_momentum()
    r = mc.run("momentum", dict(geo, v1=v1, v2=v2, theta_n=theta_n, e=0.0, mu_frac=1.0), n=500, seed=0)
    fig = figures.mc_histograms(r)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend[0] == f"vehicle 1: every sample {float(r0.delta_v1) / units.MPH:.1f} mph (no spread)"
    lo, hi = fig.axes[0].get_xlim()
    assert lo < float(r0.delta_v1) / units.MPH < float(r0.delta_v2) / units.MPH < hi


def test_mc_histograms_say_how_many_samples_and_which_were_flagged():
    r = mc.run("crash3", example_inputs(), n=20_000, seed=2)
    flagged = {k: v for k, v in r.status_counts.items() if v and k != "ok"}
    assert flagged, "the illustrative study has flagged samples"
    fig = figures.mc_histograms(r, system="us")
    sup = fig._suptitle.get_text()
    for name, count in flagged.items():
        assert f"{name} {count:,} (left out of the histograms)" in sup
    assert [ax.get_xlabel() for ax in fig.axes] == ["ΔV (mph)", "pre-impact speed (mph)"]
    assert f"{r.count('v1'):,} of 20,000 samples" in fig.axes[1].get_title()
    # the p50 / interval text lives in legends below the axes, never over the bars
    for ax in fig.axes:
        assert not ax.texts
        assert ax.get_legend().get_bbox_to_anchor().y0 < ax.get_window_extent().y0


def test_mc_histograms_of_ill_conditioned_speeds():
    """Near head-on the speeds are not determined: ILL_CONDITIONED samples enter ΔV but not
    the speed histograms, and the figure says so."""
    r = mc.run(
        "energy",
        dict(GEO, theta=math.pi - 0.03, energy=mc.Uniform(6e4, 9e4), theta_e=mc.Normal(0.0, 0.05), e=0.1),
        n=4000,
        seed=3,
    )
    n_ill = r.status_counts["ill_conditioned"]
    assert n_ill > 0
    fig = figures.mc_histograms(r)
    assert f"ill_conditioned {n_ill:,} (in the ΔV histograms, left out of the speed statistics)" in fig._suptitle.get_text()
    assert r.count("v1") < r.count("delta_v1")
    assert f"{r.count('v1'):,} of 4,000" in fig.axes[1].get_title()


# ---- sweeps -------------------------------------------------------------------------------------


def _bands(ax, hatch=None, color=None):
    """Full-height spans (axvspan) of an axis, optionally with a hatch or face colour."""
    from matplotlib.colors import to_rgb
    from matplotlib.patches import Polygon, Rectangle

    out = []
    for p in ax.patches:
        if not isinstance(p, (Rectangle, Polygon)):
            continue
        if hatch is not None and p.get_hatch() != hatch:
            continue
        if color is not None and np.allclose(p.get_facecolor()[:3], to_rgb(color)) is False:
            continue
        xs = p.get_xy()[:, 0] if isinstance(p, Polygon) else np.array([p.get_x(), p.get_x() + p.get_width()])
        out.append((xs.min(), xs.max()))
    return out


def test_sweep_over_theta_marks_the_ill_conditioned_band():
    geo, energy, theta_e, e = _published_energy()
    grid = np.linspace(-math.pi, math.pi, 361)
    r = crashmc.energy(**dict(geo, theta=grid), energy=energy, theta_e=theta_e, e=e)
    ill = np.isin(r.status, [crashmc.Status.ILL_CONDITIONED, crashmc.Status.SINGULAR_HEADING])
    assert ill.any()
    fig = figures.sweep(grid, r, theta_e=theta_e, over="theta", marker=geo["theta"], system="si")
    a, b, c = fig.axes[:3]
    hatched = _bands(b, hatch="///")
    assert hatched, "the ill-conditioned band is drawn"
    deg = np.degrees(grid)
    for x in deg[ill]:
        assert any(lo - 1e-9 <= x <= hi + 1e-9 for lo, hi in hatched), x
    # head-on (theta = 180°) is in it, theta = -90° is not
    assert any(lo <= 180.0 <= hi for lo, hi in hatched)
    assert not any(lo <= -90.0 <= hi for lo, hi in hatched)
    assert a.get_ylabel() == "speed (m/s)" and "approach angle theta" in c.get_xlabel()
    assert "heading" in c.get_ylabel()
    marks = [ln for ln in b.get_lines() if ln.get_label() == "case theta"]
    assert marks and marks[0].get_xdata()[0] == pytest.approx(math.degrees(geo["theta"]))


def test_sweep_over_theta_e_shades_the_physical_band_and_plots_post_impact_headings():
    geo, energy, theta_e, e = _published_energy()
    grid, r = crashmc.sweep_theta_e(**geo, energy=energy, e=e, points=361)
    fig = figures.sweep(grid, r, theta_e=theta_e, system="metric")
    a, b, c = fig.axes[:3]
    assert a.get_ylabel() == b.get_ylabel() == "speed (km/h)"
    assert not _bands(b, hatch="///")  # theta = -150°: well conditioned everywhere
    physical = crashmc.is_valid(r.status) & (r.v1 >= 0) & (r.v2 >= 0)
    green = _bands(b, color="tab:green")
    deg = np.degrees(grid)
    assert green and all(any(lo <= x <= hi for lo, hi in green) for x in deg[physical])
    assert not any(any(lo + 1e-9 < x < hi - 1e-9 for lo, hi in green) for x in deg[~physical])
    # the headings panel holds each vehicle's post-impact direction of travel
    lines = {ln.get_label(): ln for ln in c.get_lines()}
    y = lines["vehicle 1 after"].get_ydata()
    want = np.degrees(heading(r.v1x_after, r.v1y_after))
    np.testing.assert_allclose(y[np.isfinite(y)], want[np.isfinite(want)], atol=1e-9)
    assert np.nanmax(np.abs(np.diff(y))) < 180  # broken where the angle wraps, never a vertical jump


def test_sweep_of_crash3_clips_and_marks_the_tan2_alpha_poles():
    grid = np.linspace(0.0, 2 * math.pi, 361)
    r = _crash3(grid)
    fig = figures.sweep(grid, r, theta_e=ILL["theta_e"], system="us")
    a, b = fig.axes[:2]
    labels = [t for t in a.texts if t.get_text() == "force parallel to a face"]
    xs = sorted(t.xy[0] for t in labels)
    # vehicle 1's front: alpha1 = theta_e crosses 90° at theta_e = 90°; vehicle 2's front:
    # alpha2 = theta_e + 180° - theta crosses -90° at theta_e = theta - 270° (mod 360)
    pole2 = (math.degrees(ILL["theta"]) - 270.0) % 360.0
    assert len(xs) == 2 and xs[0] == pytest.approx(90.0, abs=0.5) and xs[1] == pytest.approx(pole2, abs=0.5)
    # the y range is the physical region's: the values near the poles are clipped
    top = a.get_ylim()[1]
    assert np.nanmax(r.closing_speed_before / units.MPH) > 2 * top
    ok = np.asarray(r.status) == crashmc.Status.OK
    assert np.nanmax(r.closing_speed_before[ok] / units.MPH) < top
    # no result where the force comes from inside a vehicle: greyed
    grey = _bands(a, color="0.45")
    assert any(lo < 180.0 < hi for lo, hi in grey)


def test_sweep_rejects_an_unknown_axis():
    geo, energy, theta_e, e = _published_energy()
    grid, r = crashmc.sweep_theta_e(**geo, energy=energy, e=e, points=19)
    with pytest.raises(ValueError, match="over"):
        figures.sweep(grid, r, over="pdof")


# ---- scene, crush profile, stiffness ------------------------------------------------------------


def test_scene_of_a_momentum_result_labels_speeds_axes_and_the_impulse():
    geo, r, dims, speeds, theta_n = _published_momentum()
    fig = figures.scene(geo, r, dims=dims, theta_n=theta_n, speeds=speeds, system="us")
    ax = fig.axes[0]
    texts = _texts(fig)
    for want in ("20.0 mph before", "40.0 mph before", "n", "t", "20 mph"):
        assert want in texts, want
    after1 = math.hypot(float(r.v1x_after), float(r.v1y_after)) / units.MPH
    assert f"{after1:.1f} mph after" in texts
    assert ax.get_xlabel() == "x (in), vehicle 1's right"
    assert any("PDOF_x -82.9°" in t for t in texts)  # published table 4-2: PDOF_x = -82.933°
    assert any("theta_n 6.1°" in t for t in texts)
    # without the speeds a momentum scene says what is missing instead of failing
    fig = figures.scene(geo, r, dims=dims, system="si")
    assert any("speeds=(v1, v2)" in t for t in _texts(fig))
    assert fig.axes[0].get_xlabel().startswith("x (m)")


def test_scene_scale_bar_matches_the_arrows():
    geo, r, dims, speeds, theta_n = _published_momentum()
    fig = figures.scene(geo, r, dims=dims, speeds=speeds, system="us")
    ax = fig.axes[0]
    bar = [ln for ln in ax.get_lines() if ln.get_linewidth() == 3][0]
    bar_len = np.ptp(bar.get_xdata())
    value = float([t.get_text() for t in ax.texts if t.get_text().endswith(" mph")][0].split()[0])
    # vehicle 2's 40 mph arrow: its drawn length over the bar's equals 40 / value
    arrows = [t for t in ax.texts if t.arrow_patch is not None and t.get_text() == ""]
    lengths = sorted(np.hypot(*(np.asarray(t.xy) - np.asarray(t.xyann))) for t in arrows)
    assert lengths[-1] / bar_len == pytest.approx(40.0 / value, rel=1e-9)


def test_crush_profile_marks_the_centroid_and_warns_beyond_45_degrees():
    d, w = ILL["depths1"], ILL["positions1"]
    fig = figures.crush_profile(d, w, "front", width=ILL["width1"], a=ILL["a1"], b=ILL["b1"], alpha=math.radians(20), system="si")
    ax = fig.axes[0]
    star = [ln for ln in ax.get_lines() if ln.get_label().startswith("crush-area centroid")][0]
    cen = crashmc.contact_point(d, w, face="front", width=ILL["width1"], a=ILL["a1"], b=ILL["b1"])
    assert (star.get_xdata()[0], star.get_ydata()[0]) == pytest.approx((float(cen.x), float(cen.y)), abs=1e-9)
    texts = _texts(fig)
    assert "α = 20.0°" in texts and not any("beyond 45°" in t for t in texts)
    assert "C1 = 0.12 m" in texts  # depths in the crush unit of SI: m
    fig = figures.crush_profile(
        d, w, "right", width=1.75, a=1.75, b=2.55, alpha=math.radians(55), contact=(0.7, 0.5), system="metric"
    )
    texts = _texts(fig)
    assert any(t.startswith("α = 55.0°\nbeyond 45°") for t in texts)
    assert "contact point (given)" in texts and "C1 = 12 cm" in texts  # 0.12 m = 12 cm
    assert fig.axes[0].get_xlabel() == "x (m), right"


def test_figures_take_the_clis_arguments():
    """The calls of `crashmc solve` for a crush case: crash3's body-frame centroid, an explicit
    contact point (or None), a title; stiffness given as a barrier line, an energy line or A, B."""
    r = _crash3()
    fig = figures.crush_profile(
        ILL["depths2"],
        ILL["positions2"],
        "front",
        width=ILL["width2"],
        a=ILL["a2"],
        b=ILL["b2"],
        alpha=float(r.alpha2),
        centroid=(float(r.x2), float(r.y2)),
        contact=None,
        system="us",
        title="vehicle 2: crush profile",
    )
    ax = fig.axes[0]
    star = [ln for ln in ax.get_lines() if ln.get_label().startswith("crush-area centroid")][0]
    assert (star.get_xdata()[0], star.get_ydata()[0]) == pytest.approx((float(r.x2) / units.IN, float(r.y2) / units.IN))
    assert ax.get_title() == "vehicle 2: crush profile" and "contact point (given)" not in _texts(fig)
    A, B, G = (float(v) for v in crashmc.stiffness_from_barrier(1500.0, 2.2, 24.0, 1.7))
    d1 = math.sqrt(B)
    for kw in (
        dict(kind="barrier", mass=1500.0, width=1.7, b0=2.2, b1=24.0),
        dict(kind="energy_line", d0=A / d1, d1=d1),
        dict(kind="ab"),
        dict(kind="ab", mass=1500.0, width=1.7),
    ):
        fig = figures.stiffness(A=A, B=B, system="si", title="vehicle 2: stiffness", **kw)
        box = [t.get_text() for t in fig.axes[0].texts if "A = " in t.get_text()][0]
        assert f"A = {A:,.4g} N/m" in box and f"G = A²/2B = {G:,.4g} N" in box, kw
    with pytest.raises(ValueError, match="kind"):
        figures.stiffness(kind="spring", A=A, B=B)


def test_stiffness_lines_annotate_A_B_G_in_the_chosen_units():
    A, B, G = (float(v) for v in crashmc.stiffness_from_barrier(1500.0, 2.2, 22.0, 1.7))
    fig = figures.stiffness(kind="barrier", A=A, B=B, mass=1500.0, width=1.7, points=[(0.5, 13.4)], system="us")
    ax = fig.axes[0]
    box = [t.get_text() for t in ax.texts if "A = " in t.get_text()][0]
    assert f"A = {A / units.LBF_PER_IN:,.4g} lbf/in" in box and f"B = {B / units.LBF_PER_IN2:,.4g} lbf/in²" in box
    assert f"G = A²/2B = {G / units.LBF:,.4g} lbf" in box
    assert "b0 = 4.92 mph" in box  # 2.2 m/s recovered from A, B
    assert ax.get_xlabel() == "residual crush (in)" and ax.get_ylabel() == "impact speed (mph)"
    line = [ln for ln in ax.get_lines() if ln.get_label() == "stiffness line"][0]
    assert line.get_ydata()[0] == pytest.approx(2.2 / units.MPH)
    fig = figures.stiffness(kind="energy", A=A, B=B, system="metric")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "residual crush (cm)" and ax.get_ylabel() == "√(2E/L) (√N)"
    box = [t.get_text() for t in ax.texts if "A = " in t.get_text()][0]
    assert f"A = {A / 1000:,.4g} kN/m" in box
    line = [ln for ln in ax.get_lines() if ln.get_label() == "stiffness line"][0]
    assert line.get_ydata()[0] == pytest.approx(A / math.sqrt(B))  # d0 = A / d1, d1 = sqrt(B)


# ---- energy partition ---------------------------------------------------------------------------


def _partition_lines(fig):
    return {ln.get_label(): (np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())) for ln in fig.axes[0].get_lines()}


def test_energy_partition_thesis_example_normalization():
    """The thesis's example (identical 3500 lb vehicles, k = h = 4 ft, E_R = 10,000 lbf·ft):
    the dissipated line is E_R, and every branch is crashmc.nondimensional's value (units of
    m1 s_before²) times E_R / (½ M̄eff (1 - e²)) = 8 E_R (M̄eff = 1/4, e = 0)."""
    fig = figures.energy_partition_thesis_example(system="us")
    lines = _partition_lines(fig)
    s, loss = lines["dissipated (sum of the P branches)"]
    assert s.min() == -2.0 and s.max() == 1.0 and fig.axes[0].get_xlim() == (-2.0, 1.0)
    np.testing.assert_allclose(loss, 10_000.0, rtol=1e-12)
    assert "lbf·ft" in fig.axes[0].get_ylabel()
    nd = crashmc.nondimensional(1.0, 1.0, 1.0, 0.0, s)
    assert partition_scale(1.0, 1.0, 1.0, 0.0) == pytest.approx(1 / 8)
    for name, label in (
        ("energy1p", "vehicle 1, point P"),
        ("energy2p", "vehicle 2, point P"),
        ("energy1", "vehicle 1, translation"),
        ("energy2_omega", "vehicle 2, rotation"),
    ):
        np.testing.assert_allclose(lines[label][1], 8.0 * 10_000.0 * np.asarray(getattr(nd, name)), rtol=1e-12)
    # the point-P branches sum to E_R; at sigma1 = -1/2 (P's velocities symmetric) they split it evenly
    np.testing.assert_allclose(lines["vehicle 1, point P"][1] + lines["vehicle 2, point P"][1], 10_000.0, rtol=1e-12)
    k = int(np.argmin(np.abs(s + 0.5)))
    assert lines["vehicle 1, point P"][1][k] == pytest.approx(5_000.0, rel=1e-9)
    # the same figure in kJ
    lines = _partition_lines(figures.energy_partition_thesis_example(system="metric"))
    np.testing.assert_allclose(lines["dissipated (sum of the P branches)"][1], 10_000.0 * units.LBF_FT / 1000.0, rtol=1e-12)


def test_energy_partition_is_in_units_of_the_dissipated_energy():
    m2, h1, h2, e = 1.2, 0.4, 0.9, 0.2
    sig = np.linspace(-1, 0, 11)
    fig = figures.energy_partition(m2, h1, h2, e, sigma1=sig)
    lines = _partition_lines(fig)
    np.testing.assert_allclose(
        lines["vehicle 1, point P"][1] + lines["vehicle 2, point P"][1],
        lines["dissipated (sum of the P branches)"][1],
        rtol=1e-12,
    )
    np.testing.assert_allclose(lines["dissipated (sum of the P branches)"][1], 1.0, rtol=1e-12)
    nd = crashmc.nondimensional(m2, h1, h2, e, sig)
    scale = 0.5 * float(np.asarray(nd.m_eff).reshape(-1)[0]) * (1 - e * e)  # ½ M̄eff (1 - e²)
    assert partition_scale(m2, h1, h2, e) == pytest.approx(scale, rel=1e-12)
    np.testing.assert_allclose(lines["vehicle 2, translation"][1], np.asarray(nd.energy2) / scale, rtol=1e-12)
    assert "dissipated energy E_R" in fig.axes[0].get_ylabel()
    # e = 1 dissipates nothing: the figure falls back to units of m1 s_before²
    fig = figures.energy_partition(m2, h1, h2, 1.0, sigma1=sig)
    assert "m1 s_before²" in fig.axes[0].get_ylabel() and "E_R" not in fig.axes[0].get_ylabel()


# ---- the CLI's reports --------------------------------------------------------------------------


def test_cli_reports_hold_figures_json_and_csv(tmp_path, capsys):
    from crashmc import cli

    out = tmp_path / "rep"
    assert cli.main(["demo", "--samples", "5000", "--out", str(out)]) == 0
    for name in ("summary.json", "summary.csv", "mc_histograms.png", "mc_histograms.svg"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.reader(l for l in (out / "summary.csv").read_text().splitlines() if not l.startswith("#")))
    assert rows[0][:3] == ["output", "label", "unit"] and rows[1][1] == "delta-V, vehicle 1" and len({len(r) for r in rows}) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert float(rows[1][7]) == pytest.approx(summary["statistics"]["delta_v1"]["p50"], rel=1e-12)  # column 7: p50
    assert "seed 1" in _png_description(out / "mc_histograms.png")
    # `crashmc mc published_4_1 --out DIR`: a momentum study tracks no pre-impact speeds
    assert cli.main(["mc", "published_4_1", "--samples", "1000", "--out", str(tmp_path / "m")]) == 0
    assert (tmp_path / "m" / "mc_histograms.png").stat().st_size > 0
    assert cli.main(["sweep", "published_4_3", "--out", str(out), "--points", "19"]) == 0
    assert cli.main(["solve", "published_4_1", "--out", str(out)]) == 0
    assert list(out.glob("sweep*.svg")) and (out / "scene.png").exists()
    assert cli.main(["solve", "published_4_1", "--out", str(out)]) == 2  # never overwrite silently
    capsys.readouterr()
