"""`--obstacles` through the command line: a flight among a forest with its summary and pictures, the scene with its
obstacle geoms, and the refusals (bad files, layouts that do not fit, flags that do not go together, commands and
policies that do not sense obstacles), which leave nothing behind."""

from __future__ import annotations

import json

import pytest

from tests.conftest import assert_user_error, run_cli


def test_fly_among_a_forest_reports_obstacle_collisions_and_draws_them(tmp_path):
    plot = tmp_path / "paths.png"
    args = ["fly", "--robots", "4", "--formation", "line", "--controller", "goto", "--duration", "12", "--json"]
    proc = run_cli(*args, "--obstacles", "forest", "--obstacle-density", "0.2", "--seed", "2", "--plot", str(plot))
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["obstacles"]["source"] == "forest" and s["obstacles"]["circles"] > 0
    assert 0 <= s["obstacle_collisions"] <= 4 and s["safe_robots"] <= 4 - s["obstacle_collisions"]
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plain = json.loads(run_cli(*args).stdout)  # without obstacles: no obstacle section, nothing touched
    assert plain["obstacle_collisions"] == 0 and "obstacles" not in plain


@pytest.mark.fast
def test_scene_writes_the_obstacle_geoms_and_loads_in_mujoco(tmp_path):
    import mujoco

    out = tmp_path / "scene.xml"
    proc = run_cli("scene", "--robots", "3", "--obstacles", "walls", "--dynamics", "quadrotor", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    boxes = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name.startswith("obstacle_box")]
    assert len(boxes) >= 2 and "obstacles (walls)" in proc.stdout
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # quadrotors hit them


FLY = ["fly", "--robots", "4", "--controller", "goto"]


@pytest.mark.fast
@pytest.mark.parametrize(
    "text, words",
    [
        ('{"circles": [[0, 0, NaN]]}', ("malformed", "not a finite number")),
        ("{}", ("holds no obstacles",)),
        ('{"boxes": [[1, 2]]}', ("malformed", "box")),
        ('{"circles": [[0, 0, 100]]}', ("covers the start",)),
    ],
)
def test_bad_obstacle_files_are_refused_and_nothing_is_written(tmp_path, text, words):
    bad = tmp_path / "obstacles.json"
    bad.write_text(text)
    plot = tmp_path / "paths.png"
    assert_user_error(run_cli(*FLY, "--obstacles", str(bad), "--plot", str(plot)), *words)
    assert not plot.exists()


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (["--obstacles", "forest", "--obstacle-density", "0.6"], ("--obstacle-density", "0.5")),
        (["--obstacles", "walls", "--obstacle-density", "0.2"], ("--obstacle-density", "forest")),
        (["--obstacles", "walls", "--formation", "swap"], ("walls", "share a centre")),
        (["--obstacles", "walls", "--formation", "random"], ("walls", "overlap")),
        (["--obstacles", "jungle"], ("unknown obstacle layout",)),
        (["--obstacles", "missing.csv"], ("not found",)),
    ],
)
def test_obstacle_flag_mistakes_are_one_line_errors(tmp_path, args, words):
    assert_user_error(run_cli(*FLY, *args, "--plot", str(tmp_path / "p.png")), *words)
    assert not (tmp_path / "p.png").exists()


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (["fly", "--obstacles", "forest"], ("does not sense obstacles", "orca", "train --obstacles forest")),
        (["eval", "--quick", "--obstacles", "walls"], ("eval --suite matrix does not support obstacles yet",)),
    ],
)
def test_what_does_not_fly_among_obstacles_says_so(tmp_path, args, words):
    assert_user_error(run_cli(*args, cwd=tmp_path), *words)
    assert list(tmp_path.iterdir()) == []
