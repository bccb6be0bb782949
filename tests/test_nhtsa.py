"""crashmc.nhtsa: reader, J211 filter, measured ΔV, barrier figures, stiffness, CLI (docs/model.md §12).

Expected values are computed here independently of the package (from the raw files, from the
J211 formulas, from synthetic pulses), never copied from the package's output."""

from __future__ import annotations

import argparse
import io
import json
import math
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import crashmc
from crashmc import nhtsa, units
from crashmc.errors import InputError

T10146 = nhtsa.shipped_test(10146)
T7292 = nhtsa.shipped_test(7292)


def _raw_header(path: Path) -> str:
    with zipfile.ZipFile(path) as z:
        name = next(n for n in z.namelist() if n.lower().endswith(".ev5"))
        return z.read(name).decode("latin-1")


@pytest.fixture(scope="module")
def camry():
    return nhtsa.read_test(T10146)


@pytest.fixture(scope="module")
def taurus():
    return nhtsa.read_test(T7292)


@pytest.fixture(scope="module")
def camry_barrier(camry):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nhtsa.ExcludedChannelWarning)
        return nhtsa.barrier_pulse(camry)


@pytest.fixture(scope="module")
def camry_dv(camry):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nhtsa.ExcludedChannelWarning)
        return nhtsa.delta_v(camry, 1)


# ---- reader -----------------------------------------------------------------------------------


def test_records_match_the_raw_header_fields(camry, taurus):
    for test, path in ((camry, T10146), (taurus, T7292)):
        lines = _raw_header(path).splitlines()
        test_line = lines[lines.index("----- TEST -----") + 1].split("|")
        assert test.info.configuration == test_line[8]
        assert test.info.closing_speed == pytest.approx(float(test_line[14]) / 3.6)
        start = lines.index("----- VEHICLE -----") + 1
        for veh, line in zip(test.vehicles, lines[start : start + len(test.vehicles)]):
            f = line.split("|")
            assert veh.mass == float(f[10])
            assert veh.speed == pytest.approx(float(f[41]) * 1000 / 3600)
            assert veh.crush.width == pytest.approx(float(f[54]) / 1000)
            assert veh.crush.depths == pytest.approx(tuple(float(x) / 1000 for x in f[47:53]))
            assert veh.damage.text == f[53]
    assert camry.vehicles[0].damage.clock == 12 and camry.vehicles[0].damage.face == "front"
    assert taurus.vehicle(2).damage.clock == 11
    assert taurus.vehicle(2).crab_angle == pytest.approx(math.radians(7))


def test_missing_and_flagged_channels_are_reported(camry):
    with zipfile.ZipFile(T10146) as z:
        files = {int(n.rsplit(".", 1)[1]) for n in z.namelist() if n.rsplit(".", 1)[1].isdigit()}
    header = _raw_header(T10146).splitlines()
    start = header.index("----- INSTRUMENTATION -----") + 1
    listed = {int(l.split("|")[1]): l.split("|")[17] for l in header[start:] if l.count("|") > 10}
    assert set(camry.missing) == set(listed) - files
    assert set(camry.flagged) == {n for n, s in listed.items() if s != "AM"}
    assert {347, 500} <= set(camry.flagged)
    with pytest.raises(nhtsa.ChannelUnavailableError):
        camry.channel_data(347)
    with pytest.raises(nhtsa.ChannelUnavailableError):
        camry.channel_data(1)  # listed, no file
    with pytest.warns(nhtsa.FlaggedChannelWarning):
        d = camry.channel_data(347, accept_flagged=True)
    assert d.values.size == 3500


def test_channel_in_si_with_time(camry):
    d = camry.channel_data(93)
    with zipfile.ZipFile(T10146) as z:
        raw = np.loadtxt(io.StringIO(z.read("v10146.093").decode()))
    np.testing.assert_allclose(d.time, raw[:, 0])
    np.testing.assert_allclose(d.values, raw[:, 1] * 9.80665)
    assert d.unit == "m/s^2" and d.status == "AM"


def test_not_recorded_becomes_none_and_folder_and_ev5_inputs(tmp_path):
    with zipfile.ZipFile(T7292) as z:
        z.extractall(tmp_path)
    text = (tmp_path / "v07292.EV5").read_text(encoding="latin-1")
    lines = text.splitlines()
    i = lines.index("----- VEHICLE -----") + 1
    f = lines[i].split("|")
    f[10], f[47] = "9999", ""
    lines[i] = "|".join(f)
    (tmp_path / "v07292.EV5").write_text("\n".join(lines) + "\n", encoding="latin-1")
    for src in (tmp_path, tmp_path / "v07292.EV5"):
        t = nhtsa.read_test(src)
        assert t.vehicle(1).mass is None
        assert t.vehicle(1).crush.depths[0] is None and not t.vehicle(1).crush.complete
        assert t.channel_data(149).values.size == 4126


def test_sae_to_model_is_the_section_12_map():
    x, y, yaw = nhtsa.sae_to_model(1.0, 2.0, 0.3)
    assert (x, y, yaw) == (2.0, 1.0, -0.3)


def test_damage_code_decoding():
    d = nhtsa.decode_damage_code("03RPEW4")
    assert (d.clock, d.face, d.extent) == (3, "right", 4)
    assert d.theta_e == pytest.approx(-math.pi / 2)
    with pytest.raises(InputError):
        nhtsa.decode_damage_code("XYZ")


# ---- bad input ----------------------------------------------------------------------------------


def _zip_with(tmp_path, header: str, channels: dict[int, str] | None = None, name="bad.zip"):
    p = tmp_path / name
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("v07292.EV5", header)
        for n, text in (channels or {}).items():
            z.writestr(f"v07292.{n:03d}", text)
    return p


def test_bad_headers_raise_named_errors(tmp_path):
    text = _raw_header(T7292)
    with pytest.raises(nhtsa.NhtsaFormatError, match="END"):
        nhtsa.read_test(_zip_with(tmp_path, text[: text.rfind("\n", 0, len(text) // 2) + 1], name="trunc.zip"))
    with pytest.raises(nhtsa.NhtsaFormatError, match="fields"):  # cut inside a record
        nhtsa.read_test(_zip_with(tmp_path, text[: len(text) // 2], name="trunc2.zip"))
    short = text.replace("1|02|08|2007||4S|", "1|02|", 1).split("|4S|1FAFP")[0]
    lines = text.splitlines()
    i = lines.index("----- VEHICLE -----") + 1
    lines[i] = "|".join(lines[i].split("|")[:20])
    with pytest.raises(nhtsa.NhtsaFormatError, match="fields"):
        nhtsa.parse_header("\n".join(lines), file="x.EV5")
    lines = text.splitlines()
    f = lines[i].split("|")
    f[10] = "heavy"
    lines[i] = "|".join(f)
    with pytest.raises(nhtsa.NhtsaFormatError, match="field 11"):
        nhtsa.parse_header("\n".join(lines), file="x.EV5")
    p = tmp_path / "noev5.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "nothing")
    with pytest.raises(nhtsa.NhtsaFormatError, match="EV5"):
        nhtsa.read_test(p)
    assert short  # the truncated record text was built


def _record(**kw):
    base = dict(
        vehicle=1,
        number=5,
        sensor="AC",
        position="NA",
        location="VECG",
        axis="XG",
        unit="G'S",
        prefilter=None,
        sensor_range=None,
        initial_velocity=None,
        first=-2,
        last=7,
        interval=1e-4,
        status="AM",
        primary=True,
        comment="",
        has_file=True,
    )
    base.update(kw)
    return nhtsa.ChannelRecord(**base)


def _channel_text(t, v):
    return "\n".join(f"{a:.6f}\t{b:.6f}" for a, b in zip(t, v))


def test_bad_channels_raise_named_errors():
    rec = _record()
    t = np.arange(-2, 8) * 1e-4
    ok = nhtsa.parse_channel(_channel_text(t, np.ones(10)), rec)
    assert ok.values == pytest.approx(np.full(10, 9.80665))
    v = np.ones(10)
    with pytest.raises(nhtsa.NhtsaFormatError, match="finite"):
        nhtsa.parse_channel(_channel_text(t, v).replace("1.000000", "nan", 1), rec)
    with pytest.raises(nhtsa.NhtsaFormatError, match="samples"):
        nhtsa.parse_channel(_channel_text(t[:-1], v[:-1]), rec)
    t2 = t.copy()
    t2[4], t2[5] = t2[5], t2[4]
    with pytest.raises(nhtsa.NhtsaFormatError, match="increase"):
        nhtsa.parse_channel(_channel_text(t2, v), rec)
    with pytest.raises(nhtsa.NhtsaFormatError, match="unit"):
        nhtsa.parse_channel(_channel_text(t, v), _record(unit="FURLONG"))
    with pytest.raises(nhtsa.NhtsaFormatError, match="number"):
        nhtsa.parse_channel(_channel_text(t, v).replace("1.000000", "x1", 1), rec)
    with pytest.raises(nhtsa.NhtsaFormatError, match="interval"):
        nhtsa.parse_channel(_channel_text(t * 2, v), rec)


def test_no_usable_accelerometer(tmp_path):
    text = _raw_header(T7292)
    # every vehicle-1 structure accelerometer flagged: no ΔV, a named error
    out = []
    for line in text.splitlines():
        f = line.split("|")
        if len(f) > 18 and f[0] == "1" and f[4] in ("VECG", "DSLF", "DSRF"):
            f[17] = "QD"
        out.append("|".join(f))
    p = tmp_path / "v07292"
    p.mkdir()
    (p / "v07292.EV5").write_text("\n".join(out), encoding="latin-1")
    t = nhtsa.read_test(p)
    with pytest.raises(nhtsa.NoUsableSensorError), warnings.catch_warnings():
        warnings.simplefilter("ignore", nhtsa.ExcludedChannelWarning)
        nhtsa.delta_v(t, 1)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_header_parser(data):
    text = _HEADER_7292
    lines = text.splitlines()
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["drop", "cut", "garble", "field"]))
        if op == "drop":
            lines.pop(i)
        elif op == "cut":
            lines[i] = lines[i][: data.draw(st.integers(0, max(len(lines[i]) - 1, 0)))]
        elif op == "garble":
            lines[i] = data.draw(st.text(max_size=40))
        else:
            f = lines[i].split("|")
            j = data.draw(st.integers(0, len(f) - 1))
            f[j] = data.draw(st.sampled_from(["", "9999", "nan", "abc", "-1", "1e400", "12.5"]))
            lines[i] = "|".join(f)
        if not lines:
            break
    try:
        rec = nhtsa.parse_header("\n".join(lines), file="fuzz.EV5")
    except InputError:
        return
    for v in rec["vehicles"]:
        assert v.mass is None or (math.isfinite(v.mass) and v.mass > 0)
    for c in rec["channels"].values():
        assert c.interval > 0 and c.last >= c.first


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0, max_size=12), st.integers(0, 3))
def test_fuzz_channel_parser(values, mode):
    n = len(values)
    t = (np.arange(n) - 2) * 1e-4
    if mode == 1 and n > 2:
        t = t[::-1]
    text = _channel_text(t, values) if mode != 3 else "\n".join(f"{x}" for x in values)
    rec = _record(first=-2, last=max(n - 3, -2))
    try:
        d = nhtsa.parse_channel(text, rec)
    except InputError:
        return
    assert np.isfinite(d.values).all() and (np.diff(d.time) > 0).all() and d.values.size == rec.n_samples


_HEADER_7292 = _raw_header(T7292)


# ---- J211 filter ---------------------------------------------------------------------------------


def _j211_coefficients(cfc, T, factor=2.0775):
    """SAE J211-1 Appendix C's explicit formulas."""
    wd = 2 * math.pi * cfc * factor
    wa = math.sin(wd * T / 2) / math.cos(wd * T / 2)
    den = 1 + math.sqrt(2) * wa + wa * wa
    a0 = wa * wa / den
    b1 = -2 * (wa * wa - 1) / den
    b2 = (-1 + math.sqrt(2) * wa - wa * wa) / den
    return a0, 2 * a0, a0, b1, b2


@pytest.mark.parametrize("cfc,T", [(60, 1e-4), (180, 1e-4), (180, 8e-5), (600, 1e-4), (1000, 5e-5)])
def test_filter_coefficients_are_j211s(cfc, T):
    b, a = nhtsa.j211_coefficients(cfc, T)
    # the standard's printed constant 2.0775 is the derived (5/3)/(sqrt2-1)^(1/4) rounded
    a0, a1, a2, b1, b2 = _j211_coefficients(cfc, T)
    np.testing.assert_allclose(b, [a0, a1, a2], rtol=2e-5)
    np.testing.assert_allclose(a, [1.0, -b1, -b2], rtol=2e-5)
    a0, a1, a2, b1, b2 = _j211_coefficients(cfc, T, (5 / 3) / (math.sqrt(2) - 1) ** 0.25)
    np.testing.assert_allclose(b, [a0, a1, a2], rtol=1e-9)
    np.testing.assert_allclose(a, [1.0, -b1, -b2], rtol=1e-9)
    assert nhtsa.CFC_DESIGN_FACTOR == pytest.approx(2.0775, abs=5e-5)


def _gain_db(cfc, f, dt=1e-4, n=40000):
    t = np.arange(n) * dt
    x = np.sin(2 * np.pi * f * t)
    y = nhtsa.cfc_filter(x, dt, cfc)
    mid = slice(n // 4, 3 * n // 4)
    return 20 * math.log10(np.sqrt(np.mean(y[mid] ** 2)) / np.sqrt(np.mean(x[mid] ** 2)))


@pytest.mark.parametrize("cfc", [60, 180])
def test_filter_magnitude_response_against_j211(cfc):
    # J211-1: the class's -3 dB frequency F_H = (5/3) CFC (CFC 60: 100 Hz); flat (within
    # +0.5/-1 dB) up to the CFC; phaseless 4-pole: |H| = 1/(1+(f/fd)^4), fd = 2.0775 CFC
    assert _gain_db(cfc, 0.1 * cfc) == pytest.approx(0.0, abs=0.05)
    assert -1.0 <= _gain_db(cfc, cfc) <= 0.5
    assert _gain_db(cfc, 5 / 3 * cfc) == pytest.approx(-3.01, abs=0.1)
    fd = 2.0775 * cfc
    for f in (0.5 * cfc, 2 * cfc, 4 * cfc):
        expect = -20 * math.log10(1 + (f / fd) ** 4)
        # bilinear pre-warping at fd makes the digital response slightly steeper above fd
        assert _gain_db(cfc, f) == pytest.approx(expect, abs=0.25 + 0.03 * abs(expect))


def test_cfc60_at_100_hz_is_minus_3_db():
    assert _gain_db(60, 100.0) == pytest.approx(-3.01, abs=0.1)


def test_synthetic_pulse_of_known_delta_v_through_bias_filter_integral():
    dt = 1e-4
    t = np.arange(-500, 3000) * dt
    tau = 0.1
    dv_true = -15.0
    a = np.where((t >= 0) & (t <= tau), dv_true / tau * (1 - np.cos(2 * np.pi * t / tau)), 0.0)
    rng = np.random.default_rng(3)
    raw = a + 0.7 + rng.normal(0, 5.0, t.size)  # bias and noise
    x, bias = nhtsa.remove_bias(t, raw)
    assert bias == pytest.approx(0.7, abs=0.7)
    v = nhtsa.cumulative_integral(t, nhtsa.cfc_filter(x, dt, 180))
    assert v[t >= tau][0] == pytest.approx(dv_true, rel=0.01, abs=0.05)
    assert v[-1] == pytest.approx(dv_true, abs=0.4)


# ---- measured ΔV, restitution, barrier -----------------------------------------------------------


def test_barrier_test_delta_v_sign_and_sensors(camry, camry_dv):
    V = camry.vehicle(1).speed
    # independent: bias-free, unfiltered trapezoid of each crossmember channel, contact to end
    ref = []
    for n in (93, 94, 99, 100):
        d = camry.channel_data(n)
        a = d.values - d.values[d.time < 0].mean()
        post = d.time >= 0
        ref.append(np.trapezoid(a[post], d.time[post]))
    assert camry_dv.y == pytest.approx(np.mean(ref), abs=0.15)  # forward axis: y of §1
    assert abs(camry_dv.x) < 0.2
    assert camry_dv.spread == pytest.approx(max(ref) - min(ref), abs=0.15)
    e, spread = nhtsa.restitution(camry_dv, V)
    assert 0.05 < e < 0.3
    assert e == pytest.approx(-camry_dv.peak_y / V - 1)


def test_barrier_impulse_matches_m_delta_v(camry, camry_barrier, camry_dv):
    m = camry.vehicle(1).mass
    # the load cells' impulse against the accelerometers' m ΔV: within the spread plus 5 %
    assert camry_barrier.impulse == pytest.approx(-m * camry_dv.peak_y, rel=0.05)
    # restitution both ways agrees within 0.05
    assert camry_barrier.restitution == pytest.approx(nhtsa.restitution(camry_dv, camry.vehicle(1).speed)[0], abs=0.05)
    # impulse from an independent sum of the cells' raw Fx, bias-free, unfiltered
    total = sum(camry.channel_data(n).values for n in camry_barrier.cells)
    t = camry.channel_data(camry_barrier.cells[0]).time
    total = total - total[t < 0].mean()
    post = t >= 0
    assert camry_barrier.impulse == pytest.approx(-np.trapezoid(total[post], t[post]), rel=0.01)


def test_barrier_energy_and_crush(camry, camry_barrier):
    bp = camry_barrier
    m, V = bp.mass, bp.speed
    # at maximum crush the vehicle has stopped: ∫F dx = ½ m V² (work-energy), and net absorbed = ½ m (V² − v_r²)
    assert bp.energy_at_max_crush == pytest.approx(0.5 * m * V * V, rel=0.002)
    assert bp.absorbed_energy == pytest.approx(0.5 * m * (V * V - bp.rebound_speed**2), rel=0.002)
    # dynamic crush exceeds the residual maximum crush (§12)
    assert bp.max_dynamic_crush > camry.vehicle(1).crush.max_crush
    # crush from an independent double integral of the force
    i = np.searchsorted(bp.time, 0.0)
    t, f = bp.time[i:], np.clip(bp.force[i:], None, None)
    v = V - np.concatenate([[0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))]) / m
    x = np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert bp.max_dynamic_crush == pytest.approx(x.max(), rel=1e-3)


def test_vtv_ground_frame_and_momentum_balance(taurus):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nhtsa.ExcludedChannelWarning)
        d1 = nhtsa.delta_v(taurus, 1)
        d2 = nhtsa.delta_v(taurus, 2)
        b1 = nhtsa.delta_v(taurus, 1, frame="body")
        wide = nhtsa.delta_v(taurus, 1, sill_spacing=2.0)
    assert d1.frame == "ground" and b1.frame == "body" and d1.sill_spacing == pytest.approx(0.75 * 1.845)
    # a wider assumed spacing means less yaw from the same acceleration difference
    assert abs(wide.final_yaw) == pytest.approx(abs(d1.final_yaw) * d1.sill_spacing / 2.0, rel=1e-6)
    theta = math.radians(173)
    mb = nhtsa.momentum_balance(taurus, d1, d2, theta=theta)
    m1, m2 = taurus.vehicle(1).mass, taurus.vehicle(2).mass
    r = np.array([d2.x * math.cos(theta) - d2.y * math.sin(theta), d2.x * math.sin(theta) + d2.y * math.cos(theta)])
    resid = m1 * np.array([d1.x, d1.y]) + m2 * r
    assert mb["relative"] == pytest.approx(
        np.linalg.norm(resid) / (0.5 * (m1 * math.hypot(d1.x, d1.y) + m2 * math.hypot(d2.x, d2.y)))
    )


# ---- stiffness ------------------------------------------------------------------------------------


def test_campbell_uniform_profile_returns_kinetic_energy():
    # Campbell's line with a uniform crush C: L (A C + B C²/2 + G) = ½ m (b0 + b1 C)² = ½ m V²
    m, V, C, L, b0 = 1500.0, 15.0, 0.45, 1.5, 2.0
    s = nhtsa.campbell(m, V, C, L, b0=b0)
    E = crashmc.crush_energy(np.full(6, C), np.linspace(0, L, 6), s.A, s.B)
    assert E == pytest.approx(0.5 * m * V * V, rel=1e-9)
    assert s.b1 == pytest.approx((V - b0) / C)
    assert s.A == pytest.approx(m * b0 * s.b1 / L) and s.B == pytest.approx(m * s.b1**2 / L)


def test_energy_balance_of_the_barrier_test(camry, camry_barrier):
    est = nhtsa.stiffness_table(camry, barrier=camry_barrier)
    methods = {e.method for e in est}
    assert methods == {"campbell_impact_speed", "campbell_energy_speed", "load_cell_fit"}
    veh = camry.vehicle(1)
    d = np.asarray(veh.crush.depths)
    # independent: the exact §6 integral on the six-point profile, strip by strip
    w = np.linspace(0, veh.crush.width, 6)
    for e in est:
        if e.method != "campbell_energy_speed":
            continue
        strips = np.diff(w)
        E = (
            e.A * np.sum((d[:-1] + d[1:]) / 2 * strips)
            + e.B * np.sum((d[:-1] ** 2 + d[:-1] * d[1:] + d[1:] ** 2) / 6 * strips)
            + e.G * strips.sum()
        )
        eb = nhtsa.energy_balance(camry, e)
        assert eb["crush_energy"] == pytest.approx(E, rel=1e-9)
        # §12: the energy-equivalent speed's stiffness gives back the absorbed energy within 5 %
        assert E == pytest.approx(camry_barrier.absorbed_energy, rel=0.05)


def test_load_cell_fit_recovers_a_synthetic_line():
    x = np.linspace(0.0, 0.6, 200)
    A, B, L = 60e3, 900e3, 1.4
    s = nhtsa.load_cell_fit(x, L * (A + B * x), L)
    assert (s.A, s.B) == pytest.approx((A, B), rel=1e-9)
    assert s.G == pytest.approx(A * A / (2 * B), rel=1e-9)


def test_multi_test_least_squares_on_synthetic_tests():
    m, L = 1600.0, 1.5
    b0, b1 = 2.2, 25.0
    crush = np.array([0.2, 0.3, 0.4, 0.5, 0.6])
    exact = [(m, b0 + b1 * c, c, L) for c in crush]
    s = nhtsa.multi_test_stiffness(exact)
    assert s.b0 == pytest.approx(b0, rel=1e-9) and s.b1 == pytest.approx(b1, rel=1e-9)
    assert s.A == pytest.approx(m * b0 * b1 / L, rel=1e-9) and s.B == pytest.approx(m * b1 * b1 / L, rel=1e-9)
    # noisy tests: the reported covariance matches the scatter of repeated fits
    rng = np.random.default_rng(7)
    fits, covs = [], []
    for _ in range(400):
        noisy = [(m, b0 + b1 * c + rng.normal(0, 0.3), c, L) for c in crush]
        f = nhtsa.multi_test_stiffness(noisy)
        fits.append((f.A, f.B))
        covs.append(np.array(f.cov_AB))
    fits = np.array(fits)
    emp = np.cov(fits.T)
    mean_cov = np.mean(covs, axis=0)
    assert np.sqrt(mean_cov[1, 1]) == pytest.approx(np.sqrt(emp[1, 1]), rel=0.25)
    assert np.sqrt(mean_cov[0, 0]) == pytest.approx(np.sqrt(emp[0, 0]), rel=0.25)
    forced = nhtsa.multi_test_stiffness(exact[:2], b0=b0)
    assert forced.b1 == pytest.approx(b1, rel=1e-9)
    with pytest.raises(InputError):
        nhtsa.multi_test_stiffness(exact[:2])


def test_summary_plugs_into_monte_carlo(camry, camry_barrier):
    s = nhtsa.summarize(nhtsa.stiffness_table(camry, barrier=camry_barrier))
    line = s.energy_line()
    assert isinstance(line, crashmc.mc.EnergyLine)
    assert line.first.mean == pytest.approx(s.d0) and -1 <= line.rho <= 1


def test_barrier_equivalent_speed():
    assert nhtsa.barrier_equivalent_speed(0.5 * 1500 * 12.0**2, 1500) == pytest.approx(12.0)


# ---- CLI -----------------------------------------------------------------------------------------


def _parser():
    from crashmc.cli.nhtsa import add_parser

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--units", choices=("us", "si", "metric"), default="us")
    common.add_argument("--json", action="store_true")
    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers(), common)
    return p


def test_cli_json_si(capsys, tmp_path):
    a = _parser().parse_args(["nhtsa", str(T7292), "--json", "--units", "si", "--case", str(tmp_path / "c.toml")])
    assert a.func(a) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["test"] == 7292 and out["configuration"] == "VTV" and out["barrier"] is None
    assert isinstance(out["momentum_balance"], dict) and 0 <= out["momentum_balance"]["relative"]
    v = out["vehicles"]
    assert [x["number"] for x in v] == [1, 2]
    assert v[0]["mass"] == 1735 and v[0]["speed"] == pytest.approx(113.4 / 3.6)
    for key in ("x", "y", "magnitude", "peak_magnitude", "spread"):
        assert key in v[0]["delta_v"]
    assert v[0]["restitution"] is None and v[0]["stiffness"] == []
    assert v[0]["crush"]["width"] == pytest.approx(1.53)
    from crashmc import case as case_mod

    c = case_mod.load(tmp_path / "c.toml")
    assert c.vehicles[0].values["mass"] == 1735


def test_cli_barrier_text_figures_and_case(capsys, tmp_path):
    a = _parser().parse_args(
        ["nhtsa", str(T10146), "--units", "si", "--json", "--b0", "5", "--out", str(tmp_path), "--case", str(tmp_path / "c.toml")]
    )
    assert a.func(a) == 0
    out = json.loads(capsys.readouterr().out)
    b = out["barrier"]
    for key in ("impulse", "peak_force", "max_dynamic_crush", "absorbed_energy"):
        assert b[key] > 0
    st_ = out["vehicles"][0]["stiffness"]
    assert {s["method"] for s in st_} == {"campbell_impact_speed", "campbell_energy_speed", "load_cell_fit"}
    assert all({"method", "b0", "A", "B", "G"} <= set(s) for s in st_)
    assert out["vehicles"][0]["restitution"] is not None
    assert (tmp_path / "nhtsa_10146_barrier.png").exists() and (tmp_path / "nhtsa_10146_pulses.svg").exists()
    from crashmc import case as case_mod

    case = case_mod.load(tmp_path / "c.toml")
    assert case.vehicles[0].stiffness["b0"] == pytest.approx(5 * units.MPH, rel=1e-4)


def test_cli_bad_input(tmp_path):
    from crashmc.cli.nhtsa import cmd_nhtsa

    with pytest.raises(InputError):
        cmd_nhtsa(
            argparse.Namespace(
                file=str(tmp_path / "none.zip"), units="si", json=False, b0=None, out=None, case=None, sill_spacing=None
            )
        )
    with pytest.raises(InputError):
        cmd_nhtsa(argparse.Namespace(file=str(T7292), units="si", json=False, b0=[-1.0], out=None, case=None, sill_spacing=None))
