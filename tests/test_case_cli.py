"""Case files (TOML with pint units) and the crashmc command line."""

from __future__ import annotations

import json

import pytest

import crashmc
from crashmc import cli, mc, units, workflow
from crashmc.case import CaseError, loads
from crashmc.mc.example import example_inputs

from conftest import OUTPUT_MAP, load_cases, published_tolerance

PUBLISHED = {c["id"]: c for c in load_cases()}
MINIMAL = """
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
theta_n = "6.141 deg"
"""


def test_pint_factors_are_the_exact_units_of_model_section1():
    for text, kind, factor in (
        ("1 lb", "mass", units.LB),
        ("1 ft", "length", units.FT),
        ("1 in", "length", units.IN),
        ("1 mph", "speed", units.MPH),
        ("1 lbf*ft", "energy", units.LBF_FT),
        ("1 deg", "angle", units.DEG),
    ):
        assert units.parse(text, kind) == pytest.approx(factor, rel=1e-15)


@pytest.mark.parametrize(
    "name, case_id, method",
    [
        ("published_4_1", "table-4-1/4-2", "momentum"),
        ("published_4_3", "table-4-3/4-4", "energy"),
        ("published_5_1", "table-5-1/5-2", "momentum"),
        ("published_5_3", "table-5-3/5-4", "energy"),
    ],
)
def test_shipped_published_cases_reproduce_the_tables(name, case_id, method):
    """One shipped case file per published case; each reproduces its table."""
    out = workflow.solve(cli.load_case(name))
    assert set(out) >= {method}
    result = out[method]
    assert result.status == crashmc.Status.OK
    for key, value in PUBLISHED[case_id]["outputs"].items():
        field, unit = OUTPUT_MAP[key]
        assert abs(getattr(result, field) / unit - value) <= published_tolerance(value), (case_id, key)
    if method == "momentum":
        # §5: the energy method fed the momentum result recovers the speeds: to round-off for
        # e = 0; with restitution only as far as n is aligned with the impulse (here to the
        # printed precision of theta_n), so to the published tolerance
        case = cli.load_case(name)
        rel = 1e-12 if case.collision["e"] == 0 else 1e-3
        assert out["energy_from_momentum"]
        assert out["energy"].v1 == pytest.approx(case.need("vehicle1.v"), rel=rel)
        assert out["energy"].v2 == pytest.approx(case.need("vehicle2.v"), rel=rel)


def test_shipped_illustrative_case_is_the_python_example_study():
    a = workflow.run_mc(cli.load_case("illustrative_crash3"), samples=60_000, seed=4)
    b = mc.run("crash3", example_inputs(), n=60_000, seed=4)
    assert a.status_counts == b.status_counts
    for o in b.outputs:
        assert a.mean(o) == b.mean(o) and a.std(o) == b.std(o) and a.quantile(o, 0.9) == b.quantile(o, 0.9)


def test_units_in_case_files_are_converted():
    case = loads(MINIMAL)
    assert case.vehicles[0].values["mass"] == pytest.approx(4000 * units.LB, rel=1e-15)
    assert case.collision["theta"] == pytest.approx(-150 * units.DEG, rel=1e-15)
    si = loads(MINIMAL.replace('"4000 lb"', '"1814.36948 kg"'))
    assert si.vehicles[0].values["mass"] == 1814.36948


@pytest.mark.parametrize(
    "edit, field, line, rule",
    [
        (('mass = "4000 lb"', 'mass = "4000 mph"'), "vehicle1.mass", 3, "is not a mass"),
        (('k = "4.484 ft"', 'wheelbase = "9 ft"'), "vehicle1.wheelbase", 4, "not a known field"),
        (('mass = "3500 lb"', 'mass = "-3500 lb"'), "vehicle2.mass", 9, "must be finite and > 0"),
        (('theta_n = "6.141 deg"', 'theta_n = "6.141 deg"\ne = 1.5'), "collision.e", 17, "must be in [0, 1]"),
        (('v = "20 mph"', 'v = "twenty"'), "vehicle1.v", 7, "cannot read"),
        (('k = "4.288 ft"', ""), "vehicle2.k", None, "is required"),
    ],
)
def test_case_errors_name_field_line_and_rule(edit, field, line, rule):
    text = MINIMAL.replace(*edit, 1)
    with pytest.raises(CaseError) as exc:
        loads(text, "bad.toml")
    msg = str(exc.value)
    assert field in msg and rule in msg, msg
    if line is not None:
        assert msg.startswith(f"bad.toml:{line}:"), msg
        assert text.splitlines()[line - 1].split("=")[0].strip() == field.split(".")[-1]  # that line holds the field
    assert isinstance(exc.value, crashmc.InputError)


def test_malformed_toml_and_unknown_sections():
    with pytest.raises(CaseError, match=r"bad.toml:3: TOML: is malformed"):
        loads('[vehicle1]\nmass = "1 kg"\nk = = 3\n', "bad.toml")
    with pytest.raises(CaseError, match="weather: is not a known section"):
        loads(MINIMAL + "\n[weather]\nrain = true\n", "bad.toml")


def test_crush_and_uncertainty_errors():
    base = cli.load_case("illustrative_crash3").text
    with pytest.raises(CaseError, match=r"vehicle1.crush.face: must be one of"):
        loads(base.replace('face = "front"', 'face = "roof"', 1))
    with pytest.raises(CaseError, match="vehicle1.crush.depths: needs as many points as positions"):
        loads(base.replace('"0.15 m"]', '"0.15 m", "0.1 m"]', 1))
    with pytest.raises(CaseError, match="vehicle1.mass: dist must be one of"):
        loads(base.replace('dist = "normal", mean = "1650 kg"', 'dist = "gaussian", mean = "1650 kg"', 1))
    with pytest.raises(CaseError, match="vehicle1.mass.sd: .* is not a mass"):
        loads(base.replace('sd = "40 kg"', 'sd = "40 m"', 1))
    with pytest.raises(CaseError, match="vehicle1.mass: sd must be >= 0"):
        loads(base.replace('sd = "40 kg"', 'sd = "-40 kg"', 1))
    with pytest.raises(CaseError, match="vehicle1.paint: is not a field that can be uncertain"):
        loads(base + '"vehicle1.paint" = { dist = "uniform", lo = 0, hi = 1 }\n')


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_crush_cases_sweep_and_find_pdof_recompute_crush_energy_per_theta_e():
    """The §6 force-angle correction makes crush energy depend on theta_e: a crush case's
    sweep and roots must use crash3 at each theta_e, not the nominal energy."""
    case = cli.load_case("illustrative_crash3")
    grid, r = workflow.sweep(case, points=13)
    k = 1  # 30 deg, away from the case's nominal 22.9 deg
    kw = workflow.crash3_kwargs(case)
    kw["theta_e"] = grid[k]
    one = crashmc.crash3(kw.pop("depths1"), kw.pop("positions1"), kw.pop("depths2"), kw.pop("positions2"), **kw)
    assert r.energy[k] == one.energy and r.v1[k] == one.v1 and r.delta_v2[k] == one.delta_v2
    assert r.energy[k] != workflow.solve(case)["energy"].energy
    nominal = workflow.solve(case)["energy"]
    roots = workflow.find_pdof(case, closing_heading=float(crashmc.heading(nominal.closing_vx, nominal.closing_vy)))
    i = int(abs(roots.theta_e - case.collision["theta_e"]).argmin())
    assert abs(roots.theta_e[i] - case.collision["theta_e"]) < 1e-9
    assert roots.result.v1[i] == pytest.approx(nominal.v1, rel=1e-9) and roots.result.energy[i] == pytest.approx(
        nominal.energy, rel=1e-9
    )


def test_cli_solve_json_and_units(capsys):
    code, out, _ = run_cli(capsys, "solve", "published_4_1", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["units"]["delta_v1"] == "mph" and data["status"] == {"momentum": "ok", "energy": "ok"}
    assert data["energy_from_momentum"] and abs(data["energy"]["v1"] - 20.0) < 1e-9
    assert abs(data["momentum"]["delta_v1"] - 22.86) <= published_tolerance(22.86)
    code, out, _ = run_cli(capsys, "solve", "published_4_1", "--json", "--units", "si")
    assert json.loads(out)["momentum"]["delta_v1"] == pytest.approx(22.86 * units.MPH, rel=1e-3)


def test_cli_find_pdof_and_sweep(capsys):
    code, out, _ = run_cli(capsys, "find-pdof", "published_4_3", "--speed-ratio", "2", "--json")
    roots = json.loads(out)["roots"]
    assert code == 0 and len(roots) == 1 and abs(roots[0]["theta_e_deg"] - 7.067) < 0.02
    assert roots[0]["v1"] == pytest.approx(20.0, rel=2e-3) and roots[0]["v2"] == pytest.approx(40.0, rel=2e-3)
    code, out, _ = run_cli(capsys, "sweep", "published_4_3", "--points", "13", "--json")
    data = json.loads(out)
    assert code == 0 and len(data["theta_e"]) == 13 and data["theta_e"][-1] == pytest.approx(360.0)
    code, _, err = run_cli(capsys, "find-pdof", "published_4_3")
    assert code == 2 and "exactly one" in err


def test_cli_demo_writes_a_reproducible_report_and_never_overwrites(capsys, tmp_path):
    out_dir = tmp_path / "report"
    code, out, _ = run_cli(capsys, "demo", "--samples", "50000", "--out", str(out_dir))
    assert code == 0 and "ILLUSTRATIVE" in out and f"wrote {out_dir / 'summary.json'}" in out
    report = json.loads((out_dir / "summary.json").read_text())
    assert report["crashmc"] == crashmc.__version__ and report["seed"] == 1 and report["samples"] == 50_000
    assert report["case"] == "illustrative_crash3.toml" and report["statistics"]["delta_v1"]["unit"] == "mph"
    code, _, err = run_cli(capsys, "demo", "--samples", "50000", "--out", str(out_dir))
    assert code == 2 and "already holds a report" in err
    code, _, _ = run_cli(capsys, "demo", "--samples", "50000", "--out", str(out_dir), "--force")
    assert code == 0
    assert not list(out_dir.glob(".summary.*"))  # no temporary file left behind


def test_cli_demo_default_folder_is_never_overwritten(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for folder in ("crashmc-demo", "crashmc-demo-2"):
        code, out, _ = run_cli(capsys, "demo", "--samples", "20000")
        assert code == 0 and f"wrote {folder}/summary.json" in out
    assert (tmp_path / "crashmc-demo" / "summary.json").exists() and (tmp_path / "crashmc-demo-2" / "summary.json").exists()


def test_cli_exit_codes_for_bad_input(capsys, tmp_path):
    code, _, err = run_cli(capsys, "solve", str(tmp_path / "missing.toml"))
    assert code == 2 and "missing.toml: file: cannot be read (No such file or directory)" in err
    bad = tmp_path / "bad.toml"
    bad.write_text(MINIMAL.replace('"4000 lb"', '"4000 mph"'))
    code, _, err = run_cli(capsys, "solve", str(bad))
    assert code == 2 and f"{bad}:3: vehicle1.mass" in err
    code, _, _ = run_cli(capsys, "mc", "published_4_1", "--samples", "0")
    assert code == 2
    code, _, _ = run_cli(capsys, "no-such-command")
    assert code == 2


def test_cli_mc_on_a_case_with_uncertain_speeds(capsys, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(MINIMAL + 'e = 0.0\n[uncertainty]\n"vehicle1.v" = { dist = "normal", mean = "20 mph", sd = "2 mph" }\n')
    code, out, _ = run_cli(capsys, "mc", str(path), "--samples", "20000", "--seed", "3", "--json")
    data = json.loads(out)
    assert code == 0 and data["model"] == "momentum" and data["seed"] == 3
    assert data["statistics"]["delta_v1"]["mean"] == pytest.approx(22.86, rel=0.02)


def test_finding2_a_case_without_restitution_names_collision_e(capsys, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(MINIMAL)
    for command in ("solve", "mc"):
        code, _, err = run_cli(capsys, command, str(path), *(("--samples", "1000") if command == "mc" else ()))
        assert code == 2 and "collision.e: is required" in err, err


def test_console_script_is_installed():
    import shutil
    import subprocess
    import sys

    exe = shutil.which("crashmc") or str(__import__("pathlib").Path(sys.executable).parent / "crashmc")
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and crashmc.__version__ in out.stdout
