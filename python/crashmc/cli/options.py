"""Option parsers shared by the subcommands: whole-number counts and the run options of the
commands that sample (``demo``, ``mc``, ``reconstruct``)."""

from __future__ import annotations

import argparse
import decimal
import sys
from typing import Optional

from crashmc.errors import InputError

#: how a count may be written (the help texts and the parser's refusal show it)
COUNT_FORMS = "e.g. 200000, 2e5 or 2_000_000"
#: the largest count the parser reads: more than any study takes (mc's 10^12), and small
#: enough that a typed exponent (1e999999999) never becomes a giant integer
COUNT_MAX = 10**15  # 1e15 in the refusal
#: the options still read but hidden from the help, by dest: deprecated aliases
DEPRECATED_OPTIONS = ("engine",)


def count(text: str) -> int:
    """A positive whole number, written as ``200000``, ``2e5`` or ``2_000_000`` (read exactly,
    without a float's rounding); argparse reports a refusal as a usage error naming the option
    (exit 2)."""
    try:
        float(text)  # the syntax of a Python number: underscores only between digits
        value = decimal.Decimal(text.strip())
    except (ValueError, decimal.InvalidOperation):
        value = None
    if value is None or not value.is_finite() or not 1 <= value <= COUNT_MAX or value != value.to_integral_value():
        raise argparse.ArgumentTypeError(f"must be a positive whole number up to 1e15 ({COUNT_FORMS}), got {text!r}")
    return int(value)


def add_run_options(
    p: argparse.ArgumentParser,
    *,
    samples: str,
    samples_default: str,
    seed: str,
    runs: str,
    checkpoint: str,
    out: str,
    report: bool,
) -> None:
    """The run options of a sampling subcommand on ``p``. ``samples``: what the count counts,
    ``samples_default`` and ``seed`` the defaults; ``runs``: what runs on the cluster; ``checkpoint``:
    when the checkpoint is updated; ``out``: what --out holds. ``report``: the command writes a
    report folder and can ask before a long run, so it takes --force and --yes."""
    p.add_argument("--samples", type=count, default=None, help=f"{samples}, {COUNT_FORMS} (default: {samples_default})")
    p.add_argument("--seed", type=int, default=None, help=f"random seed (default: {seed})")
    p.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help=f"run {runs} on the Dask cluster of this scheduler (default: this machine's cores)",
    )
    # deprecated: --scheduler alone selects the cluster ("engine" names the forward, weighted and
    # tempered engines); still read, hidden from the help
    p.add_argument("--engine", choices=("local", "dask"), default=None, action=_DeprecatedEngine, help=argparse.SUPPRESS)
    p.add_argument("--checkpoint", metavar="FILE", help=f"checkpoint file: resume from it, update it after every {checkpoint}")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.add_argument("--out", help=f"folder for {out}")
    if report:
        p.add_argument("--force", action="store_true", help="replace an existing report in --out")
        p.add_argument("--yes", action="store_true", help="run a study estimated to take over a minute without asking")


class _DeprecatedEngine(argparse.Action):
    """``--engine {local,dask}``: stored, with a deprecation note on stderr."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(
            f"{parser.prog}: note: --engine is deprecated; --scheduler ADDR alone runs on a Dask cluster, "
            "without it the run stays on this machine",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)


def dask_scheduler(args) -> Optional[str]:
    """The Dask scheduler address the run options select (None: this machine): --scheduler, unless
    the deprecated --engine local keeps the run here; --engine dask needs --scheduler."""
    engine, scheduler = getattr(args, "engine", None), getattr(args, "scheduler", None)
    if engine == "local":
        return None
    if engine == "dask" and not scheduler:
        raise InputError("--scheduler", "is required with --engine dask", show_value=False)
    return scheduler or None
