"""Slips a new user made in a review of the input handling: each is refused in the user's
terms, warned about, or said, never an internal error or a silent answer."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import crashmc
from crashmc import cli, infer, mc, workflow
from crashmc.case import loads
from crashmc.cli.commands import _cases_dir, shipped_cases
from crashmc.mc.example import example_inputs

from conftest import CRASH3_KW, PROFILE, case_refused, replace_once

CRASH3_CASE = (_cases_dir() / "illustrative_crash3.toml").read_text()
#: the crash3 case without its [uncertainty]: what solve reads
BASE = CRASH3_CASE.split("[uncertainty]")[0]
RECON_CASE = (_cases_dir() / "illustrative_reconstruction.toml").read_text()


def _warned(text: str, field: str, words: str, run=None) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        case = loads(text, "case.toml")
        if run is not None:
            run(case)
    messages = [str(w.message) for w in caught if issubclass(w.category, crashmc.PlausibilityWarning)]
    assert any(f" {field} = " in m and words in m for m in messages), messages
    return messages


STIFF = '"vehicle1.stiffness" = { b0 = { dist = "normal", mean = "2.2 m/s", sd = "0.3 m/s" }, b1 = { dist = "normal", mean = "22 1/s", sd = "2.5 1/s" }, rho = -0.3 }'


@pytest.mark.parametrize(
    "text, field, words",
    [
        (CRASH3_CASE.replace("rho = -0.3 }", 'rho = "minus" }', 1), "uncertainty.vehicle1.stiffness.rho", ("[-1, 1]", "'minus'")),
        (CRASH3_CASE.replace("rho = -0.3 }", "rho = [1] }", 1), "uncertainty.vehicle1.stiffness.rho", ("[-1, 1]",)),
        (CRASH3_CASE.replace("rho = -0.3 }", "rho = -3 }", 1), "uncertainty.vehicle1.stiffness.rho", ("[-1, 1]", "-3")),
        (BASE.replace('b0 = "2.2 m/s"', 'A = "245 lbf/in"\nb0 = "2.2 m/s"', 1), "vehicle1.stiffness", ("give one form",)),
        (
            BASE.replace('depths = ["0.12 m", "0.30 m", "0.42 m", "0.44 m", "0.33 m", "0.15 m"]', 'depths = "0.3 m"'),
            "vehicle1.crush.depths",
            ("list of at least 2 points",),
        ),
        (BASE.replace('theta = "-2.40 rad"', 'theta = ["-2.40 rad"]'), "collision.theta", ("single value",)),
        (BASE.replace('"0.30 m", "0.42 m"', '0.30, "0.42 m"', 1), "vehicle1.crush.depths", ("every point with its unit",)),
        (RECON_CASE.replace('label = "EDR delta-V, vehicle 1"', "label = 5"), "evidence.delta_v1.label", ("must be text",)),
        (re.sub(r'\nspeed_sd = "[^"]+"', "", RECON_CASE, count=1), "speed_sd", ("is required", "no default")),
        (BASE.replace("[vehicle2]", '[vehicle2]\nbarrier = "yes"', 1), "vehicle2.barrier", ("may only be true",)),
    ],
)
def test_review_malformed_fields_are_refused_not_internal_errors(text, field, words):
    case_refused(text, field, *words)


def test_review_a_lognormal_given_its_median_as_mu_is_refused():
    with pytest.raises(crashmc.InputError, match="log of the median"):
        mc.LogNormal(1650, 0.1)
    assert mc.LogNormal.from_median(1650, 0.1).mu == pytest.approx(np.log(1650))


def test_review_a_known_speed_the_crush_contradicts_warns():
    slip = replace_once(BASE, 'b = "2.70 m"', 'b = "2.70 m"\nv = "13 km/h"')  # meant 13 m/s
    _warned(slip, "vehicle1.v", "disagrees with", workflow.solve)
    right = replace_once(BASE, 'b = "2.70 m"', 'b = "2.70 m"\nv = "46 km/h"')
    with warnings.catch_warnings():
        warnings.simplefilter("error", crashmc.PlausibilityWarning)
        workflow.solve(loads(right))


def test_review_inputs_no_method_uses_are_said():
    published = (_cases_dir() / "published_4_1.toml").read_text()
    text = replace_once(published, 'theta_n = "6.141 deg"', 'theta_n = "6.141 deg"\nenergy = "1000 lbf*ft"')
    messages = _warned(text, "collision.energy", "is not used", workflow.solve)
    assert all(issubclass(crashmc.UnusedInputWarning, crashmc.PlausibilityWarning) for _ in messages)
    varied = replace_once(
        CRASH3_CASE,
        '"collision.theta" =',
        '"collision.theta_n" = { dist = "normal", mean = "10 deg", sd = "50 deg" }\n"collision.theta" =',
    )
    _warned(varied, "uncertainty.collision.theta_n", "is not used", lambda c: workflow.run_mc(c, samples=1000, seed=1))


def test_review_a_contact_point_off_the_crushed_face_warns():
    _warned(
        replace_once(BASE, 'b = "2.70 m"', 'b = "2.70 m"\nx = "0 m"\ny = "-2.0 m"'), "vehicle1.x", "off the crushed front face"
    )


def test_review_a_positions_spread_that_unorders_the_profile_is_refused():
    text = replace_once(
        CRASH3_CASE,
        '"vehicle1.crush.depths" = { sd = "0.03 m", offset_sd = "0.02 m" }',
        '"vehicle1.crush.positions" = { sd = "0.3 m" }',
    )
    case_refused(text, "uncertainty.vehicle1.crush.positions", "would not increase")
    ok = replace_once(
        CRASH3_CASE,
        '"vehicle1.crush.depths" = { sd = "0.03 m", offset_sd = "0.02 m" }',
        '"vehicle1.crush.positions" = { sd = "0.01 m", offset_sd = "0.05 m" }',
    )
    assert loads(ok).uncertainty["vehicle1.crush.positions"] == {"sd": 0.01, "offset_sd": 0.05}


def test_review_every_shipped_case_runs_through_mc():
    for name in shipped_cases():
        assert cli.main(["mc", name, "--samples", "2000", "--seed", "1", "--yes"]) == 0, name


def test_review_reconstruction_evidence_is_screened_in_python():
    with pytest.warns(crashmc.PlausibilityWarning, match=r"direction_sd = 8 rad") as record:
        post = infer.run(
            "crash3",
            example_inputs(),
            [infer.RunOut(2, distance=1.2, drag=0.7, direction=-1.0, direction_sd=8.0, speed_sd=0.5)],
            n=10_000,
            seed=1,
            warn=False,
        )
    assert any("direction_sd" in str(w.message) for w in record)
    assert [w.field for w in post.plausibility_warnings] == ["evidence[0] (runout2).direction_sd"]


def test_review_crash3_profiles_are_held_to_their_vehicle():
    with pytest.warns(crashmc.PlausibilityWarning, match="positions1"):
        r = crashmc.crash3(PROFILE[0], np.array(PROFILE[1]) * 10, *PROFILE, **CRASH3_KW)
    assert [w.field for w in r.warnings] == ["positions1"]
    with pytest.warns(crashmc.PlausibilityWarning, match="depths2"):
        crashmc.crash3(*PROFILE, np.array(PROFILE[0]) * 100, PROFILE[1], **CRASH3_KW)
    with warnings.catch_warnings():
        warnings.simplefilter("error", crashmc.PlausibilityWarning)
        crashmc.crash3(*PROFILE, *PROFILE, **CRASH3_KW)
