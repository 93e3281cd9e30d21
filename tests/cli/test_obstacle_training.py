"""Training among forests with obstacle sensing, and flying and benchmarking the policy among obstacles, through the
command line; the flags that do not go together are one-line errors that leave nothing behind."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarm_sim.experiments.density import POLICIES
from tests.conftest import assert_user_error, run_cli

TINY = ["train", "--algo", "gppo", "--robots", "4", "--worlds", "2", "--updates", "2", "--horizon", "8"]
TINY += ["--eval-every", "2", "--eval-episodes", "2", "--no-record"]  # one evaluation, the last stage's: one evaluator


@pytest.mark.slow
def test_train_among_a_forest_curriculum_then_fly_and_benchmark_it(tmp_path):
    """Two updates, one per density of the curriculum, the reactive rule teaching, evaluated after the second; the run
    senses the nearest obstacles (the default among them), fly flies it among a forest, and the density suite
    benchmarks it there."""
    run = tmp_path / "run"
    proc = run_cli(*TINY, "--obstacles", "forest", "--obstacle-curriculum", "0,0.2", "--teacher", "reactive", "--out", str(run))
    assert proc.returncode == 0, proc.stderr
    config = json.loads((run / "config.json").read_text())
    assert config["swarm"]["sensing"]["kind"] == "points"
    assert config["train"]["obstacles"] == "forest" and config["train"]["obstacle_curriculum"] == [0.0, 0.2]
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [round(r["obstacle_density"], 3) for r in rows] == [0.0, 0.2] and "eval_success" in rows[-1]
    fly = run_cli("fly", "--robots", "4", "--formation", "line", "--policy", str(run), "--obstacles", "forest", "--json")
    assert fly.returncode == 0, fly.stderr
    summary = json.loads(fly.stdout)
    assert summary["obstacles"]["circles"] > 0 and 0 <= summary["obstacle_collisions"] <= 4
    out = tmp_path / "bench"
    suite = ["eval", "--suite", "density", "--robots", "4", "--flight-seeds", "1", "--scenarios", "circle", "--no-progress"]
    proc = run_cli(*suite, "--obstacles", "forest", "--policies", str(run), "--controllers", "goto", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert {r["flyer"] for r in results["flights"]} == {"run", "goto"}
    assert all(r["obstacles"] > 0 and "obstacle_collisions" in r for r in results["flights"])
    assert "obstacle hits" in (out / "report.md").read_text()


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (["--obstacles", "walls"], ("draw a forest per episode", "--obstacles forest")),
        (["--obstacle-density", "0.2"], ("add --obstacles forest",)),
        (["--obstacles", "forest", "--obstacle-curriculum", "0,0.1", "--algo", "gpg"], ("--algo gppo",)),
        (["--obstacles", "forest", "--obstacle-curriculum", "0,0.1", "--obstacle-density", "0.1"], ("drop --obstacle-density",)),
        (["--obstacles", "forest", "--obstacle-curriculum", "0,0.1", "--curriculum", "4,8"], ("give one of them",)),
        (["--sensing-count", "3"], ("add --sensing points or rays",)),
        (["--sensing", "rays", "--odd"], ("--odd needs vector features",)),
    ],
)
def test_training_obstacle_flag_mistakes_are_one_line_errors(tmp_path, args, words):
    run = tmp_path / "run"
    assert_user_error(run_cli("train", "--algo", "gppo", *args, "--out", str(run)), *words)
    assert not run.exists()


@pytest.mark.fast
@pytest.mark.parametrize(
    "args",
    [
        ["train", "--obstacles", "forest", "--obstacle-density", "0.45"],  # training forests cover at most 0.4
        ["train", "--obstacles", "forest", "--obstacle-curriculum", "0,nan"],
        ["train", "--sensing", "rays", "--sensing-count", "0"],
        ["train", "--sensing-range", "inf"],
    ],
)
def test_bad_training_obstacle_numbers_are_refused_by_the_parser(tmp_path, args):
    proc = run_cli(*args, "--out", str(tmp_path / "run"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (["--suite", "density", "--obstacles", "walls", "--scenarios", "swap,circle"], ("walls need a gap", "swap")),
        (["--suite", "robustness", "--obstacles", "forest"], ("--suite robustness does not support obstacles",)),
        (["--suite", "density", "--obstacles", "obstacles.json"], ("forest or walls",)),
        (["--suite", "density", "--obstacle-density", "0.2"], ("add --obstacles forest",)),
        (
            ["--suite", "density", "--obstacles", "forest", "--policies", str(POLICIES / "gppo_16robots.msgpack")],
            ("does not sense obstacles",),
        ),  # fmt: skip
    ],
)
def test_suite_obstacle_mistakes_are_one_line_errors(tmp_path, args, words):
    out = tmp_path / "out"
    assert_user_error(run_cli("eval", "--quick", *args, "--out", str(out)), *words)
    assert not out.exists()


@pytest.mark.fast
def test_walls_suite_flies_formations_with_room_for_two_walls():
    """Among walls the suite flies the formations only (the preset's, or those given), no default policy, each
    formation far enough from its starts for two walls."""
    from swarm_sim.experiments import density

    suite = density.suite_of("density", True, {"obstacles": "walls"})
    assert suite.scenarios == ("circle",) and suite.policies == () and suite.obstacles == "walls"
    assert density.suite_of("density", True, {"obstacles": "walls", "scenarios": ("grid", "arrowhead")}).scenarios == (
        "grid", "arrowhead",
    )  # fmt: skip
    scenario_of, suite_obstacles = density.scenario_of, density.suite_obstacles
    scns = [scenario_of("arrowhead", 16, seed, walls=True) for seed in range(2)]
    for scn, walls in zip(scns, suite_obstacles(suite, scns), strict=True):
        axis = scn.goals.mean(0) - scn.starts.mean(0)
        along = walls.boxes[:, :2] @ (axis / np.linalg.norm(axis))
        assert len(set(np.round(along, 2))) == 2  # two rows of wall pieces across the flight
