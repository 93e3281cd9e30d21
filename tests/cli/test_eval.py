"""`swarm-sim eval`'s refusals and help: the parser's own messages exactly, and the checks past the parser (a folder
with results, a file or unmakeable --out, PPO minibatches beyond the batch) leave nothing behind."""

from __future__ import annotations

import re

import pytest

from swarm_sim.config import FORMATIONS
from swarm_sim.experiments import matrix
from tests.conftest import assert_user_error, run_cli

HELP = "(see 'swarm-sim eval --help')"


@pytest.mark.fast
@pytest.mark.parametrize(
    "flag, value, message",
    [
        (
            "--formations",
            "hexagon",
            f"expected comma-separated names from {', '.join(FORMATIONS)}, got 'hexagon'",
        ),
        ("--seeds", "x", "expected comma-separated integers, got 'x'"),
        ("--seeds", "-1", "expected comma-separated integers from 0 to 2147483647, got '-1'"),
    ],
)
def test_bad_flag_values_are_refused_by_the_parser(tmp_path, flag, value, message):
    out = tmp_path / "a"
    proc = run_cli("eval", flag, value, "--out", str(out))
    assert_user_error(proc)
    assert proc.stderr == f"swarm-sim: error: argument {flag}: {message} {HELP}\n"
    assert not out.exists()


@pytest.mark.fast
def test_eval_refuses_bad_input_past_the_parser(tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "report.md").write_text("old")
    assert_user_error(run_cli("eval", "--quick", "--out", str(full)), "not empty", "--resume")
    assert [p.name for p in full.iterdir()] == ["report.md"] and (full / "report.md").read_text() == "old"
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert_user_error(run_cli("eval", "--quick", "--out", str(a_file)), "is a file")
    assert_user_error(run_cli("eval", "--quick", "--out", str(a_file / "sub")), "cannot create results folder")
    assert a_file.read_text() == "x"
    # the matrix is checked before the results folder is made
    proc = run_cli("eval", "--quick", "--worlds", "1", "--horizon", "2", "--ppo-minibatches", "4", "--out", str(tmp_path / "c"))
    assert_user_error(proc, "--ppo-minibatches 4 exceeds the 2 samples per batch")
    assert not (tmp_path / "c").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "full"]


@pytest.mark.fast
def test_help_states_the_matrix_sizes():
    proc = run_cli("eval", "--help")
    assert proc.returncode == 0
    text = re.sub(r"\s+", " ", proc.stdout)
    full = matrix.Matrix(mode="full", **matrix.FULL)
    assert f"Full matrix (default): {len(matrix.training_runs(full))} training runs of 400 updates x 256 worlds" in text
    assert "--quick" in text and "--transfer-robots" in text
