"""`fly --video` and `fly --plot` on a tiny real flight: files read back with imageio (frame count, size, pixels), and a
failed write leaves the old file and no temporary."""

from __future__ import annotations

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from swarm_sim.apps import palette, video
from swarm_sim.apps.paths_plot import write_paths_plot
from swarm_sim.apps.video import VideoConfig, write_video

ROBOTS, SECONDS = 3, 2.0  # 20 control steps
pytestmark = pytest.mark.filterwarnings("ignore:os.fork")  # imageio's reader starts ffmpeg; JAX warns on any fork


@pytest.fixture(scope="module")
def flight():
    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly

    return fly(build_scenario(ROBOTS, "arrowhead", "random", 0), FlightRequest("goto", duration=SECONDS, keep_trajectory=True))


def test_mp4_has_a_frame_per_step_at_the_default_speed(flight, tmp_path):
    summary, traj = flight
    assert len(traj["pos"]) == 20
    path = write_video(tmp_path / "flight.mp4", traj, summary, progress=False)
    reader = iio2.get_reader(path, format="FFMPEG")
    try:
        # 2 s of flight at 2 simulated seconds per video second and 20 fps: take-off plus 20 frames.
        assert reader.count_frames() == 21
        first = reader.get_data(0)
    finally:
        reader.close()
    assert first.shape == (720, 720, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["flight.mp4"]


def test_gif_has_its_own_rate_and_size_and_shows_the_drones(flight, tmp_path):
    summary, traj = flight
    path = write_video(tmp_path / "flight.gif", traj, summary, VideoConfig(speed=4.0), progress=False)
    frames = iio.imread(path, index=None)
    # 2 s at 4 simulated seconds per video second and 10 fps: a frame every 0.4 s, take-off plus 5.
    assert frames.shape == (6, 480, 480, 3)
    blue = np.array(palette.STATUS_COLOURS[palette.FLYING][1])
    assert (np.abs(frames[0].astype(int) - blue).max(-1) < 40).sum() > 20  # flying discs are drawn
    assert not np.array_equal(frames[0], frames[-1])  # and they move


def test_plot_is_a_png_of_the_figure_size(flight, tmp_path):
    summary, traj = flight
    path = write_paths_plot(tmp_path / "paths.png", traj, summary, size_in=4.0)
    image = iio.imread(path)
    assert image.shape[:2] == (600, 600)  # 4 in at 150 dpi
    goal = np.array(palette.GOAL)
    assert (np.abs(image[..., :3].astype(int) - goal).max(-1) < 40).sum() > 10  # the goals are marked


@pytest.mark.parametrize("name", ["flight.mp4", "flight.gif"])
def test_an_interrupted_video_leaves_the_old_file_and_no_temporary(flight, tmp_path, monkeypatch, name):
    summary, traj = flight
    out = tmp_path / name
    out.write_bytes(b"old")
    drawn = []
    real_frame = video.FlightScene.frame

    def frame_then_interrupt(scene, h):
        drawn.append(h)
        if len(drawn) == 5:
            raise KeyboardInterrupt  # Ctrl-C (or SIGTERM, see interrupts.py) halfway through the frames
        return real_frame(scene, h)

    monkeypatch.setattr(video.FlightScene, "frame", frame_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_video(out, traj, summary, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == [name] and out.read_bytes() == b"old"
