"""`fly --video` and `fly --plot` through the CLI: the files come out and read back, and bad paths or flags are one
line, exit 2, before anything flies, with nothing left behind."""

from __future__ import annotations

import json

import imageio.v3 as iio
import pytest

from tests.conftest import assert_user_error, run_cli

TINY = ["fly", "--robots", "3", "--controller", "goto", "--duration", "1"]


def test_fly_writes_the_video_and_the_plot_it_names(tmp_path):
    done = run_cli(*TINY, "--video", "v.gif", "--plot", "p.png", "--json", cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert (summary["video"], summary["plot"]) == ("v.gif", "p.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png", "v.gif"]  # no temporary beside them
    assert iio.imread(tmp_path / "v.gif", index=None).shape == (6, 480, 480, 3)  # 1 s at speed 2, 10 fps: 0 to 1 s
    assert iio.imread(tmp_path / "p.png").shape[:2] == (1200, 1200)
    assert "os.fork" not in done.stderr  # ffmpeg isn't started, so neither is JAX's fork warning; Pillow writes GIFs


def test_fly_video_summary_names_the_file(tmp_path):
    done = run_cli(*TINY, "--video", "v.mp4", "--video-speed", "5", cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "  video:              v.mp4" in done.stdout.splitlines()
    assert "os.fork" not in done.stderr  # the bundled ffmpeg starts without JAX's warning
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


@pytest.mark.fast
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--video", "v.avi"], ["must end in .mp4 or .gif"]),
        (["--video", "folder"], ["must end in"]),
        (["--video", "missing/v.mp4"], ["missing", "does not exist"]),
        (["--video", "/proc/v.mp4"], ["cannot write"]),
        (["--plot", "p.jpg"], ["must end in .png"]),
        (["--plot", "folder/sub.png/x.png"], ["does not exist"]),
        (["--video-speed", "2"], ["--video"]),
        (["--video", "v.mp4", "--video-speed", "0"], ["--video-speed"]),
        (["--video", "v.mp4", "--video-speed", "inf"], ["--video-speed"]),
    ],
)
def test_bad_video_and_plot_flags_fail_before_flying(tmp_path, flags, words):
    (tmp_path / "folder").mkdir()
    assert_user_error(run_cli(*TINY, *flags, cwd=tmp_path, timeout=120), *words)
    assert [p.name for p in tmp_path.rglob("*")] == ["folder"]
