"""The command line never presents a run without a result as a success, reports plausibility
warnings in its own words (``--strict`` refuses them), and its tables, figures and options say
what they hold."""

from __future__ import annotations

import argparse
import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import crashmc
from crashmc import cli, workflow
from crashmc.cli import commands, report

ROOT = Path(__file__).resolve().parents[1]

#: the README's crush case, vehicle 2 struck on its left at theta = -90 deg
CRUSH_CASE = """
title = "Front-to-side impact"
[vehicle1]
mass = "1650 kg"
k = "1.35 m"
width = "1.80 m"
a = "1.85 m"
b = "2.70 m"
[vehicle1.crush]
face = "front"
depths = ["12 cm", "30 cm", "42 cm", "44 cm", "33 cm", "15 cm"]
positions = ["0 m", "0.34 m", "0.68 m", "1.02 m", "1.36 m", "1.70 m"]
[vehicle1.stiffness]
A = "245 lbf/in"
B = "95 lbf/in^2"
[vehicle2]
mass = "1400 kg"
k = "1.25 m"
width = "1.75 m"
a = "1.70 m"
b = "2.50 m"
[vehicle2.crush]
face = "left"
depths = ["10 cm", "20 cm", "30 cm", "25 cm", "15 cm", "5 cm"]
positions = ["0 m", "0.5 m", "1.0 m", "1.5 m", "2.0 m", "2.5 m"]
[vehicle2.stiffness]
A = "200 lbf/in"
B = "80 lbf/in^2"
[collision]
theta = "-90 deg"
theta_e = "5 deg"
e = 0.1
[uncertainty]
"collision.theta_e" = { dist = "normal", mean = "5 deg", sd = "5 deg" }
"vehicle1.crush.depths" = { sd = "2 cm", offset_sd = "1 cm" }
"""

MOMENTUM_CASE = """
[vehicle1]
mass = "4000 lb"
k = "4.484 ft"
x = "24 in"
y = "60 in"
v = "20 mph"
[vehicle2]
mass = "3500 lb"
k = "4.288 ft"
x = "24 in"
y = "60 in"
v = "40 mph"
[collision]
theta = "-150 deg"
theta_n = "{theta_n} deg"
e = 0.0
"""
#: theta_n turned half a turn: the contact points separate along n
SEPARATING = MOMENTUM_CASE.format(theta_n="186.141")
#: ... with an energy and a force direction as well, so that the energy method runs on its own
SEPARATING_WITH_ENERGY = SEPARATING + 'theta_e = "7.067 deg"\nenergy = "173275 lbf*ft"\n'
#: both methods from their own inputs, both with a result
BOTH_OWN_INPUTS = MOMENTUM_CASE.format(theta_n="6.141") + 'theta_e = "7.5 deg"\nenergy = "180000 lbf*ft"\n'

MESSAGE = "case.toml:3: vehicle1.mass = 1480 g is below the 300 kg of the lightest road vehicle"


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- a run without a result ------------------------------------------------------------------


def test_finding9_solve_exit_code_no_result(capsys, tmp_path):
    path = write(tmp_path, CRUSH_CASE)
    out = workflow.solve(cli.load_case(str(path)))
    assert out["energy"].status == crashmc.Status.FORCE_FROM_INSIDE  # the premise
    code, stdout, err = run(capsys, "solve", path)
    assert code == commands.EXIT_NO_RESULT == 4
    assert "nan" not in stdout.lower()  # no table of undefined numbers
    assert "force_from_inside" in err and "vehicle 2's crushed face (left) comes from inside the vehicle" in err
    assert "the profile is on the wrong face or theta_e is wrong" in err
    code, stdout, err = run(capsys, "solve", path, "--json")
    data = json.loads(stdout)
    assert code == 4 and data["status"]["energy"] == "force_from_inside"
    assert "vehicle 2's crushed face (left)" in data["no_result"]["energy"] and "crashmc: no result" in err


def test_finding9_solve_exit_code_separating_contact(capsys, tmp_path):
    path = write(tmp_path, SEPARATING)
    code, stdout, err = run(capsys, "solve", path)
    assert code == 4 and "nan" not in stdout.lower()
    assert "momentum" in err and "separating_contact" in err and "do not close on each other" in err
    assert "theta_n" in err  # what to check


def test_finding9_partial_result_exit_0_names_the_column(capsys, tmp_path):
    path = write(tmp_path, SEPARATING_WITH_ENERGY)
    code, stdout, err = run(capsys, "solve", path)
    assert code == 0, err
    assert "the momentum column has no result: status separating_contact" in stdout
    assert "delta-V, vehicle 1" in stdout  # the energy column's numbers are there
    data = json.loads(run(capsys, "solve", path, "--json")[1])
    assert set(data["no_result"]) == {"momentum"} and data["status"]["energy"] == "ok"
    assert math.isfinite(data["energy"]["delta_v1"])


def test_finding9_mc_exit_code_no_valid_sample(capsys, tmp_path):
    path = write(tmp_path, CRUSH_CASE)
    report_dir = tmp_path / "report"
    code, stdout, err = run(capsys, "mc", path, "--samples", "20000", "--out", report_dir)
    assert code == 4
    assert "none of the 20,000 samples has a valid result" in err and "force_from_inside 20,000" in err
    assert "comes from inside the vehicle" in err and "no report written" in err
    assert "nan" not in stdout.lower() and not (report_dir / "summary.json").exists()
    code, stdout, _ = run(capsys, "mc", path, "--samples", "20000", "--json")
    data = json.loads(stdout)
    assert code == 4 and data["status_counts"]["force_from_inside"] == 20000 and "force_from_inside" in data["no_result"]
    code, stdout, _ = run(capsys, "mc", "illustrative_crash3", "--samples", "20000", "--json")
    assert code == 0 and json.loads(stdout)["no_result"] is None


def test_finding9_demo_is_unaffected(capsys, tmp_path):
    code, stdout, err = run(capsys, "demo", "--samples", "20000", "--out", tmp_path / "demo")
    assert code == 0, err
    assert "crashmc: no result" not in err
    assert "physics check" in stdout and (tmp_path / "demo" / "summary.json").exists()


def test_finding9_find_pdof_without_a_root_has_no_result(capsys, monkeypatch):
    real = workflow.find_pdof

    def none_found(case, **evidence):
        roots = real(case, **evidence)
        keep = np.zeros(len(roots.theta_e), dtype=bool)
        return type("Roots", (), {"theta_e": roots.theta_e[keep], "result": roots.result})()

    monkeypatch.setattr(commands.workflow, "find_pdof", none_found)
    code, _, err = run(capsys, "find-pdof", "published_4_3", "--speed-ratio", "2")
    assert code == 4 and "no force direction theta_e" in err


def test_finding9_sweep_without_a_valid_angle_has_no_result(capsys, monkeypatch):
    real = workflow.sweep

    def all_inside(case, **kw):
        grid, r = real(case, **kw)
        r.status[:] = crashmc.Status.FORCE_FROM_INSIDE
        return grid, r

    monkeypatch.setattr(commands.workflow, "sweep", all_inside)
    code, _, err = run(capsys, "sweep", "published_4_3", "--points", "13")
    assert code == 4 and "no theta_e of the 13" in err and "force_from_inside 13" in err


def test_finding9_exit_codes_are_documented():
    doc = cli.__doc__
    page = (ROOT / "docs" / "cli.md").read_text()
    for code in (commands.EXIT_OK, commands.EXIT_INPUT, commands.EXIT_INTERNAL, commands.EXIT_NO_RESULT, 130):
        assert f"* {code}:" in doc and f"| {code} |" in page, code
    assert "--strict" in doc and "--strict" in page


# ---- plausibility warnings ----------------------------------------------------------------------


@pytest.fixture
def implausible(monkeypatch):
    """load_case warns (twice, as a loader reading a field twice would) before it loads."""
    real = commands.load_case

    def load(name):
        for _ in range(2):
            warnings.warn(
                crashmc.PlausibilityWarning(
                    "case.toml:3: vehicle1.mass", "1480 g", "is below the 300 kg of the lightest road vehicle"
                ),
                stacklevel=2,
            )
        return real(name)

    monkeypatch.setattr(commands, "load_case", load)


def test_plausibility_warning_printed_once_in_crashmc_words(capsys, implausible):
    code, stdout, err = run(capsys, "solve", "published_4_1")
    assert code == 0 and "delta-V, vehicle 1" in stdout
    assert err.count(f"crashmc: warning: {MESSAGE}") == 1
    assert "PlausibilityWarning" not in err and "warnings.warn" not in err  # not Python's format
    # a second command in the same process warns again
    assert run(capsys, "solve", "published_4_1")[2].count("crashmc: warning:") == 1


@pytest.mark.parametrize("where", ["before", "after"])
def test_strict_refuses_an_implausible_input(capsys, implausible, where):
    argv = ["--strict", "solve", "published_4_1"] if where == "before" else ["solve", "published_4_1", "--strict"]
    code, stdout, err = run(capsys, *argv)
    assert code == commands.EXIT_INPUT and stdout == ""
    assert f"crashmc: error: {MESSAGE} (--strict)" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["solve", "published_4_1"],
        ["mc", "published_4_1", "--samples", "1000"],
        ["demo", "--samples", "20000"],
        ["sweep", "published_4_3", "--points", "5"],
        ["find-pdof", "published_4_3", "--speed-ratio", "2"],
        ["cases"],
    ],
)
def test_json_outputs_carry_the_warnings(capsys, monkeypatch, tmp_path, implausible, argv):
    monkeypatch.chdir(tmp_path)
    code, stdout, _ = run(capsys, *argv, "--json")
    data = json.loads(stdout)
    assert code == 0 and isinstance(data, dict) and data["warnings"].count(MESSAGE) == 1


def test_json_outputs_without_warnings_say_so(capsys):
    for argv in (["solve", "published_4_1"], ["cases"], ["sweep", "published_4_3", "--points", "3"]):
        assert json.loads(run(capsys, *argv, "--json")[1])["warnings"] == []


def test_emit_json_adds_the_warnings_to_any_object(capsys):
    report.WARNINGS.clear()
    report.warn("--threads 9 is more than the 8 cores")
    report.emit_json({"test": 1, "warnings": ["from the library"]})
    data = json.loads(capsys.readouterr().out)
    assert data == {"test": 1, "warnings": ["from the library", "--threads 9 is more than the 8 cores"]}
    report.WARNINGS.clear()


def test_mc_report_records_the_warnings(capsys, tmp_path, implausible):
    code, _, err = run(capsys, "mc", "published_4_1", "--samples", "1000", "--out", tmp_path / "r")
    assert code == 0, err
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["warnings"] == [MESSAGE]


# ---- tables, figures and options ----------------------------------------------------------------


def test_finding13_solve_difference_column_is_relative_percent(capsys, tmp_path):
    path = write(tmp_path, BOTH_OWN_INPUTS)
    code, stdout, err = run(capsys, "solve", path, "--units", "si")
    assert code == 0, err
    header = next(line for line in stdout.splitlines() if line.startswith("quantity"))
    assert header.split()[-2:] == ["diff", "%"] and "difference" not in header
    data = json.loads(run(capsys, "solve", path, "--units", "si", "--json")[1])
    for field, label in (("delta_v1", "delta-V, vehicle 1"), ("energy_loss", "energy dissipated")):
        m, e = data["momentum"][field], data["energy"][field]
        row = next(line for line in stdout.splitlines() if line.startswith(label))
        assert float(row.split()[-1]) == pytest.approx(100 * abs(m - e) / max(abs(m), abs(e)), rel=0.02, abs=0.006)


def test_finding13_differences_of_angles_wrap_and_of_zeros_use_their_kind():
    deg = math.pi / 180
    rows = [
        ("pdof_x", "", "angle", -179.9 * deg, 179.9 * deg),
        ("v1", "", "speed", 20.0, 20.0),
        ("closing_speed_after", "", "speed", 1e-17, -1e-17),
    ]
    d = commands._differences(rows)
    assert d["pdof_x"] == pytest.approx(0.2 / 179.9, rel=1e-9)
    assert d["closing_speed_after"] < 1e-15 and d["v1"] == 0


def _scene_figures(capsys, monkeypatch, tmp_path, name, units):
    from crashmc import figures

    figs = {}
    real = figures.save

    def keep(fig, folder, fname, **kw):
        figs[fname] = fig
        return real(fig, folder, fname, **kw)

    monkeypatch.setattr(figures, "save", keep)
    code, _, err = run(capsys, "solve", name, "--units", units, "--out", tmp_path / name, "--force")
    assert code == 0, err
    return figs["scene"]


@pytest.mark.parametrize(
    "name, units",
    [("illustrative_crash3", "metric"), ("illustrative_crash3", "us"), ("published_4_1", "us"), ("published_4_3", "si")],
)
def test_finding13_scene_speed_labels_clear_of_arrows_and_each_other(capsys, monkeypatch, tmp_path, name, units):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = _scene_figures(capsys, monkeypatch, tmp_path, name, units)
    FigureCanvasAgg(fig).draw()  # (closing the figure took its canvas)
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    speed = [t for t in ax.texts if t.get_text().endswith((" before", " after"))]
    assert len(speed) >= 3
    boxes = [t.get_window_extent(renderer) for t in speed]
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    s = np.linspace(0, 1, 200)[:, None]
    for t, box in zip(speed, boxes):
        for a in arrows:
            tail, tip = ax.transData.transform(a.xyann), ax.transData.transform(a.xy)
            assert box.count_contains(tail + s * (tip - tail)) == 0, (t.get_text(), "covers an arrow")
        others = [b for u, b in zip(speed, boxes) if u is not t]
        assert not any(box.overlaps(b) for b in others), (t.get_text(), "covers another label")


def test_finding13_threads_beyond_the_cores_warn(capsys, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    code, _, err = run(capsys, "mc", "published_4_1", "--samples", "1000", "--threads", "3")
    assert code == 0 and "crashmc: warning: --threads 3 is more than the 2 cores of this machine" in err
    data = json.loads(run(capsys, "mc", "published_4_1", "--samples", "1000", "--threads", "3", "--json")[1])
    assert any("--threads 3" in w for w in data["warnings"])
    assert "warning" not in run(capsys, "mc", "published_4_1", "--samples", "1000", "--threads", "2")[2]


@pytest.mark.parametrize("text", ["13", "1.3e1", "1_3", "13.0"])
def test_finding13_points_takes_the_number_forms_of_samples(capsys, text):
    code, stdout, err = run(capsys, "sweep", "published_4_3", "--points", text, "--json")
    assert code == 0, err
    assert len(json.loads(stdout)["theta_e"]) == 13
    code, _, err = run(capsys, "mc", "published_4_1", "--samples", text, "--json")
    assert code == 0, err


@pytest.mark.parametrize("text, rule", [("1e9", "from 2 to 1,000,000"), ("1", "from 2 to"), ("12.5", "whole number")])
def test_finding13_points_out_of_range_is_refused(capsys, text, rule):
    code, stdout, err = run(capsys, "sweep", "published_4_3", "--points", text)
    assert code == 2 and stdout == "" and "--points" in err and rule in err and text in err


def test_finding13_every_argument_of_every_subcommand_has_help():
    """Every option has a help text, but a deprecated alias, which is read and hidden."""
    from crashmc.cli.options import DEPRECATED_OPTIONS

    missing = []

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{path} {name}")
            elif not action.help or (action.help == argparse.SUPPRESS and action.dest not in DEPRECATED_OPTIONS):
                missing.append(f"{path}: {'/'.join(action.option_strings) or action.dest}")

    walk(cli.build_parser(), "crashmc")
    assert not missing, missing
