"""The run options of the sampling subcommands (demo, mc, reconstruct): one definition, one
parser for sample counts."""

from __future__ import annotations

import json

import pytest

from crashmc import cli
from crashmc.cli.commands import EXIT_FLAGGED, EXIT_INPUT, EXIT_OK

CASES = {"mc": ["mc", "published_4_1"], "reconstruct": ["reconstruct", "illustrative_reconstruction"], "demo": ["demo"]}


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def parsed(command: str, *argv: str):
    return cli.build_parser().parse_args([*CASES[command], *argv])


def options(command: str) -> dict:
    """The subcommand's options by flag: (default, type, action class)."""
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command").choices[command]
    return {a.option_strings[-1]: (a.default, a.type, type(a)) for a in sub._actions if a.option_strings}


@pytest.mark.parametrize("command", sorted(CASES))
@pytest.mark.parametrize("text, n", [("200000", 200_000), ("2e5", 200_000), ("2_000_000", 2_000_000), ("1.5e3", 1500)])
def test_sample_counts_in_every_written_form(command, text, n):
    args = parsed(command, "--samples", text)
    assert args.samples == n and type(args.samples) is int


@pytest.mark.parametrize("command", sorted(CASES))
@pytest.mark.parametrize("text", ["2.5", "0", "-1000", "1e-3", "nan", "inf", "1000.00000000000001", "1__000", "2e5x", "1e16"])
def test_a_count_that_is_no_positive_whole_number_is_refused(capsys, command, text):
    code, out, err = run(capsys, *CASES[command], "--samples", text)
    assert code == EXIT_INPUT and out == ""
    assert "argument --samples: must be a positive whole number" in err and repr(text) in err


def test_2e5_runs_in_mc_and_reconstruct(capsys):
    code, out, err = run(capsys, "mc", "published_4_1", "--samples", "2e3", "--json")
    assert code == EXIT_OK, err
    assert json.loads(out)["n"] == 2000
    code, out, err = run(capsys, "reconstruct", "illustrative_reconstruction", "--samples", "2e3", "--json")
    assert code in (EXIT_OK, EXIT_FLAGGED), err
    assert json.loads(out)["evaluations"] > 0


def test_the_run_options_are_the_same_in_every_sampling_command():
    mc, demo, rec = options("mc"), options("demo"), options("reconstruct")
    assert demo == mc
    assert set(mc) - set(rec) == {"--force", "--yes"}  # reconstruct writes figures only and never asks
    assert set(rec) - set(mc) == {"--precision"}  # a reconstruction's stopping rule
    assert {k: v for k, v in mc.items() if k in rec} == {k: v for k, v in rec.items() if k in mc}
    assert mc["--scheduler"][0] is None and mc["--samples"][0] is None and mc["--seed"][0] is None


@pytest.mark.parametrize("command", ["mc", "reconstruct"])
def test_the_scheduler_alone_selects_dask(capsys, command):
    from crashmc.cli.options import dask_scheduler

    args = parsed(command, "--scheduler", "tcp://10.0.0.1:8786")
    assert dask_scheduler(args) == "tcp://10.0.0.1:8786"
    assert dask_scheduler(parsed(command)) is None
    # the deprecated --engine is read but not shown
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command").choices[command]
    assert "--engine" not in sub.format_help() and "--scheduler ADDR" in sub.format_help()


@pytest.mark.parametrize("command", ["mc", "reconstruct"])
def test_the_deprecated_engine_option_still_works(capsys, command):
    from crashmc.cli.options import dask_scheduler

    args = parsed(command, "--engine", "dask", "--scheduler", "tcp://10.0.0.1:8786")
    assert "--engine is deprecated" in capsys.readouterr().err
    assert (args.engine, dask_scheduler(args)) == ("dask", "tcp://10.0.0.1:8786")
    assert dask_scheduler(parsed(command, "--engine", "local", "--scheduler", "tcp://10.0.0.1:8786")) is None
    code, out, err = run(capsys, *CASES[command], "--samples", "2e3", "--engine", "dask")
    assert code == EXIT_INPUT and "--scheduler is required with --engine dask" in err
    assert "--engine is deprecated" in err
    code, out, err = run(capsys, *CASES[command], "--samples", "2e3", "--engine", "local", "--json")
    assert code in (EXIT_OK, EXIT_FLAGGED) and "--engine is deprecated" in err
