"""`--dynamics` and the domain randomisation flags through the command line: scene, fly, train (+ resume), bench, eval."""

from __future__ import annotations

import json

import mujoco
import pytest

from swarm_sim.config import RandomisationConfig, to_dict
from tests.conftest import assert_user_error, run_cli


def test_scene_writes_a_loadable_quadrotor_scene(tmp_path):
    out = tmp_path / "quad.xml"
    proc = run_cli("scene", "--robots", "5", "--dynamics", "quadrotor", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "quadrotor dynamics" in proc.stdout
    m = mujoco.MjModel.from_xml_path(str(out))
    assert (m.nu, m.na, m.nq) == (20, 20, 35)


@pytest.mark.slow
def test_fly_on_the_quadrotor(tmp_path):
    proc = run_cli("fly", "--robots", "3", "--formation", "line", "--dynamics", "quadrotor", "--duration", "3", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["dynamics"] == "quadrotor" and summary["steps"] == 30
    assert summary["min_separation_m"] > 0


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (("fly", "--dynamics", "rigid"), ("--dynamics", "rigid", "velocity", "quadrotor")),
        (("scene", "--dynamics", "quad"), ("--dynamics",)),
        (("train", "--latency", "3"), ("--latency", "0 to 2")),
        (("train", "--randomise-mass", "1"), ("--randomise-mass",)),
        (("train", "--randomise-tau", "-0.1"), ("--randomise-tau",)),
        (("train", "--pos-noise", "inf"), ("--pos-noise", "finite")),
        (("train", "--vel-noise", "5"), ("--vel-noise",)),
        (("bench", "--dynamics", "x"), ("--dynamics",)),
        (("eval", "--dynamics", "x"), ("--dynamics", "velocity, quadrotor")),
    ],
)
def test_bad_dynamics_and_randomisation_values_are_one_line_errors(args, words):
    assert_user_error(run_cli(*args), *words)


@pytest.mark.slow
def test_train_with_randomisation_records_it_and_flies_its_own_physics(tmp_path):
    run = tmp_path / "run"
    tiny = ["--robots", "3", "--worlds", "4", "--horizon", "5", "--updates", "1", "--eval-every", "1", "--eval-episodes", "2"]
    proc = run_cli(
        "train", *tiny, "--hidden", "4", "--dynamics", "quadrotor", "--randomise-mass", "0.2", "--randomise-tau", "0.3",
        "--latency", "2", "--pos-noise", "0.02", "--vel-noise", "0.05", "--no-record", "--out", str(run),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    config = json.loads((run / "config.json").read_text())
    assert config["swarm"]["dynamics"] == "quadrotor"
    asked = RandomisationConfig(mass=0.2, time_constant=0.3, latency=2, position_noise=0.02, velocity_noise=0.05)
    assert config["train"]["randomise"] == json.loads(json.dumps(to_dict(asked)))  # tuples as JSON lists
    flown = run_cli("fly", "--robots", "3", "--formation", "line", "--policy", str(run), "--duration", "2", "--json")
    assert flown.returncode == 0, flown.stderr
    assert json.loads(flown.stdout)["dynamics"] == "quadrotor"  # the policy's own physics by default
    assert_user_error(run_cli("train", "--resume", str(run), "--dynamics", "velocity"), "quadrotor", "--dynamics")


def test_bench_measures_the_quadrotor():
    proc = run_cli(
        "bench", "--robots", "3", "--worlds", "2", "--steps", "5", "--engines", "mjx,mujoco-c", "--dynamics", "quadrotor",
        "--physics-hz", "500", "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert [(r["engine"], r["dynamics"]) for r in rows] == [("mjx", "quadrotor"), ("mujoco-c", "quadrotor")]
    for r in rows:  # a drone-second is 500 physics steps at 500 Hz
        assert r["physics_hz"] == 500 and r["robot_steps_per_s"] > 0
        assert abs(r["drone_seconds_per_s"] - r["robot_steps_per_s"] / 500) <= 0.1
