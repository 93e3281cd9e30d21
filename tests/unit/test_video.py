"""The pieces of `fly --video` and `fly --plot` on hand-made arrays: frame sampling, trails, graph edges, drawn pixels,
the palette's status codes, and paths refused before anything flies."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from swarm_sim.apps import palette, video
from swarm_sim.apps.paths_plot import check_plot_path, collision_points
from swarm_sim.apps.video import VideoConfig
from swarm_sim.config import TaskConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.limits import MAX_TRACED_DRONES
from swarm_sim.task import metrics


def test_palette_status_codes_are_task_metrics_codes():
    assert (palette.FLYING, palette.AT_GOAL, palette.IN_COLLISION) == (
        metrics.STATUS_FLYING,
        metrics.STATUS_AT_GOAL,
        metrics.STATUS_COLLISION,
    )
    assert palette.GOAL != palette.STATUS_COLOURS[palette.AT_GOAL][1]  # arrived drones must not hide their goals


def test_frames_sample_every_speed_over_fps_seconds_and_end_on_the_last_step():
    cfg = VideoConfig(fps=20, speed=2.0)  # a frame every 0.1 s: every 10 Hz step
    np.testing.assert_array_equal(video.frame_steps(20, 0.1, cfg), np.arange(21))
    cfg = VideoConfig(fps=10, speed=4.0)  # every 0.4 s: every fourth step; 25 steps end between frames
    np.testing.assert_array_equal(video.frame_steps(25, 0.1, cfg), [0, 4, 8, 12, 16, 20, 24, 25])


def test_gif_takes_its_own_frame_rate_and_size():
    cfg = VideoConfig(fps=20, size_px=720, gif_fps=10, gif_size_px=480)
    assert (video.for_format(cfg, ".GIF").fps, video.for_format(cfg, ".gif").size_px) == (10, 480)
    assert video.for_format(cfg, ".mp4") == cfg


def test_trail_segments_join_fixed_stride_vertices_newest_first():
    pos = np.arange(30, dtype=np.float32)[:, None, None] * np.ones((1, 2, 2), np.float32)  # drone at (h, h) at index h
    paths = video.trail_paths(pos, h=23, stride=5, ages=3)
    assert len(paths) == 3  # one compound path per age, whatever h
    ends = [p.vertices[:2, 0].tolist() for p in paths]  # drone 0's segment of each age
    assert ends == [[23, 20], [20, 15], [15, 10]]
    early = video.trail_paths(pos, h=3, stride=5, ages=3)
    assert [p.vertices[:2, 0].tolist() for p in early] == [[3, 0], [0, 0], [0, 0]]  # not yet flown: zero length


def test_edge_path_draws_each_undirected_edge_once():
    pos = np.array([[0, 0], [1, 0], [2, 0]], np.float32)
    edges = np.array([[1, 2], [0, 0], [0, 1]])  # 0-1 both ways, 0-2 one way, 2-1 one way; slot 1 of drone 1 unused
    valid = np.array([[True, True], [True, False], [True, True]])
    path = video.edge_path(pos, edges, valid)
    segments = {tuple(sorted(map(tuple, path.vertices[k : k + 2].tolist()))) for k in range(0, len(path.vertices), 2)}
    assert len(path.vertices) == 6 and segments == {((0, 0), (1, 0)), ((0, 0), (2, 0)), ((1, 0), (2, 0))}
    assert path.codes.tolist() == [MplPath.MOVETO, MplPath.LINETO] * 3
    traced = video.edge_path(pos, edges[[2]], valid[[2]], rows=np.array([2]))  # only drone 2's list: its two edges
    kept = {tuple(sorted(map(tuple, traced.vertices[k : k + 2].tolist()))) for k in range(0, len(traced.vertices), 2)}
    assert kept == {((0, 0), (2, 0)), ((1, 0), (2, 0))}


def test_a_large_swarm_draws_trails_and_edges_of_a_bounded_number_of_drones():
    robots = 3 * MAX_TRACED_DRONES + 1
    traj = {**tiny_trajectory(), "pos0": np.zeros((robots, 2), np.float32)}
    traj["pos"] = np.zeros((10, robots, 2), np.float32)
    traj["goals"] = np.zeros((robots, 2))
    traj["status"] = np.zeros((10, robots), np.int8)
    traj["edges"], traj["edge_valid"] = np.zeros((10, robots, 2), np.int32), np.ones((10, robots, 2), bool)
    scene = video.FlightScene(traj, {"robots": robots}, video.VideoConfig(size_px=64), TaskConfig())
    assert len(scene.traced) <= MAX_TRACED_DRONES and scene.traced[1] == 4  # every 4th drone of 3,001
    assert scene.frame(3).shape == (64, 64, 3)
    kept = {**traj, "edges": traj["edges"][:, scene.traced], "edge_valid": traj["edge_valid"][:, scene.traced]}
    cut = video.FlightScene({**kept, "edge_rows": scene.traced}, {"robots": robots}, video.VideoConfig(size_px=64), TaskConfig())
    np.testing.assert_array_equal(cut.frame(3), scene.frame(3))  # the traced drones' edges alone draw the same frame


def tiny_trajectory() -> dict:
    """Two drones flying right, 10 steps; drone 1 is at its goal from step 5 on, both collide at step 9."""
    steps = 10
    x = np.linspace(0.1, 1.0, steps, dtype=np.float32)
    pos = np.stack([np.stack([x, np.zeros(steps)], -1), np.stack([x, np.full(steps, 2.0)], -1)], 1).astype(np.float32)
    status = np.zeros((steps, 2), np.int8)
    status[5:, 1] = palette.AT_GOAL
    status[9] = palette.IN_COLLISION
    zeros = np.zeros(steps)
    return {
        "pos": pos, "pos0": np.array([[0.0, 0.0], [0.0, 2.0]], np.float32), "goals": np.array([[3.0, 0.0], [1.0, 2.0]]),
        "status": status, "edges": np.array([[[1], [0]]] * steps), "edge_valid": np.ones((steps, 2, 1), bool),
        "reward": zeros, "metrics": {"at_goal": zeros, "collisions": zeros, "min_separation": zeros + 2, "mean_dist": zeros},
        "control_dt": 0.1, "altitude": 1.0,
    }  # fmt: skip


def pixel_colour(scene: video.FlightScene, frame: np.ndarray, xy) -> np.ndarray:
    x, y = scene.ax.transData.transform(xy)
    return frame[int(round(frame.shape[0] - y)), int(round(x))]


def test_frames_show_each_drone_in_its_status_colour_where_it_is():
    traj = tiny_trajectory()
    scene = video.FlightScene(traj, {}, VideoConfig(size_px=320), TaskConfig())
    first, middle, last = scene.frame(0), scene.frame(6), scene.frame(10)
    assert first.shape == (320, 320, 3) and first.dtype == np.uint8
    blue, green, red = (np.array(palette.STATUS_COLOURS[c][1]) for c in (palette.FLYING, palette.AT_GOAL, palette.IN_COLLISION))
    np.testing.assert_allclose(pixel_colour(scene, first, (0.0, 0.0)), blue, atol=30)
    np.testing.assert_allclose(pixel_colour(scene, middle, traj["pos"][5, 1]), green, atol=30)
    np.testing.assert_allclose(pixel_colour(scene, middle, traj["pos"][5, 0]), blue, atol=30)
    np.testing.assert_allclose(pixel_colour(scene, last, traj["pos"][9, 0]), red, atol=30)
    assert np.abs(pixel_colour(scene, last, (0.0, 0.0)).astype(int) - blue).max() > 60  # the take-off disc is gone


def test_collision_points_are_where_robots_were_in_collision():
    traj = tiny_trajectory()
    np.testing.assert_array_equal(collision_points(traj["pos"], traj["status"]), traj["pos"][9])


@pytest.mark.parametrize("check, name", [(video.check_video_path, "flight.avi"), (check_plot_path, "paths.mp4")])
def test_unknown_formats_are_refused(check, name):
    with pytest.raises(UserError, match="must end in"):
        check(name)
