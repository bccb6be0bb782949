"""The command line gives the library's answers or refuses: published tables, sideswipes and
the §5 agreement through `crashmc solve --json`, case-file rules with their file:line, and
the paths that used to give a confident wrong number."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import crashmc
from crashmc import cli, units, workflow
from crashmc.case import CaseError, loads

from conftest import OUTPUT_MAP, load_cases, published_tolerance

PUBLISHED = {c["id"]: c for c in load_cases()}
CASES = Path(crashmc.__file__).parent / "cases"


def run(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def solve_json(capsys, *argv):
    code, out, err = run(capsys, "solve", *argv, "--json", "--units", "us")
    assert code == 0, err
    return json.loads(out)


# JSON field names of the published outputs, in US units
US_UNIT = {"mph": 1.0, "degps": 1.0, "lbfft": 1.0, "deg": 1.0}


@pytest.mark.parametrize(
    "name, case_id, method",
    [
        ("published_4_1", "table-4-1/4-2", "momentum"),
        ("published_4_3", "table-4-3/4-4", "energy"),
        ("published_5_1", "table-5-1/5-2", "momentum"),
        ("published_5_3", "table-5-3/5-4", "energy"),
    ],
)
def test_published_tables_through_solve_json(capsys, name, case_id, method):
    data = solve_json(capsys, name)
    assert data["units"]["delta_v1"] == "mph" and data["units"]["omega1_after"] == "deg/s"
    for key, value in PUBLISHED[case_id]["outputs"].items():
        field = OUTPUT_MAP[key][0]
        assert abs(data[method][field] - value) <= published_tolerance(value), (case_id, key, data[method][field], value)
    if method == "momentum":
        # the energy column, fed the momentum result (§5), agrees to round-off
        assert data["energy_from_momentum"] and data["largest_relative_difference"] <= 1e-9
        for field, m in data["momentum"].items():
            e = data["energy"][field]
            assert abs(m - e) <= 1e-9 * max(abs(m), abs(e), 1.0), field


@pytest.mark.parametrize("theta_n, e, mu_frac", [(30.0, 0.0, 0.8), (-20.0, 0.3, 1.0), (15.0, 0.2, 0.5), (6.141, 0.1, 0.0)])
def test_momentum_cases_agree_with_the_fed_energy_method_to_round_off(capsys, tmp_path, theta_n, e, mu_frac):
    """Sliding (mu_frac < 1) and restitution with n off the impulse: the energy method fed
    the separation velocity agrees to round-off (before, fed only e, it differed by 1e-1)."""
    text = (CASES / "published_4_1.toml").read_text()
    text = text.replace('theta_n = "6.141 deg"', f'theta_n = "{theta_n} deg"').replace("e = 0.0", f"e = {e}")
    text = text.replace("mu_frac = 1.0", f"mu_frac = {mu_frac}")
    path = tmp_path / "case.toml"
    path.write_text(text)
    data = solve_json(capsys, str(path))
    assert data["status"] == {"momentum": "ok", "energy": "ok"}
    assert data["largest_relative_difference"] <= 1e-9
    assert data["energy"]["v1"] == pytest.approx(20.0, rel=1e-12) and data["energy"]["v2"] == pytest.approx(40.0, rel=1e-12)


def test_sideswipe_cases_are_solved_as_sliding(capsys):
    """The energy-method sideswipe case recovers the momentum case's speeds to the precision
    of its printed inputs (solved as pinned it gave wrong speeds)."""
    mom = solve_json(capsys, "sideswipe_momentum")
    assert mom["largest_relative_difference"] <= 1e-9
    en = solve_json(capsys, "sideswipe_energy")
    assert en["status"]["energy"] == "ok"
    assert en["energy"]["v1"] == pytest.approx(20.0, rel=1e-5) and en["energy"]["v2"] == pytest.approx(40.0, rel=1e-5)
    assert en["energy"]["delta_v1"] == pytest.approx(mom["momentum"]["delta_v1"], rel=1e-6)
    case = cli.load_case("sideswipe_energy")
    pinned = crashmc.energy(**workflow.geometry(case), energy=case.collision["energy"], theta_e=case.collision["theta_e"], e=0.0)
    assert abs(pinned.v1 / units.MPH - 20.0) > 10  # what the pinned reading would have said
    # the sweep and the root search use the separation velocity too
    code, out, _ = run(capsys, "sweep", "sideswipe_energy", "--json", "--points", "361")
    data = json.loads(out)
    k = int(np.argmin(np.abs(np.array(data["theta_e"]) - math.degrees(case.collision["theta_e"]))))
    r = crashmc.energy(
        **workflow.geometry(case),
        energy=case.collision["energy"],
        theta_e=math.radians(data["theta_e"][k]),
        separation_vx=case.collision["separation_vx"],
        separation_vy=case.collision["separation_vy"],
    )
    assert data["v1"][k] == pytest.approx(r.v1 / units.MPH, rel=1e-12)
    code, out, _ = run(capsys, "find-pdof", "sideswipe_energy", "--json", "--speed-ratio", "2")
    roots = json.loads(out)["roots"]
    assert code == 0 and any(abs(r["theta_e_deg"] - 11.2997) < 0.01 and abs(r["v1"] - 20) < 1e-3 for r in roots), roots


def test_momentum_case_sweep_and_find_pdof_use_its_energy_loss(capsys):
    mom = solve_json(capsys, "published_4_1")["momentum"]
    code, out, _ = run(capsys, "sweep", "published_4_1", "--json", "--points", "3601")
    data = json.loads(out)
    assert code == 0 and "momentum" in data["energy_from"]
    k = int(np.argmin(np.abs(np.array(data["theta_e"]) - (mom["pdof_x"] + 90.0))))
    assert data["delta_v1"][k] == pytest.approx(mom["delta_v1"], rel=1e-3)  # not 0.048 mph from 1 J
    code, out, _ = run(capsys, "find-pdof", "published_4_1", "--json", "--speed-ratio", "2")
    roots = json.loads(out)["roots"]
    assert (
        len(roots) == 1
        and roots[0]["v1"] == pytest.approx(20.0, rel=1e-6)
        and roots[0]["delta_v1"] == pytest.approx(mom["delta_v1"], rel=1e-6)
    )


MINIMAL = (CASES / "published_4_1.toml").read_text()


@pytest.mark.parametrize(
    "old, new, field, fix",
    [
        ('theta = "-150 deg"', "theta = -150", "collision.theta", 'theta = "-150 deg"'),
        ('theta_n = "6.141 deg"', "theta_n = 6.141", "collision.theta_n", 'theta_n = "6.141 deg"'),
        ('v = "20 mph"', "v = 35", "vehicle1.v", 'v = "35 mph"'),
        ('mass = "4000 lb"', "mass = 4000", "vehicle1.mass", 'mass = "4000 lb"'),
    ],
)
def test_bare_numbers_on_dimensional_fields_are_refused_with_the_fix(old, new, field, fix):
    text = MINIMAL.replace(old, new, 1)
    with pytest.raises(CaseError) as exc:
        loads(text, "c.toml")
    msg = str(exc.value)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if l.strip() == new)
    assert msg.startswith(f"c.toml:{line}: {field}: ") and "has no unit" in msg and fix in msg, msg


def test_dimensionless_fields_stay_bare_and_uncertainty_needs_units():
    case = loads(MINIMAL, "c.toml")
    assert case.collision["e"] == 0.0 and case.collision["mu_frac"] == 1.0
    text = MINIMAL + '\n[uncertainty]\n"collision.theta" = { dist = "normal", mean = "-150 deg", sd = 7 }\n'
    with pytest.raises(CaseError) as exc:
        loads(text, "c.toml")
    line = len(text.splitlines())
    assert str(exc.value).startswith(f"c.toml:{line}: uncertainty.collision.theta.sd: 7 has no unit"), str(exc.value)


def test_errors_are_reported_where_the_value_is():
    """A field named by [uncertainty] and wrong in its own table is reported at its own line;
    a wrong uncertainty entry at the entry's line."""
    unc = '\n[uncertainty]\n"vehicle1.mass" = { dist = "normal", mean = "4000 lb", sd = "50 lb" }\n'
    text = MINIMAL.replace('mass = "4000 lb"', 'mass = "4000 mph"', 1) + unc
    with pytest.raises(CaseError) as exc:
        loads(text, "c.toml")
    assert str(exc.value).startswith("c.toml:6: vehicle1.mass: "), str(exc.value)
    text = MINIMAL + unc.replace('sd = "50 lb"', 'sd = "50 m"')
    with pytest.raises(CaseError) as exc:
        loads(text, "c.toml")
    assert str(exc.value).startswith(f"c.toml:{len(text.splitlines())}: uncertainty.vehicle1.mass.sd: "), str(exc.value)
    with pytest.raises(CaseError) as exc:
        loads(MINIMAL[: MINIMAL.index("[vehicle2]")] + MINIMAL[MINIMAL.index("[collision]") :], "c.toml")
    assert str(exc.value).startswith("c.toml:") and "vehicle2: section is required" in str(exc.value)


def test_missing_stiffness_and_a_single_crush_profile_name_the_missing_piece(capsys, tmp_path):
    text = (CASES / "illustrative_crash3.toml").read_text()
    no_stiffness = text.replace(
        '[vehicle2.stiffness]\nb0 = "2.2 m/s"\nb1 = "24 1/s"\ntest_mass = "1500 kg"\ntest_width = "1.7 m"\n', ""
    )
    with pytest.raises(CaseError, match=r"the energy method needs vehicle2.stiffness"):
        workflow.solve(loads(no_stiffness, "c.toml"))
    start = text.index("[vehicle2.crush]")
    one_profile = text[:start] + text[text.index("[vehicle2.stiffness]") :]
    path = tmp_path / "one.toml"
    path.write_text(one_profile)
    code, out, err = run(capsys, "solve", str(path))
    assert code == 2 and "vehicle2: has no [vehicle2.crush] profile while vehicle1 has one" in err and out == ""
    bare = MINIMAL.replace('theta_n = "6.141 deg"\n', "")
    with pytest.raises(CaseError) as exc:
        workflow.solve(loads(bare, "c.toml"))
    assert "momentum method needs collision.theta_n" in str(exc.value) and "energy method needs collision.theta_e" in str(
        exc.value
    )


def test_force_from_inside_and_steep_angles_are_flagged_in_solve_and_mc(capsys, tmp_path):
    text = (CASES / "illustrative_crash3.toml").read_text()
    wrong = tmp_path / "wrong_face.toml"
    wrong.write_text(text.replace('face = "front"', 'face = "rear"', 1))
    code, out, err = run(capsys, "solve", str(wrong), "--json")
    data = json.loads(out)
    assert code == cli.EXIT_NO_RESULT and "comes from inside the vehicle" in err  # no result is not a success
    assert data["status"]["energy"] == "force_from_inside" and any("comes from inside the vehicle" in n for n in data["notes"])
    assert data["energy"]["delta_v1"] is None or not math.isfinite(data["energy"]["delta_v1"])
    steep = tmp_path / "steep.toml"
    steep.write_text(text.replace('theta_e = "0.40 rad"', 'theta_e = "50 deg"').replace('mean = "0.40 rad"', 'mean = "50 deg"'))
    data = solve_json(capsys, str(steep))
    assert data["status"]["energy"] == "steep_force_angle" and any("beyond CRASH3's 45 deg" in n for n in data["notes"])
    assert data["vehicles"][0]["alpha_deg"] == pytest.approx(50.0)
    code, out, _ = run(capsys, "mc", str(wrong), "--samples", "20000", "--json")
    counts = json.loads(out)["status_counts"]
    assert counts["force_from_inside"] > 19000
    assert code == (cli.EXIT_NO_RESULT if counts["force_from_inside"] == 20000 else 0)


def test_a_given_contact_point_wins_over_the_crush_centroid(capsys, tmp_path):
    text = (
        (CASES / "illustrative_crash3.toml").read_text().replace('b = "2.70 m"\n', 'b = "2.70 m"\nx = "0.1 m"\ny = "1.6 m"\n', 1)
    )
    path = tmp_path / "point.toml"
    path.write_text(text)
    data = json.loads(run(capsys, "solve", str(path), "--json", "--units", "si")[1])
    v1 = data["vehicles"][0]
    assert v1["contact_point"] == {"x": 0.1, "y": 1.6, "given": True} and v1["centroid"]["y"] != pytest.approx(1.6)
    case = loads(text)
    crush = workflow.solve_crush(case)
    g = dict(workflow.geometry(case))
    assert (g["x1"], g["y1"]) == (0.1, 1.6) and (g["x2"], g["y2"]) == (float(crush.x2), float(crush.y2))
    expected = crashmc.energy(**g, energy=crush.energy, theta_e=case.collision["theta_e"], e=case.collision["e"])
    assert data["energy"]["delta_v1"] == pytest.approx(float(expected.delta_v1), rel=1e-12)
    assert data["energy"]["v1"] == pytest.approx(float(expected.v1), rel=1e-12)
    code, _, err = run(capsys, "mc", str(path), "--samples", "1000")
    assert code == 2 and "vehicle1.x" in err and "crush centroids" in err


def test_global_options_work_before_the_subcommand(capsys):
    before = json.loads(run(capsys, "--units", "si", "--json", "solve", "published_4_1")[1])
    after = json.loads(run(capsys, "solve", "published_4_1", "--units", "si", "--json")[1])
    assert before == after and before["units"]["delta_v1"] == "m/s"
    metric = json.loads(run(capsys, "--units", "metric", "solve", "published_4_1", "--json")[1])
    assert metric["units"]["delta_v1"] == "km/h" and metric["momentum"]["delta_v1"] == pytest.approx(22.86 * 1.609344, rel=1e-3)


def test_mc_report_of_a_momentum_case_and_sample_counts(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    out_dir = tmp_path / "report"
    code, out, err = run(capsys, "mc", "published_4_1", "--samples", "1e3", "--out", str(out_dir))
    assert code == 0, err
    assert (out_dir / "summary.json").exists() and (out_dir / "mc_histograms.png").exists()
    assert json.loads((out_dir / "summary.json").read_text())["samples"] == 1000
    code, _, err = run(capsys, "mc", "published_4_1", "--samples", "12.5")
    assert code == 2 and "whole number" in err


def test_a_run_of_hours_is_estimated_and_needs_yes(capsys):
    code, out, err = run(capsys, "mc", "illustrative_crash3", "--samples", "1e12")
    assert code == 2 and "would take about" in err and "--yes" in err and out == ""


def test_a_closed_pipe_is_not_an_internal_error():
    script = "import sys; from crashmc.cli import main; sys.exit(main(['sweep', 'published_4_3', '--points', '3601']))"
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.readline()
    p.stdout.close()  # as `| head -1` does
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and "internal error" not in err and "Traceback" not in err, err


def test_rear_end_with_a_known_speed_and_without(capsys, tmp_path):
    data = solve_json(capsys, "illustrative_rear_end")
    assert data["status"]["energy"] == "ok"
    assert data["energy"]["v1"] == pytest.approx(50.0 / 1.609344, rel=1e-12)  # the known speed, mph
    case = cli.load_case("illustrative_rear_end")
    r = workflow.solve(case)["energy"]
    # 1-D: the closing speed along the force line is v1 - v2
    assert float(r.v1 - r.v2) == pytest.approx(float(r.closing_speed_before), rel=1e-12)
    code, out, _ = run(capsys, "solve", "illustrative_rear_end")
    assert "vehicle 1's speed is known; vehicle 2's follows from the closing speed" in out
    path = tmp_path / "unknown.toml"
    path.write_text((CASES / "illustrative_rear_end.toml").read_text().replace('v = "50 km/h"\n', ""))
    code, out, _ = run(capsys, "solve", str(path))
    assert code == 0 and "the pre-impact speeds are not determined" in out
    speed_row = next(l for l in out.splitlines() if l.startswith("pre-impact speed, vehicle 1"))
    assert speed_row.split()[-1] == "-" and "delta-V, vehicle 1" in out and "closing speed" in out


def test_head_on_case_is_flagged_and_gives_no_speeds(capsys):
    data = solve_json(capsys, "illustrative_head_on")
    assert data["status"]["energy"] == "ill_conditioned" and "v1" not in data["energy"]
    assert data["energy"]["delta_v1"] > 0 and data["energy"]["speed_amplification"] > 5
    assert any("near collinear" in n and "1 deg of theta_e moves them" in n for n in data["notes"])


def test_every_shipped_case_solves_and_says_its_status(capsys):
    for name in cli.shipped_cases():
        data = solve_json(capsys, name)
        assert any(s is not None for s in data["status"].values()), name


def test_readme_numpy_example_selects_full_results():
    """Speeds are taken over status OK only (r.valid also holds NEGATIVE_SPEED and other flags)."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    example = readme.split("## Monte Carlo")[0]
    assert "r.v1[r.valid]" not in example and "r.status == crashmc.Status.OK" in example and "r.v1[ok]" in example
