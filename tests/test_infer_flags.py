"""Flags of a reconstruction that the checks alone miss (the simulated-evidence test of
crashmc.infer.tension), evidence inputs outside their valid range, unknown output names, and
`crashmc reconstruct` on a shipped case's name (docs/reconstruction.md)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import crashmc
from crashmc import infer, mc
from crashmc.cli import main
from crashmc.cli.commands import EXIT_FLAGGED, EXIT_INPUT, EXIT_OK
from crashmc.errors import InputError
from crashmc.infer.tension import TENSION_P
from crashmc.mc.example import example_inputs

GEOM = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.25, x1=0.3, y1=1.9, x2=-0.2, y2=1.9, theta=-2.4, theta_n=0.3, e=0.1)
#: 10 km/h: the lower bound of both speeds' prior
LO = 10 / 3.6
CASE = Path(crashmc.__file__).parent / "cases" / "illustrative_reconstruction.toml"


def bounded_inputs():
    return dict(GEOM, v1=mc.Uniform(LO, 30.0), v2=mc.Uniform(LO, 30.0))


def run_quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", infer.ReconstructionWarning)
        return infer.run(*args, **kw)


def test_finding7_contradiction_flags():
    """A recorder's v2 of 1 ± 1 m/s against a prior that starts at 10 km/h (2.8 m/s): the
    posterior piles against the bound and no check reaches its threshold, but the evidence is
    less likely than any the model simulates, so the run is flagged and the item named."""
    ev = [infer.Observe("v2", 1.0, 1.0)]
    with pytest.warns(infer.ReconstructionWarning, match="simulated"):
        post = infer.run("momentum", bounded_inputs(), ev, n=300_000, seed=1)
    assert not post.contradiction and not any(c.flagged for c in post.checks)
    assert post.quantile("v2", 0.5) < LO + 0.5  # piled against the bound
    assert post.flagged and not post.ok
    assert "low_evidence" in post.flags() and post.pulling == "observe v2"
    assert post.tension.p_log_z < TENSION_P and post.tension.log_z < np.quantile(post.tension.log_z_sim, TENSION_P)
    assert "flagged" in repr(post) and "observe v2" in repr(post)
    assert "FLAGGED" in str(post) and "pulled by observe v2" in str(post)
    # the same prior and a value inside it: no flag
    fine = run_quiet("momentum", bounded_inputs(), [infer.Observe("v2", 12.0, 1.0)], n=300_000, seed=1)
    assert fine.ok and not fine.flagged and fine.flags() == [] and fine.tension.p_log_z > 0.01


def test_finding7_posterior_pressed_against_a_prior_bound_is_flagged():
    post = run_quiet("momentum", bounded_inputs(), [infer.Observe("v2", -4.0, 1.0)], n=300_000, seed=1)
    assert "pressed_against_prior_bound" in post.flags()
    assert [p[:2] for p in post.tension.pressed] == [("v2", "lower")]
    assert any("v2 is pressed against the lower bound" in w for w in post.warnings)


def test_finding7_the_item_that_pulls_is_named_among_several():
    """ΔV_1 agrees with the model, the run-out speed does not (a 0.1 m slide at ΔV_1 = 6.5 m/s):
    the run-out is the item that pulls."""
    inputs = dict(GEOM, v1=mc.Normal(13.0, 3.0), v2=mc.Normal(11.0, 3.0))
    ev = [
        infer.Observe("delta_v1", 6.5, 0.25),
        infer.RunOut(2, distance=mc.Normal(0.1, 0.02), drag=mc.Normal(0.7, 0.05), speed_sd=0.3),
    ]
    post = run_quiet("momentum", inputs, ev, n=300_000, seed=1)
    assert post.flagged and "low_evidence" in post.flags() and post.pulling == "runout2"
    gain = post.tension.items
    assert gain["runout2"][0] > gain["observe delta_v1"][0]


def test_finding7_no_false_alarm_on_well_specified_reconstructions():
    """Crashes drawn from the illustrative crash3 prior with simulated recorder ΔVs (the
    calibration's machinery): the simulated-evidence test's p-values are near uniform and at
    most 2 of 40 runs flag (each flag's chance is 0.5 % by construction)."""
    from calibration import SD1, SD2, draw_truths

    k, seed = 40, 7
    truths = draw_truths(k, seed)
    rng = np.random.default_rng(seed)
    p, flagged = [], []
    for j in range(k):
        d1 = truths["delta_v1"][j] + SD1 * rng.standard_normal()
        d2 = truths["delta_v2"][j] + SD2 * rng.standard_normal()
        ev = [infer.Observe("delta_v1", d1, SD1), infer.Observe("delta_v2", d2, SD2)]
        post = run_quiet("crash3", example_inputs(), ev, n=30_000, seed=seed * 100_003 + j)
        p.append(post.tension.p_log_z)
        flagged.append(post.flagged)
    assert sum(flagged) <= 2, flagged
    assert 0.25 < np.median(p) < 0.75 and np.mean(np.asarray(p) < 0.1) < 0.3  # ranks like a replicate


def test_finding7_flag_in_the_command_line_text_json_and_exit_code(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(CASE.read_text().replace('direction = "-58 deg"', 'direction = "138 deg"'))
    code = main(["reconstruct", str(bad), "--samples", "100000", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == EXIT_FLAGGED == 5
    assert doc["flagged"] and not doc["ok"] and doc["pulling_item"] == "runout2"
    assert "low_evidence" in doc["flags"] and doc["tension"]["p_log_evidence"] < 0.001
    assert main(["reconstruct", str(bad), "--samples", "100000"]) == EXIT_FLAGGED
    text = capsys.readouterr().out
    assert "FLAGGED" in text and "pulled by runout2" in text
    # the shipped case itself (the right direction) stays unflagged
    assert main(["reconstruct", str(CASE), "--samples", "100000", "--json"]) == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] and not doc["flagged"] and doc["flags"] == [] and doc["tension"]["p_log_evidence"] > 0.01


@pytest.mark.parametrize("name", ["illustrative_reconstruction", "illustrative_both_methods"])
def test_finding7_shipped_cases_are_not_flagged(name):
    from crashmc.cli.commands import load_case
    from crashmc.cli.reconstruct import items_from_case
    from crashmc.workflow import mc_inputs

    case = load_case(name)
    model, inputs = mc_inputs(case)
    post = run_quiet(model, inputs, items_from_case(case), n=300_000, seed=1)
    assert not post.flagged, post.warnings


def test_finding8_runout_inputs_outside_their_range_are_refused():
    for kw, field, rule in (
        (dict(distance=mc.Normal(-3.4, 0.4), drag=mc.Normal(0.7, 0.05)), "distance", "mean -3.4 m"),
        (dict(distance=mc.Normal(0.5, 0.5), drag=0.7), "distance", "15.9 % of its probability at or below 0"),
        (dict(distance=1.0, drag=mc.Normal(0.02, 0.05)), "drag", "at or below 0"),
        (dict(distance=1.0, drag=-0.7), "drag", "must be > 0"),
        (dict(distance=mc.Uniform(-1.0, 2.0), drag=0.7), "distance", "at or below 0"),
    ):
        with pytest.raises(InputError) as exc:
            infer.run("crash3", example_inputs(), [infer.RunOut(2, **kw, speed_sd=0.5)], n=10_000, seed=1)
        assert exc.value.arg == f"evidence[0] (runout2).{field}" and rule in exc.value.rule, exc.value
        if field == "distance" and not isinstance(kw["distance"], float):
            assert "truncated normal" in exc.value.rule and "lognormal" in exc.value.rule
    # a normal with a negligible share below 0 and a truncated normal are accepted
    ok = run_quiet(
        "crash3",
        example_inputs(),
        [infer.RunOut(2, distance=mc.TruncatedNormal(0.3, 0.4, lo=0.0), drag=mc.Normal(0.7, 0.05), speed_sd=0.5)],
        n=30_000,
        seed=1,
    )
    assert ok.evals > 0


def test_finding8_negative_runout_distance_in_a_case_file_names_the_field(tmp_path, capsys):
    text = CASE.read_text().replace('mean = "1.2 m", sd = "0.2 m"', 'mean = "-3.4 m", sd = "0.4 m"')
    assert '"-3.4 m"' in text
    path = tmp_path / "neg.toml"
    path.write_text(text)
    assert main(["reconstruct", str(path), "--samples", "20000"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "internal error" not in err and "ZeroDivision" not in err
    assert "evidence.runout2.distance" in err and "truncated" in err
    # crashmc.infer's error about an item, as the case file's field with the value written there
    from crashmc.cli.commands import load_case
    from crashmc.cli.reconstruct import case_error

    case = load_case("illustrative_reconstruction")
    exc = case_error(case, InputError("evidence[1] (runout2).distance", "must lie in (0, inf)", -3.4))
    assert exc.arg == "evidence.runout2.distance" and exc.value == '{ dist = "normal", mean = "1.2 m", sd = "0.2 m" }'
    exc = case_error(case, InputError("evidence[0] (EDR delta-V, vehicle 1).output", "is an unknown output"))
    assert exc.arg == "evidence.delta_v1"


def test_finding8_unknown_output_names_suggest_the_closest():
    for item in (infer.Observe("deltav1", 10.9, 0.4), infer.Bounds("deltav1", 0.0, 20.0)):
        with pytest.raises(InputError, match="unknown output") as exc:
            infer.run("crash3", example_inputs(), [item], n=10_000, seed=1)
        assert exc.value.arg.endswith(".output") and "did you mean delta_v1" in exc.value.rule
    with pytest.raises(InputError, match="did you mean v2"):
        infer.run("crash3", example_inputs(), [infer.Observe("V2", 10.0, 1.0)], n=10_000, seed=1)
    from crashmc.infer.evidence import check_name

    with pytest.raises(InputError) as exc:
        check_name("momentum", "deltav1", "evidence.deltav1")
    assert exc.value.arg == "evidence.deltav1" and "delta_v1" in exc.value.rule
    check_name("momentum", "delta_v1", "evidence.delta_v1")


def test_finding8_unknown_output_in_a_case_file(tmp_path, capsys):
    for key in ("deltav1", "delta_v"):
        path = tmp_path / f"{key}.toml"
        path.write_text(CASE.read_text().replace('"delta_v1" = { value', f'"{key}" = {{ value'))
        assert main(["reconstruct", str(path), "--samples", "20000"]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert f"evidence.{key}" in err and "unknown output" in err and "delta_v1" in err, err
        assert "dimensionless" not in err


def test_finding11_reconstruct_takes_a_shipped_case_name(capsys):
    assert main(["reconstruct", "illustrative_reconstruction", "--samples", "30000", "--json"]) == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    assert doc["case"] == "illustrative_reconstruction" and doc["ok"]
    assert main(["reconstruct", "no_such_case", "--samples", "30000"]) == EXIT_INPUT
    assert "not a shipped case" in capsys.readouterr().err
