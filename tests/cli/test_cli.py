"""The swarm-sim command as a user runs it: subprocesses, exit codes, one-line errors, no partial files."""

from __future__ import annotations

import json
import time

import mujoco
import pytest

from swarm_sim.core.limits import MAX_ROBOTS
from tests.conftest import ROOT, assert_user_error, in_process, run_cli


@pytest.mark.fast
def test_help_lists_subcommands():
    proc = run_cli("--help")
    assert proc.returncode == 0
    for cmd in ("scene", "fly", "train", "bench", "eval", "view"):
        assert cmd in proc.stdout


@pytest.mark.fast
def test_unknown_command():
    proc = run_cli("nope")
    assert_user_error(proc, "invalid choice: 'nope'")


@pytest.mark.fast
def test_scene_writes_loadable_mjcf_with_mesh(tmp_path):
    out = tmp_path / "scene.xml"
    proc = run_cli("scene", "--robots", "11", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "quadrotor.stl").is_file()
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nbody == 12 and m.nu == 22
    from swarm_sim.sim._mjx import mjx

    mx = mjx.put_model(m)
    assert mx.nu == 22


@pytest.mark.fast
@pytest.mark.parametrize("value, shown", [("0", "0"), ("-3", "-3"), ("abc", "'abc'")])
def test_bad_robot_counts_are_refused_by_the_parser(value, shown, tmp_path):
    """argparse's own message, exactly: the flag, what it expects, what it got, where help is."""
    proc = run_cli("fly", "--robots", value, "--controller", "goto")
    assert_user_error(proc)
    assert proc.stderr == (
        f"swarm-sim: error: argument --robots: expected an integer from 1 to {MAX_ROBOTS:,}, got {shown} "
        "(see 'swarm-sim fly --help')\n"
    )
    out = tmp_path / "s.xml"
    proc = run_cli("scene", "--robots", value, "-o", str(out))
    assert proc.stderr == (
        f"swarm-sim: error: argument --robots: expected an integer from 1 to {MAX_ROBOTS:,}, got {shown} "
        "(see 'swarm-sim scene --help')\n"
    )
    assert proc.returncode == 2 and not out.exists()


@pytest.mark.fast
def test_a_robot_count_the_parser_accepts_but_the_goals_cannot_serve(tmp_path):
    """Past argparse: --robots 3 is a valid number, but the goal file has 2 points; the error names the fix."""
    short = tmp_path / "short.csv"
    short.write_text("0,0\n2,0\n")
    proc = run_cli("fly", "--robots", "3", "--formation", str(short), "--controller", "goto", "--json")
    assert_user_error(proc, "has 2 points but 3 robots fly", "--robots 2")
    assert proc.stdout == ""


@pytest.mark.fast
def test_unknown_formation():
    assert_user_error(run_cli("fly", "--robots", "3", "--formation", "hexagon", "--controller", "goto"), "unknown formation")


@pytest.mark.fast
def test_formation_file_errors(tmp_path):
    missing = tmp_path / "nope.csv"
    assert_user_error(run_cli("fly", "--robots", "3", "--formation", str(missing), "--controller", "goto"), "not found")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert_user_error(run_cli("fly", "--robots", "3", "--formation", str(bad), "--controller", "goto"), "malformed")


@pytest.mark.fast
def test_unwritable_scene_output(tmp_path):
    assert_user_error(run_cli("scene", "--robots", "3", "-o", str(tmp_path / "missing" / "s.xml")), "does not exist")
    assert_user_error(run_cli("scene", "--robots", "3", "-o", str(tmp_path)), "folder")
    assert list(tmp_path.iterdir()) == []


def test_fly_goto_json(tmp_path):
    pts = tmp_path / "goals.csv"
    pts.write_text("x,y\n" + "\n".join(f"{4 + 2 * i},1" for i in range(4)))
    proc = run_cli("fly", "--robots", "4", "--formation", str(pts), "--controller", "goto", "--json", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in ("robots", "robots_at_goal", "success", "collisions", "min_separation_m", "time_to_formation_s", "seed", "policy"):
        assert key in out
    assert out["robots"] == 4 and out["seed"] == 3 and out["robots_at_goal"] == 4 and out["policy"] == "goto"
    assert isinstance(out["collisions"], int) and out["time_to_formation_s"] > 0


def test_fly_reactive_passes_head_on(tmp_path):
    """Two robots on a line swap places (--assign index keeps the file's order): the reactive rule passes without a
    collision and both arrive."""
    goals = tmp_path / "swap.csv"
    goals.write_text("1,0\n-1,0\n")  # the line start puts robot 0 at (-1, 0) and robot 1 at (1, 0)
    flags = ["--robots", "2", "--start", "line", "--formation", str(goals), "--assign", "index", "--json", "--duration", "20"]
    proc = run_cli("fly", *flags, "--controller", "reactive")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["controller"] == "reactive" and out["policy"] == "reactive"
    assert out["collisions"] == 0 and out["robots_at_goal"] == 2 and out["success"] is True
    assert out["min_separation_m"] > 0.3  # never closer than the collision distance


@pytest.mark.fast
def test_fly_unknown_controller():
    proc = run_cli("fly", "--robots", "3", "--controller", "nope")
    assert_user_error(proc, "unknown controller 'nope'", "learned", "goto", "reactive")


def test_gcn_is_another_name_for_the_learned_controller():
    """`--controller gcn` (the learned controller's older name) flies the checkpoint, and the summary names it
    `learned`."""
    flags = ["--robots", "3", "--policy", "policies/gcn_3robots.msgpack", "--duration", "1", "--json"]
    flown = {name: run_cli("fly", *flags, "--controller", name, cwd=ROOT) for name in ("gcn", "learned")}
    assert all(proc.returncode == 0 for proc in flown.values()), flown["gcn"].stderr
    old, new = (json.loads(flown[name].stdout) for name in ("gcn", "learned"))  # equal but for timings
    assert old["controller"] == new["controller"] == "learned" and old == new | {k: old[k] for k in ("wall_s", "phases_s")}


def test_bench_json_rows():
    proc = run_cli("bench", "--robots", "2", "--worlds", "3", "--steps", "2", "--engines", "mjx,mujoco-c", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert {r["engine"] for r in rows} == {"mjx", "mujoco-c"}
    for r in rows:
        assert {"engine", "device", "robots", "worlds", "steps", "robot_steps_per_s"} <= set(r)
        assert r["robots"] == 2 and r["worlds"] == 3 and r["robot_steps_per_s"] > 0
    assert_user_error(run_cli("bench", "--engines", "warp"), "unknown engine")


def test_fly_reports_its_phases(monkeypatch):
    from collections import OrderedDict

    from swarm_sim.learn import flights

    monkeypatch.setattr(flights, "_shared", OrderedDict())  # no program of an earlier test: this flight compiles
    t0 = time.perf_counter()
    proc = in_process("fly", "--robots", "3", "--controller", "goto", "--duration", "1", "--json")
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr
    phases = json.loads(proc.stdout)["phases_s"]
    for name in ("imports", "scenario", "assignment", "controller", "plan", "env", "compile", "flight"):
        assert name in phases, name
    assert all(s >= 0 for s in phases.values()) and sum(phases.values()) <= wall
    shown = in_process("fly", "--robots", "3", "--controller", "goto", "--duration", "1", "--verbose").stdout
    assert "phases:" in shown and "controller:" in shown and "flight:" in shown
    assert "compile:" not in shown  # the same flight again: the first one's program serves (learn/flights.shared)


def test_an_interrupted_verbose_flight_still_prints_its_phases(monkeypatch):
    import swarm_sim.apps.fly as fly_app

    def cut(scn, request, phases):  # Ctrl-C, SIGTERM or `timeout` while the flight plans
        with phases("plan"):
            raise KeyboardInterrupt

    monkeypatch.setattr(fly_app, "fly", cut)
    proc = in_process("fly", "--robots", "3", "--controller", "goto", "--verbose")
    assert proc.returncode == 130
    shown = proc.stderr.splitlines()
    assert shown[-1] == "swarm-sim: interrupted" and "swarm-sim: phases until interrupted:" in shown
    assert any(line.split()[0] == "scenario:" for line in shown) and any(line.split()[0] == "plan:" for line in shown)


def test_a_flight_too_large_for_the_device_is_refused_before_it_compiles(monkeypatch):
    import swarm_sim.apps.fly as fly_app

    monkeypatch.setattr(fly_app, "device_bytes", lambda: 1_000_000)  # a 1 MB device
    monkeypatch.setattr(fly_app, "Precompiled", lambda *a, **k: pytest.fail("compiled"))
    proc = in_process("fly", "--robots", "1024", "--formation", "random", "--controller", "goto")
    assert_user_error(proc, "1,024 robots", "device memory", "lower --robots")
