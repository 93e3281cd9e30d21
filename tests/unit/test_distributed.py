"""The multi-process flags and settings agreement, without starting any process: what is accepted, what is a
one-line mistake, and what `--coordinator auto` reads from Slurm's environment (through JAX's own detection)."""

from __future__ import annotations

import argparse

import pytest

from swarm_sim.cli import argtypes
from swarm_sim.core.errors import UserError
from swarm_sim.learn import distributed

LAUNCHER_VARS = ("SLURM_", "OMPI_", "KUBERNETES_", "JAX_COORDINATOR", "CLOUD_TPU", "TPU_")


def flags(coordinator=None, num_processes=None, process_id=None, timeout=5, devices=None):
    """request_of's arguments as the multi-process flags give them."""
    return {"coordinator": coordinator, "count": num_processes, "index": process_id, "timeout_s": timeout, "devices": devices}


@pytest.fixture
def no_launcher(monkeypatch):
    """An environment without any cluster launcher's variables."""
    import os

    for name in list(os.environ):
        if name.startswith(LAUNCHER_VARS):
            monkeypatch.delenv(name)
    return monkeypatch


def test_one_process_needs_no_flags():
    assert distributed.request_of(**flags()) is None
    assert distributed.ONE.writer and distributed.ONE.count == 1
    assert not distributed.Processes(count=2, index=1).writer


def test_explicit_flags_are_taken_as_given():
    req = distributed.request_of(**flags("10.0.0.1:1234", 4, 3, timeout=7))
    assert (req.coordinator, req.count, req.index, req.local_device_ids, req.timeout_s) == ("10.0.0.1:1234", 4, 3, None, 7)


@pytest.mark.parametrize(
    "args, words",
    [
        (flags(num_processes=2), "need --coordinator"),
        (flags(process_id=0), "need --coordinator"),
        (flags("h:1", 2), "needs --num-processes P and --process-id I"),
        (flags("h:1", 2, 2), "--process-id 2 is not below --num-processes 2"),
        (flags("h:1", 2, 0, devices=1), "drop it"),
    ],
)
def test_incomplete_or_contradictory_flags_are_user_errors(args, words):
    with pytest.raises(UserError, match=words):
        distributed.request_of(**args)


def test_address_flag_values():
    assert argtypes.address_or_auto("node1:65535") == "node1:65535"
    assert argtypes.address_or_auto("[::1]:80") == "[::1]:80"
    assert argtypes.address_or_auto("auto") == "auto"
    for bad in ("node1", ":80", "node1:0", "node1:65536", "node1:x"):
        with pytest.raises(argparse.ArgumentTypeError):
            argtypes.address_or_auto(bad)


def test_auto_reads_slurm_through_jax(no_launcher):
    env = {"SLURM_JOB_ID": "4242", "SLURM_STEP_NODELIST": "gpu[007-008]", "SLURM_NTASKS": "16"}
    env |= {"SLURM_PROCID": "9", "SLURM_LOCALID": "1"}
    for k, v in env.items():
        no_launcher.setenv(k, v)
    req = distributed.request_of(**flags("auto"))
    port = 4242 % 4096 + 65535 - 4096 + 1  # JAX's port from the job id
    assert (req.coordinator, req.count, req.index, req.local_device_ids) == (f"gpu007:{port}", 16, 9, [1])
    no_launcher.setenv("JAX_COORDINATOR_PORT", "5000")
    assert distributed.request_of(**flags("auto", process_id=3)).coordinator == "gpu007:5000"
    assert distributed.request_of(**flags("auto", process_id=3)).index == 3  # a flag overrides the launcher


def test_auto_without_a_launcher_is_a_user_error(no_launcher):
    with pytest.raises(UserError, match="found no cluster launcher"):
        distributed.request_of(**flags("auto"))


def test_settings_are_compared_leaf_by_leaf():
    flat = distributed.flat_settings({"train": {"worlds": 8, "hidden": (8, 8)}, "algorithm": "gpg", "agent": None})
    assert flat == {"train.worlds": "8", "train.hidden": "[8, 8]", "algorithm": '"gpg"', "agent": "null"}


def test_one_process_agrees_with_itself():
    assert distributed.agreed(distributed.ONE, lambda: 5, lambda v: {"v": v}) == 5

    def fails():
        raise UserError("bad flag")

    with pytest.raises(UserError, match="bad flag"):
        distributed.agreed(distributed.ONE, fails, lambda v: {})


def test_only_the_writer_touches_the_run_folder(tmp_path):
    """RunFolder on a process other than 0: no folder created, no log cut back, no checkpoint, summary or log row."""
    from swarm_sim.learn.trainer import METRICS, RunFolder

    reader = RunFolder(tmp_path / "new", agent=None, writer=False)
    reader.create(state=None)
    reader.save("checkpoint.msgpack", state=None)
    reader.write_summary({})
    with reader.metrics_log() as log:
        log.write("a row\n")
    assert not (tmp_path / "new").exists()
    rows = '{"update": 1}\n{"update": 2}\n'
    (tmp_path / METRICS).write_text(rows)
    RunFolder(tmp_path, agent=None, writer=False).truncate_metrics(1)
    assert (tmp_path / METRICS).read_text() == rows
    RunFolder(tmp_path, agent=None, writer=True).truncate_metrics(1)
    assert (tmp_path / METRICS).read_text() == '{"update": 1}\n'
