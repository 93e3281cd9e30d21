"""Checkpoint versions: a file of an older version is upgraded on loading, one version at a time, to the map this
swarm-sim reads.

`MIGRATIONS[n]` turns the raw map of a version-n file into one of version n + 1. A change to what a checkpoint
holds (a new field, a renamed one, a default that files written before the change must not take) raises VERSION
and adds the step from the version before; `checkpoint.save` always writes VERSION, with every field.
"""

from __future__ import annotations

import json

from swarm_sim.config import QuadrotorConfig, to_dict
from swarm_sim.config.agents import GPPOConfig
from swarm_sim.config.obstacles import ObstacleConfig, SensingConfig
from swarm_sim.core.errors import UserError

VERSION = 5

# Version 1 files were written while these fields were added; a file without one was trained and flown as the
# value here says (before collision_margin, training counted collisions at delta itself).
_ADDED_IN_VERSION_1 = {
    "policy": {"activation": "tanh", "odd": False},
    "swarm": {"dynamics": "velocity", "command_history": 0},
    "task": {"collision_penalty": 5.0, "goal_bonus": 0.2, "settle_penalty": 0.0},
    "graph": {"proximity": "linear", "closing_velocity": False},
    "train": {
        "collision_margin": 0.0, "swap_fraction": 0.5, "reward": "team", "scenario": "training", "curriculum": [],
        "area_per_robot": 4.0,
    },
    "randomise": {  # all off: no training world of a file without them was randomised that way
        "mass": 0.0, "time_constant": 0.0, "latency": 0, "position_noise": 0.0, "velocity_noise": 0.0, "lag": [],
        "gain": [], "second_order": 0.0, "damping": [0.5, 1.0], "natural_frequency": [8.0, 20.0], "quadrotor": 0.0,
    },
    "gppo": {"teacher": "none", "teacher_coef": 1.0, "teacher_share": 0.4},  # the weights are unused without a teacher
}  # fmt: skip


def _version_1_to_2(blob: dict) -> dict:
    """Every field added while version 1 was current, filled in where a file lacks it. A file without `algorithm`
    is GPG's (which has no agent config); one without `swarm.quadrotor` flew velocity only and takes this version's
    airframe, which only `--dynamics quadrotor` flies."""
    blob.setdefault("algorithm", "gpg")
    blob.setdefault("agent", None)
    swarm, train = blob.get("swarm"), blob.get("train")
    _fill(blob.get("policy"), "policy")
    _fill(swarm, "swarm")
    if isinstance(swarm, dict):
        swarm.setdefault("quadrotor", json.loads(json.dumps(to_dict(QuadrotorConfig()))))  # as saved: lists
        _fill(swarm.get("task"), "task")
        _fill(swarm.get("graph"), "graph")
    _fill(train, "train")
    if isinstance(train, dict):
        _fill(train.setdefault("randomise", {}), "randomise")
    if blob["algorithm"] == "gppo":
        _fill(blob["agent"], "gppo")
    return blob


def _fill(section, name: str) -> None:
    """Add the version-1 fields `section` lacks (a section that is not a map is left for the loader to refuse)."""
    if isinstance(section, dict):
        for key, value in _ADDED_IN_VERSION_1[name].items():
            section.setdefault(key, value)


def _version_2_to_3(blob: dict) -> dict:
    """What version 3 added, off where a file lacks it: such a file trained without the safety layer in the loop
    (train.shield), drew latencies from 0 (randomise.min_latency), had no goal-precision term, observed no obstacles
    (swarm.sensing) and trained in empty worlds (train.obstacles)."""
    swarm, train = blob.get("swarm"), blob.get("train")
    if isinstance(swarm, dict):
        swarm.setdefault("sensing", json.loads(json.dumps(to_dict(SensingConfig()))))
        if isinstance(swarm.get("task"), dict):
            swarm["task"].setdefault("goal_precision", 0.0)
    if isinstance(train, dict):
        train.setdefault("shield", False)
        if isinstance(train.get("randomise"), dict):
            train["randomise"].setdefault("min_latency", 0)
        for key, value in (("obstacles", "none"), ("obstacle_density", ObstacleConfig.density), ("obstacle_curriculum", [])):
            train.setdefault(key, value)
    return blob


def _version_3_to_4(blob: dict) -> dict:
    """What version 4 added: graph PPO's barrier loss, off (weight 0) where a file lacks it, and train.init_from (such a
    run started from its seed's parameters)."""
    if isinstance(blob.get("train"), dict):
        blob["train"].setdefault("init_from", "")
    if blob.get("algorithm") == "gppo" and isinstance(blob.get("agent"), dict):
        blob["agent"].setdefault("barrier_coef", 0.0)  # margin and lookahead weigh nothing then: today's defaults
        blob["agent"].setdefault("barrier_margin", GPPOConfig.barrier_margin)
        blob["agent"].setdefault("barrier_lookahead", GPPOConfig.barrier_lookahead)
    return blob


def _version_4_to_5(blob: dict) -> dict:
    """What version 5 added: graph PPO's delay-aware barrier (agent.barrier_predict), off where a file lacks it."""
    if blob.get("algorithm") == "gppo" and isinstance(blob.get("agent"), dict):
        blob["agent"].setdefault("barrier_predict", False)
    return blob


MIGRATIONS = {1: _version_1_to_2, 2: _version_2_to_3, 3: _version_3_to_4, 4: _version_4_to_5}


def check_version(blob: dict, path) -> None:
    """A UserError for a file this swarm-sim cannot read: a version newer than VERSION, or no version."""
    version = blob.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise UserError(f"checkpoint {path} has no valid version ({version!r}): retrain, or restore the file")
    if version > VERSION:
        raise UserError(f"checkpoint {path} is version {version}, newer than this swarm-sim reads ({VERSION}): upgrade swarm-sim")


def migrate(blob: dict) -> dict:
    """The raw map of a checkpoint of any version up to VERSION (check_version passed), as version VERSION."""
    while blob["version"] < VERSION:
        blob = MIGRATIONS[blob["version"]](blob)
        blob["version"] += 1
    return blob
