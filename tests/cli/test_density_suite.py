"""`swarm-sim eval --suite density` end to end on a tiny suite, and its refusals (flags of the other suite, unknown
names, a missing policy), which leave nothing behind."""

from __future__ import annotations

import json

import pytest

from tests.conftest import assert_user_error, run_cli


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
        (("--suite", "density", "--controllers", "gcn"), ("unknown controller 'gcn'", "goto, reactive, orca")),
        (("--suite", "density", "--policies", "no/such.msgpack"), ("no/such.msgpack does not exist",)),
        (("--suite", "density", "--policies", ","), ("--policies", "comma-separated")),
    ],
)
def test_density_suite_refusals_leave_nothing(tmp_path, args, words):
    out = tmp_path / "r"
    proc = run_cli("eval", *args, "--out", str(out), "--compile-cache", "none")
    assert_user_error(proc, *words)
    assert not out.exists()
