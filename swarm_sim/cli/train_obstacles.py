"""`swarm-sim train`'s obstacle flags: training among forests drawn per episode, and what the policy senses of them
(config/obstacles.py SensingConfig, stored in the checkpoint's swarm)."""

from __future__ import annotations

import argparse

from swarm_sim import argtypes
from swarm_sim.config.obstacles import (
    MAX_SENSING_COUNT,
    MAX_SENSING_RANGE,
    MAX_TRAINING_DENSITY,
    SENSING_KINDS,
    TRAINING_LAYOUTS,
    TRAINING_SENSING,
    SensingConfig,
)
from swarm_sim.errors import UserError

RUN_SETTINGS = {
    "obstacles": ("train", "obstacles"),
    "obstacle_density": ("train", "obstacle_density"),
    "obstacle_curriculum": ("train", "obstacle_curriculum"),
    "sensing": ("sensing", "kind"),
    "sensing_count": ("sensing", "count"),
    "sensing_range": ("sensing", "range"),
}
"""flag -> (section, field), as cli/train.py's RUN_SETTINGS: what --resume compares."""


def densities(text: str) -> tuple[float, ...]:
    """Comma-separated forest densities from 0 to MAX_TRAINING_DENSITY, in the order trained."""
    items = text.split(",")
    if any(not v.strip() for v in items):
        raise argparse.ArgumentTypeError(f"expected comma-separated densities, got {text!r} with an empty item")
    return tuple(argtypes.float_in(0.0, MAX_TRAINING_DENSITY)(v.strip()) for v in items)


def add_flags(t) -> None:
    """--obstacles, --obstacle-density, --obstacle-curriculum, --sensing, --sensing-count, --sensing-range (all None
    by default, so --resume tells a given one from a default)."""
    s = SensingConfig()
    t.add_argument(
        "--obstacles",
        metavar="|".join(TRAINING_LAYOUTS),
        help="training worlds fly empty, or among a forest drawn per episode (task/obstacle_draws.py; default none)",
    )
    t.add_argument(
        "--obstacle-density",
        type=argtypes.float_in(0.0, MAX_TRAINING_DENSITY),
        metavar="F",
        help=f"--obstacles forest: the share of the area the trees cover, 0 to {MAX_TRAINING_DENSITY:g} (default 0.1)",
    )
    t.add_argument(
        "--obstacle-curriculum",
        type=densities,
        metavar="F1,F2,...",
        help="--obstacles forest: densities to train on in turn, an equal share of the updates each (gppo; evaluations "
        "fly the last)",
    )
    t.add_argument(
        "--sensing",
        choices=SENSING_KINDS,
        help=f"what a robot observes of obstacles: the nearest obstacles' surface points, or range rays (default "
        f"{TRAINING_SENSING.kind} with --obstacles forest, else {s.kind})",
    )
    t.add_argument(
        "--sensing-count",
        type=argtypes.int_in(1, MAX_SENSING_COUNT),
        metavar="M",
        help=f"surface points or rays per robot (default {s.count})",
    )
    t.add_argument(
        "--sensing-range",
        type=argtypes.float_in(0.05, MAX_SENSING_RANGE),
        metavar="M",
        help=f"m within which obstacles are sensed; the features saturate there (default {s.range:g})",
    )


def check(algo: str, fields: dict, curriculum: tuple, odd: bool) -> None:
    """A UserError for obstacle flags that do not go together (a new run's `fields`, by section); fills in the
    sensing of a run among obstacles that names none."""
    train, sensing = fields["train"], fields["sensing"]
    layout = train.get("obstacles", "none")
    if layout not in TRAINING_LAYOUTS:
        raise UserError(
            f"--obstacles {layout}: training worlds draw a forest per episode; give --obstacles forest (walls and files "
            "fly with swarm-sim fly and eval)"
        )
    if layout == "none" and train.keys() & {"obstacle_density", "obstacle_curriculum"}:
        raise UserError("--obstacle-density and --obstacle-curriculum set the training forest: add --obstacles forest")
    if "obstacle_curriculum" in train:
        if "obstacle_density" in train:
            raise UserError("--obstacle-curriculum lists the densities trained on: drop --obstacle-density")
        if algo != "gppo":
            raise UserError(f"--obstacle-curriculum trains in stages, as graph PPO does: use --algo gppo, or drop it for {algo}")
        if curriculum:
            raise UserError("--curriculum and --obstacle-curriculum both split the updates into stages: give one of them")
    if sensing.get("kind", "none" if layout == "none" else TRAINING_SENSING.kind) == "none":
        if sensing.keys() & {"count", "range"}:
            raise UserError("--sensing-count and --sensing-range shape the obstacle sensing: add --sensing points or rays")
    elif layout != "none":
        sensing.setdefault("kind", TRAINING_SENSING.kind)
    if odd and sensing.get("kind") == "rays":
        raise UserError("--odd needs vector features, and ray ranges are not: use --sensing points, or drop --odd")
