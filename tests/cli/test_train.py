"""`swarm-sim train` for every algorithm through the CLI: run folders, resume, flying the result, one-line errors,
Ctrl-C; and `fly --policy` refusing what is not a checkpoint."""

from __future__ import annotations

import json
import shutil

import jax
import msgpack
import numpy as np
import pytest

from swarm_sim.core import registry
from swarm_sim.core.errors import UserError
from swarm_sim.learn import checkpoint
from tests.conftest import assert_user_error, run_cli

TINY = ["--robots", "3", "--worlds", "4", "--horizon", "20", "--eval-every", "1", "--eval-episodes", "2"]
RUN_FILES = ("checkpoint.msgpack", "best.msgpack", "config.json", "metrics.jsonl", "curve.png", "summary.json")


@pytest.fixture
def cli():
    """run_cli in this process: a resume or a flight of the same program reuses what the run compiled."""
    return run_cli


def metrics_rows(run) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def fly_json(cli, *args: str) -> dict:
    proc = cli("fly", *args, "--json", "--duration", "3")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def assert_training_recordings(run, rows: list[dict]) -> None:
    """One evaluation flight per evaluation and the training scalars, read back with Rerun's reader."""
    import numpy as np
    from rerun.chunk import RrdReader

    from swarm_sim.apps import record

    names = [f"eval-update{r['update']:05d}.rrd" for r in rows]
    assert sorted(p.name for p in (run / "recordings").iterdir()) == names
    for path in (run / "recordings").iterdir():
        assert path.read_bytes()[:4] == record.RRD_MAGIC
        assert {"/world/drones", "/metrics/reward"} <= set(RrdReader(path).store().schema().entity_paths())
    chunks = [c for c in RrdReader(run / "training.rrd").store().stream() if c.entity_path == "/train/reward" and not c.is_static]
    updates = np.concatenate([c.to_record_batch().column("update").to_numpy() for c in chunks])
    values = np.concatenate([np.asarray(c.to_record_batch().column("Scalars:scalars").flatten()) for c in chunks])
    order = np.argsort(updates)
    np.testing.assert_array_equal(updates[order], [r["update"] for r in rows])
    np.testing.assert_allclose(values[order], [r["reward"] for r in rows], rtol=1e-6)
    static = static_values(run / "training.rrd")
    assert static["RecordingInfo:name"] == [f"training {run.name}: gpg, 3 robots"]  # named by its run, not by the clock
    (notes,) = static["TextDocument:text"]
    assert ", ".join(names) in notes and f"swarm-sim view {run}/training.rrd" in notes
    assert "eval_collisions counts the collision pairs of all of them" in notes and "2 episodes" in notes
    (flight_summary,) = static_values(run / "recordings" / "eval-update00001.rrd")["TextDocument:text"]
    assert "episode 1 of 2" in flight_summary


def static_values(path) -> dict:
    """Every static component of a recording: column name -> its value (one entity holds each of those read here)."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(path).store().stream():
        if chunk.is_static:
            batch = chunk.to_record_batch()
            out |= {name: batch.column(name).to_pylist()[-1] for name in batch.schema.names if ":" in name}
    return out


@pytest.mark.slow
def test_gpg_train_resume_and_fly(cli, tmp_path):
    """A run stopped after two of its three updates and resumed (one schedule: the resume reuses what the first
    command traced), recording every evaluation; extending a run's --updates on resume: the PPO test below."""
    run = tmp_path / "run"
    tiny = [*TINY, "--hidden", "8", "--updates", "3"]
    proc = cli("train", *tiny, "--stop-after", "2", "--out", str(run))  # with recordings
    assert proc.returncode == 0, proc.stderr
    assert len(metrics_rows(run)) == 2
    config = (run / "config.json").read_bytes()
    assert json.loads(config)["algorithm"] == "gpg"
    assert_user_error(cli("train", *tiny, "--out", str(run)), "already exists", "--resume")
    assert (run / "config.json").read_bytes() == config
    proc = cli("train", "--resume", str(run))
    assert proc.returncode == 0, proc.stderr
    for name in RUN_FILES:
        assert (run / name).is_file(), name
    rows = metrics_rows(run)
    assert [r["update"] for r in rows] == [1, 2, 3]
    assert_training_recordings(run, rows)
    assert checkpoint.load(run / "checkpoint.msgpack")["update"] == 3
    assert_user_error(cli("train", "--resume", str(run), "--hops", "3"), "does not match")
    out = fly_json(cli, "--robots", "5", "--formation", "line", "--policy", str(run))
    assert out["policy"].endswith("best.msgpack") and out["robots"] == 5


def assert_run_files(run, algo: str, updates: int) -> dict:
    """A finished run without recordings (--no-record): its files, the algorithm named in each, a row with an
    evaluation per update and both checkpoints in swarm-sim's format; the last checkpoint, loaded."""
    for name in RUN_FILES:
        assert (run / name).is_file(), name
    assert not (run / "recordings").exists() and not (run / "training.rrd").exists()  # --no-record
    assert json.loads((run / "config.json").read_text())["algorithm"] == algo
    assert json.loads((run / "summary.json").read_text())["algorithm"] == algo
    rows = metrics_rows(run)
    assert [r["update"] for r in rows] == list(range(1, updates + 1)) and all("eval_success" in r for r in rows)
    for name in ("checkpoint.msgpack", "best.msgpack"):
        raw = msgpack.unpackb((run / name).read_bytes(), strict_map_key=False)
        assert raw["format"] == "swarm-sim-checkpoint" and raw["algorithm"] == algo and raw["agent"] is not None
    blob = checkpoint.load(run / "checkpoint.msgpack")
    assert blob["update"] == updates and blob["algorithm"] == algo and blob["train"].robots == 3
    return blob


@pytest.mark.slow
def test_ppo_train_resume_and_fly(cli, tmp_path):
    """PPO trains, a resume extends its --updates, and its centralised actor flies only its training swarm size.
    (VPG's run, resume and flight: test_stop_after_then_resume_is_the_run_trained_straight.)"""
    run = tmp_path / "ppo"
    proc = cli("train", "--algo", "ppo", *TINY, "--updates", "2", "--out", str(run), "--no-record")
    assert proc.returncode == 0, proc.stderr
    blob = assert_run_files(run, "ppo", 2)
    assert "fly it: swarm-sim fly --robots 3 " in proc.stdout
    proc = cli("train", "--resume", str(run), "--updates", "3", "--no-record")
    assert proc.returncode == 0, proc.stderr
    assert [r["update"] for r in metrics_rows(run)] == [1, 2, 3]
    resumed = checkpoint.load(run / "checkpoint.msgpack")
    assert resumed["update"] == 3 and resumed["algorithm"] == "ppo" and resumed["agent"] == blob["agent"]
    out = fly_json(cli, "--robots", "3", "--policy", str(run))
    assert out["robots"] == 3 and out["policy"].endswith("best.msgpack")
    proc = cli("fly", "--robots", "5", "--policy", str(run), "--json")
    assert_user_error(proc, "flies only 3 robots, not 5", "--robots 3")
    assert proc.stdout == ""


@pytest.mark.slow
def test_stop_after_then_resume_is_the_run_trained_straight(cli, tmp_path):
    """VPG: a run stopped and resumed twice equals the run trained straight, row for row; the straight run's files,
    its per-robot MLP flying 5 robots, a fine-tune from it, and a resume that changes the algorithm refused."""
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    args = ["--algo", "vpg", *TINY, "--updates", "3", "--no-record"]
    proc = cli("train", *args, "--out", str(straight))
    assert proc.returncode == 0, proc.stderr
    assert_run_files(straight, "vpg", 3)
    assert "fly it: swarm-sim fly --robots 11 " in proc.stdout
    proc = cli("train", *args, "--out", str(stopped), "--stop-after", "1")
    assert proc.returncode == 0, proc.stderr
    assert f"stopped after update 1 of 3; checkpoint in {stopped}; continue with: swarm-sim train --resume" in proc.stdout
    assert checkpoint.load(stopped / "checkpoint.msgpack")["update"] == 1 and not (stopped / "summary.json").exists()
    assert_user_error(cli("train", "--resume", str(stopped), "--stop-after", "1"), "--stop-after 1 must lie after the 1")
    lost = tmp_path / "lost-best"  # a checkpoint whose best.msgpack is gone: the resumed run keeps a best of its own
    shutil.copytree(stopped, lost)
    (lost / "best.msgpack").unlink()
    assert cli("train", "--resume", str(lost)).returncode == 0
    assert (lost / "best.msgpack").is_file() and json.loads((lost / "summary.json").read_text())["best"]["update"] > 1
    assert cli("train", "--resume", str(stopped), "--stop-after", "2").returncode == 0
    assert cli("train", "--resume", str(stopped)).returncode == 0
    drop_time = lambda rows: [{k: v for k, v in r.items() if k != "time_s"} for r in rows]  # noqa: E731
    assert drop_time(metrics_rows(stopped)) == drop_time(metrics_rows(straight))  # the same schedule, the same numbers
    assert json.loads((stopped / "summary.json").read_text())["held_out_reward"] == pytest.approx(
        json.loads((straight / "summary.json").read_text())["held_out_reward"]
    )
    # a fine-tune starts from the run's parameters: at a learning rate of ~0 it ends where that run ended
    tuned = tmp_path / "tuned"
    proc = cli("train", *args, "--updates", "1", "--lr", "1e-12", "--init-from", str(straight), "--out", str(tuned))
    assert proc.returncode == 0, proc.stderr
    start, end = (checkpoint.load(run / "checkpoint.msgpack") for run in (straight, tuned))
    assert end["train"].init_from == str(straight) and end["update"] == 1
    # (three updates moved that run's parameters far from the seed's, where a fine-tune that ignored the file would be)
    for a, b in zip(jax.tree_util.tree_leaves(start["params"]), jax.tree_util.tree_leaves(end["params"]), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)

    out = fly_json(cli, "--robots", "5", "--formation", "line", "--policy", str(straight))  # the per-robot MLP: any number
    assert out["robots"] == 5 and out["policy"].endswith("best.msgpack")
    before = (straight / "checkpoint.msgpack").read_bytes()
    proc = cli("train", "--resume", str(straight), "--algo", "gpg", "--updates", "4", "--no-record")
    assert_user_error(proc, "--algo gpg does not match the run's vpg", "drop those flags")
    assert (straight / "checkpoint.msgpack").read_bytes() == before and len(metrics_rows(straight)) == 3


def test_init_from_refuses_a_missing_file_or_another_algorithms_checkpoint(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", "--algo", "vpg", *TINY, "--init-from", str(tmp_path / "nope.msgpack"), "--out", str(run))
    assert_user_error(proc, "nope.msgpack not found")
    proc = run_cli("train", "--algo", "vpg", *TINY, "--init-from", "policies/gcn_3robots.msgpack", "--out", str(run))
    assert_user_error(proc, "was trained with --algo gpg, not vpg")
    assert not run.exists()


@pytest.mark.fast
def test_stop_after_must_fall_inside_the_schedule(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", *TINY, "--updates", "3", "--stop-after", "3", "--out", str(run))
    assert_user_error(proc, "--stop-after 3 must lie after the 0 updates done and before --updates 3", "1..2")
    assert not run.exists()


@pytest.mark.fast
def test_unknown_algorithm_is_a_one_line_error(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", "--algo", "nope", *TINY, "--updates", "1", "--out", str(run), "--no-record")
    assert_user_error(proc, f"unknown algorithm 'nope': choose one of {', '.join(registry.ALGORITHMS)}")
    assert not run.exists()


@pytest.mark.fast
def test_teacher_flags_belong_to_graph_ppo(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", "--algo", "gpg", "--teacher", "reactive", *TINY, "--out", str(run), "--no-record")
    assert_user_error(proc, "--teacher*, --barrier* are graph PPO's", "--algo gppo")
    assert not run.exists()
    assert_user_error(run_cli("train", "--algo", "gppo", "--teacher-share", "0", *TINY), "--teacher-share", "positive")


@pytest.mark.fast
def test_odd_actor_belongs_to_the_gcn_algorithms(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", "--algo", "vpg", "--odd", *TINY, "--out", str(run), "--no-record")
    assert_user_error(proc, "--odd shapes the GCN actor of gpg and gppo", "drop it for --algo vpg")
    assert not run.exists()


@pytest.mark.fast
def test_margin_odd_area_and_penalty_reach_the_run_settings(tmp_path):
    from swarm_sim.cli.main import build_parser
    from swarm_sim.cli.train import train_settings

    argv = ["train", "--algo", "gppo", "--collision-margin", "0.4", "--odd", "--scenario", "density"]
    argv += ["--area-per-robot", "2.5", "--reward", "per_robot", "--collision-penalty", "20", "--out", str(tmp_path / "run")]
    argv += ["--shield", "--latency", "2", "--min-latency", "1", "--goal-precision", "0.5"]
    _, tc, pc, swarm, *_ = train_settings(build_parser().parse_args(argv))
    assert tc.collision_margin == 0.4 and pc.odd and tc.area_per_robot == 2.5 and swarm.task.collision_penalty == 20
    assert tc.shield and tc.randomise.min_latency == 1 and swarm.task.goal_precision == 0.5
    _, tc, pc, swarm, *_ = train_settings(build_parser().parse_args(["train", "--out", str(tmp_path / "other")]))
    assert tc.collision_margin == 0.2 and not pc.odd and tc.area_per_robot == 4.0 and swarm.task.collision_penalty == 5
    assert not tc.shield and tc.randomise.min_latency == 0 and swarm.task.goal_precision == 0
    for algo, own in (("gppo", True), ("ppo", True), ("vpg", False)):  # --lr is the algorithm's own rate where it has one
        argv = ["train", "--algo", algo, "--lr", "0.02", "--out", str(tmp_path / algo)]
        _, tc, _, _, agent, _ = train_settings(build_parser().parse_args(argv))
        assert tc.lr == 0.02 and (getattr(agent, "lr", None) == 0.02) == own
    with pytest.raises(UserError, match="--collision-penalty, --settle-penalty and --goal-precision weigh the per-robot reward"):
        train_settings(build_parser().parse_args(["train", "--collision-penalty", "9", "--out", str(tmp_path / "x")]))


@pytest.mark.fast
def test_area_per_robot_belongs_to_the_density_scenario(tmp_path):
    run = tmp_path / "run"
    proc = run_cli("train", "--area-per-robot", "2", *TINY, "--out", str(run), "--no-record")
    assert_user_error(proc, "--area-per-robot sets the density scenario's layouts", "--scenario density")
    assert not run.exists()
    assert_user_error(run_cli("train", "--area-per-robot", "0.5", *TINY), "--area-per-robot", "from 1 to 100")


@pytest.mark.fast
def test_resume_of_a_folder_without_a_checkpoint(tmp_path):
    assert_user_error(run_cli("train", "--resume", str(tmp_path)), "cannot resume", "no checkpoint.msgpack")


@pytest.mark.fast
def test_fly_refuses_bad_checkpoints(tmp_path):
    bad = tmp_path / "bad.msgpack"
    bad.write_bytes(b"\x92\x01\x02")  # a valid msgpack array, not a checkpoint map
    assert_user_error(run_cli("fly", "--robots", "3", "--policy", str(bad)), "not a swarm-sim checkpoint")
    assert_user_error(run_cli("fly", "--robots", "3", "--policy", str(tmp_path / "none.msgpack")), "not found")


def test_worlds_must_divide_over_devices(tmp_path):
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=4", "JAX_PLATFORMS": "cpu"}
    proc = run_cli("train", "--worlds", "6", "--updates", "1", "--out", str(tmp_path / "run"), env=env, timeout=300)
    assert_user_error(proc, "--worlds 6 is not a multiple of the 4 devices")
