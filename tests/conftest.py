"""Shared helpers for the tests."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"


def pytest_configure(config):
    """A persistent compilation cache for this test process and every process it starts, one per xdist worker, made
    empty here and deleted at the end: a program compiled once (the 11-robot flight, the 3-robot training step) is
    read back by later tests and their subprocesses instead of compiled again. It changes wall time, never results
    (an entry is the executable of the same program). A worker runs one test at a time, so no two processes write
    one entry at once; tests that start processes side by side turn it off (`NO_CACHE`)."""
    worker = getattr(config, "workerinput", {}).get("workerid", "main")
    config.swarm_sim_cache = tempfile.mkdtemp(prefix=f"swarm-sim-test-cache-{worker}-")
    os.environ[CACHE_ENV] = config.swarm_sim_cache
    import jax  # noqa: PLC0415  (after the variable is set: jax reads it when imported)

    jax.config.update("jax_compilation_cache_dir", config.swarm_sim_cache)


def pytest_unconfigure(config):
    shutil.rmtree(getattr(config, "swarm_sim_cache", ""), ignore_errors=True)


NO_CACHE = {"JAX_ENABLE_COMPILATION_CACHE": "false"}
"""The environment entries that turn the test cache off in a process (for processes run side by side)."""


def subprocess_env(**extra: str) -> dict[str, str]:
    """The environment of a child Python: it imports this checkout's swarm_sim (ROOT first on PYTHONPATH), whatever
    the working folder or an installed copy."""
    path = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return dict(os.environ, PYTHONPATH=path, PYTHONUNBUFFERED="1", **extra)


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 600, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """Run `swarm-sim ARGS` as a user would, in a subprocess (`env`: extra environment variables)."""
    env = subprocess_env(**(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "swarm_sim.cli", *args],
        cwd=cwd or ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def assert_user_error(proc: subprocess.CompletedProcess, *words: str) -> None:
    """Exit code 2, exactly one line on stderr naming the problem, and no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("swarm-sim: error:"), lines[0]
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])


@pytest.fixture
def cli():
    return run_cli
