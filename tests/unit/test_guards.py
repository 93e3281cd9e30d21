"""The pure guards behind the one-line errors: flag parsers, size bounds, config types, path checks, the closest pair
of points, the metrics log cut back on resume."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from swarm_sim.cli import argtypes
from swarm_sim.config import PolicyConfig, SwarmConfig, from_dict, to_dict
from swarm_sim.core import limits
from swarm_sim.core.errors import UserError


def test_layer_widths_keep_repeats_where_seed_lists_drop_them():
    from swarm_sim.cli.train_flags import layer_widths

    assert layer_widths("32,32") == (32, 32)  # two layers, not one
    assert argtypes.int_list(0)("3,1,3") == (3, 1)
    with pytest.raises(argparse.ArgumentTypeError, match="layers"):
        layer_widths(",".join(["4"] * (limits.MAX_LAYERS + 1)))


@pytest.mark.parametrize("text", ["0", "1000001", "1e3", "abc", str(2**64)])
def test_bounded_integers_refuse_outside_their_range(text):
    with pytest.raises(argparse.ArgumentTypeError):
        argtypes.int_at_least(1, limits.MAX_ROBOTS)(text)


def test_size_products_are_bounded_at_the_limit_not_before():
    assert limits.training_size_problem(4, limits.MAX_BATCH_ROBOTS // 4, 1, 1) is None
    assert "drones" in limits.training_size_problem(4, limits.MAX_BATCH_ROBOTS // 4 + 1, 1, 1)
    assert "robot-steps" in limits.training_size_problem(1, 1 << 20, (1 << 10) + 1, 1)
    assert limits.bench_size_problem(1001, 16, 100) is None


def test_configs_from_files_are_type_checked():
    data = to_dict(SwarmConfig())
    assert from_dict(SwarmConfig, data) == SwarmConfig()
    for bad in ({"hidden": "abc"}, {"hops": 2.5}, {"hops": True}, {"init_log_std": float("nan")}, {"hidden": [8, "x"]}):
        with pytest.raises(ValueError):
            from_dict(PolicyConfig, bad)
    with pytest.raises(ValueError, match="map"):
        from_dict(SwarmConfig, None)
    assert from_dict(PolicyConfig, {"hidden": [8, 8], "init_log_std": -1}) == PolicyConfig(hidden=(8, 8), init_log_std=-1.0)


def test_closest_pair_matches_brute_force_with_duplicates():
    from swarm_sim.task.formations import closest_pair

    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.integers(0, 6, size=(12, 2)).astype(float)  # a small grid: duplicates are likely
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        d[np.diag_indices(len(pts))] = np.inf
        i, j, gap = closest_pair(pts)
        assert i < j and gap == d.min() and d[i, j] == gap
    assert closest_pair(np.zeros((1, 2))) is None


def test_writability_is_tried_and_leaves_nothing(tmp_path):
    from swarm_sim.core.io_utils import creatable_folder, ensure_writable

    assert ensure_writable(tmp_path / "a.txt") == tmp_path / "a.txt"
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UserError, match="afile is a file"):
        ensure_writable(tmp_path / "afile" / "deeper" / "b.txt")
    with pytest.raises(UserError, match="afile is a file"):
        creatable_folder(tmp_path / "afile" / "run", "cannot create run folder")
    with pytest.raises(UserError, match="cannot"):
        ensure_writable("/proc/swarm-sim-test.xml")
    assert creatable_folder(tmp_path / "new" / "run", "x") == tmp_path / "new" / "run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_a_results_folder_holding_only_an_empty_runs_folder_counts_as_empty(tmp_path):
    from swarm_sim.experiments.runner import prepare_out

    (tmp_path / "out" / "runs").mkdir(parents=True)
    assert prepare_out(str(tmp_path / "out")) == tmp_path / "out"
    (tmp_path / "out" / "runs" / "a-run").mkdir()
    with pytest.raises(UserError, match="not empty"):
        prepare_out(str(tmp_path / "out"))


def test_resume_cuts_the_log_back_to_the_checkpoint(tmp_path):
    from swarm_sim.learn.trainer import METRICS, truncate_metrics

    rows = [json.dumps({"update": u, "reward": -1.0}) for u in range(1, 6)]
    (tmp_path / METRICS).write_text("\n".join(rows) + '\n{"update": 6, "rew')  # killed mid-write
    truncate_metrics(tmp_path, 3)
    assert [json.loads(line)["update"] for line in (tmp_path / METRICS).read_text().splitlines()] == [1, 2, 3]


def test_json_output_never_holds_non_finite_numbers():
    from swarm_sim.core.io_utils import json_safe

    out = json.dumps(json_safe({"a": float("inf"), "b": [float("nan"), 1.5], "c": None}), allow_nan=False)
    assert json.loads(out) == {"a": None, "b": [None, 1.5], "c": None}


def test_a_signal_during_a_deferred_block_waits_for_its_end():
    import os
    import signal

    from swarm_sim.core import interrupts

    interrupts.install()
    done = []
    with pytest.raises(interrupts.Terminated):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            done.append("the block ran to its end")
    assert done == ["the block ran to its end"]
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_a_robot_count_over_the_limit_is_told_the_memory_it_would_need():
    parse = argtypes.int_at_least(1, limits.MAX_ROBOTS, limits.robots_memory)
    assert parse(str(limits.MAX_ROBOTS)) == limits.MAX_ROBOTS
    with pytest.raises(argparse.ArgumentTypeError) as refused:
        parse(str(2 * limits.MAX_ROBOTS))
    need = 2 * limits.MAX_ROBOTS * limits.DEVICE_BYTES_PER_ROBOT / 1e9
    assert "MAX_ROBOTS" in str(refused.value) and f"{need:,.1f} GB" in str(refused.value)
    with pytest.raises(argparse.ArgumentTypeError) as low:
        parse("0")
    assert "memory" not in str(low.value)  # only a count over the limit costs memory


def test_device_memory_is_checked_at_its_size_not_before():
    need = 1000 * 2 * limits.DEVICE_BYTES_PER_ROBOT
    assert limits.device_memory_problem(1000, 2, need) is None
    assert limits.device_memory_problem(1000, 2, None) is None  # a device that does not say
    assert "2 world(s) of 1,000 robots" in limits.device_memory_problem(1000, 2, need - 1)
