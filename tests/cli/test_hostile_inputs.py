"""Hostile inputs, as a careless user types them: every one is a one-line `swarm-sim: error: ...`, exit code 2, no
traceback, and the files around it exactly as they were.

The cheap cases share one subprocess: a driver calls the CLI's `main(argv)` for each, in a folder of prepared bad
files, with stdout and stderr captured and the folder's entries compared before and after each case (JAX and NumPy are imported
once, not once per case). A few cases also run as `python -m swarm_sim.cli`, to show the driver sees what a user
sees; the one that must train (a diverging run) has its own process.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_sim.core.limits import MAX_ROBOTS
from tests.conftest import ROOT, assert_user_error, run_cli

POLICY = ROOT / "policies" / "gcn_3robots.msgpack"
HUGE = str(2**64)
TINY_TRAIN = ["--robots", "2", "--worlds", "2", "--horizon", "5", "--eval-every", "1", "--eval-episodes", "2", "--hidden", "4"]
NO_CACHE = ["--compile-cache", "none"]

# name -> (argv, words the error line must contain)
CASES: dict[str, tuple[list[str], tuple[str, ...]]] = {
    # numbers that are not numbers, or absurd sizes: refused by the flag parsers
    "fly spacing inf": (["fly", "--spacing", "inf"], ("--spacing", "finite")),
    "fly spacing nan": (["fly", "--spacing", "nan"], ("--spacing",)),
    "fly spacing 0": (["fly", "--spacing", "0"], ("--spacing",)),
    "fly spacing 1e300": (["fly", "--spacing", "1e300"], ("--spacing", "100000")),
    "fly seed -1": (["fly", "--seed", "-1"], ("--seed",)),
    "fly seed 2**64": (["fly", "--seed", HUGE], ("--seed", "2147483647")),
    "fly seed 1.5": (["fly", "--seed", "1.5"], ("--seed",)),
    "train seed -1": (["train", "--seed", "-1"], ("--seed",)),
    "train seed 2**64": (["train", "--seed", HUGE], ("--seed",)),
    "eval seeds 2**64": (["eval", "--seeds", f"0,{HUGE}", *NO_CACHE], ("--seeds",)),
    "fly distance inf": (["fly", "--distance", "inf"], ("--distance", "finite")),
    "fly distance nan": (["fly", "--distance", "nan"], ("--distance",)),
    "fly duration inf": (["fly", "--duration", "inf"], ("--duration",)),
    "fly duration -1": (["fly", "--duration", "-1"], ("--duration",)),
    "fly robots 10M": (["fly", "--robots", "10000000", "--start", "line"], ("--robots", f"{MAX_ROBOTS:,}")),
    "fly robots 0": (["fly", "--robots", "0"], ("--robots",)),
    "scene robots 10M": (["scene", "--robots", "10000000"], ("--robots",)),
    "bench worlds 1e9": (["bench", "--worlds", "1000000000"], ("--worlds",)),
    "bench robots 10M": (["bench", "--robots", "10000000"], ("--robots",)),
    "bench steps 1e9": (["bench", "--steps", "1000000000"], ("--steps",)),
    "bench batch too big": (["bench", "--robots", "10000", "--worlds", "10000"], ("too large", "--worlds")),
    "train worlds 1e9": (["train", "--worlds", "1000000000"], ("--worlds",)),
    "train updates 1e12": (["train", "--updates", "1000000000000"], ("--updates",)),
    "train horizon 1e9": (["train", "--horizon", "1000000000"], ("--horizon",)),
    "train eval episodes 1e9": (["train", "--eval-episodes", "1000000000"], ("--eval-episodes",)),
    "train hops 1000": (["train", "--hops", "1000"], ("--hops",)),
    "train hidden 1e9": (["train", "--hidden", "1000000000"], ("--hidden",)),
    "train hidden 0": (["train", "--hidden", "32,0"], ("--hidden",)),
    "train hidden 65 layers": (["train", "--hidden", ",".join(["4"] * 65)], ("--hidden", "layers")),
    "train batch too big": (["train", "--worlds", "1000000", "--robots", "100"], ("too large", "--worlds")),
    "train lr inf": (["train", "--lr", "inf"], ("--lr",)),
    "train lr 0": (["train", "--lr", "0"], ("--lr",)),
    "train init log std nan": (["train", "--init-log-std", "nan"], ("--init-log-std",)),
    "train swap fraction 2": (["train", "--swap-fraction", "2"], ("--swap-fraction",)),
    "train swap fraction nan": (["train", "--swap-fraction", "nan"], ("--swap-fraction",)),
    "train radius inf": (["train", "--radius", "inf"], ("--radius",)),
    "train unknown algo": (["train", "--algo", "sac"], ("unknown algorithm", "gpg")),
    "view port 70000": (["view", "x.rrd", "--port", "70000"], ("--port",)),
    "view grpc port 0": (["view", "x.rrd", "--grpc-port", "0"], ("--grpc-port",)),
    "view port without web": (["view", "flight.rrd", "--port", "9123"], ("--web",)),
    "eval worlds 1e9": (["eval", "--worlds", "1000000000", *NO_CACHE], ("--worlds",)),
    "eval transfer robots 1e7": (["eval", "--transfer-robots", "10000000", *NO_CACHE], ("--transfer-robots",)),
    "eval batch too big": (["eval", "--worlds", "1000000", "--robots-train", "100", *NO_CACHE], ("too large",)),
    "eval ppo lr inf": (["eval", "--ppo-lr", "inf", *NO_CACHE], ("--ppo-lr",)),
    # numbers that parse but make a scenario no float32 flight can hold, or a certain collision
    "fly distance -1e30 json": (["fly", "--distance=-1e30", "--json"], ("m from the origin", "--distance")),
    "fly distance 1e300": (["fly", "--distance", "1e300"], ("--distance",)),
    "fly spacing 0.1": (["fly", "--spacing", "0.1", "--start", "line"], ("collision distance", "--spacing")),
    "fly duration 1e12": (
        ["fly", "--robots", "2", "--controller", "goto", "--duration", "1e12"],
        ("control steps", "--duration"),
    ),
    "fly record too long": (
        ["fly", "--robots", "1000", "--controller", "goto", "--duration", "20000", "--record", "r.rrd"],
        ("robot-steps", "--record"),
    ),
    "fly unknown controller": (["fly", "--controller", "pid"], ("unknown controller",)),
    "fly goto with a policy": (["fly", "--controller", "goto", "--policy", "X"], ("--policy", "--controller learned")),
    # two outputs of one command naming one file: the second write would replace the first
    "fly record and video one file": (
        ["fly", "--robots", "3", "--duration", "1", "--controller", "goto", "--record", "same.gif", "--video", "same.gif"],
        ("--record and --video", "same.gif"),
    ),
    "fly record and plot one file": (
        ["fly", "--robots", "3", "--duration", "1", "--controller", "goto", "--record", "x.png", "--plot", "./x.png"],
        ("--record and --plot", "x.png"),
    ),
    "view one port for both": (["view", "flight.rrd", "--web", "--port", "9090", "--grpc-port", "9090"], ("--grpc-port", "9090")),
    # flags that would have no effect, and curricula that would not train as written
    "train teacher share without teacher": (
        ["train", "--algo", "gppo", "--teacher-share", "0.5"],
        ("--teacher-share", "--teacher NAME"),
    ),
    "train barrier predict without its loss": (
        ["train", "--algo", "gppo", "--barrier-predict"],
        ("--barrier-predict", "--barrier-coef W"),
    ),
    "train teacher coef with teacher none": (
        ["train", "--algo", "gppo", "--teacher", "none", "--teacher-coef", "2"],
        ("--teacher-coef", "--teacher NAME"),
    ),
    "train curriculum empty item": (["train", "--algo", "gppo", "--curriculum", "4,,8"], ("--curriculum", "empty item")),
    "train curriculum largest first": (
        ["train", "--algo", "gppo", "--curriculum", "8,4"],
        ("--curriculum", "smallest first", "4,8"),
    ),
    "train curriculum too few updates": (
        ["train", "--algo", "gppo", "--curriculum", "4,8", "--updates", "1"],
        ("--curriculum has 2 sizes", "--updates 2"),
    ),
    "train gppo on the sparse path": (["train", "--algo", "gppo", "--curriculum", "8,1024"], ("--curriculum", "1,023 or fewer")),
    "train gppo 1024 robots": (["train", "--algo", "gppo", "--robots", "1024", "--worlds", "4"], ("--robots", "below 1,024")),
    "bench robots trailing comma": (["bench", "--robots", "3,11,"], ("--robots", "empty item")),
    "fly unknown start": (["fly", "--start", "spiral"], ("unknown start",)),
    # formation files
    "formation duplicate points": (["fly", "--robots", "3", "--formation", "dup.csv"], ("points 1 and 2", "apart")),
    "formation points too close": (["fly", "--robots", "3", "--formation", "close.json"], ("points 2 and 3", "0.1 m")),
    "formation extra points": (["fly", "--robots", "3", "--formation", "extra.csv"], ("has 4 points", "--robots 4")),
    "formation too few points": (["fly", "--robots", "3", "--formation", "short.csv"], ("has 2 points",)),
    "formation third column": (["fly", "--robots", "3", "--formation", "xyz.csv"], ("two numbers each",)),
    "formation json true": (["fly", "--robots", "3", "--formation", "bool.json"], ("true is not a number",)),
    "formation json string": (["fly", "--robots", "3", "--formation", "str.json"], ("malformed",)),
    "formation json deep": (["fly", "--robots", "3", "--formation", "deep.json"], ("malformed",)),
    "formation json 1e400": (["fly", "--robots", "3", "--formation", "inf.json"], ("not a finite number",)),
    "formation csv nan": (["fly", "--robots", "3", "--formation", "nan.csv"], ("not a finite number",)),
    "formation huge field": (["fly", "--robots", "3", "--formation", "huge.csv"], ("malformed", "field")),
    "formation directory": (["fly", "--robots", "3", "--formation", "x.csv"], ("is a folder",)),
    "formation empty": (["fly", "--robots", "3", "--formation", "empty.csv"], ("expected [x, y] points",)),
    "formation not utf-8": (["fly", "--robots", "3", "--formation", "binary.csv"], ("utf-8",)),
    "formation far away": (["fly", "--robots", "3", "--formation", "far.csv"], ("from the origin",)),
    "formation too big a file": (["fly", "--robots", "3", "--formation", "big.csv"], ("MiB",)),
    # checkpoints a user edited by hand, or that diverged
    "fly policy without params": (["fly", "--robots", "3", "--policy", "noparams.msgpack"], ("no parameters",)),
    "fly policy that is a string": (["fly", "--robots", "3", "--policy", "policystr.msgpack"], ("PolicyConfig",)),
    "fly policy with swarm null": (["fly", "--robots", "3", "--policy", "swarmnull.msgpack"], ("SwarmConfig",)),
    "fly policy hidden abc": (["fly", "--robots", "3", "--policy", "hiddenabc.msgpack"], ("hidden",)),
    "fly policy NaN params": (["fly", "--robots", "3", "--policy", "nanparams.msgpack"], ("non-finite",)),
    "fly policy truncated": (["fly", "--robots", "3", "--policy", "truncated.msgpack"], ("truncated",)),
    "resume without params": (["train", "--resume", "run-noparams"], ("no parameters",)),
    "resume swarm null": (["train", "--resume", "run-swarmnull"], ("SwarmConfig",)),
    "resume policy a string": (["train", "--resume", "run-policystr"], ("PolicyConfig",)),
    "resume hidden abc": (["train", "--resume", "run-hiddenabc"], ("hidden",)),
    "resume conflicting flags": (
        ["train", "--resume", "run", "--robots", "5", "--lr", "0.1", "--updates", "500"],
        ("--robots 5 does not match the run's 3", "--lr 0.1 does not match the run's 0.003"),
    ),
    "resume config.json edited": (["train", "--resume", "run-edited"], ("config.json", "train.robots 7 (checkpoint: 3)")),
    "resume fewer updates": (["train", "--resume", "run", "--updates", "10"], ("--updates 10", "325")),
    "resume other out": (["train", "--resume", "run", "--out", "elsewhere"], ("--out",)),
    "resume a file": (["train", "--resume", "afile"], ("not a folder",)),
    "resume no checkpoint": (["train", "--resume", "emptyrun"], ("checkpoint",)),
    "eval resume truncated record": (["eval", "--quick", "--resume", "--out", "eval-trunc", *NO_CACHE], ("unreadable",)),
    "eval resume list record": (["eval", "--quick", "--resume", "--out", "eval-list", *NO_CACHE], ("not a run record",)),
    # output paths
    "scene into /proc": (["scene", "-o", "/proc/s.xml"], ("cannot write",)),
    "scene under a file": (["scene", "-o", "afile/s.xml"], ("afile is a file",)),
    "scene mesh is a folder": (["scene", "-o", "m1/s.xml"], ("quadrotor.stl is a folder",)),
    "scene user's own mesh": (["scene", "-o", "m2/s.xml"], ("not swarm-sim's",)),
    "scene into a folder": (["scene", "-o", "m1"], ("is a folder",)),
    "scene not xml": (["scene", "-o", "s.txt"], (".xml",)),
    "fly record into /proc": (["fly", "--record", "/proc/r.rrd"], ("cannot write",)),
    "fly record under a file": (["fly", "--record", "afile/r.rrd"], ("afile is a file",)),
    "fly record a folder": (["fly", "--record", "m1"], ("is a folder",)),
    "train out in /proc": (["train", "--out", "/proc/x/run"], ("cannot create",)),
    "train out under a file": (["train", "--out", "afile/run"], ("afile is a file",)),
    "train out exists": (["train", "--out", "run"], ("already exists",)),
    "eval compile cache in /proc": (["eval", "--quick", "--out", "results", "--compile-cache", "/proc/x"], ("compile cache",)),
    "eval out in /proc": (["eval", "--quick", "--out", "/proc/x", *NO_CACHE], ("cannot create",)),
    "eval out a file": (["eval", "--quick", "--out", "afile", *NO_CACHE], ("is a file",)),
    "eval out not empty": (["eval", "--quick", "--out", "m2", *NO_CACHE], ("not empty",)),
}

DRIVER = r"""
import contextlib, io, json, sys, time, traceback
from pathlib import Path
from swarm_sim.cli.main import main

def snapshot():  # a rewrite (even to the same bytes, through a rename) changes a file's inode or mtime; a folder's
    # mtime also moves when a probe file comes and goes in it, which leaves nothing: folders compare by existence
    entries = {p: p.stat() for p in Path(".").rglob("*")}
    return {str(p): "dir" if p.is_dir() else (s.st_size, s.st_mtime_ns, s.st_ino) for p, s in entries.items()}

results = {}
for name, argv in json.loads(Path(sys.argv[1]).read_text()).items():
    before, err, out, t0 = snapshot(), io.StringIO(), io.StringIO(), time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
        except BaseException:
            rc = "uncaught"
            traceback.print_exc()
    after = snapshot()
    changed = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
    results[name] = {"seconds": round(time.perf_counter() - t0, 2), "rc": rc, "changed": changed}
    results[name].update(stderr=err.getvalue(), stdout=out.getvalue())
Path(sys.argv[2]).write_text(json.dumps(results))
"""


def write_bad_checkpoints(folder: Path) -> None:
    """Hand-edited copies of the shipped policy, as files and as run folders."""
    from flax import serialization

    def edited(edit) -> bytes:
        blob = serialization.msgpack_restore(POLICY.read_bytes())
        edit(blob)
        return serialization.msgpack_serialize(blob)

    def nan_first_kernel(blob):
        tree = blob["params"]
        while isinstance(next(iter(tree.values())), dict):
            tree = next(iter(tree.values()))
        name = next(iter(tree))
        tree[name] = np.full_like(tree[name], np.nan)

    edits = {
        "noparams": lambda b: b.pop("params"),
        "policystr": lambda b: b.update(policy="abc"),
        "swarmnull": lambda b: b.update(swarm=None),
        "hiddenabc": lambda b: b["policy"].update(hidden="abc"),
        "nanparams": nan_first_kernel,
    }
    for name, edit in edits.items():
        data = edited(edit)
        (folder / f"{name}.msgpack").write_bytes(data)
        (folder / f"run-{name}").mkdir()
        (folder / f"run-{name}" / "checkpoint.msgpack").write_bytes(data)
    (folder / "truncated.msgpack").write_bytes(POLICY.read_bytes()[:200])
    (folder / "run").mkdir()
    shutil.copy(POLICY, folder / "run" / "checkpoint.msgpack")  # a run at update 325 of 400: 3 robots, lr 0.003
    shutil.copytree(folder / "run", folder / "run-edited")  # its config.json says 7 robots, its checkpoint 3
    (folder / "run-edited" / "config.json").write_text(json.dumps(edited_config(POLICY, robots=7)))
    (folder / "emptyrun").mkdir()
    (folder / "emptyrun" / "config.json").write_text("{}")


def edited_config(path: Path, **train) -> dict:
    """The config.json of the run whose checkpoint is `path`, with these training settings changed."""
    from swarm_sim.config import to_dict
    from swarm_sim.learn import checkpoint

    blob = checkpoint.load(path)
    return {
        "algorithm": blob["algorithm"],
        "train": dict(to_dict(blob["train"]), **train),
        "policy": to_dict(blob["policy"]),
        "swarm": to_dict(blob["swarm"]),
        "agent": None,
    }


def write_bad_files(folder: Path) -> None:
    files = {
        "dup.csv": "0,0\n0,0\n4,0\n",
        "close.json": "[[0, 0], [4, 0], [4, 0.1]]",
        "extra.csv": "x,y\n0,0\n2,0\n4,0\n6,0\n",
        "short.csv": "0,0\n2,0\n",
        "xyz.csv": "0,0,1\n2,0,1\n4,0,1\n",
        "bool.json": "[[true, 0], [2, 0], [4, 0]]",
        "str.json": '{"points": "abc"}',
        "deep.json": "[" * 100_000,
        "inf.json": "[[1e400, 0], [2, 0], [4, 0]]",
        "nan.csv": "nan,0\n2,0\n4,0\n",
        "huge.csv": "0," + "1" * 200_000 + "\n2,0\n4,0\n",
        "empty.csv": "",
        "far.csv": "1e6,0\n2,0\n4,0\n",
        "big.csv": "# padding\n" * 7_000_000,  # 70 MB, over the 64 MiB a formation file may have
        "afile": "not a folder\n",
        "flight.rrd": "",
    }
    for name, text in files.items():
        (folder / name).write_text(text)
    (folder / "binary.csv").write_bytes(b"\xff\xfe\x00\x01")
    (folder / "x.csv").mkdir()
    (folder / "m1" / "quadrotor.stl").mkdir(parents=True)
    (folder / "m1" / "s.xml").write_text("<mujoco/> <!-- the user's own scene -->\n")
    (folder / "m2").mkdir()
    (folder / "m2" / "quadrotor.stl").write_text("solid the user's own mesh\nendsolid\n")
    for name, record in (("eval-trunc", '{"id": "gpg'), ("eval-list", "[1, 2]")):
        (folder / name / "runs" / "gpg-3robots-k2-dynamic-seed0").mkdir(parents=True)
        (folder / name / "runs" / "gpg-3robots-k2-dynamic-seed0" / "record.json").write_text(record)


def cli_env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """(folder of bad files, {case: result}) after every case of CASES ran through the driver."""
    folder = tmp_path_factory.mktemp("hostile")
    write_bad_files(folder)
    write_bad_checkpoints(folder)
    cases = folder.parent / f"{folder.name}-cases.json"
    cases.write_text(json.dumps({name: argv for name, (argv, _) in CASES.items()}))
    results = folder.parent / f"{folder.name}-results.json"
    proc = subprocess.run(
        [sys.executable, "-c", DRIVER, str(cases), str(results)],
        cwd=folder,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return folder, json.loads(results.read_text())


@pytest.mark.fast
@pytest.mark.parametrize("name", list(CASES))
def test_hostile_input_is_a_one_line_error_that_changes_nothing(sweep, name):
    _, results = sweep
    result, words = results[name], CASES[name][1]
    assert result["rc"] == 2, (result["rc"], result["stderr"][-2000:])
    lines = [line for line in result["stderr"].splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("swarm-sim: error: "), result["stderr"][-2000:]
    for word in words:
        assert word.lower() in lines[0].lower(), (word, lines[0])
    assert result["stdout"] == ""
    assert result["changed"] == [], result["changed"]


@pytest.mark.fast
def test_the_driver_sees_what_a_user_sees(sweep):
    """The same cases through `python -m swarm_sim.cli`: the same line and exit code, one parse error and one later."""
    folder, results = sweep
    for name in ("fly seed 2**64", "scene mesh is a folder"):
        proc = subprocess.run(
            [sys.executable, "-m", "swarm_sim.cli", *CASES[name][0]], cwd=folder, env=cli_env(), capture_output=True, text=True
        )
        assert_user_error(proc, *CASES[name][1])
        assert proc.stderr == results[name]["stderr"]


@pytest.mark.fast
def test_the_user_files_beside_a_refused_scene_are_untouched(sweep):
    folder, _ = sweep
    assert (folder / "m1" / "s.xml").read_text() == "<mujoco/> <!-- the user's own scene -->\n"
    assert (folder / "m2" / "quadrotor.stl").read_text().startswith("solid the user's own mesh")
    assert not (folder / "results").exists() and not (folder / "runs").exists()


def test_scene_keeps_its_own_mesh_and_writes_both_files_or_neither(tmp_path):
    """Beside swarm-sim's own quadrotor.stl (the same bytes) a scene is written and the mesh left as it is; a new
    folder gets both files."""
    from swarm_sim.sim.mesh import mesh_bytes

    (tmp_path / "ours").mkdir()
    (tmp_path / "ours" / "quadrotor.stl").write_bytes(mesh_bytes())
    inode = (tmp_path / "ours" / "quadrotor.stl").stat().st_ino
    assert run_cli("scene", "--robots", "3", "-o", "ours/s.xml", cwd=tmp_path).returncode == 0
    assert (tmp_path / "ours" / "quadrotor.stl").stat().st_ino == inode and (tmp_path / "ours" / "s.xml").is_file()
    (tmp_path / "new").mkdir()
    assert run_cli("scene", "--robots", "3", "-o", "new/s.xml", cwd=tmp_path).returncode == 0
    assert (tmp_path / "new" / "quadrotor.stl").read_bytes() == mesh_bytes()
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["quadrotor.stl", "s.xml"]


def test_fly_json_is_strict_json_even_for_a_lone_drone(tmp_path):
    """One robot has no pair, so no separation: null, never Infinity; distances rounded like the other numbers."""
    proc = run_cli("fly", "--robots", "1", "--controller", "goto", "--duration", "1", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr

    def refuse(constant):
        raise AssertionError(f"non-JSON constant {constant} in --json output")

    out = json.loads(proc.stdout, parse_constant=refuse)
    assert out["min_separation_m"] is None
    assert out["mean_dist_m"] == round(out["mean_dist_m"], 4) and out["mean_dist_m"] > 0


def test_a_diverging_run_stops_with_one_line_and_saves_nothing_of_it(tmp_path):
    """exp(100) overflows float32: the first update's loss is NaN. The run folder stays as it was made (config and
    the update-0 checkpoint: resumable), with no row and no best.msgpack from the NaN update."""
    run = tmp_path / "run"
    proc = run_cli("train", *TINY_TRAIN, "--updates", "2", "--init-log-std", "100", "--no-record", "--out", str(run), timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    errors = [line for line in proc.stderr.splitlines() if "swarm-sim:" in line or "Traceback" in line]
    assert len(errors) == 1 and errors[0].startswith("swarm-sim: error: training diverged at update 1"), proc.stderr[-2000:]
    assert "--init-log-std" in errors[0] and proc.stderr.strip().endswith(errors[0])
    assert sorted(p.name for p in run.iterdir()) == ["checkpoint.msgpack", "config.json", "metrics.jsonl"]
    assert (run / "metrics.jsonl").read_text() == ""
    from swarm_sim.learn import checkpoint

    assert checkpoint.load(run / "checkpoint.msgpack")["update"] == 0
