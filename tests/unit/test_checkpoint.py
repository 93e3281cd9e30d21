"""Checkpoints: a msgpack map (never pickle), round trips, the algorithm and its config, refusals."""

from __future__ import annotations

import pickle

import jax
import msgpack
import numpy as np
import pytest
from flax import serialization

from swarm_sim.agent_config import VPGConfig
from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.errors import UserError
from swarm_sim.learn import checkpoint
from swarm_sim.learn.networks import init_params, make_policy


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    pc, swarm = PolicyConfig(hops=3, hidden=(8,)), SwarmConfig()
    model = make_policy(pc, 2)
    params = init_params(model, jax.random.PRNGKey(4), 6)
    path = tmp_path_factory.mktemp("ckpt") / "p.msgpack"
    checkpoint.save(path, params, pc, swarm, TrainConfig(), update=7, meta={"note": "x"})
    return path, params, model, pc, swarm


def test_checkpoint_is_a_msgpack_map_and_not_a_pickle(saved):
    path = saved[0]
    raw = path.read_bytes()
    data = msgpack.unpackb(raw, strict_map_key=False)  # flax's arrays come back as ExtType: fine
    assert isinstance(data, dict) and data["format"] == "swarm-sim-checkpoint" and data["version"] == 1
    assert data["algorithm"] == "gpg" and data["update"] == 7 and data["meta"] == {"note": "x"}
    with pytest.raises(Exception):  # noqa: B017 (whatever pickle raises: it cannot read the file)
        pickle.loads(raw)


def test_checkpoint_round_trip_and_refusals(saved, tmp_path):
    path, params, model, pc, swarm = saved
    blob = checkpoint.load(path)
    assert blob["policy"] == pc and blob["swarm"] == swarm and blob["update"] == 7 and blob["train"] == TrainConfig()
    assert blob["algorithm"] == "gpg" and blob["agent"] is None
    restored = checkpoint.restore_params(blob, init_params(model, jax.random.PRNGKey(0), 6))
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(restored), strict=True):
        np.testing.assert_array_equal(a, b)
    other = make_policy(PolicyConfig(hops=2, hidden=(8,)), 2)
    with pytest.raises(UserError, match="architecture does not match"):
        checkpoint.restore_params(blob, init_params(other, jax.random.PRNGKey(0), 6))
    truncated = tmp_path / "t.msgpack"
    truncated.write_bytes(path.read_bytes()[:200])
    with pytest.raises(UserError, match="corrupt or truncated"):
        checkpoint.load(truncated)
    with pytest.raises(UserError, match="not found"):
        checkpoint.load(tmp_path / "missing.msgpack")
    foreign = tmp_path / "f.msgpack"
    foreign.write_bytes(msgpack.packb({"format": "something-else"}))
    with pytest.raises(UserError, match="not a swarm-sim checkpoint"):
        checkpoint.load(foreign)
    future = tmp_path / "v2.msgpack"
    future.write_bytes(msgpack.packb({"format": checkpoint.FORMAT, "version": 2}))
    with pytest.raises(UserError, match="has version 2, this swarm-sim reads version 1"):
        checkpoint.load(future)


def test_algorithm_and_agent_config_are_recorded(saved, tmp_path):
    _, params, _, pc, swarm = saved
    path = checkpoint.save(
        tmp_path / "v.msgpack", params, pc, swarm, TrainConfig(), algorithm="vpg", agent=VPGConfig(hidden=(8,))
    )
    blob = checkpoint.load(path)
    assert blob["algorithm"] == "vpg" and blob["agent"] == VPGConfig(hidden=(8,))
    checkpoint.check_algorithm(blob, "vpg", path)
    with pytest.raises(UserError, match="was trained with --algo vpg, not gpg: pass --algo vpg"):
        checkpoint.check_algorithm(blob, "gpg", path)


def test_files_written_before_the_algorithm_field_load_as_gpg(saved, tmp_path):
    path = saved[0]
    blob = serialization.msgpack_restore(path.read_bytes())
    del blob["algorithm"], blob["agent"]
    old = tmp_path / "old.msgpack"
    old.write_bytes(serialization.msgpack_serialize(blob))
    loaded = checkpoint.load(old)
    assert loaded["algorithm"] == "gpg" and loaded["agent"] is None


def test_resolve_a_run_folder(tmp_path):
    assert checkpoint.resolve(tmp_path) == tmp_path / "checkpoint.msgpack"
    assert checkpoint.resolve(tmp_path / "x.msgpack") == tmp_path / "x.msgpack"
