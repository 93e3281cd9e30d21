"""Several processes, one training run: `swarm-sim train --coordinator` on 2 local CPU processes (2 host devices
each, JAX's Gloo collectives) against the same run in one process on one device, and the start-up errors that must
not hang.

Each process runs in its own empty folder with `--out run`, so what a process wrote is what its folder holds.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from flax import serialization

from tests.conftest import NO_CACHE, ROOT, TEST_XLA_FLAGS, assert_user_error, in_process

pytestmark = pytest.mark.slow

TRAIN = ["train", "--robots", "3", "--worlds", "8", "--horizon", "10", "--updates", "2", "--eval-every", "1"]
TRAIN += ["--eval-episodes", "4", "--hidden", "8", "--no-record", "--out", "run"]

# The CLI's own main(), with train_run's return value (the summary every process computes) printed afterwards:
# the only way to see what a process that writes nothing has computed.
SPY = textwrap.dedent(
    """
    import json, sys
    import swarm_sim.apps.training as training
    from swarm_sim.cli.main import main
    summaries, real = [], training.train_run
    training.train_run = lambda *a, **k: summaries.append(real(*a, **k)) or summaries[-1]
    code = main(sys.argv[1:])
    print("SUMMARY " + json.dumps(summaries))
    sys.exit(code)
    """
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(tmp: Path, name: str, args: list[str], devices: int, spy: bool = False) -> tuple[subprocess.Popen, Path]:
    """Start `swarm-sim ARGS` in the empty folder tmp/work/<name>; its output goes to tmp/logs/<name>.out/.err."""
    cwd, logs = tmp / "work" / name, tmp / "logs"
    cwd.mkdir(parents=True)
    logs.mkdir(exist_ok=True)
    env = dict(
        os.environ,
        XLA_FLAGS=f"--xla_force_host_platform_device_count={devices} {TEST_XLA_FLAGS}",
        JAX_PLATFORMS="cpu",
        PYTHONPATH=str(ROOT),
        PYTHONUNBUFFERED="1",
        **NO_CACHE,  # the processes compile side by side
    )
    command = [sys.executable, "-c", SPY] if spy else [sys.executable, "-m", "swarm_sim.cli"]
    with open(logs / f"{name}.out", "w") as out, open(logs / f"{name}.err", "w") as err:
        return subprocess.Popen(command + args, cwd=cwd, env=env, stdout=out, stderr=err, text=True), logs / name


def finish(started: list[tuple[subprocess.Popen, Path]], timeout: float) -> list[subprocess.CompletedProcess]:
    """Wait for every process (killing all of them past the timeout, so none is left behind)."""
    deadline, done = time.monotonic() + timeout, []
    try:
        for proc, log in started:
            proc.wait(timeout=max(1.0, deadline - time.monotonic()))
            out, err = (log.with_suffix(s).read_text() for s in (".out", ".err"))
            done.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    finally:
        for proc, _ in started:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return done


def two_processes(tmp: Path, name: str, args0: list[str], args1: list[str], spy: bool = False) -> list:
    flags = [
        "--coordinator",
        f"127.0.0.1:{free_port()}",
        "--num-processes",
        "2",
        "--coordinator-timeout",
        "300",
    ]  # a loaded machine starts processes slowly
    pair = zip(("0", "1"), (args0, args1), strict=True)
    return [launch(tmp, f"{name}{i}", [*a, *flags, "--process-id", i], 2, spy) for i, a in pair]


def params_of(run: Path) -> list[np.ndarray]:
    import jax

    blob = serialization.msgpack_restore((run / "checkpoint.msgpack").read_bytes())
    return jax.tree_util.tree_leaves(blob["params"])


def without(row: dict, *keys: str) -> dict:
    return {k: v for k, v in row.items() if k not in keys}


def spied_summary(proc: subprocess.CompletedProcess) -> dict:
    line = next(x for x in proc.stdout.splitlines() if x.startswith("SUMMARY "))
    (summary,) = json.loads(line[len("SUMMARY ") :])
    return summary


def test_two_processes_train_like_one_process(tmp_path):
    """The two processes' run equals the same run in one process on one device (this test's, through main(argv)
    while they train: no third process to start and compile side by side)."""
    started = two_processes(tmp_path, "p", TRAIN, TRAIN, spy=True)
    (tmp_path / "work" / "one").mkdir()
    one = in_process(*TRAIN, cwd=tmp_path / "work" / "one")
    p0, p1 = finish(started, timeout=900)
    assert one.returncode == p0.returncode == p1.returncode == 0, (one.stderr[-2000:], p0.stderr[-2000:], p1.stderr[-2000:])
    work = tmp_path / "work"
    reference, run = work / "one" / "run", work / "p0" / "run"
    assert sorted(os.listdir(run)) == sorted(os.listdir(reference))
    assert os.listdir(work / "p1") == []  # process 1 wrote nothing
    assert "trained 2 updates" in p0.stdout and "trained" not in p1.stdout  # and reported nothing
    for a, b in zip(params_of(reference), params_of(run), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)  # equal up to the summation order
    rows = [[json.loads(x) for x in (r / "metrics.jsonl").read_text().splitlines()] for r in (reference, run)]
    assert len(rows[0]) == len(rows[1]) == 2
    for a, b in zip(*rows, strict=True):
        assert a.keys() == b.keys() and a["eval_collisions"] == b["eval_collisions"]
        numbers = [k for k in a if k != "time_s"]
        np.testing.assert_allclose([a[k] for k in numbers], [b[k] for k in numbers], rtol=1e-5, atol=1e-6)
    # every process computed the same evaluations; process 0's summary.json holds them
    written = json.loads((run / "summary.json").read_text())
    assert without(spied_summary(p0), "wall_s") == without(spied_summary(p1), "wall_s") == without(written, "wall_s")
    expected = json.loads((reference / "summary.json").read_text())
    assert written["best"]["update"] == expected["best"]["update"]
    assert abs(written["held_out_reward"] - expected["held_out_reward"]) < 1e-5


def test_start_up_errors_are_one_line_and_bounded(tmp_path):
    """No coordinator, no peers, settings that differ, worlds that don't divide over all processes' devices: each
    is a one-line error with exit 2 on every process, in bounded time (all exit before the test's own timeout,
    with 2 s coordinator timeouts), and nothing is written."""

    def alone(index: int) -> list[str]:  # a process whose partner never starts, on a port of its own
        coordinator = ["--coordinator", f"127.0.0.1:{free_port()}", "--coordinator-timeout", "2"]
        return [*TRAIN, *coordinator, "--num-processes", "2", "--process-id", str(index)]

    started = [
        launch(tmp_path, "alone1", alone(1), 2),  # nothing listens on the port
        launch(tmp_path, "alone0", alone(0), 2),  # its peer never comes
        *two_processes(tmp_path, "differ", TRAIN, [*TRAIN, "--worlds", "16"]),
        *two_processes(tmp_path, "six", [*TRAIN, "--worlds", "6"], [*TRAIN, "--worlds", "6"]),
    ]
    alone1, alone0, *pairs = finish(started, timeout=300)
    assert_user_error(alone1, "could not reach the coordinator", "--coordinator-timeout")
    assert_user_error(alone0, "not all 2 processes joined")
    for proc in pairs[:2]:
        assert_user_error(proc, "disagree on settings", "process 1 has another train.worlds")
    for proc in pairs[2:]:
        # the mesh spans both processes' devices: the all-reduce of a run crosses processes
        assert_user_error(proc, "--worlds 6 is not a multiple of the 4 devices of the 2 processes")
    written = [p for p in (tmp_path / "work").rglob("*") if p.is_file()]
    assert written == [], written
