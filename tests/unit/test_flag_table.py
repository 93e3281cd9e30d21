"""The declarative flag tables (cli/flag_table.py): every entry points at a real settings field, the parser built
from a table shows the config's defaults, given flags land on the config objects, and `train --resume` compares
the same paths against a run's settings."""

from __future__ import annotations

import dataclasses
import re

import pytest

from swarm_sim.cli import build_parser
from swarm_sim.cli.eval_flags import DENSITY_FLAGS, MATRIX_FLAGS
from swarm_sim.cli.flag_table import MISSING, given, value_at, with_values
from swarm_sim.cli.flags import AIRFRAME_FLAGS
from swarm_sim.cli.train import resume_conflicts
from swarm_sim.cli.train_flags import TRAIN_FLAGS, defaults
from swarm_sim.config import AirframeConfig, SwarmConfig, TrainConfig
from swarm_sim.experiments.density import DensitySuite
from swarm_sim.experiments.matrix import Matrix
from tests.conftest import run_cli

pytestmark = pytest.mark.fast


def test_every_table_entry_names_a_field_its_tree_holds():
    tree = defaults()
    assert [f.name for f in TRAIN_FLAGS if value_at(tree, f.path) is MISSING] == []
    assert [f.name for f in AIRFRAME_FLAGS if value_at({"airframe": AirframeConfig()}, f.path) is MISSING] == []
    matrix_fields = {f.name for f in dataclasses.fields(Matrix)} - {"mode"}
    assert {f.path.split(".", 1)[1] for f in MATRIX_FLAGS} == matrix_fields  # results.json's command sets every one
    assert {f.path.split(".", 1)[1] for f in DENSITY_FLAGS} <= {f.name for f in dataclasses.fields(DensitySuite)}
    for table in (TRAIN_FLAGS, MATRIX_FLAGS, DENSITY_FLAGS, AIRFRAME_FLAGS):
        assert len({f.path for f in table}) == len(table) and len({f.name for f in table}) == len(table)


def test_help_shows_the_config_defaults():
    text = re.sub(r"\s+", " ", run_cli("train", "--help").stdout)
    tc = TrainConfig()
    assert f"robots per world (default {tc.robots})" in text and f"Adam learning rate (default {tc.lr};" in text
    assert f"graph rule (default {SwarmConfig().graph.kind})" in text
    assert "hidden layer widths, comma-separated (default 32,32)" in text


def test_given_flags_land_on_nested_config_fields():
    args = build_parser().parse_args(["train", "--robots", "5", "--graph", "radius", "--randomise-mass", "0.2", "--odd"])
    flags = given(args, TRAIN_FLAGS)
    assert flags == {"train.robots": 5, "policy.odd": True, "swarm.graph.kind": "radius", "train.randomise.mass": 0.2}
    tree = with_values(defaults(), flags)
    assert tree["train"].robots == 5 and tree["train"].randomise.mass == 0.2 and tree["policy"].odd
    assert tree["swarm"].graph.kind == "radius" and tree["swarm"].graph.k == SwarmConfig().graph.k
    assert defaults()["train"].robots == TrainConfig().robots  # the defaults themselves are untouched
    with pytest.raises(ValueError, match="proximity"):  # each rebuilt dataclass runs its own checks
        with_values(defaults(), {"swarm.graph.proximity": "cubic"})


def test_resume_compares_the_same_paths_with_the_run():
    held = {**defaults(), "algorithm": "gpg", "agent": None, "train": TrainConfig(robots=3, updates=50)}
    flags = {"train.robots": 3, "train.updates": 90, "train.lr": 0.1, "agent.teacher": "orca"}
    assert resume_conflicts(flags, held) == [
        f"--lr 0.1 does not match the run's {TrainConfig().lr}",
        "--teacher is not a setting of the run's algorithm gpg",
    ]  # --updates may change on resume; --robots 3 matches
