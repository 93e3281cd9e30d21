"""`swarm-sim eval --suite density` end to end on a tiny suite, and its refusals (flags of the other suite, unknown
names, a missing policy), which leave nothing behind."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path

import pytest

from tests.conftest import ROOT, assert_user_error, run_cli


@pytest.mark.slow
def test_tiny_density_suite_writes_its_results(tmp_path):
    out = tmp_path / "density"
    proc = run_cli(
        "eval", "--suite", "density", "--robots", "4", "--flight-seeds", "2", "--scenarios", "swap,random",
        "--policies", "policies/gcn_3robots.msgpack", "--controllers", "goto,reactive", "--out", str(out), "--no-progress",
        "--compile-cache", "none",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "density suite: 12 flights" in proc.stdout
    res = json.loads((out / "results.json").read_text())
    assert len(res["flights"]) == 3 * 1 * 2 * 2  # flyers x sizes x scenarios x seeds
    assert {f["flyer"] for f in res["flights"]} == {"gcn_3robots", "goto", "reactive"}
    by = {(s["flyer"], s["scenario"], s["robots"]): s for s in res["summary"]}
    # go-to-goal flies the swap straight through the centre: every pair meets there
    assert by[("goto", "swap", 4)]["success_rate"] == 0 and by[("goto", "swap", 4)]["colliding_pairs"] == 6
    assert by[("goto", "swap", 4)]["path_ratio"] == pytest.approx(1.0, abs=0.02)
    assert by[("reactive", "swap", 4)]["share_safe"] == 1.0
    assert [(v["scenario"], v["robots"]) for v in res["verdict"]] == [("swap", 4), ("random", 4)]
    report = (out / "report.md").read_text()
    assert "### swap: 2 seeds per size" in report and "against the reactive rule and ORCA" in report
    for name in res["figures"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (("--suite", "density", "--seeds", "0,1"), ("--seeds", "not a flag of --suite density")),
        (("--suite", "density", "--resume"), ("--resume", "not a flag of --suite density")),
        (("--robots", "16"), ("--robots", "not a flag of --suite matrix")),
        (("--suite", "density", "--coordinator", "auto"), ("--coordinator", "not a flag of --suite density")),
        (("--suite", "density", "--scenarios", "swap,hexagon"), ("unknown scenario 'hexagon'", "swap, random")),
        (("--suite", "density", "--controllers", "learned"), ("unknown controller 'learned'", "goto, reactive, orca")),
        (("--suite", "density", "--policies", "no/such.msgpack"), ("no/such.msgpack does not exist",)),
        (("--suite", "density", "--policies", ","), ("--policies", "comma-separated")),
    ],
)
def test_density_suite_refusals_leave_nothing(tmp_path, args, words):
    out = tmp_path / "r"
    proc = run_cli("eval", *args, "--out", str(out), "--compile-cache", "none")
    assert_user_error(proc, *words)
    assert not out.exists()


def suite_of(*argv: str):
    """The DensitySuite that `swarm-sim eval ARGV` flies."""
    from swarm_sim.cli.eval_flags import eval_request
    from swarm_sim.cli.main import build_parser
    from swarm_sim.experiments.density import suite_of

    r = eval_request(build_parser().parse_args(["eval", *argv]))
    return suite_of(r.suite, r.quick, r.overrides)


@pytest.mark.fast
def test_the_default_policies_are_found_from_any_folder(tmp_path, monkeypatch):
    """The suites' default policies are the shipped ones wherever swarm-sim runs, as fly's default is (#29 row 5)."""
    monkeypatch.chdir(tmp_path)
    for suite, quick in ((s, q) for s in ("density", "robustness") for q in ((), ("--quick",))):
        policies = suite_of("--suite", suite, *quick, "--out", "e1").policies
        assert policies and all(Path(p).is_absolute() and Path(p).is_file() for p in policies), policies
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fast
def test_every_policy_is_checked_before_any_folder_is_made(tmp_path):
    """A file that is no checkpoint, given after a good policy, is refused before the good one flies and before
    --out (or its parent) exists (#29 row 6)."""
    (tmp_path / "notpol.msgpack").write_bytes(b"not a policy")
    good = str(ROOT / "policies" / "gcn_3robots.msgpack")
    proc = run_cli(
        "eval", "--suite", "density", "--quick", "--policies", f"{good},notpol.msgpack", "--out", "newdir2/a",
        "--compile-cache", "none", cwd=tmp_path,
    )  # fmt: skip
    assert_user_error(proc, "notpol.msgpack", "corrupt")
    assert [p.name for p in tmp_path.iterdir()] == ["notpol.msgpack"]


@pytest.mark.slow
def test_sigterm_during_the_flights_leaves_no_results_folder(tmp_path):
    """The results folder is made once the flights are done: a suite stopped while it flies leaves nothing (#29 row 8)."""
    from tests.cli.test_interrupts import EXIT_S, STARTUP_S, spawned, stderr_of, wait_for

    out = tmp_path / "es1"
    argv = ["eval", "--suite", "density", "--robots", "4,8,16", "--flight-seeds", "4", "--controllers", "goto,reactive"]
    with spawned(*argv, "--policies", str(ROOT / "policies" / "gcn_3robots.msgpack"), "--out", str(out), cwd=tmp_path) as proc:
        wait_for(lambda: re.search(r"\| [1-9]\d*/\d+ \[", stderr_of(proc)), proc, STARTUP_S)  # a group flown
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=EXIT_S * 3) == 143, stderr_of(proc)[-2000:]  # the next group may be compiling
        assert stderr_of(proc).strip().splitlines()[-1] == "swarm-sim: interrupted"
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fast
def test_controllers_none_flies_the_learned_policies_only():
    suite = suite_of("--suite", "robustness", "--controllers", "none", "--out", "e1")
    assert suite.controllers == () and suite.policies
