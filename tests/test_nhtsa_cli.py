"""`crashmc nhtsa` and the reader's entry points: shipped tests by number or file name; every
vector in crashmc's frame (docs/model.md §1: x right, y forward), named, and the same in the
text report, the JSON payload and the figures; --json in the units of --units."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

from crashmc import nhtsa, units
from crashmc.cli import main
from crashmc.errors import InputError
from crashmc.nhtsa import shipped

pytestmark = pytest.mark.filterwarnings("ignore::crashmc.nhtsa.ExcludedChannelWarning")

SPEED = {"si": (1.0, "m/s"), "metric": (units.KPH, "km/h"), "us": (units.MPH, "mph")}
LENGTH = {"si": (1.0, "m"), "metric": (1e-3, "mm"), "us": (units.IN, "in")}


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def taurus_si():
    """Test 7292's result in SI, straight from the analysis (no CLI)."""
    from crashmc.nhtsa.analysis import analyze

    test = nhtsa.read_test(nhtsa.shipped_test(7292))
    return test, analyze(test)


# ---- shipped tests by number or file name ---------------------------------------------------------


@pytest.mark.parametrize("spec", ["v10146.zip", "10146", "V10146.ZIP", "v10146", 10146, "7292", "07292", "v07292.zip", 7292])
def test_finding11_nhtsa_shipped_names(spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no such file here: the name means the shipped test
    number = int(re.sub(r"\D", "", str(spec)))
    assert shipped.resolve(spec) == nhtsa.shipped_test(number)
    assert nhtsa.read_test(spec).number == number


def test_finding11_nhtsa_cli_takes_a_shipped_test_by_name_and_number(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = _run(capsys, "nhtsa", "v10146.zip", "--json", "--units", "si")
    assert code == 0 and json.loads(out)["test"] == 10146
    code, out, _ = _run(capsys, "nhtsa", "7292")
    assert code == 0 and out.startswith("NHTSA test 7292 (VTV")


def test_finding11_nhtsa_an_existing_path_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "7292").mkdir()  # a folder of that name, without a header: read, and refused as such
    with pytest.raises(nhtsa.NhtsaFormatError, match="EV5 header"):
        nhtsa.read_test("7292")


@pytest.mark.parametrize("spec", ["1234", "v99999.zip", "figs/v10146.zip", "camry.zip", ""])
def test_finding11_nhtsa_unknown_test_lists_the_shipped_ones(spec, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as err:
        nhtsa.read_test(spec)
    assert err.value.arg == "path" and err.value.value == spec
    for n in nhtsa.SHIPPED_TESTS:
        assert str(n) in str(err.value) and nhtsa.shipped_test(n).name in str(err.value)
    code, _, msg = _run(capsys, "nhtsa", spec)
    assert code == 2 and msg.startswith("crashmc: error: FILE ") and "10146 (v10146.zip), 7292 (v07292.zip)" in msg
    with pytest.raises(InputError, match="number must be a shipped test's number"):
        nhtsa.shipped_test(1234)
    with pytest.raises(InputError, match="path must be a path, or a shipped test's number") as err:
        nhtsa.read_test(1234)
    assert err.value.value == 1234


def test_finding11_nhtsa_command_line_in_a_fresh_folder(tmp_path):
    """The README's command as a user types it, from a folder that holds no test file."""
    out = subprocess.run(
        [sys.executable, "-W", "ignore", "-m", "crashmc", "nhtsa", "v10146.zip", "--units", "metric"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("NHTSA test 10146 (VTB")


# ---- one frame, named, in text, JSON and figures ---------------------------------------------------


def _sensor_rows(text: str) -> list[tuple[str, float, float]]:
    rows = re.findall(r"^ {4}(\S+ ch \d+/\d+)\s+x right\s+(-?[\d.]+) km/h\s+y forward\s+(-?[\d.]+) km/h$", text, re.M)
    return [(label, float(x), float(y)) for label, x, y in rows]


def test_finding12_nhtsa_vectors_in_crashmcs_frame_named_everywhere(capsys, taurus_si):
    test, res = taurus_si
    code, text, err = _run(capsys, "nhtsa", "7292", "--units", "metric")
    assert code == 0, err
    # the frame is named at every ΔV, and no component is printed without its direction
    assert text.count("x right, y forward (crashmc, §1)") == 2
    for line in text.splitlines():
        if re.search(r"\b[xy] -?\d", line):
            pytest.fail(f"a component printed without its direction: {line!r}")
    rows = _sensor_rows(text)
    assert len(rows) == 6
    # crashmc's frame from the raw SAE integrals (SAE: x forward, y right): x right = y_SAE, y forward = x_SAE
    dv = {v: nhtsa.delta_v(test, v) for v in (1, 2)}
    sensors = [s for v in (1, 2) for s in dv[v].sensors]
    for (label, x, y), s in zip(rows, sensors):
        assert label == s.label
        assert x == pytest.approx(s.dvy[-1] / units.KPH, abs=0.006)
        assert y == pytest.approx(s.dvx[-1] / units.KPH, abs=0.006)
    # vehicle 1 of the offset frontal test: pushed back and to its right, as the left sill's SAE channels say
    label, x, y = rows[0]
    assert label.startswith("DSLF") and x > 0 > y
    assert "x right" in str(dv[1]) and "y forward" in str(dv[1])


@pytest.mark.parametrize("system", ["si", "metric", "us"])
def test_finding12_nhtsa_json_honours_units(system, capsys, taurus_si):
    _, res = taurus_si
    code, out, _ = _run(capsys, "nhtsa", "7292", "--json", "--units", system)
    assert code == 0
    payload = json.loads(out)
    f, label = SPEED[system]
    lf, llabel = LENGTH[system]
    assert payload["units_system"] == system and "note" not in payload
    units_of = payload["units"]
    assert units_of["speed"] == units_of["x"] == units_of["magnitude"] == label
    assert units_of["depths"] == llabel and units_of["mass"] == ("lb" if system == "us" else "kg")
    assert units_of["theta"] == ("rad" if system == "si" else "deg")
    for got, want in zip(payload["vehicles"], res["vehicles"]):
        assert got["speed"] == pytest.approx(want["speed"] / f)
        assert got["mass"] == pytest.approx(want["mass"] / (units.LB if system == "us" else 1.0))
        assert got["crush"]["depths"] == pytest.approx([d / lf for d in want["crush"]["depths"]])
        for key in ("x", "y", "magnitude", "peak_magnitude", "spread"):
            assert got["delta_v"][key] == pytest.approx(want["delta_v"][key] / f)
        for gs, ws in zip(got["delta_v"]["sensors"], want["delta_v"]["sensors"]):
            assert (gs["x"], gs["y"]) == pytest.approx((ws["x"] / f, ws["y"] / f))
        assert got["delta_v"]["axes"].startswith("crashmc") and "x to the vehicle's right, y forward" in got["delta_v"]["axes"]
    theta = res["momentum_balance"]["theta"]
    assert payload["momentum_balance"]["theta"] == pytest.approx(theta if system == "si" else np.degrees(theta))


def test_finding12_nhtsa_json_agrees_with_the_text(capsys):
    _, text, _ = _run(capsys, "nhtsa", "7292", "--units", "metric")
    _, out, _ = _run(capsys, "nhtsa", "7292", "--units", "metric", "--json")
    payload = json.loads(out)
    sensors = [s for v in payload["vehicles"] for s in v["delta_v"]["sensors"]]
    for (label, x, y), s in zip(_sensor_rows(text), sensors, strict=True):
        assert label == s["label"] and x == pytest.approx(s["x"], abs=0.006) and y == pytest.approx(s["y"], abs=0.006)


def test_finding12_nhtsa_figures_plot_what_the_json_says(capsys, tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    from crashmc.figures import nhtsa as nhtsa_figures

    saved = {}
    real = nhtsa_figures.save

    def keep(fig, folder, name, **kw):
        saved[name] = fig
        return real(fig, folder, name, **kw)

    monkeypatch.setattr(nhtsa_figures, "save", keep)
    code, out, _ = _run(capsys, "nhtsa", "7292", "--units", "us", "--json", "--out", str(tmp_path))
    assert code == 0
    payload = json.loads(out)
    fig = saved["nhtsa_7292_pulses"]
    dv_axes = [ax for ax in fig.axes if ax.get_title().startswith("vehicle") and "ΔV" in ax.get_title()]
    assert len(dv_axes) == 2
    for ax, veh in zip(dv_axes, payload["vehicles"]):
        assert "x right, y forward" in ax.get_title() and "SAE" not in ax.get_title()
        assert ax.get_ylabel() == "ΔV (mph)"
        lines = {ln.get_label(): ln.get_ydata()[-1] for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        for s in veh["delta_v"]["sensors"]:
            assert lines[f"{s['label']} x right"] == pytest.approx(s["x"], rel=1e-9)
            assert lines[f"{s['label']} y forward"] == pytest.approx(s["y"], rel=1e-9)
    for ax in fig.axes:
        assert "SAE" not in ax.get_title()


def test_finding12_delta_v_text_of_the_python_api_names_its_frame():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        test = nhtsa.read_test(10146)
        dv = nhtsa.delta_v(test, 1)
        body = nhtsa.delta_v(test, 1, frame="body")
    assert "ground frame: vehicle 1's axes at contact, x right, y forward (crashmc, §1)" in str(dv)
    assert "body frame" in str(body) and "x right" in str(body)
    assert f"y forward {dv.y:+.2f} m/s" in str(dv) and dv.y < 0  # a frontal barrier test: ΔV backwards


@pytest.mark.parametrize(
    "system, width, max_crush",
    [
        ("si", "width 1.260 m", "max dynamic crush 0.677 m"),
        ("metric", "width 1260 mm", "max dynamic crush 677 mm"),
        ("us", "width 49.6 in", "max dynamic crush 26.6 in"),
    ],
)
def test_lengths_print_to_the_systems_precision(capsys, system, width, max_crush):
    """A crush width, average and dynamic crush print with as many decimals as the system's
    crush depths (in SI, not rounded to whole metres)."""
    code, out, _ = _run(capsys, "nhtsa", "10146", "--units", system)
    assert code == 0 and width in out and max_crush in out
