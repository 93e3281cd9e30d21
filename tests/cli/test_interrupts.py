"""Stopping a command from outside: SIGTERM (what `timeout`, schedulers and `kill PID` send) is handled like Ctrl-C,
and what SIGKILL leaves behind is resumable.

Every wait is bounded, and a process still running when a test ends (or fails) is killed with its whole group.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from swarm_sim.core import interrupts
from tests.conftest import ROOT

TINY = ["--robots", "2", "--worlds", "2", "--horizon", "5", "--eval-episodes", "2", "--hidden", "4", "--no-record"]
LONG = [*TINY, "--updates", "100000", "--eval-every", "50000"]  # a checkpoint only at update 0: rows run ahead of it
STARTUP_S = 300  # import, build and compile on a busy 2-core CPU
EXIT_S = 60  # from the signal to the exit: one update and the checkpoint


@contextlib.contextmanager
def spawned(*argv: str, cwd: Path):
    """`swarm-sim ARGV` in its own process group; the group is killed if it outlives the block. Its stderr goes to an
    unnamed file (`stderr_of`): a pipe nobody reads fills with progress-bar updates, and the trainer then blocks on
    its next write, long before the condition a test waits for."""
    err = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarm_sim.cli", *argv],
        cwd=cwd,
        # with the worker's compilation cache (tests/conftest.py): a process reuses the update that an earlier one of
        # this module compiled (the cache changes times, never numbers). SIGKILL comes only once the updates a test waits
        # for ran, so after their programs were written; SIGTERM raises between Python bytecodes, never mid-write
        env=dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1"),
        stdout=subprocess.DEVNULL,
        stderr=err,
        text=True,
        start_new_session=True,
        # a shell's background job inherits SIGINT ignored, and so would swarm-sim: restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    proc.err = err
    try:
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=EXIT_S)
        err.close()


def stderr_of(proc: subprocess.Popen) -> str:
    """What a `spawned` process has written to stderr so far."""
    proc.err.seek(0)
    return proc.err.read()


def wait_for(condition, proc: subprocess.Popen, limit_s: float, poll_s: float = 0.05) -> None:
    t0 = time.monotonic()
    while not condition():
        assert proc.poll() is None, f"exited {proc.returncode} early: {stderr_of(proc)[-2000:]}"
        assert time.monotonic() - t0 < limit_s, "timed out"
        time.sleep(poll_s)


def logged_updates(run: Path) -> list[int]:
    path = run / "metrics.jsonl"
    if not path.exists():
        return []
    return [json.loads(line)["update"] for line in path.read_text().splitlines() if line.endswith("}")]


def checkpoint_update(run: Path) -> int:
    from swarm_sim.learn import checkpoint

    return checkpoint.load(run / "checkpoint.msgpack")["update"]


@pytest.mark.slow
def test_sigterm_saves_a_checkpoint_and_resume_after_sigkill_logs_every_update_once(tmp_path):
    """SIGKILL leaves rows logged past the last checkpoint (update 0 here); --resume cuts them and trains them again,
    and SIGTERM then stops it like Ctrl-C: one line, exit 143, a checkpoint that matches the log."""
    run = tmp_path / "run"
    with spawned("train", *LONG, "--out", str(run), cwd=tmp_path) as proc:
        wait_for(lambda: len(logged_updates(run)) >= 3, proc, STARTUP_S)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=EXIT_S)
    killed_at = len(logged_updates(run))
    assert checkpoint_update(run) == 0 and killed_at >= 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing hidden beside the run

    with spawned("train", "--resume", str(run), cwd=tmp_path) as proc:
        # past the killed run's rows (and so past its truncation), and a few more
        wait_for(lambda: len(logged_updates(run)) >= killed_at + 3, proc, STARTUP_S)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=EXIT_S) == 143
        last_line = stderr_of(proc).strip().splitlines()[-1]
    updates = logged_updates(run)
    assert updates == list(range(1, len(updates) + 1))  # every update once, in order: no row of the killed run repeated
    assert checkpoint_update(run) == updates[-1]
    assert last_line == (
        f"swarm-sim: interrupted; checkpoint saved in {run} (update {updates[-1]}); continue with: swarm-sim train --resume {run}"
    )


def test_ctrl_c_as_soon_as_the_run_folder_appears_leaves_a_resumable_run(tmp_path):
    """The run folder appears whole: whenever Ctrl-C lands, it holds config.json and a checkpoint, and --resume takes it."""
    run = tmp_path / "run"
    with spawned("train", *LONG, "--out", str(run), cwd=tmp_path) as proc:
        wait_for(run.exists, proc, STARTUP_S, poll_s=0.005)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=EXIT_S) == 130
        last_line = stderr_of(proc).strip().splitlines()[-1]
    update = checkpoint_update(run)
    assert last_line.startswith(f"swarm-sim: interrupted; checkpoint saved in {run} (update {update})")
    assert {"config.json", "checkpoint.msgpack", "metrics.jsonl"} <= {p.name for p in run.iterdir()}
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []

    from swarm_sim.cli.main import build_parser
    from swarm_sim.cli.train import train_settings

    algo, tc, *_ = train_settings(build_parser().parse_args(["train", "--resume", str(run)]))  # what --resume accepts
    assert algo == "gpg" and tc.robots == 2 and tc.updates == 100000


SIGTERM_MID_RECORDING = r"""
import os, signal, sys
from swarm_sim.core import interrupts
from swarm_sim.apps import record
from swarm_sim.apps.record import rr

interrupts.install()

def log(rec):
    rec.log("x", rr.Scalars(1.0))
    rec.flush()
    os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` would, in the middle of the write
    rec.log("x", rr.Scalars(2.0))

try:
    record._write_atomically(sys.argv[1], record.flight_blueprint(), log)
except interrupts.Terminated as exc:
    sys.exit(exc.exit_code)
"""


def test_sigterm_while_a_recording_is_written_leaves_no_temporary_file(tmp_path):
    (tmp_path / "old.rrd").write_bytes(b"the previous recording")
    proc = subprocess.run(
        [sys.executable, "-c", SIGTERM_MID_RECORDING, str(tmp_path / "old.rrd")],
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 143, proc.stderr[-2000:]
    assert [p.name for p in tmp_path.iterdir()] == ["old.rrd"]  # no hidden .old.rrd.*.tmp
    assert (tmp_path / "old.rrd").read_bytes() == b"the previous recording"


@pytest.mark.fast
def test_a_sigterm_whose_raise_was_dropped_is_raised_again_by_check():
    """Python may run the handler where exceptions are dropped (a gc callback): check() raises the signal again."""
    handler = signal.getsignal(signal.SIGTERM)
    try:
        interrupts.install()
        interrupts.check()  # nothing received: nothing raised
        with contextlib.suppress(interrupts.Terminated):  # the first raise, dropped
            signal.raise_signal(signal.SIGTERM)
        with pytest.raises(interrupts.Terminated) as exc:
            interrupts.check()
        assert exc.value.exit_code == 143
        interrupts.install()  # a new command forgets it
        interrupts.check()
    finally:
        signal.signal(signal.SIGTERM, handler)


SHORT_CHUNKS = ["--updates", "100000", "--eval-every", "20"]  # the trainer runs updates in chunks up to each evaluation
SIGTERM_IN_A_GC_CALLBACK = r"""
import gc, os, signal, sys, threading
from pathlib import Path
from swarm_sim.cli.main import main

metrics, sent = Path(sys.argv[1]) / "metrics.jsonl", []

def send_inside_gc(phase, info):  # the handler then runs here, and gc drops its exception ("Exception ignored in")
    if sent or threading.current_thread() is not threading.main_thread() or not metrics.exists():
        return
    if metrics.read_text().count("\n") >= 2:
        sent.append(1)
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(10000):
            pass

gc.callbacks.append(send_inside_gc)
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.slow
def test_sigterm_dropped_inside_a_gc_callback_still_stops_training(tmp_path):
    """#29 row 2: the raise inside JAX's gc callback was lost and training ran to its end; now it stops at the next
    update with 143 and a checkpoint. (The metrics file grows a chunk of updates at a time, up to each evaluation:
    short chunks, so the signal comes within seconds.)"""
    run = tmp_path / "run"
    err = tempfile.TemporaryFile("w+")
    proc = subprocess.run(
        [sys.executable, "-c", SIGTERM_IN_A_GC_CALLBACK, str(run), "train", *TINY, *SHORT_CHUNKS, "--out", str(run)],
        cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.DEVNULL, stderr=err,
        timeout=STARTUP_S + EXIT_S,
    )  # fmt: skip
    err.seek(0)
    stderr = err.read()
    assert proc.returncode == 143, stderr[-2000:]
    assert "Exception ignored" in stderr  # the raise was dropped, as in the issue
    assert stderr.strip().splitlines()[-1].startswith(f"swarm-sim: interrupted; checkpoint saved in {run}")
    assert checkpoint_update(run) == logged_updates(run)[-1] < 100000  # stopped, not trained to its end
    assert not (run / "summary.json").exists()


@pytest.mark.slow
def test_sigterm_stops_training_at_every_moment(tmp_path):
    """SIGTERM while the process starts (imports, build), while the first update compiles (the run folder has just
    appeared) and during an evaluation: always exit 143 and the interrupted line. (Between updates: the resumed run
    of test_sigterm_saves_a_checkpoint_and_resume_after_sigkill_logs_every_update_once and the coordinated run.)"""
    moments = {
        "starting": lambda run: (time.sleep(3), True)[1],
        "compiling": lambda run: run.exists(),
        "evaluating": lambda run: len(logged_updates(run)) >= 1,
    }
    for name, ready in moments.items():
        run = tmp_path / name.replace(" ", "-")
        every = ["--eval-every", "1", "--eval-episodes", "64"] if name == "evaluating" else []
        with spawned("train", *LONG, *every, "--out", str(run), cwd=tmp_path) as proc:
            wait_for(functools.partial(ready, run), proc, STARTUP_S, poll_s=0.005)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=EXIT_S * 3) == 143, (name, stderr_of(proc)[-2000:])
            assert stderr_of(proc).strip().splitlines()[-1].startswith("swarm-sim: interrupted"), name


@pytest.mark.slow
def test_sigterm_stops_a_coordinated_run(tmp_path):
    """#29 row 3: jax.distributed.initialize installs JAX's preemption notifier for SIGTERM; swarm-sim takes it back."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    run = tmp_path / "run"
    coordinated = ["--coordinator", f"127.0.0.1:{port}", "--num-processes", "1", "--process-id", "0"]
    with spawned("train", *LONG, *coordinated, "--out", str(run), cwd=tmp_path) as proc:
        wait_for(lambda: len(logged_updates(run)) >= 2, proc, STARTUP_S)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=EXIT_S) == 143, stderr_of(proc)[-2000:]
        assert stderr_of(proc).strip().splitlines()[-1].startswith(f"swarm-sim: interrupted; checkpoint saved in {run}")


@pytest.mark.slow
def test_a_sigterm_inside_the_orca_teachers_callback_still_saves_the_checkpoint(tmp_path):
    """`timeout` sends its SIGTERM wherever the process is; a gppo run with ORCA as teacher spends much of each update
    in the teacher's host callback, where the Terminated raised comes out of the jitted update as JAX's own error.
    The trainer still saves the state whose row is logged last, and stops with Terminated (exit 143)."""
    import jax
    import jax.numpy as jnp

    from swarm_sim.cli.main import build_parser
    from swarm_sim.cli.train import train_settings
    from swarm_sim.learn import trainer
    from swarm_sim.learn.agents.common import build_agent

    argv = ["train", "--algo", "gppo", "--teacher", "orca", *TINY, "--updates", "5", "--eval-every", "100"]
    algo, tc, pc, swarm, agent_cfg, run = train_settings(build_parser().parse_args([*argv, "--out", str(tmp_path / "run")]))
    agent = build_agent(algo, tc, pc, swarm, agent_cfg)
    update = jax.jit(agent.update)

    def terminate(x):  # a host callback during which SIGTERM arrives, as in the teacher's
        os.kill(os.getpid(), signal.SIGTERM)
        return x

    in_callback = jax.jit(lambda x: jax.pure_callback(terminate, jax.ShapeDtypeStruct((), jnp.float32), x))
    calls = []

    def update_fn(ts):
        calls.append(1)
        if len(calls) == 3:
            in_callback(jnp.float32(0.0)).block_until_ready()
        return update(ts)

    handler = signal.getsignal(signal.SIGTERM)
    interrupts.install()
    try:
        with pytest.raises(interrupts.Terminated):
            trainer.train(run, agent, progress=False, update_fn=update_fn)
    finally:
        interrupts.install()  # forgets the SIGTERM, for the tests after this one in the process
        signal.signal(signal.SIGTERM, handler)
    assert logged_updates(Path(run)) == [1, 2]
    assert checkpoint_update(Path(run)) == 2
