"""crashmc.infer (docs/model.md §13): exactness against quadrature, calibration on synthetic
crashes, robustness to contradicting evidence, bad evidence, reproducibility."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import crashmc
from crashmc import infer, mc
from crashmc.errors import InputError
from crashmc.infer.posterior import weighted_quantile
from crashmc.mc.example import example_inputs

GEOM = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.25, x1=0.3, y1=1.9, x2=-0.2, y2=1.9, theta=-2.4, theta_n=0.3, e=0.1)


def momentum_inputs(**over):
    d = dict(GEOM, v1=mc.Normal(13.0, 3.0), v2=mc.Normal(11.0, 3.0))
    d.update(over)
    return d


def quadrature(value, sd, m=801, span=7.0):
    """The exact 2-D posterior of (v1, v2) given ΔV_1 = value ± sd, on a grid in z."""
    z = np.linspace(-span, span, m)
    z1, z2 = np.meshgrid(z, z, indexing="ij")
    v1, v2 = 13.0 + 3.0 * z1.ravel(), 11.0 + 3.0 * z2.ravel()
    g = {k: v for k, v in GEOM.items()}
    r = crashmc.momentum(
        g["m1"], g["m2"], g["k1"], g["k2"], g["x1"], g["y1"], g["x2"], g["y2"], g["theta"], v1, v2, theta_n=g["theta_n"], e=g["e"]
    )
    ok = np.isin(r.status, [int(crashmc.Status.OK), int(crashmc.Status.ILL_CONDITIONED)])
    w = np.exp(-0.5 * (z1.ravel() ** 2 + z2.ravel() ** 2)) * np.exp(-0.5 * ((r.delta_v1 - value) / sd) ** 2) * ok
    w = np.where(np.isfinite(w), w, 0.0)
    return v1, v2, w


@pytest.mark.parametrize("proposals, engine", [("auto", "fitted"), ("moves", "tempered"), ("prior", "weighted")])
def test_posterior_matches_quadrature_within_monte_carlo_error(proposals, engine):
    """Every way of spending the budget at β = 1 gives the quadrature posterior within its own
    errors."""
    value, sd = 6.5, 0.25
    ev = [infer.Observe("delta_v1", value, sd)]
    post = infer.run("momentum", momentum_inputs(), ev, n=400_000, seed=3, proposals=proposals)
    v1, v2, w = quadrature(value, sd)
    assert post.ok, post.warnings
    assert post.engine == engine and abs(post.evals - 400_000) <= 0.05 * 400_000
    for name, x in (("v1", v1), ("v2", v2)):
        exact_mean = np.sum(w * x) / np.sum(w)
        err = abs(post.mean(name) - exact_mean)
        assert err < 4 * post.mean_se(name) + 1e-3, (name, err, post.mean_se(name))
        q = [0.05, 0.5, 0.95]
        exact_q = weighted_quantile(x, w, q)
        est, se = post.quantile(name, q), post.quantile_se(name, q)
        assert np.all(np.abs(est - exact_q) < 4 * se + 0.02), (name, est, exact_q, se)
    # the evidence is tight: the posterior of ΔV_1 is about the observation
    assert abs(post.mean("delta_v1") - value) < 0.1
    assert post.std("delta_v1") < sd


def test_same_seed_same_bits_for_any_thread_count():
    ev = [infer.Observe("delta_v1", 6.5, 0.25)]
    a = infer.run("momentum", momentum_inputs(), ev, n=60_000, seed=9, threads=1)
    b = infer.run("momentum", momentum_inputs(), ev, n=60_000, seed=9, threads=2)
    assert a.quantile("v1", 0.5) == b.quantile("v1", 0.5)
    assert a.log_evidence == b.log_evidence and a.ess == b.ess
    np.testing.assert_array_equal(a.samples(resample=False)["v2"], b.samples(resample=False)["v2"])
    c = infer.run("momentum", momentum_inputs(), ev, n=60_000, seed=10, threads=2)
    assert c.quantile("v1", 0.5) != a.quantile("v1", 0.5)


def test_weak_evidence_runs_the_weighted_engine_on_the_whole_budget():
    n = 300_000
    post = infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", 6.0, 5.0)], n=n, seed=1)
    assert post.engine == "weighted" and post.weighted is not None
    # every evaluation is accounted for: the pilot system, the kept proposals, the weighted run
    assert post.evals == n and post.weighted.acc.n == post.info["n_proposals"] > 0.9 * n
    assert post.ess > 0.5 * post.weighted.acc.n and post.ok
    # the followed quantities: the uncertain inputs and the default outputs, not the constants
    assert {"v1", "v2", "delta_v1", "pdof_x"} <= set(post.weighted.columns) and "m1" not in post.weighted.columns
    # histogram statistics agree with the kept draws' within the draws' Monte Carlo error
    w = post.weights / post.weights.sum()
    for name in ("v1", "delta_v2"):
        x = post.samples(resample=False)[name]
        ok = np.isfinite(x)
        kept_mean = np.sum(w[ok] * x[ok]) / np.sum(w[ok])
        assert abs(post.mean(name) - kept_mean) < 4 * post.std(name) / math.sqrt(post.particles)
        q30 = post.quantile(name, 0.3)
        assert abs(post.cdf(name, q30) - 0.3) < 1e-6
    # a quantity the weighted run does not follow comes from the kept draws, with their error
    assert "closing_speed_before" not in post.weighted.columns
    x = post.samples(resample=False)["closing_speed_before"]
    assert post.quantile("closing_speed_before", 0.5) == weighted_quantile(x, post.weights, 0.5)
    assert 0 < post.mean_se("closing_speed_before") < post.std("closing_speed_before") / 50
    # the followed quantities' errors are the weighted run's: smaller by about sqrt(M / K)
    ratio = post.mean_se("v1") / (post.std("v1") / math.sqrt(post.ess))
    assert 0.5 < ratio < 2, ratio
    with pytest.raises(InputError, match="q"):
        post.quantile("v1", 1.5)
    # the outputs followed: the reconstruction's by default, every one on request
    everything = infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", 6.0, 5.0)], n=n, seed=1, outputs="all")
    assert "closing_speed_before" in everything.weighted.columns and everything.mean("v1") == post.mean("v1")
    with pytest.raises(InputError, match="outputs"):
        infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", 6.0, 5.0)], n=n, seed=1, outputs=["v1_after"])
    with pytest.raises(InputError, match="outputs"):
        infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", 6.0, 5.0)], n=n, seed=1, outputs=3)


def test_weighted_engine_matches_quadrature_within_monte_carlo_error():
    value, sd = 6.5, 3.0  # weak: the prior proposals keep most of their ESS
    post = infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", value, sd)], n=2_000_000, seed=4)
    assert post.weighted is not None and post.ok, post.warnings
    v1, v2, w = quadrature(value, sd)
    q = [0.05, 0.5, 0.95]
    for name, x in (("v1", v1), ("v2", v2)):
        exact_mean = np.sum(w * x) / np.sum(w)
        assert abs(post.mean(name) - exact_mean) < 4 * post.mean_se(name) + 1e-3, (name, post.mean(name), exact_mean)
        exact_q = weighted_quantile(x, w, q)
        est, se = post.quantile(name, q), post.quantile_se(name, q)
        # a bin of the histogram is 1/8192 of twice the prior pilot's span: about 0.01 m/s here
        assert np.all(np.abs(est - exact_q) < 4 * se + 0.02), (name, est, exact_q, se)
        exact_sd = math.sqrt(np.sum(w * (x - exact_mean) ** 2) / np.sum(w))
        assert abs(post.std(name) - exact_sd) < 0.01 * exact_sd


def test_weighted_engine_same_bits_for_any_thread_count():
    ev = [infer.Observe("delta_v1", 6.0, 4.0)]
    a = infer.run("momentum", momentum_inputs(), ev, n=400_000, seed=5, threads=1)
    b = infer.run("momentum", momentum_inputs(), ev, n=400_000, seed=5, threads=2)
    assert a.weighted is not None and a.weighted.acc.to_bytes() == b.weighted.acc.to_bytes()
    assert a.quantile("v1", 0.5) == b.quantile("v1", 0.5) and a.log_evidence == b.log_evidence
    np.testing.assert_array_equal(a.weights, b.weights)
    c = infer.run("momentum", momentum_inputs(), ev, n=400_000, seed=6, threads=2)
    assert c.quantile("v1", 0.5) != a.quantile("v1", 0.5)


def test_weighted_engine_proposals_are_mc_runs_samples():
    # the weighted engine's prior proposals are mc.run's own samples with the same seed: with
    # evidence every admitted sample meets, its weighted mean is mc.run's mean
    n = 200_000
    ev = [infer.Bounds("v1", -1e3, 1e3)]
    post = infer.run("momentum", momentum_inputs(), ev, n=n, seed=7)
    assert post.weighted is not None
    res = mc.run("momentum", momentum_inputs(), n=post.weighted.acc.n, seed=7)
    assert abs(post.mean("delta_v1") - res.mean("delta_v1")) < 1e-12 * abs(res.mean("delta_v1"))
    assert abs(post.quantile("delta_v1", 0.5) - res.quantile("delta_v1", 0.5)) < 1e-3


def test_log_evidence_of_a_gaussian_observation_of_an_input():
    # evidence on an input with a normal prior: Z = sd/sqrt(sd² + s²) exp(-½ (m - v)²/(sd² + s²))
    post = infer.run("momentum", momentum_inputs(), [infer.Observe("v1", 20.0, 0.5)], n=200_000, seed=2)
    s2 = 3.0**2 + 0.5**2
    exact = math.log(0.5 / math.sqrt(s2)) - 0.5 * (13.0 - 20.0) ** 2 / s2
    # validity of the momentum samples (a few separating or non-physical ones) changes Z a little
    assert abs(post.log_evidence - exact) < max(4 * post.log_evidence_se, 0.05), (post.log_evidence, exact)
    post_mean = (13.0 / 9.0 + 20.0 / 0.25) / (1 / 9.0 + 1 / 0.25)
    assert abs(post.mean("v1") - post_mean) < 4 * post.mean_se("v1") + 0.01


def test_summary_exports_and_samples():
    ev = [
        infer.Observe("delta_v1", 7.2, 0.36),
        infer.RunOut(2, distance=mc.Normal(14.0, 0.5), drag=mc.Normal(0.7, 0.05), direction=-2.2, direction_sd=0.1, speed_sd=0.5),
    ]
    post = infer.run("crash3", example_inputs(), ev, n=300_000, seed=1)
    text = str(post)
    assert "ESS" in text and "log evidence" in text and "runout2" in text
    s = post.samples(500)
    assert len(s["v1"]) == 500
    df = post.to_pandas()
    assert "weight" in df and abs(df["weight"].sum() - 1) < 1e-9
    idata = post.to_arviz(1000)
    assert "v1" in idata.posterior and "runout2_distance" in idata.posterior
    assert post.quantile("runout2.speed", 0.5) > 0
    assert len(post.checks) == 3 and not any(c.flagged for c in post.checks)


def test_contradicting_runout_is_flagged_and_collapses_the_prior_ess():
    # vehicle 2 sliding 90 m on dry asphalt needs ~35 m/s after impact: far beyond what the crush allows
    # the latent distance absorbs part of it (pulled from 90 m to about 75 m), so the run is
    # flagged by the simulated evidence, whatever the check shows
    ev = [infer.RunOut(2, distance=mc.Normal(90.0, 1.0), drag=mc.Normal(0.7, 0.03), speed_sd=0.5)]
    with pytest.warns(infer.ReconstructionWarning, match="less likely than the model's own"):
        post = infer.run("crash3", example_inputs(), ev, n=200_000, seed=1)
    assert post.flagged and not post.ok and {"low_evidence", "prior_ess_collapse"} <= set(post.flags())
    assert post.pulling == "runout2"
    assert post.prior_ess < 2.0
    ok = infer.run(
        "crash3",
        example_inputs(),
        [infer.RunOut(2, distance=mc.Normal(12.0, 1.0), drag=mc.Normal(0.7, 0.03), speed_sd=0.5)],
        n=200_000,
        seed=1,
    )
    assert not ok.contradiction and ok.log_evidence > post.log_evidence + 20


@pytest.mark.parametrize(
    "item, arg, rule",
    [
        (infer.Observe("delta_v9", 1.0, 0.1), "evidence[0] (observe delta_v9).output", "not an output"),
        (infer.Observe("delta_v1", 1.0, -0.1), "evidence[0] (observe delta_v1).sd", "> 0"),
        (infer.Bounds("v1", 5.0, 2.0), "evidence[0] (bounds v1).lo", "below hi"),
        (infer.RunOut(2, distance=14.0), "evidence[0] (runout2).drag", "needs a drag factor"),
        (infer.RunOut(3, distance=14.0, drag=0.7), "evidence[0] (runout3).vehicle", "1 or 2"),
        (infer.RunOut(2, distance="14 m", drag=0.7), "evidence[0] (runout2).distance", "units belong in case files"),
        (
            infer.RunOut(2, distance=14.0, drag=0.7, direction=-126.0, direction_sd=0.1),
            "evidence[0] (runout2).direction",
            "within one turn",
        ),
        (infer.RunOut(2, distance=14.0, drag=0.7), "evidence[0] (runout2).speed_sd", "has no default"),
        (infer.RunOut(2, distance=14.0, drag=0.7, direction=-2.2), "evidence[0] (runout2).direction_sd", "needs its sd"),
        (infer.RunOut(2, distance=-1.0, drag=0.7), "evidence[0] (runout2).distance", ">= 0"),
        ("delta_v1", "evidence[0]", "must be an infer"),
    ],
)
def test_bad_evidence_is_refused_naming_item_and_rule(item, arg, rule):
    with pytest.raises(InputError) as exc:
        infer.run("crash3", example_inputs(), [item], n=10_000, seed=1)
    assert exc.value.arg == arg and rule in exc.value.rule


def test_bad_evidence_and_options():
    with pytest.raises(InputError, match="crush energy is evidence for the momentum model"):
        infer.run(
            "crash3",
            example_inputs(),
            [infer.CrushEnergy([0, 0.1], [0, 1], [0, 0.1], [0, 1], {"A1": 1, "B1": 1, "A2": 1, "B2": 1})],
            n=10_000,
            seed=1,
        )
    with pytest.raises(InputError, match="is missing B2"):
        infer.run(
            "momentum",
            momentum_inputs(),
            [infer.CrushEnergy([0, 0.1], [0, 1], [0, 0.1], [0, 1], {"A1": 1, "B1": 1, "A2": 1})],
            n=10_000,
            seed=1,
        )
    with pytest.raises(InputError, match="must be None or a dask.distributed.Client"):
        infer.run("momentum", momentum_inputs(), [infer.Observe("delta_v1", 6.0, 1.0)], n=10_000, seed=1, client=object())
    with pytest.raises(InputError, match="at least one item"):
        infer.run("momentum", momentum_inputs(), [], n=10_000, seed=1)


def calibration(n_truths: int, seed: int, *, n: int = 30_000):
    """Draws crashes from the crash3 prior, simulates a recorder's ΔV_1 (± 0.35 m/s) and ΔV_2
    (± 0.5 m/s) from each truth, reconstructs, and returns the posterior CDF of the truth for
    v1 and v2 (uniform when calibrated)."""
    from calibration import run_calibration

    return run_calibration(n_truths, seed, n=n)


def test_calibration_small():
    ranks = calibration(60, seed=5)
    for name in ("v1", "v2"):
        u = ranks[name]
        for level in (0.5, 0.9):
            inside = np.mean(np.abs(u - 0.5) < level / 2)
            sd = math.sqrt(level * (1 - level) / len(u))
            assert abs(inside - level) < 3 * sd + 1e-9, (name, level, inside)


@pytest.mark.slow
def test_calibration_full():
    """500 crashes at the budget docs/reconstruction.md quotes (2e5 evaluations each); at 3e4
    the 90 % interval of v1 covers too little (the docs say so)."""
    ranks = calibration(500, seed=11, n=200_000)
    for name in ("v1", "v2"):
        u = ranks[name]
        for level in (0.5, 0.9, 0.95):
            inside = np.mean(np.abs(u - 0.5) < level / 2)
            sd = math.sqrt(level * (1 - level) / len(u))
            assert abs(inside - level) < 3 * sd, (name, level, inside)


# ---- case files and the command line ------------------------------------------------------

CASE = __import__("pathlib").Path(crashmc.__file__).parent / "cases" / "illustrative_reconstruction.toml"


def test_shipped_reconstruction_case_runs_from_the_command_line(tmp_path, capsys):
    import json

    from crashmc.cli import main

    code = main(["reconstruct", str(CASE), "--samples", "100000", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["ok"], doc["warnings"]
    assert {"v1", "v2", "delta_v1", "pdof_x", "e"} <= set(doc["quantities"])
    assert len(doc["checks"]) == 3 and not any(c["flagged"] for c in doc["checks"])
    lo, mid, hi = doc["quantities"]["v1"]["posterior"]
    plo, _, phi = doc["quantities"]["v1"]["prior"]
    assert hi - lo < 0.5 * (phi - plo)
    assert doc["engine"] in ("fitted", "weighted") and doc["evaluations"] == 100_000


def test_a_precision_on_an_evidence_input_is_followed_over_every_proposal():
    ev = [infer.RunOut(2, distance=mc.Normal(12.0, 1.0), drag=mc.Normal(0.7, 0.03), speed_sd=0.5)]
    post = infer.run("crash3", example_inputs(), ev, n=4_000_000, seed=2, precision={"runout2.distance": 0.01}, warn=False)
    assert post.info["precision_reached"] and post.evals < 4_000_000
    assert "runout2.distance" in post.weighted.columns
    assert max(post.mean_se("runout2.distance"), *post.quantile_se("runout2.distance", [0.05, 0.5, 0.95])) <= 0.01


def test_reconstruct_stops_at_a_precision_given_with_its_units(capsys):
    import json

    from crashmc.cli import main
    from crashmc.cli.commands import EXIT_INPUT

    code = main(["reconstruct", str(CASE), "--samples", "4e6", "--precision", "v1=0.3 mph", "v2=0.3 mph", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["precision_reached"] is True and doc["evaluations"] < 4_000_000
    code = main(["reconstruct", str(CASE), "--precision", "v1=0.3", "--json"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and "--precision v1 '0.3'" in err and "m/s" in err
    code = main(["reconstruct", str(CASE), "--precision", "v1", "--json"])
    assert code == EXIT_INPUT and "NAME=SE" in capsys.readouterr().err
    # refusals after parsing name the option and show the value as written, in its unit
    for value, rule in (
        ("v1=0 mph", "must be a finite standard error > 0, got '0 mph'"),
        ("v1=-1 mph", "got '-1 mph'"),
        ("v1=nan mph", "got 'nan mph'"),
        ("v9=1 mph", "is not an input, output or evidence input"),
    ):
        code = main(["reconstruct", str(CASE), "--samples", "2e5", "--precision", value, "--json"])
        err = capsys.readouterr().err
        assert code == EXIT_INPUT and f"--precision {value.split('=')[0]} " in err and rule in err, err


def test_weak_evidence_case_runs_the_weighted_engine_from_the_command_line(tmp_path, capsys):
    import json

    from crashmc.cli import main

    text = CASE.read_text()
    weak = text[: text.index("[evidence]")] + '[evidence]\n"delta_v1" = { value = "19.5 mph", sd = "6 mph" }\n'
    case = tmp_path / "weak.toml"
    case.write_text(weak)
    assert main(["reconstruct", str(case), "--samples", "300000", "--json", "--out", str(tmp_path / "out")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["engine"] == "weighted" and doc["ok"] and doc["evaluations"] == 300_000
    assert doc["ess"] > 100_000 and (tmp_path / "out" / "reconstruction_corner.png").exists()
    assert main(["reconstruct", str(case), "--samples", "300000"]) == 0
    assert "weighted engine" in capsys.readouterr().out


def test_evidence_section_errors_name_the_line():
    from crashmc.case import CaseError, loads

    text = CASE.read_text()
    with pytest.raises(CaseError, match="needs a drag factor") as exc:
        loads(text.replace('drag = { dist = "normal", mean = 0.70, sd = 0.05 }\n', ""), "x.toml")
    assert exc.value.line is not None
    with pytest.raises(CaseError, match="has no unit"):
        loads(text.replace('value = "19.5 mph"', "value = 19.5"), "x.toml")
    with pytest.raises(CaseError, match="value and sd"):
        loads(text.replace('sd = "1.0 mph", label', 'sigma = "1.0 mph", label'), "x.toml")
    with pytest.raises(CaseError, match="not a run-out field"):
        loads(text.replace('speed_sd = "0.5 m/s"', 'speed_sd = "0.5 m/s"\nfriction = 0.7'), "x.toml")
    # each error at its own line: the field's, never the [evidence] header's or [uncertainty]'s
    lines = text.splitlines()

    def line_of(needle):
        return next(i for i, l in enumerate(lines, 1) if needle in l)

    for old, new, where, rule in (
        (
            'mean = "1.2 m", sd = "0.2 m"',
            'mean = "1.2 m", sd = "-0.2 m"',
            "distance = ",
            "evidence.runout2.distance: sd must be >= 0",
        ),
        (
            'mean = "1.2 m", sd = "0.2 m"',
            'mean = "1.2 m", sd = 0.2',
            "distance = ",
            "evidence.runout2.distance.sd: 0.2 has no unit",
        ),
        ('direction = "-58 deg"', 'direction = "-58 kg"', "direction = ", "has no angle unit"),
        ('value = "19.5 mph"', 'value = "19.5 kg"', '"delta_v1" = ', "evidence.delta_v1: '19.5 kg' is not a speed"),
    ):
        with pytest.raises(CaseError) as exc:
            loads(text.replace(old, new), "x.toml")
        assert rule in str(exc.value) and str(exc.value).count("x.toml") == 1, str(exc.value)
        assert exc.value.line == line_of(where), (str(exc.value), line_of(where))
    case = loads(text, "x.toml")
    assert [e["kind"] for e in case.evidence] == ["observe", "runout"]
    assert abs(case.evidence[0]["value"] - 19.5 * 0.44704) < 1e-12
    assert abs(case.evidence[1]["direction"] + math.radians(58)) < 1e-12


def test_crush_energy_and_runout_together_are_narrower_than_either():
    import infer_example as example

    t = example.truth()
    ev = example.evidence(t)
    widths = {}
    for name, items in ev.items():
        p = infer.run("momentum", example.prior(), items, n=150_000, seed=2, warn=False)
        q = p.quantile("v1", [0.05, 0.95])
        widths[name] = q[1] - q[0]
        assert p.quantile("v1", 0.05) < t["v1"] < p.quantile("v1", 0.95) or name == "crush energy"
    assert widths["both"] < widths["run-out"] < widths["crush energy"]


BOTH = CASE.parent / "illustrative_both_methods.toml"


def test_crush_energy_evidence_in_a_case_file_is_the_python_examples_reconstruction():
    import infer_example as example

    from crashmc.case import load
    from crashmc.cli.reconstruct import items_from_case
    from crashmc.workflow import mc_inputs

    case = load(str(BOTH))
    model, inputs = mc_inputs(case)
    assert model == "momentum" and [e["kind"] for e in case.evidence] == ["crush_energy", "runout", "runout"]
    a = infer.run(model, inputs, items_from_case(case), n=200_000, seed=4, warn=False)
    b = infer.run("momentum", example.prior(), example.evidence(example.truth())["both"], n=200_000, seed=4, warn=False)
    assert a.log_evidence == b.log_evidence
    np.testing.assert_array_equal(a.samples(resample=False)["v1"], b.samples(resample=False)["v1"])
    np.testing.assert_array_equal(a.samples(resample=False)["crush_energy"], b.samples(resample=False)["crush_energy"])


def test_crush_energy_section_errors_name_the_field():
    from crashmc.case import CaseError, loads

    text = BOTH.read_text()
    with pytest.raises(CaseError, match="rel_sd: is required") as exc:
        loads(text.replace("rel_sd = 0.10\n", ""), "x.toml")
    assert exc.value.line is not None
    with pytest.raises(CaseError, match="not a crush-energy field"):
        loads(text.replace("rel_sd = 0.10\n", "rel_sd = 0.10\nsd = 0.1\n"), "x.toml")
    with pytest.raises(CaseError, match=r"must be a number in \(0, 10\)"):
        loads(text.replace("rel_sd = 0.10\n", 'rel_sd = "10 %"\n'), "x.toml")
    no_crush = text
    for i, d in (
        (1, '0.12 m", "0.30 m", "0.42 m", "0.44 m", "0.33 m", "0.15 m'),
        (2, '0.20 m", "0.35 m", "0.38 m", "0.30 m", "0.18 m", "0.06 m'),
    ):
        no_crush = no_crush.replace(
            f'[vehicle{i}.crush]\nface = "front"\ndepths = ["{d}"]\n'
            'positions = ["0 m", "0.34 m", "0.68 m", "1.02 m", "1.36 m", "1.70 m"]\n',
            "",
        ).replace(f'"vehicle{i}.crush.depths" = {{ sd = "0.03 m", offset_sd = "0.02 m" }}\n', "")
    assert "[vehicle1.crush]" not in no_crush and "[vehicle2.crush]" not in no_crush
    with pytest.raises(CaseError, match="crush-energy evidence needs vehicle1.crush and vehicle1.stiffness"):
        loads(no_crush, "x.toml")


def test_reconstruct_prints_and_writes_the_chosen_units(capsys):
    import json

    from crashmc.cli import main

    docs = {}
    for system in ("si", "us", "metric"):
        assert main(["--units", system, "reconstruct", str(CASE), "--samples", "60000", "--json"]) == 0
        docs[system] = json.loads(capsys.readouterr().out)
    si, us, metric = (docs[s]["quantities"] for s in ("si", "us", "metric"))
    assert (si["v1"]["unit"], us["v1"]["unit"], metric["v1"]["unit"]) == ("m/s", "mph", "km/h")
    assert us["v1"]["posterior"][1] == pytest.approx(si["v1"]["posterior"][1] / 0.44704, rel=1e-12)
    assert metric["v1"]["posterior"][1] == pytest.approx(si["v1"]["posterior"][1] * 3.6, rel=1e-12)
    assert us["pdof_x"]["mean"] == pytest.approx(math.degrees(si["pdof_x"]["mean"]), rel=1e-12)
    assert main(["reconstruct", str(CASE), "--samples", "60000"]) == 0
    text = capsys.readouterr().out
    assert " mph " in text and "lbf*ft" in text


def test_the_core_refuses_malformed_evidence_items_by_name():
    """The binding takes typed items; the core checks their columns and parameters itself
    (InputError naming the item, never a panic), whatever the Python layer let through."""
    from crashmc import _core
    from crashmc.mc.plan import make_plan

    plan = make_plan("momentum", momentum_inputs(), n=1, seed=0, outputs="all")
    model, inputs, pairs, profiles = plan.core_parts()
    bad = [
        (_core.Evidence.observe(_core.Column.output(999), 1.0, 1.0), "Output(999) is out of range"),
        (_core.Evidence.observe(_core.Column.aux(0), 1.0, 1.0), "Aux(0) is out of range"),
        (_core.Evidence.observe(_core.Column.input(0), 1.0, -1.0), "finite sd > 0"),
        (_core.Evidence.bounds(_core.Column.input(0), 2.0, 1.0), "lo < hi"),
        (_core.Evidence.runout(0, 1, 5, 6, direction=0.0, direction_sd=0.1, speed_sd=0.5), "out of range"),
        (
            _core.Evidence.crush_energy(
                8, 9, 8, faces=(_core.Face.FRONT, _core.Face.FRONT), a=[0, 1], b=[2, 3], profiles=[0, 1, 2, 3], rel_sd=0.1
            ),
            "out of range",
        ),
    ]
    for item, rule in bad:
        with pytest.raises(InputError, match=re.escape(rule)) as exc:
            _core.InferProblem(model, inputs, pairs, profiles, [], {}, [], [], [], [item], [0])
        assert exc.value.arg == "evidence" and "item 0" in exc.value.rule
    with pytest.raises(InputError, match="is not an evidence input"):
        _core.InferProblem(model, inputs, pairs, profiles, ["d"], {"x": _core.Dist.const(1.0)}, [], [], [], [], [0])


def test_the_deprecated_names_still_work_and_warn():
    """engine= (a Dask client), Posterior.stream, StreamStats and MCResult.engine: the old names
    of client=, Posterior.weighted, WeightedStats and MCResult.runner."""
    from crashmc.infer import posterior

    ev = [infer.Observe("delta_v1", 6.0, 5.0)]
    post = infer.run("momentum", momentum_inputs(), ev, n=100_000, seed=1)
    with pytest.warns(DeprecationWarning, match="client="):
        old = infer.run("momentum", momentum_inputs(), ev, n=100_000, seed=1, engine="local")
    assert old.weighted.acc.to_bytes() == post.weighted.acc.to_bytes()
    with pytest.warns(DeprecationWarning, match="Posterior.weighted"):
        assert post.stream is post.weighted
    with pytest.warns(DeprecationWarning, match="WeightedStats"):
        assert posterior.StreamStats is posterior.WeightedStats
    with pytest.raises(InputError, match="pass client= alone"):
        infer.run("momentum", momentum_inputs(), ev, n=100_000, seed=1, engine="local", client="local")
    with pytest.warns(DeprecationWarning, match="must be None|client="), pytest.raises(InputError, match="dask"):
        infer.run("momentum", momentum_inputs(), ev, n=100_000, seed=1, engine=object())
    r = mc.run("momentum", momentum_inputs(), n=10_000, seed=1)
    with pytest.warns(DeprecationWarning, match="client="):
        r_old = mc.run("momentum", momentum_inputs(), n=10_000, seed=1, engine="local")
    assert r_old.mean("delta_v1") == r.mean("delta_v1")
    with pytest.warns(DeprecationWarning, match="MCResult.runner"):
        assert r.engine == r.runner == "local"
    with pytest.raises(InputError, match="pass client= alone"):
        mc.run("momentum", momentum_inputs(), n=10_000, seed=1, engine="local", client="local")


def test_every_kind_of_evidence_is_exported():
    """crashmc.infer exports each kind of evidence through evidence.__all__: a kind added to
    KINDS without its name there would be missing from crashmc.infer."""
    from crashmc.infer import evidence

    assert set(evidence.__all__) == {k.__name__ for k in evidence.KINDS}
    assert all(getattr(infer, k.__name__) is k for k in evidence.KINDS)


def test_one_item_is_evidence_as_a_list_of_one():
    """An item alone is a list of one (the plausibility screen ran on it as an iterable)."""
    ev = infer.Observe("delta_v1", 6.0, 5.0)
    one = infer.run("momentum", momentum_inputs(), ev, n=20_000, seed=3, warn=False)
    listed = infer.run("momentum", momentum_inputs(), [ev], n=20_000, seed=3, warn=False)
    assert one.mean("v1") == listed.mean("v1")
