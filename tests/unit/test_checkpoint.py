"""Checkpoints: a msgpack map (never pickle), round trips, the algorithm and its config, refusals, and older versions
upgraded on loading."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import jax
import msgpack
import numpy as np
import pytest
from flax import serialization

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.config.agents import GPPOConfig, VPGConfig
from swarm_sim.core.errors import UserError
from swarm_sim.learn import checkpoint, migrations
from swarm_sim.learn.networks import init_params, make_policy


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    pc, swarm = PolicyConfig(hops=3, hidden=(8,)), SwarmConfig()
    model = make_policy(pc, 2)
    params = init_params(model, jax.random.PRNGKey(4), 6)
    path = tmp_path_factory.mktemp("ckpt") / "p.msgpack"
    checkpoint.save(path, params=params, policy=pc, swarm=swarm, train=TrainConfig(), update=7, meta={"note": "x"})
    return path, params, model, pc, swarm


def test_checkpoint_is_a_msgpack_map_and_not_a_pickle(saved):
    path = saved[0]
    raw = path.read_bytes()
    data = msgpack.unpackb(raw, strict_map_key=False)  # flax's arrays come back as ExtType: fine
    assert isinstance(data, dict) and data["format"] == "swarm-sim-checkpoint" and data["version"] == migrations.VERSION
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
    newer = checkpoint.VERSION + 1
    future = tmp_path / "future.msgpack"
    future.write_bytes(msgpack.packb({"format": checkpoint.FORMAT, "version": newer}))
    want = rf"is version {newer}, newer than this swarm-sim reads \({checkpoint.VERSION}\): upgrade swarm-sim$"
    with pytest.raises(UserError, match=want):
        checkpoint.load(future)
    for version in (None, 0, "2", True):
        future.write_bytes(msgpack.packb({"format": checkpoint.FORMAT, "version": version}))
        with pytest.raises(UserError, match="has no valid version"):
            checkpoint.load(future)


def test_algorithm_and_agent_config_are_recorded(saved, tmp_path):
    _, params, _, pc, swarm = saved
    path = checkpoint.save(
        tmp_path / "v.msgpack",
        params=params,
        policy=pc,
        swarm=swarm,
        train=TrainConfig(),
        algorithm="vpg",
        agent=VPGConfig(hidden=(8,)),
    )
    blob = checkpoint.load(path)
    assert blob["algorithm"] == "vpg" and blob["agent"] == VPGConfig(hidden=(8,))
    checkpoint.check_algorithm(blob, "vpg", path)
    with pytest.raises(UserError, match="was trained with --algo vpg, not gpg: pass --algo vpg"):
        checkpoint.check_algorithm(blob, "gpg", path)


def raw(path) -> dict:
    return serialization.msgpack_restore(Path(path).read_bytes())


def rewritten(blob: dict, path: Path) -> Path:
    path.write_bytes(serialization.msgpack_serialize(blob))
    return path


def test_files_written_before_the_algorithm_field_load_as_gpg(saved, tmp_path):
    blob = raw(saved[0])
    del blob["algorithm"], blob["agent"]
    loaded = checkpoint.load(rewritten(dict(blob, version=1), tmp_path / "old.msgpack"))
    assert loaded["algorithm"] == "gpg" and loaded["agent"] is None
    with pytest.raises(UserError, match="damaged or hand-edited"):  # files of this version hold every field
        checkpoint.load(rewritten(blob, tmp_path / "current.msgpack"))


def test_every_shipped_policy_loads():
    shipped = sorted((Path(__file__).parents[2] / "policies").glob("*.msgpack"))
    assert len(shipped) >= 6
    for path in shipped:
        assert 1 <= raw(path)["version"] <= checkpoint.VERSION
        blob = checkpoint.load(path)
        assert blob["version"] == checkpoint.VERSION and blob["algorithm"] in ("gpg", "gppo"), path.name


# What a version-1 file written before the quadrotor mode, graph PPO's teacher and the airframes lacks (the shipped
# gcn_3robots.msgpack lacks most of these).
OLDER_FIELDS = {
    "policy": ("activation", "odd"),
    "swarm": ("dynamics", "quadrotor", "command_history"),
    "task": ("collision_penalty", "goal_bonus", "settle_penalty"),
    "graph": ("proximity", "closing_velocity"),
    "train": ("swap_fraction", "collision_margin", "reward", "scenario", "area_per_robot", "curriculum", "randomise"),
    "agent": (
        "teacher",
        "teacher_coef",
        "teacher_share",
        "barrier_coef",
        "barrier_margin",
        "barrier_lookahead",
        "barrier_predict",
    ),  # fmt: skip
}


def strip_older_fields(blob: dict) -> dict:
    blob = copy.deepcopy(blob)
    sections = {"task": blob["swarm"]["task"], "graph": blob["swarm"]["graph"]}
    for name, fields in OLDER_FIELDS.items():
        section = sections[name] if name in sections else blob[name]
        for field in fields:
            del section[field]
    return blob


def test_older_files_migrate_to_what_the_loader_expects(saved, tmp_path):
    """A version-1 file without the fields added later comes out of migrate() as the current file of the same
    training; a complete version-1 file changes only its version."""
    _, params, _, pc, swarm = saved
    train = TrainConfig(collision_margin=0.0)  # what training counted before the margin existed
    path = checkpoint.save(
        tmp_path / "g.msgpack", params=params, policy=pc, swarm=swarm, train=train, algorithm="gppo", agent=GPPOConfig()
    )
    current = raw(path)
    assert current["version"] == migrations.VERSION
    old = strip_older_fields(dict(current, version=1))
    assert migrations.migrate(copy.deepcopy(old)).keys() == current.keys()
    upgraded = migrations.migrate(old)
    for key in ("version", "algorithm", "agent", "policy", "swarm", "train"):
        assert upgraded[key] == current[key], key
    loaded = checkpoint.load(rewritten(strip_older_fields(dict(current, version=1)), tmp_path / "old.msgpack"))
    assert loaded["swarm"] == swarm and loaded["train"] == train and loaded["agent"] == GPPOConfig()
    complete = migrations.migrate(dict(copy.deepcopy(current), version=1))
    assert {k: v for k, v in complete.items() if k not in ("params", "opt_state")} == {
        k: v for k, v in current.items() if k not in ("params", "opt_state")
    }


def test_version_2_files_fly_and_train_without_what_version_3_added(saved, tmp_path):
    """A version-2 file (no training shield, smallest latency or goal precision) loads as trained: all three off."""
    _, params, _, pc, swarm = saved
    path = checkpoint.save(tmp_path / "v2.msgpack", params=params, policy=pc, swarm=swarm, train=TrainConfig())
    blob = raw(path)
    del blob["train"]["shield"], blob["train"]["randomise"]["min_latency"], blob["swarm"]["task"]["goal_precision"]
    loaded = checkpoint.load(rewritten(dict(blob, version=2), tmp_path / "old.msgpack"))
    assert loaded["train"] == TrainConfig() and loaded["swarm"] == swarm
    assert not loaded["train"].shield and loaded["train"].randomise.min_latency == 0


def test_every_older_version_has_a_migration():
    assert sorted(migrations.MIGRATIONS) == list(range(1, migrations.VERSION))


def test_resolve_a_run_folder(tmp_path):
    assert checkpoint.resolve(tmp_path) == tmp_path / "checkpoint.msgpack"
    assert checkpoint.resolve(tmp_path / "x.msgpack") == tmp_path / "x.msgpack"


def test_version_2_files_sense_no_obstacles_and_trained_in_empty_worlds(saved, tmp_path):
    """A version-2 file (before obstacle sensing) loads as the same swarm and training, sensing nothing, so it keeps
    its observation width and flies the numbers it flew."""
    _, params, _, pc, swarm = saved
    current = raw(checkpoint.save(tmp_path / "g.msgpack", params=params, policy=pc, swarm=swarm, train=TrainConfig()))
    old = copy.deepcopy(current)
    del old["swarm"]["sensing"]
    for key in ("obstacles", "obstacle_density", "obstacle_curriculum"):
        del old["train"][key]
    loaded = checkpoint.load(rewritten(dict(old, version=2), tmp_path / "v2.msgpack"))
    assert loaded["swarm"] == swarm and loaded["train"] == TrainConfig() and loaded["swarm"].obs_dim == 6
    assert loaded["swarm"].sensing.kind == "none"
