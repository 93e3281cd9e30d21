"""The airframe flags through the command line: `fly --latency ... --shield` flies and reports them; bad values and
flags that do not go together are one-line errors that leave nothing; `train` records the new randomisation."""

from __future__ import annotations

import json

import pytest

from swarm_sim.learn import checkpoint
from tests.conftest import assert_user_error, run_cli

TINY = ["fly", "--robots", "3", "--formation", "line", "--duration", "3", "--json"]


def test_fly_reports_the_airframe_and_the_shield():
    proc = run_cli(*TINY, "--controller", "goto", "--latency", "1", "--gain", "0.9", "--damping", "0.7", "--shield")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["airframe"]["latency"] == 1 and out["airframe"]["gain"] == 0.9 and out["airframe"]["damping"] == 0.7
    assert out["shield"]["margin"] > 0 and out["collisions"] == 0
    plain = json.loads(run_cli(*TINY, "--controller", "goto").stdout)
    assert "airframe" not in plain and "shield" not in plain
    assert out["mean_dist_m"] > plain["mean_dist_m"]  # late and short of its command, goto is further from its goals


def test_a_shield_trained_policy_flies_with_its_shield_unless_told_to_fly_bare():
    from swarm_sim.learn.controllers import POLICY_DIR

    trained = POLICY_DIR / "gppo_airframe3_16robots.msgpack"  # trained with `train --shield`
    assert checkpoint.load(trained)["train"].shield
    own = json.loads(run_cli(*TINY, "--policy", str(trained)).stdout)
    bare = json.loads(run_cli(*TINY, "--policy", str(trained), "--no-shield").stdout)
    assert own["shield"]["margin"] > 0 and "shield" not in bare


@pytest.mark.slow
def test_fly_at_a_faster_physics_rate_reports_it():
    flags = [*TINY, "--controller", "goto", "--dynamics", "quadrotor", "--robots", "2"]
    proc = run_cli(*flags, "--physics-hz", "500")
    assert proc.returncode == 0, proc.stderr
    fast, nominal = json.loads(proc.stdout), json.loads(run_cli(*flags).stdout)
    assert fast["physics_hz"] == 500 and "physics_hz" not in nominal
    assert fast["steps"] == nominal["steps"]  # the same control steps, ten times the physics steps in each
    assert abs(fast["mean_dist_m"] - nominal["mean_dist_m"]) < 0.05 and fast["mean_dist_m"] != nominal["mean_dist_m"]


@pytest.mark.fast
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--latency", "-1"], ("--latency", "0 to 5")),
        (["--latency", "9"], ("--latency",)),
        (["--gain", "inf"], ("--gain", "finite")),
        (["--gain", "0"], ("--gain", "0.1 to 2")),
        (["--lag", "nan"], ("--lag",)),
        (["--damping", "1e9"], ("--damping",)),
        (["--natural-frequency", "10"], ("--natural-frequency", "--damping")),
        (["--lag", "0.2", "--dynamics", "quadrotor"], ("--lag", "quadrotor")),
        (["--pos-noise", "-0.1"], ("--pos-noise",)),
        (["--robots", "5000", "--latency", "1", "--start", "line"], ("perturbed airframe", "--robots")),
        (["--physics-hz", "55"], ("--physics-hz", "multiple of the 10 Hz control rate")),
        (["--physics-hz", "0"], ("--physics-hz", "10 to 2000")),
        (["--physics-hz", "1e9"], ("--physics-hz",)),
        (["--no-shield"], ("--no-shield flies a shield-trained learned policy bare", "--controller goto")),
        (["--no-shield", "--shield"], ("--no-shield", "--shield contradicts it")),
    ],
)
def test_bad_airframe_flags_are_one_line_errors(tmp_path, flags, words):
    proc = run_cli("fly", "--controller", "goto", *flags, "--record", str(tmp_path / "r.rrd"), cwd=tmp_path)
    assert_user_error(proc, *words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fast
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--randomise-lag", "0.3,0.1"], ("--randomise-lag", "LO <= HI")),
        (["--randomise-lag", "0.1"], ("--randomise-lag", "LO,HI")),
        (["--randomise-gain", "0.5,inf"], ("--randomise-gain", "finite")),
        (["--second-order-share", "1.5"], ("--second-order-share",)),
        (["--quadrotor-share", "0.5"], ("--quadrotor-share", "graph PPO")),
        (["--command-history", "99"], ("--command-history", "0 to 8")),
        (["--settle-penalty", "1"], ("--settle-penalty", "per_robot")),
        (["--goal-precision", "1"], ("--goal-precision", "per_robot")),
        (["--latency", "1", "--min-latency", "2"], ("--min-latency", "--latency")),
        (["--randomise-lag", "0.1,0.2", "--randomise-tau", "0.2"], ("--randomise-lag", "--randomise-tau", "one of them")),
    ],
)
def test_bad_training_airframe_flags_are_one_line_errors(tmp_path, flags, words):
    run = tmp_path / "run"
    proc = run_cli("train", "--robots", "3", "--worlds", "4", "--updates", "1", *flags, "--out", str(run), "--no-record")
    assert_user_error(proc, *words)
    assert not run.exists()


@pytest.mark.slow
def test_training_on_mixed_airframes_records_them_and_resumes(tmp_path):
    run = tmp_path / "run"
    flags = ["--algo", "gppo", "--reward", "per_robot", "--robots", "3", "--worlds", "4", "--horizon", "5"]
    flags += ["--eval-every", "1", "--eval-episodes", "2", "--hidden", "4", "--no-record", "--teacher", "reactive"]
    mixed = ["--latency", "2", "--randomise-lag", "0.1,0.3", "--randomise-gain", "0.8,1.1", "--second-order-share", "0.5"]
    mixed += ["--quadrotor-share", "0.5", "--command-history", "3", "--settle-penalty", "0.5"]
    # stopped after the first of two updates and resumed: one schedule, so the resume reuses what the run traced
    proc = run_cli("train", *flags, *mixed, "--updates", "2", "--stop-after", "1", "--out", str(run))
    assert proc.returncode == 0, proc.stderr
    config = json.loads((run / "config.json").read_text())
    randomise = config["train"]["randomise"]
    assert randomise["lag"] == [0.1, 0.3] and randomise["gain"] == [0.8, 1.1] and randomise["quadrotor"] == 0.5
    assert config["swarm"]["command_history"] == 3 and config["swarm"]["task"]["settle_penalty"] == 0.5
    assert_user_error(run_cli("train", "--resume", str(run), "--command-history", "1"), "--command-history 1", "does not match")
    assert run_cli("train", "--resume", str(run), "--no-record").returncode == 0
    assert checkpoint.load(run / "checkpoint.msgpack")["update"] == 2
    flown = json.loads(run_cli("fly", "--robots", "4", "--formation", "line", "--policy", str(run), "--latency", "1",
                               "--duration", "2", "--json").stdout)  # fmt: skip
    assert flown["dynamics"] == "velocity" and flown["airframe"]["latency"] == 1
