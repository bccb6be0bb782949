"""Findings of a user review of the command line: `crashmc nhtsa --case` says what it assumed,
never overwrites or creates folders silently, holds its numeric options and the test's crush
depths to what real tests take; `crashmc solve` says when a recovered speed is negative
whatever the status; `crashmc find-pdof` warns about headings beyond a turn and refuses a
speed ratio that is not > 0."""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import math
import re

import pytest

import crashmc
from crashmc import nhtsa, units
from crashmc.case import load
from crashmc.cli import main
from crashmc.cli import nhtsa as nhtsa_cli
from crashmc.cli.commands import EXIT_INPUT, EXIT_OK
from crashmc.nhtsa.analysis import vtv_theta

pytestmark = pytest.mark.filterwarnings("ignore::crashmc.nhtsa.ExcludedChannelWarning")


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _warnings(err: str) -> list[str]:
    return [line.removeprefix("crashmc: warning: ") for line in err.splitlines() if line.startswith("crashmc: warning: ")]


def _inline(text: str) -> dict[str, str]:
    """key -> its inline comment ('' without one) of each ``key = value`` line, by table."""
    out, table = {}, ""
    for line in text.splitlines():
        if line.startswith("["):
            table = line.split("]")[0].strip("[")
            continue
        m = re.match(r"(\w+) = (.*)$", line)
        if m:
            value, _, comment = m.group(2).partition("  # ")
            out[f"{table}.{m.group(1)}"] = comment
    return out


def _comments(text: str) -> str:
    """The full-line comments of a case file joined back into one text."""
    return " ".join(line[2:] for line in text.splitlines() if line.startswith("# "))


@pytest.fixture(scope="module")
def taurus():
    return nhtsa.read_test(7292)


@pytest.fixture(scope="module")
def camry():
    return nhtsa.read_test(10146)


# ---- 1. the case file says what it assumed ------------------------------------------------------


@pytest.mark.parametrize("number", [7292, 10146])
def test_review_nhtsa_case_comments_every_assumed_value(number, capsys, tmp_path):
    path = tmp_path / "c.toml"
    code, _, err = _run(capsys, "nhtsa", number, "--case", path)
    assert code == EXIT_OK, err
    text = path.read_text()
    comments = _inline(text)
    test = nhtsa.read_test(number)
    assumed = ["collision.theta_n", "collision.theta_e", "collision.mu_frac"]
    for i, veh in enumerate(test.vehicles, 1):
        assumed += [f"vehicle{i}.k", f"vehicle{i}.a"]
        if veh.crush.complete:
            assumed += [f"vehicle{i}.crush.depths", f"vehicle{i}.crush.positions"]
    if test.configuration == "VTB":
        assumed.append("vehicle1.stiffness.b0")
        assert "measured" in comments["collision.e"]
    else:
        assumed.append("collision.e")
    for key in assumed:
        assert "assumed" in comments[key], (key, comments.get(key))
    # the comments change no value: the file loads as a case
    case = load(path)
    assert case.vehicles[0].values["mass"] == pytest.approx(test.vehicle(1).mass, rel=1e-3)


def test_review_nhtsa_case_theta_e_against_the_cdc(capsys, tmp_path, taurus):
    """theta_e = 0 of a vehicle-to-vehicle test: the comment says whether each CDC clock's
    30 deg sector holds it (vehicle 2's own force direction is theta_e + 180 deg - theta)."""
    path = tmp_path / "c.toml"
    assert _run(capsys, "nhtsa", 7292, "--case", path)[0] == EXIT_OK
    comment = _inline(path.read_text())["collision.theta_e"]
    assert comment.startswith("assumed")
    theta = math.degrees(vtv_theta(taurus))
    for veh in taurus.vehicles:
        own = math.degrees(float(units.clock_to_theta_e(veh.damage.clock)))
        centre = own if veh.number == 1 else math.remainder(own - 180.0 + theta, 360.0)
        sector = (
            f"vehicle {veh.number}'s CDC ({veh.damage.clock} o'clock) puts theta_e at {centre - 15:.0f} to {centre + 15:.0f} deg"
        )
        assert sector in comment
        contradicted = abs(centre) > 15
        assert (f"{sector}: it contradicts 0 deg" in comment) == contradicted
    assert ("does not contradict" in comment) != ("contradicts 0 deg" in comment)


# ---- 2. never overwritten, no folder created -----------------------------------------------------


def test_review_nhtsa_case_does_not_overwrite(capsys, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("mine\n")
    code, out, err = _run(capsys, "nhtsa", 10146, "--case", path)
    assert code == EXIT_INPUT and "--case" in err and "--force" in err and "wrote" not in out
    assert path.read_text() == "mine\n"
    code, out, err = _run(capsys, "nhtsa", 10146, "--case", path, "--force")
    assert code == EXIT_OK, err
    assert load(path).vehicles[1].barrier


def test_review_nhtsa_case_does_not_create_a_folder(capsys, tmp_path):
    path = tmp_path / "new" / "deeper" / "c.toml"
    code, _, err = _run(capsys, "nhtsa", 10146, "--case", path)
    assert code == EXIT_INPUT and "--case" in err and "does not exist" in err
    assert not (tmp_path / "new").exists()
    code, _, err = _run(capsys, "nhtsa", 10146, "--case", tmp_path)  # a folder is not a file
    assert code == EXIT_INPUT and "--case" in err


def test_review_nhtsa_case_not_written_when_it_does_not_load(capsys, tmp_path, monkeypatch):
    from crashmc import case as case_mod

    def refuse(text, source="<case>"):
        raise crashmc.InputError("case", "refused by the test")

    monkeypatch.setattr(case_mod, "loads", refuse)
    code, _, err = _run(capsys, "nhtsa", 10146, "--case", tmp_path / "c.toml")
    assert code == EXIT_INPUT and "refused by the test" in err
    assert list(tmp_path.iterdir()) == []  # no case, no temporary file


# ---- 3. numeric options held to what real tests take ----------------------------------------------


@pytest.mark.parametrize("value", ["750", "0.2", "3.5"])
def test_review_nhtsa_sill_spacing_outside_the_plausible_range_is_warned(value, capsys):
    code, _, err = _run(capsys, "nhtsa", 7292, "--sill-spacing", value)
    assert code == EXIT_OK, err
    lo, hi = nhtsa_cli.SILL_SPACING_PLAUSIBLE
    want = f"--sill-spacing = {float(value):g} m is outside the plausible range [{lo:g}, {hi:g} m]"
    assert sum(w.startswith(want) for w in _warnings(err)) == 1, err
    code, out, err = _run(capsys, "--strict", "nhtsa", 7292, "--sill-spacing", value)
    assert code == EXIT_INPUT and out == "" and "--sill-spacing" in err


def test_review_nhtsa_sill_spacing_in_range_is_not_warned(capsys, taurus):
    inside = 0.5 * (nhtsa_cli.SILL_SPACING_PLAUSIBLE[0] + min(taurus.vehicle(1).width, nhtsa_cli.SILL_SPACING_PLAUSIBLE[1]))
    code, _, err = _run(capsys, "nhtsa", 7292, "--sill-spacing", inside)
    assert code == EXIT_OK and not [w for w in _warnings(err) if "--sill-spacing" in w]
    wider = taurus.vehicle(1).width + 0.3
    code, _, err = _run(capsys, "nhtsa", 7292, "--sill-spacing", wider)
    assert code == EXIT_OK and any(w.startswith(f"--sill-spacing = {wider:g} m is wider than vehicle 1") for w in _warnings(err))


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_review_nhtsa_sill_spacing_not_finite_and_positive_is_refused(value, capsys):
    code, out, err = _run(capsys, "nhtsa", 7292, "--sill-spacing", value)
    assert code == EXIT_INPUT and out == "" and "--sill-spacing" in err


def test_review_nhtsa_b0_outside_the_envelope_is_warned(capsys):
    from crashmc import fields

    hi = fields.field("vehicle1.stiffness.b0").plausible.hi / units.MPH
    code, _, err = _run(capsys, "nhtsa", 10146, "--b0", hi + 5)
    assert code == EXIT_OK and any(w.startswith(f"--b0 = {hi + 5:g} mph is outside the plausible range") for w in _warnings(err))
    code, _, err = _run(capsys, "nhtsa", 10146, "--b0", 4)
    assert code == EXIT_OK and not [w for w in _warnings(err) if "--b0" in w]
    code, _, err = _run(capsys, "nhtsa", 10146, "--b0", "nan")
    assert code == EXIT_INPUT and "--b0" in err


@pytest.mark.parametrize("system", ["us", "si", "metric"])
def test_review_nhtsa_sill_spacing_note_in_the_report_units(system, capsys):
    code, text, err = _run(capsys, "nhtsa", 7292, "--units", system)
    assert code == EXIT_OK, err
    _, out, _ = _run(capsys, "nhtsa", 7292, "--units", system, "--json")
    payload = json.loads(out)
    label = nhtsa_cli.DISPLAY[system]["length"][1]
    notes = re.findall(r"assumed (\S+) (\S+) apart", text)
    assert len(notes) == len(payload["vehicles"]) == 2
    for (number, unit), veh in zip(notes, payload["vehicles"]):
        assert unit == label
        assert float(number) == pytest.approx(
            veh["delta_v"]["sill_spacing"], abs=0.5 * 10 ** -{"si": 3, "metric": 0, "us": 1}[system]
        )
        (json_note,) = [n for n in veh["delta_v"]["notes"] if "apart" in n]
        assert f"assumed {number} {unit} apart" in json_note


# ---- 4. crush depths inconsistent with the test ---------------------------------------------------


def _offending(veh) -> tuple[list[int], list[int]]:
    d = veh.crush.depths
    negative = [j for j, x in enumerate(d, 1) if x is not None and x < 0]
    over = [j for j, x in enumerate(d, 1) if x is not None and veh.crush.max_crush is not None and x > veh.crush.max_crush + 5e-4]
    return negative, over


def test_review_nhtsa_inconsistent_crush_is_warned_and_commented(capsys, tmp_path, taurus):
    path = tmp_path / "c.toml"
    code, _, err = _run(capsys, "nhtsa", 7292, "--units", "metric", "--case", path)
    assert code == EXIT_OK, err
    warned = _warnings(err)
    text = path.read_text()
    for veh in taurus.vehicles:
        negative, over = _offending(veh)
        assert negative or over  # the shipped data as the review found it
        (w,) = [w for w in warned if w.startswith(f"nhtsa 7292 vehicle {veh.number} crush DPD1-6 = [")]
        for j in negative + over:
            assert f"C{j} = {veh.crush.depths[j - 1] * 1e3:.0f} mm" in w
        assert ("negative" in w) == bool(negative)
        assert f"maximum crush (CRHDST) of {veh.crush.max_crush * 1e3:.0f} mm" in w
        assert "exported case" in w and "sets " + ", ".join(f"C{j}" for j in negative) + " to 0" in w
        # the same in the case file, as a comment before the profile it describes
        assert f"crashmc: warning: {w}" in _comments(text)
        # and the exported depths are what the warning says: negatives 0, the rest as the test gives them
        depths = load(path).vehicles[veh.number - 1].crush["depths"][::-1]
        for j, x in enumerate(veh.crush.depths, 1):
            assert depths[j - 1] == pytest.approx(max(x, 0.0), abs=5e-4)
    # --strict refuses the inconsistent data rather than exporting it
    code, _, err = _run(capsys, "--strict", "nhtsa", 7292, "--case", tmp_path / "strict.toml")
    assert code == EXIT_INPUT and "crush DPD1-6" in err and not (tmp_path / "strict.toml").exists()


def test_review_nhtsa_consistent_crush_is_not_warned(capsys, tmp_path, camry):
    assert _offending(camry.vehicle(1)) == ([], [])
    code, _, err = _run(capsys, "nhtsa", 10146, "--case", tmp_path / "c.toml")
    assert code == EXIT_OK and not [w for w in _warnings(err) if "crush" in w]
    assert "crashmc: warning" not in (tmp_path / "c.toml").read_text()


def test_review_crush_warning_names_each_inconsistency(camry):
    veh = camry.vehicle(1)
    assert nhtsa_cli.crush_warning(camry, veh) is None
    c = veh.crush
    deeper = dataclasses.replace(veh, crush=dataclasses.replace(c, depths=(*c.depths[:-1], c.max_crush + 0.05)))
    w = nhtsa_cli.crush_warning(camry, deeper, "si")
    assert isinstance(w, crashmc.PlausibilityWarning) and w.field == "nhtsa 10146 vehicle 1 crush DPD1-6"
    assert f"C6 = {c.max_crush + 0.05:.3f} m exceeds" in str(w) and "negative" not in str(w)
    negative = dataclasses.replace(veh, crush=dataclasses.replace(c, depths=(-0.01, *c.depths[1:])))
    w = nhtsa_cli.crush_warning(camry, negative, "us")
    assert "C1 = -0.4 in is negative" in str(w) and "exceed" not in str(w) and "sets C1 to 0" in str(w)
    wide = dataclasses.replace(veh, crush=dataclasses.replace(c, width=veh.width + 0.2))
    assert "crush width (LENCNT)" in str(nhtsa_cli.crush_warning(camry, wide, "si"))


# ---- 5. solve: a negative recovered speed, whatever the status --------------------------------------


def _crash3(tmp_path, theta_e: str):
    text = (importlib.resources.files("crashmc") / "cases" / "illustrative_crash3.toml").read_text()
    text = text.split("[uncertainty]")[0]
    text, n = re.subn(r'theta_e = "[^"]*"', f'theta_e = "{theta_e}"', text)
    assert n == 1
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def test_review_solve_negative_speed_is_said_whatever_the_status(capsys, tmp_path):
    path = _crash3(tmp_path, "60 deg")
    code, out, err = _run(capsys, "solve", path, "--json")
    assert code == EXIT_OK, err
    data = json.loads(out)
    negative = [i for i in (1, 2) if data["energy"][f"v{i}"] < 0]
    assert negative, data["energy"]  # the case of the review
    assert data["status"]["energy"] != "negative_speed"  # another flag holds the status
    for i in negative:
        shown = f"{data['energy'][f'v{i}']:.1f} mph"
        assert any(f"vehicle {i}'s recovered pre-impact speed is negative, {shown}" in n for n in data["notes"]), data["notes"]
        assert any(data["status"]["energy"].upper() in n for n in data["notes"] if f"vehicle {i}'s recovered" in n)
    code, text, _ = _run(capsys, "solve", path)
    assert code == EXIT_OK and sum(f"vehicle {i}'s recovered pre-impact speed is negative" in text for i in negative) == len(
        negative
    )


def test_review_solve_positive_speeds_have_no_negative_note(capsys, tmp_path):
    path = _crash3(tmp_path, "0.40 rad")
    code, out, _ = _run(capsys, "solve", path, "--json")
    data = json.loads(out)
    assert code == EXIT_OK and min(data["energy"]["v1"], data["energy"]["v2"]) > 0
    assert not [n for n in data["notes"] if "is negative" in n]


# ---- 6. find-pdof: headings beyond a turn, the speed ratio -----------------------------------------


@pytest.mark.parametrize("option", ["--heading-after1", "--heading-after2", "--closing-heading", "--separation-heading"])
def test_review_find_pdof_heading_beyond_a_turn_is_warned(option, capsys):
    code, _, err = _run(capsys, "find-pdof", "published_4_3", option, 3500)
    assert any(w.startswith(f"{option} = 3500 deg is outside one turn") for w in _warnings(err)), err
    code, out, err = _run(capsys, "--strict", "find-pdof", "published_4_3", option, 3500)
    assert code == EXIT_INPUT and out == "" and option in err
    code, _, err = _run(capsys, "find-pdof", "published_4_3", option, "nan")
    assert code == EXIT_INPUT and option in err


def test_review_find_pdof_heading_read_as_wrapped(capsys):
    code, out, err = _run(capsys, "find-pdof", "published_4_3", "--heading-after1", 3500, "--json")
    assert code == EXIT_OK, err
    wrapped = math.remainder(3500, 360)
    assert f"read as {wrapped:g} deg" in err
    code, same, err2 = _run(capsys, "find-pdof", "published_4_3", "--heading-after1", wrapped, "--json")
    assert code == EXIT_OK and not _warnings(err2)
    assert [r["theta_e_deg"] for r in json.loads(out)["roots"]] == pytest.approx(
        [r["theta_e_deg"] for r in json.loads(same)["roots"]]
    )
    code, _, err = _run(capsys, "find-pdof", "published_4_3", "--heading-after1", -360)
    assert not [w for w in _warnings(err) if "--heading-after1" in w]


@pytest.mark.parametrize("ratio", ["0", "-1", "nan", "inf"])
def test_review_find_pdof_speed_ratio_not_positive_is_refused(ratio, capsys):
    code, out, err = _run(capsys, "find-pdof", "published_4_3", "--speed-ratio", ratio)
    assert code == EXIT_INPUT and out == "" and "--speed-ratio" in err


def test_review_find_pdof_large_speed_ratio_is_warned(capsys):
    code, _, err = _run(capsys, "find-pdof", "published_4_3", "--speed-ratio", 50)
    assert any(w.startswith("--speed-ratio = 50 is above 20") for w in _warnings(err)), err
    code, _, err = _run(capsys, "find-pdof", "published_4_3", "--speed-ratio", 2)
    assert code == EXIT_OK and not [w for w in _warnings(err) if "--speed-ratio" in w]
