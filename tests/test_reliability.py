"""Reliability under faults and load: Ctrl-C during a batch, a checkpointed run
killed with SIGKILL, damaged checkpoints, concurrent calls from Python threads, bounded memory
of a 10^9-sample run, and the CLI's answers to broken case files and output folders.

Processes that must be interrupted or killed run as subprocesses of this test.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import crashmc
from crashmc import cli, mc
from crashmc.mc import FORWARD_CHECKPOINT
from crashmc.mc.example import example_inputs

from conftest import CRASH3_VEHICLES
from test_mc import _fingerprint

PY = sys.executable


def _spawn(code: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-c", textwrap.dedent(code), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_line(proc: subprocess.Popen, expected: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.strip() == expected:
            return
        if not line and proc.poll() is not None:
            raise AssertionError(f"child exited early: {proc.stderr.read()}")
    raise AssertionError(f"child never printed {expected!r}")


# -- Ctrl-C during a batch ---------------------------------------------------------------------

BATCH = """
    import sys, time
    import numpy as np, crashmc
    depths, positions = np.linspace(0.1, 0.5, 256), np.linspace(0.0, 1.7, 256)
    alpha = np.zeros(10_000_000)   # about 20 s on one thread: far longer than the test waits
    print("start", flush=True)
    t0 = time.monotonic()
    try:
        crashmc.crush_energy(depths, positions, 5e4, 1e6, alpha=alpha, threads=1)
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", time.monotonic() - t0, flush=True)
"""


def test_ctrl_c_during_a_batch_raises_keyboard_interrupt_promptly():
    proc = _spawn(BATCH)
    try:
        _wait_for_line(proc, "start")
        time.sleep(1.0)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        waited = time.monotonic() - sent
    finally:
        proc.kill()
    assert out.startswith("interrupted"), (out, err)
    # The binding checks signals between slabs of 2^18 samples (here about 0.5 s each).
    assert waited < 5.0, f"KeyboardInterrupt took {waited:.1f} s"


def test_batches_in_slabs_equal_one_pass():
    """Results of a batch longer than one slab do not depend on the slab boundaries."""
    n = 600_000  # > 2 slabs
    rng = np.random.default_rng(3)
    theta_e = rng.uniform(-1, 1, n)
    kw = dict(m1=1500.0, m2=1200.0, k1=1.2, k2=1.1, x1=2.0, y1=0.3, x2=-2.2, y2=0.1, theta=1.3, energy=8e4, e=0.0)
    whole = crashmc.energy(**kw, theta_e=theta_e)
    parts = [crashmc.energy(**kw, theta_e=theta_e[i : i + 1000]) for i in (0, 262_143, 524_287, n - 1000)]
    for i, p in zip((0, 262_143, 524_287, n - 1000), parts):
        assert np.array_equal(p.delta_v1, whole.delta_v1[i : i + 1000], equal_nan=True)
        assert np.array_equal(p.status, whole.status[i : i + 1000])


# -- checkpoints survive SIGKILL ---------------------------------------------------------------

KILLED_RUN = """
    import sys
    from crashmc import mc
    from crashmc.mc.example import example_inputs
    print("start", flush=True)
    mc.run("crash3", example_inputs(), n=int(sys.argv[2]), seed=21, threads=1, checkpoint=sys.argv[1],
           blocks_per_call=1)
    print("finished", flush=True)
"""


def test_a_checkpointed_run_killed_with_sigkill_resumes_to_the_uninterrupted_result(tmp_path):
    n = 6_000_000  # ~4-8 s on one thread; the kill lands after a few checkpoints
    ck = tmp_path / "study.ckpt"
    proc = _spawn(KILLED_RUN, str(ck), str(n))
    try:
        _wait_for_line(proc, "start")
        # Wait for a few checkpoint replacements, then kill at an arbitrary moment.
        seen, deadline = set(), time.monotonic() + 120
        while len(seen) < 4 and time.monotonic() < deadline and proc.poll() is None:
            if ck.exists():
                seen.add(ck.stat().st_mtime_ns)
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert ck.exists()
    leftovers = [p.name for p in tmp_path.iterdir() if p != ck]
    resumed = mc.run("crash3", example_inputs(), n=n, seed=21, checkpoint=ck)
    assert resumed.complete and resumed.n == n
    assert _fingerprint(resumed) == _fingerprint(mc.run("crash3", example_inputs(), n=n, seed=21))
    # A kill in mid-write leaves at most the temporary file, never a damaged checkpoint.
    assert all(name.startswith("study.ckpt.") and name.endswith(".tmp") for name in leftovers), leftovers


@pytest.mark.parametrize(
    "damage", ["truncate", "flip", "garbage", "empty", "next_block", *(f"older{i}" for i in range(len(FORWARD_CHECKPOINT.older)))]
)
def test_damaged_checkpoints_are_refused_not_trusted(tmp_path, damage):
    ck = tmp_path / "study.ckpt"
    n = 100_000
    part = mc.run("momentum", _momentum_study(), n=n, seed=4, checkpoint=ck, block_size=4096)
    assert part.complete
    data = bytearray(ck.read_bytes())
    magic = FORWARD_CHECKPOINT.magic
    assert data.startswith(magic)
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "flip":
        data[-9] ^= 0x40  # a histogram count
    elif damage == "garbage":
        data[len(magic) :] = os.urandom(len(data) - len(magic))
    elif damage == "empty":
        data = bytearray()
    elif damage.startswith("older"):  # a file of another random stream or layout: its blocks cannot be continued
        data[: len(magic)] = FORWARD_CHECKPOINT.older[int(damage[len("older") :])]
    else:  # next_block no longer matches the samples merged (after the fingerprint and the digest)
        off = len(magic) + 64 + 32
        data[off : off + 8] = (3).to_bytes(8, "little")
    ck.write_bytes(bytes(data))
    with pytest.raises(crashmc.InputError, match="checkpoint") as exc:
        mc.run("momentum", _momentum_study(), n=n, seed=4, checkpoint=ck, block_size=4096)
    if damage.startswith("older"):
        assert "older crashmc (another random stream or file layout)" in str(exc.value)
    else:
        assert "damaged" in str(exc.value) or "not a crashmc checkpoint" in str(exc.value) or "different study" in str(exc.value)


def _momentum_study():
    return dict(
        m1=mc.Normal(1500, 30),
        m2=1200.0,
        k1=1.2,
        k2=1.1,
        x1=2.0,
        y1=0.3,
        x2=-2.2,
        y2=0.1,
        theta=1.3,
        v1=mc.Normal(20, 2),
        v2=12.0,
        theta_n=0.2,
        e=0.2,
    )


# -- concurrency -------------------------------------------------------------------------------


def test_calls_from_several_python_threads_equal_sequential_calls(rng):
    from conftest import random_momentum_inputs

    inputs = [random_momentum_inputs(np.random.default_rng(i), 50_000) for i in range(6)]
    p = ([0.1, 0.3, 0.4, 0.2], [0.0, 0.5, 1.0, 1.5])
    c3 = dict(CRASH3_VEHICLES, e=0.1)

    def job(i):
        if i % 3 == 0:
            return crashmc.momentum(**inputs[i], threads=(None, 1, 2)[i % 3]).to_dict()
        if i % 3 == 1:
            return crashmc.crash3(*p, *p, **c3, theta_e=np.linspace(-1, 1, 40_000) + i).to_dict()
        return mc.run("crash3", example_inputs(), n=60_000, seed=i).to_dict()

    sequential = [job(i) for i in range(6)]
    with ThreadPoolExecutor(max_workers=6) as pool:
        concurrent = list(pool.map(job, list(range(6)) * 2))
    for i, got in enumerate(concurrent):
        want = sequential[i % 6]
        assert got.keys() == want.keys()
        for k in want:
            a, b = want[k], got[k]
            if isinstance(a, np.ndarray):
                assert np.array_equal(a, b, equal_nan=True), k
            else:
                assert repr(a) == repr(b), k


# -- bounded memory at 10^9 samples -----------------------------------------------------------

PEAK = """
    import sys
    from crashmc import mc
    n = int(float(sys.argv[1]))
    r = mc.run("momentum", dict(m1=1500.0, m2=1200.0, k1=1.2, k2=1.1, x1=2.0, y1=0.3, x2=-2.2,
               y2=0.1, theta=1.3, v1=mc.Normal(20, 2), v2=12.0, theta_n=0.2, e=0.2),
               n=n, seed=1, outputs=["delta_v1"])
    assert r.n == n and r.complete
    hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
    print(hwm, r.count("delta_v1"), flush=True)
"""


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc for peak RSS")
def test_a_billion_sample_run_stays_within_bounded_memory():
    def peak(n: str) -> tuple[int, int]:
        out = subprocess.run(
            [PY, "-c", textwrap.dedent(PEAK), n], capture_output=True, text=True, check=True, timeout=3600
        ).stdout.split()
        return int(out[0]), int(out[1])

    small, _ = peak("1e6")
    big, count = peak("1e9")
    assert count > 0.99e9
    # Peak RSS in KiB: the same within 16 MiB, against the 8 GB a stored 10^9 ΔV column needs.
    assert big - small < 16 * 1024, (small, big)


# -- the CLI with broken inputs ----------------------------------------------------------------


def _cli(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\xff\xfe\x00garbage", "is not UTF-8 text"),
        (b"", "vehicle1: section is required"),
        (b"[vehicle1\nmass = 1", "TOML: is malformed"),
        (b"[vehicle1]\nmass = 1\nmass = 2\n", "TOML: is malformed"),
    ],
)
def test_cli_broken_case_files_exit_2_with_a_message(capsys, tmp_path, content, message):
    path = tmp_path / "case.toml"
    path.write_bytes(content)
    code, _, err = _cli(capsys, "solve", str(path))
    assert code == 2 and message in err, err
    assert "internal error" not in err


def test_cli_case_path_that_is_a_folder(capsys, tmp_path):
    code, _, err = _cli(capsys, "solve", str(tmp_path))
    assert code == 2 and "cannot be read" in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--samples", str(10**15)], "n must be a whole number in [1, 1e+12]"),
        (["--samples", "-5"], "argument --samples: must be a positive whole number"),
        (["--seed", "-1"], "seed must be a whole number"),
        (["--threads", "100000"], "threads must be in [0, 1024]"),
    ],
)
def test_cli_absurd_run_options_exit_2(capsys, argv, message):
    code, _, err = _cli(capsys, "mc", "published_4_1", *argv)
    assert code == 2 and message in err, err


def test_cli_unwritable_output_folder_exits_2_and_writes_nothing(capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code, _, err = _cli(capsys, "demo", "--samples", "2000", "--out", str(blocker / "report"))
    assert code == 2 and "--out cannot be created" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_cli_report_failing_half_way_leaves_no_files(capsys, tmp_path, monkeypatch):
    def disk_full(*a, **k):  # what _atomic_write raises when the disk fills after summary.csv
        raise crashmc.InputError("--out", "is not writable (No space left on device)", str(tmp_path))

    monkeypatch.setattr(cli.report, "figures", disk_full)
    out = tmp_path / "report"
    code, _, err = _cli(capsys, "demo", "--samples", "2000", "--out", str(out))
    assert code == 2 and "No space left" in err
    assert list(out.iterdir()) == []  # not even summary.csv: the marker-last report is all or nothing


def test_cli_existing_report_is_kept_byte_for_byte(capsys, tmp_path):
    out = tmp_path / "report"
    assert _cli(capsys, "demo", "--samples", "2000", "--out", str(out))[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code, _, err = _cli(capsys, "mc", "illustrative_crash3", "--samples", "3000", "--out", str(out))
    assert code == 2 and "already holds a report" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert json.loads((out / "summary.json").read_text())["samples"] == 2000
