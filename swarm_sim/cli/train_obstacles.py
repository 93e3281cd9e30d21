"""`swarm-sim train`'s obstacle flags: training among forests drawn per episode, and what the policy senses of them
(config/obstacles.py SensingConfig, stored in the checkpoint's swarm)."""

from __future__ import annotations

import argparse

from swarm_sim.cli import argtypes
from swarm_sim.cli.flag_table import Flag
from swarm_sim.config.obstacles import (
    MAX_SENSING_COUNT,
    MAX_SENSING_RANGE,
    MAX_TRAINING_DENSITY,
    SENSING_KINDS,
    TRAINING_LAYOUTS,
    TRAINING_SENSING,
    SensingConfig,
)
from swarm_sim.core.errors import UserError


def densities(text: str) -> tuple[float, ...]:
    """Comma-separated forest densities from 0 to MAX_TRAINING_DENSITY, in the order trained."""
    items = text.split(",")
    if any(not v.strip() for v in items):
        raise argparse.ArgumentTypeError(f"expected comma-separated densities, got {text!r} with an empty item")
    return tuple(argtypes.float_in(0.0, MAX_TRAINING_DENSITY)(v.strip()) for v in items)


_SENSING = SensingConfig()
FLAGS = (
    Flag(
        "--obstacles", "train.obstacles",
        "training worlds fly empty, or among a forest drawn per episode (task/obstacle_draws.py; default {default})",
        metavar="|".join(TRAINING_LAYOUTS),  # not choices: walls and files get a line saying why not
    ),
    Flag(
        "--obstacle-density", "train.obstacle_density",
        f"--obstacles forest: the share of the area the trees cover, 0 to {MAX_TRAINING_DENSITY:g} (default {{default}})",
        argtypes.float_in(0.0, MAX_TRAINING_DENSITY), metavar="F",
    ),
    Flag(
        "--obstacle-curriculum", "train.obstacle_curriculum",
        "--obstacles forest: densities to train on in turn, an equal share of the updates each (gppo; evaluations fly "
        "the last)", densities, metavar="F1,F2,...",
    ),
    Flag(
        "--sensing", "swarm.sensing.kind",
        f"what a robot observes of obstacles: the nearest obstacles' surface points, or range rays (default "
        f"{TRAINING_SENSING.kind} with --obstacles forest, else {_SENSING.kind})", choices=SENSING_KINDS,
    ),
    Flag(
        "--sensing-count", "swarm.sensing.count", "surface points or rays per robot (default {default})",
        argtypes.int_in(1, MAX_SENSING_COUNT), metavar="M",
    ),
    Flag(
        "--sensing-range", "swarm.sensing.range",
        "m within which obstacles are sensed; the features saturate there (default {default:g})",
        argtypes.float_in(0.05, MAX_SENSING_RANGE), metavar="M",
    ),
)  # fmt: skip
"""train's obstacle flags (cli/flag_table.py entries, by their paths in train's settings tree)."""


def check(algo: str, flags: dict) -> None:
    """A UserError for obstacle flags that do not go together (a new run's given flags, by path); a run among
    obstacles that names no sensing gets TRAINING_SENSING's kind (added to `flags`)."""
    layout = flags.get("train.obstacles", "none")
    if layout not in TRAINING_LAYOUTS:
        raise UserError(
            f"--obstacles {layout}: training worlds draw a forest per episode; give --obstacles forest (walls and files "
            "fly with swarm-sim fly and eval)"
        )
    forest = {"train.obstacle_density", "train.obstacle_curriculum"} & flags.keys()
    if layout == "none" and forest:
        raise UserError("--obstacle-density and --obstacle-curriculum set the training forest: add --obstacles forest")
    if "train.obstacle_curriculum" in flags:
        if "train.obstacle_density" in flags:
            raise UserError("--obstacle-curriculum lists the densities trained on: drop --obstacle-density")
        if algo != "gppo":
            raise UserError(f"--obstacle-curriculum trains in stages, as graph PPO does: use --algo gppo, or drop it for {algo}")
        if "train.curriculum" in flags:
            raise UserError("--curriculum and --obstacle-curriculum both split the updates into stages: give one of them")
    kind = flags.get("swarm.sensing.kind", "none" if layout == "none" else TRAINING_SENSING.kind)
    if kind == "none" and {"swarm.sensing.count", "swarm.sensing.range"} & flags.keys():
        raise UserError("--sensing-count and --sensing-range shape the obstacle sensing: add --sensing points or rays")
    if kind == "rays" and flags.get("policy.odd"):
        raise UserError("--odd needs vector features, and ray ranges are not: use --sensing points, or drop --odd")
    if kind != "none":
        flags.setdefault("swarm.sensing.kind", kind)
