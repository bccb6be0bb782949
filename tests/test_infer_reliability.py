"""Reliability of the reconstruction engines: the bits on a Dask cluster, a Dask worker killed in the
middle of `mc.run` and `infer.run`, checkpoints that survive SIGKILL and Ctrl-C, and damaged or
foreign checkpoints refused.

Processes that must be interrupted or killed run as subprocesses of this test.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from crashmc import infer, mc
from crashmc.errors import InputError
from crashmc.infer.tempered import TEMPERED_CHECKPOINT
from crashmc.infer.weighted import WEIGHTED_CHECKPOINT
from crashmc.mc.example import example_inputs
from test_mc import _fingerprint
from test_reliability import _spawn, _wait_for_line

EVIDENCE = """[
    infer.Observe("delta_v1", 8.7, 0.45),
    infer.RunOut(2, distance=mc.Normal(1.2, 0.2), drag=mc.Normal(0.70, 0.05), direction=-1.0, direction_sd=0.14, speed_sd=0.5),
]"""


def evidence():
    return eval(EVIDENCE, {"infer": infer, "mc": mc})


def bits(post) -> tuple:
    """Everything a posterior holds, to the bit."""
    s = post.samples(resample=False)
    return (
        post.evals,
        post.log_evidence.hex(),
        tuple(post.info["betas"]),
        tuple((k, v.tobytes()) for k, v in sorted(s.items())),
    )


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as c,
        distributed.Client(c) as client,
    ):
        yield client


def test_dask_reconstruction_is_bit_identical_to_local(cluster):
    local = infer.run("crash3", example_inputs(), evidence(), n=300_000, seed=5, warn=False)
    dask = infer.run("crash3", example_inputs(), evidence(), n=300_000, seed=5, client=cluster, warn=False)
    assert len(local.info["betas"]) > 2  # tight evidence: tempered, with Metropolis sweeps
    assert bits(dask) == bits(local)


def _kill_a_busy_worker(client, killed: dict) -> None:
    """Waits until a worker is running a task, then SIGKILLs its process (the nanny starts a
    new one); records the pid and the time."""
    pids = client.run(os.getpid)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy:
            killed["pid"], killed["t"] = pids[busy[0]], time.monotonic()
            os.kill(pids[busy[0]], signal.SIGKILL)
            return
        time.sleep(0.002)


@pytest.mark.parametrize("what", ["mc", "infer"])
def test_a_dask_worker_killed_mid_run_changes_no_bit(cluster, what):
    if what == "mc":
        n = 40_000_000  # a few seconds on two one-thread workers

        def job(client):
            return mc.run("crash3", example_inputs(), n=n, seed=12, client=client)

        same = lambda a, b: _fingerprint(a) == _fingerprint(b)  # noqa: E731
    else:

        def job(client):
            return infer.run("crash3", example_inputs(), evidence(), n=2_000_000, seed=6, client=client, warn=False)

        same = lambda a, b: bits(a) == bits(b)  # noqa: E731
    reference = job(None)
    cluster.wait_for_workers(2)
    killed: dict = {}
    killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster, killed))
    killer.start()
    disturbed = job(cluster)
    done = time.monotonic()
    killer.join()
    assert "pid" in killed and killed["t"] < done, "no worker was killed during the run"
    assert killed["pid"] not in cluster.run(os.getpid).values()
    assert same(disturbed, reference)
    cluster.wait_for_workers(2, timeout=60)  # the nanny's replacement, for the next test


# -- checkpoints ----------------------------------------------------------------------------

CHECKPOINTED = f"""
import sys
from crashmc import infer, mc
from crashmc.mc.example import example_inputs
print("start", flush=True)
try:
    infer.run("crash3", example_inputs(), {" ".join(EVIDENCE.split())}, n=4_000_000, seed=8, threads=1,
              checkpoint=sys.argv[1], warn=False)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def _interrupt_after_first_stage(ck, sig, script=CHECKPOINTED, wait_for=None):
    """Runs ``script`` with checkpoint ``ck`` in a subprocess and sends it ``sig`` once the
    checkpoint (or the file ``wait_for``) exists (after the first stage or call);
    (return code, stdout, stderr)."""
    proc = _spawn(script, str(ck))
    wait_for = ck if wait_for is None else wait_for
    try:
        _wait_for_line(proc, "start")
        deadline = time.monotonic() + 120
        while not wait_for.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def uninterrupted():
    return infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=8, warn=False)


def test_a_checkpointed_reconstruction_killed_with_sigkill_resumes_to_the_same_bits(tmp_path, uninterrupted):
    ck = tmp_path / "rec.ckpt"
    code, out, err = _interrupt_after_first_stage(ck, signal.SIGKILL)
    assert code == -signal.SIGKILL, ("the run ended before it could be killed", out, err)
    assert ck.read_bytes().startswith(TEMPERED_CHECKPOINT.magic)
    resumed = infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=8, checkpoint=ck, warn=False)
    assert resumed.info["resumed_at_stage"] >= 1 and "resumed_at_stage" not in uninterrupted.info
    assert bits(resumed) == bits(uninterrupted)
    # a finished run's checkpoint holds its last stage: running again gives the same bits
    again = infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=8, checkpoint=ck, warn=False)
    assert bits(again) == bits(uninterrupted)


def test_a_run_killed_in_its_fitted_proposals_resumes_to_the_same_bits(tmp_path, uninterrupted):
    """The fitted proposals' statistics are checkpointed beside the tempering's (PATH.fitted):
    a run killed among them resumes from the tempered system's last stage and its last
    blocks."""
    assert uninterrupted.engine == "fitted"
    ck = tmp_path / "rec.ckpt"
    fitted = tmp_path / "rec.ckpt.fitted"
    code, out, err = _interrupt_after_first_stage(ck, signal.SIGKILL, wait_for=fitted)
    assert code == -signal.SIGKILL, ("the run ended before it could be killed", out, err)
    assert fitted.read_bytes().startswith(WEIGHTED_CHECKPOINT.magic)
    resumed = infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=8, checkpoint=ck, warn=False)
    assert resumed.info["resumed_at_block"] >= 1 and "resumed_at_block" not in uninterrupted.info
    assert bits(resumed) == bits(uninterrupted)


def test_a_run_to_a_precision_stops_at_the_same_bits_for_any_thread_count():
    """Where a run with ``precision`` stops depends on the blocks alone."""
    runs = [
        infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=3, threads=t, precision={"v1": 0.02}, warn=False)
        for t in (1, 2)
    ]
    assert runs[0].info["precision_reached"] and runs[0].evals < 4_000_000
    assert bits(runs[0]) == bits(runs[1])


def test_a_run_stopped_at_its_precision_resumes_to_the_same_stop(tmp_path):
    """Running again with the checkpoint of a run that stopped at its precision stops at the
    same block: the same bits."""
    ck = tmp_path / "rec.ckpt"
    kw = dict(n=4_000_000, seed=3, precision={"v1": 0.02}, warn=False)
    first = infer.run("crash3", example_inputs(), evidence(), checkpoint=ck, **kw)
    assert first.info["precision_reached"] and first.evals < 4_000_000
    again = infer.run("crash3", example_inputs(), evidence(), checkpoint=ck, **kw)
    assert again.info["resumed_at_block"] >= 16
    assert bits(again) == bits(first) == bits(infer.run("crash3", example_inputs(), evidence(), **kw))


def test_ctrl_c_stops_a_reconstruction_and_its_checkpoint_resumes_it(tmp_path, uninterrupted):
    ck = tmp_path / "rec.ckpt"
    code, out, err = _interrupt_after_first_stage(ck, signal.SIGINT)
    assert out.splitlines()[-1] == "interrupted", (out, err)
    resumed = infer.run("crash3", example_inputs(), evidence(), n=4_000_000, seed=8, checkpoint=ck, warn=False)
    assert resumed.info["resumed_at_stage"] >= 1
    assert bits(resumed) == bits(uninterrupted)


def test_foreign_and_damaged_reconstruction_checkpoints_are_refused(tmp_path):
    ck = tmp_path / "rec.ckpt"
    ev = [infer.Observe("delta_v1", 6.5, 0.25)]
    inputs = dict(example_inputs())
    post = infer.run("crash3", inputs, ev, n=200_000, seed=1, checkpoint=ck, warn=False)
    assert len(post.info["betas"]) > 2 and ck.exists()
    good = ck.read_bytes()
    with pytest.raises(InputError, match="belongs to a different reconstruction"):
        infer.run("crash3", inputs, ev, n=200_000, seed=2, checkpoint=ck, warn=False)
    with pytest.raises(InputError, match="belongs to a different reconstruction"):
        infer.run("crash3", inputs, [infer.Observe("delta_v1", 6.6, 0.25)], n=200_000, seed=1, checkpoint=ck, warn=False)
    for damaged in (good[:-100], good[: len(good) // 2], good[:-8] + b"\x00" * 9, b"", b"not a checkpoint"):
        ck.write_bytes(damaged)
        with pytest.raises(InputError, match="checkpoint"):
            infer.run("crash3", inputs, ev, n=200_000, seed=1, checkpoint=ck, warn=False)
    ck.write_bytes(b"CRASHMC-INFER-CHECKPOINT-1\n" + good[len(TEMPERED_CHECKPOINT.magic) :])
    with pytest.raises(InputError, match="older crashmc"):
        infer.run("crash3", inputs, ev, n=200_000, seed=1, checkpoint=ck, warn=False)
    ck.write_bytes(good)
    again = infer.run("crash3", inputs, ev, n=200_000, seed=1, checkpoint=ck, warn=False)
    np.testing.assert_array_equal(again.samples(resample=False)["v1"], post.samples(resample=False)["v1"])


def test_dask_workers_with_several_threads_give_the_same_bits():
    """Tasks on one multi-threaded worker share its cached problem and take turns."""
    distributed = pytest.importorskip("distributed")
    local = infer.run("crash3", example_inputs(), evidence(), n=300_000, seed=5, warn=False)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1", dashboard_address=None
        ) as c,
        distributed.Client(c) as client,
    ):
        dask = infer.run("crash3", example_inputs(), evidence(), n=300_000, seed=5, client=client, warn=False)
    assert bits(dask) == bits(local)


def test_an_altered_checkpoint_of_the_right_length_is_refused(tmp_path):
    ck = tmp_path / "rec.ckpt"
    ev = [infer.Observe("delta_v1", 6.5, 0.25)]
    infer.run("crash3", example_inputs(), ev, n=200_000, seed=1, checkpoint=ck, warn=False)
    good = ck.read_bytes()
    for at in (len(TEMPERED_CHECKPOINT.magic) + 64 + 40, len(good) // 2, len(good) - 3):
        bad = bytearray(good)
        bad[at] ^= 0x10
        ck.write_bytes(bytes(bad))
        with pytest.raises(InputError, match="is damaged"):
            infer.run("crash3", example_inputs(), ev, n=200_000, seed=1, checkpoint=ck, warn=False)


def test_malformed_engine_calls_raise_instead_of_panicking():
    from crashmc import _core
    from crashmc.infer.evidence import compile_evidence
    from crashmc.infer.tempered import core_problem
    from crashmc.mc.plan import make_plan

    plan = make_plan("crash3", example_inputs(), n=1, seed=0, outputs="all")
    compiled = compile_evidence("crash3", plan.input_names, plan.outputs, evidence())
    problem = core_problem(plan, compiled, (0,))
    run = _core.TemperedRun(problem, particles=512, islands=4, seed=1)
    z, rec = run.latent_rows(0, 256), run.record_rows(0, 256)
    with pytest.raises(ValueError, match="out of range"):
        run.set_rows(2**64 - 1, z, rec)
    for sweep in (
        _core.Sweep(1, 0.5, 0.3, []),
        _core.Sweep(1, 1.5, 0.3, [0.0] * problem.dim**2),
        _core.Sweep(1, 0.5, float("nan"), [0.0] * problem.dim**2),
    ):
        with pytest.raises(ValueError, match="sweep"):
            problem.sweep(sweep, 0, z.copy(), rec.copy())
    # more evidence inputs than a tile holds: refused by name
    many = [infer.RunOut(2, distance=mc.Normal(1.0 + k, 0.2), drag=0.7, speed_sd=0.5, label=f"r{k}") for k in range(11)]
    with pytest.raises(InputError, match="evidence inputs; at most"):
        infer.run("crash3", example_inputs(), many, n=10_000, seed=1, warn=False)


# -- the weighted engine (weak evidence) ------------------------------------------------------

WEAK = '[infer.Observe("delta_v1", 8.7, 20.0)]'


def weak(**kw):
    return infer.run("crash3", example_inputs(), eval(WEAK, {"infer": infer}), warn=False, **kw)


def weighted_bits(post) -> tuple:
    return (*bits(post), post.weighted.acc.to_bytes())


def test_weighted_engine_on_dask_is_bit_identical_to_local(cluster, tmp_path):
    local = weak(n=3_000_000, seed=2)
    assert local.engine == "weighted"
    assert weighted_bits(weak(n=3_000_000, seed=2, client=cluster)) == weighted_bits(local)
    # and in rounds with a checkpoint, which a second run finds complete
    ck = tmp_path / "weak.ckpt"
    assert weighted_bits(weak(n=3_000_000, seed=2, client=cluster, checkpoint=ck)) == weighted_bits(local)
    again = weak(n=3_000_000, seed=2, client=cluster, checkpoint=ck)
    assert again.info["resumed_at_block"] > 0 and weighted_bits(again) == weighted_bits(local)


def test_a_dask_worker_killed_mid_weighted_run_changes_no_bit(cluster):
    reference = weak(n=30_000_000, seed=3)
    cluster.wait_for_workers(2)
    killed: dict = {}
    killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster, killed))
    killer.start()
    disturbed = weak(n=30_000_000, seed=3, client=cluster)
    done = time.monotonic()
    killer.join()
    assert "pid" in killed and killed["t"] < done, "no worker was killed during the run"
    assert weighted_bits(disturbed) == weighted_bits(reference)
    cluster.wait_for_workers(2, timeout=60)


WEAK_CHECKPOINTED = f"""
import sys
from crashmc import infer
from crashmc.mc.example import example_inputs
print("start", flush=True)
try:
    infer.run("crash3", example_inputs(), {WEAK}, n=20_000_000, seed=4, threads=1, checkpoint=sys.argv[1], warn=False)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_a_checkpointed_weighted_run_stopped_midway_resumes_to_the_same_bits(tmp_path, sig):
    from crashmc.infer.weighted import WEIGHTED_CHECKPOINT

    ck = tmp_path / "weak.ckpt"
    code, out, err = _interrupt_after_first_stage(ck, sig, WEAK_CHECKPOINTED)
    if sig == signal.SIGKILL:
        assert code == -signal.SIGKILL, ("the run ended before it could be killed", out, err)
    else:
        assert out.splitlines()[-1] == "interrupted", (out, err)
    assert ck.read_bytes().startswith(WEIGHTED_CHECKPOINT.magic)
    resumed = weak(n=20_000_000, seed=4, checkpoint=ck)
    assert resumed.info["resumed_at_block"] > 0
    assert weighted_bits(resumed) == weighted_bits(weak(n=20_000_000, seed=4))
    # a tempered reconstruction's checkpoint is not a weighted one
    with pytest.raises(InputError, match="checkpoint"):
        infer.run("crash3", example_inputs(), evidence(), n=300_000, seed=4, checkpoint=ck, warn=False)


def test_a_fitted_proposal_pickles_and_damaged_or_foreign_ones_are_refused():
    import pickle

    from crashmc import _core
    from crashmc.infer.evidence import compile_evidence
    from crashmc.infer.tempered import core_problem
    from crashmc.mc.plan import make_plan

    plan = make_plan("crash3", example_inputs(), n=1, seed=0, outputs="all")
    compiled = compile_evidence("crash3", plan.input_names, plan.outputs, evidence())
    problem = core_problem(plan, compiled, (0,))
    run = _core.TemperedRun(problem, particles=2048, islands=4, seed=1)
    run.reweight(1.0)
    q = run.fit_proposal()
    assert q.dim == problem.dim and abs(sum(q.weights) - 1.0) < 1e-12 and q.means().shape == (len(q.weights), q.dim)
    assert pickle.loads(pickle.dumps(q)).to_bytes() == q.to_bytes()
    good = bytes(q.to_bytes())
    for bad in (good[:-8], good[:20] + bytes([good[20] ^ 0x01]) + good[21:], b"not a proposal"):
        with pytest.raises(ValueError, match="the bytes are"):
            _core.Proposal.from_bytes(bad)
    other = core_problem(make_plan("crash3", {**example_inputs(), "theta_e": 0.2}, n=1, seed=0, outputs="all"), compiled, (0,))
    with pytest.raises(InputError, match="proposal"):
        _core.WeightedRun(other, [0], seed=1, n=1000, block_size=256, bins=64, keep=100, proposal=q)
