"""`fly --controller orca` through the command line, and a one-line error when its package does not import."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT, assert_user_error, run_cli


def test_fly_orca_json():
    proc = run_cli("fly", "--robots", "5", "--formation", "line", "--controller", "orca", "--json", "--duration", "3")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["controller"] == "orca" and out["robots"] == 5


@pytest.mark.fast
def test_orca_without_its_package_is_a_one_line_error(tmp_path):
    (tmp_path / "pyrvo.py").write_text("raise ImportError('simulated: no compatible binary')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    proc = subprocess.run(
        [sys.executable, "-m", "swarm_sim.cli", "fly", "--robots", "3", "--controller", "orca"],
        cwd=ROOT, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert_user_error(proc, "pyrvo", "pip install")
