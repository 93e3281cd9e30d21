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
TEST_XLA_FLAGS = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true --xla_cpu_use_fusion_emitters=false"
"""XLA's cheap CPU code generation: programs compile in about two thirds of the time. Every number the tests pin is
the same with it (`tools/dev/golden.py check` under these flags prints 'as recorded'), so every test runs with it."""
TEST_JAX_ENV = {
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",  # cache every program, not only those that took 1 s or more
    # XLA's C++ logs off but fatal ones: loading a cached program logs "Assume version compatibility" (a warning), and
    # on CPUs whose tuning features XLA writes into the entry (AMD Zen 4: +prefer-no-gather) a 2.5 kB error line per
    # program that claims the host lacks them. They would stand beside the one line a refused command prints.
    "TF_CPP_MIN_LOG_LEVEL": "3",
}


def pytest_configure(config):
    """A persistent compilation cache for this test process and every process it starts, one per xdist worker, made
    empty here and deleted at the end: a program compiled once (the 11-robot flight, the 3-robot training step) is
    read back by later tests and their subprocesses instead of compiled again. It changes wall time, never results
    (an entry is the executable of the same program). A worker runs one test at a time, so no two processes write
    one entry at once (JAX writes entries without a lock unless it also evicts, and its eviction rereads every entry
    on every write); tests that start processes side by side turn it off (`NO_CACHE`)."""
    worker = getattr(config, "workerinput", {}).get("workerid", "main")
    config.swarm_sim_cache = tempfile.mkdtemp(prefix=f"swarm-sim-test-cache-{worker}-")
    os.environ[CACHE_ENV] = config.swarm_sim_cache
    flags = os.environ.get("XLA_FLAGS", "")
    if TEST_XLA_FLAGS not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {TEST_XLA_FLAGS}".strip()
    os.environ.update(TEST_JAX_ENV)
    import jax  # noqa: PLC0415  (after the variables are set: jax reads them when imported)

    jax.config.update("jax_compilation_cache_dir", config.swarm_sim_cache)


SHARED_FIXTURE_MODULES = {
    "tests/integration/test_eval.py",  # the tiny eval matrix (about 90 s)
    "tests/integration/test_record.py",
    "tests/integration/test_video.py",
    "tests/integration/test_sparse_env.py",
    "tests/cli/test_hostile_inputs.py",
    "tests/cli/test_record.py",
    "tests/cli/test_view_process.py",
}
"""Modules whose module-scoped fixture is worth building once: xdist sends all their tests to one worker."""


@pytest.hookimpl(optionalhook=True)  # xdist's hook: `-p no:xdist` runs without it
def pytest_xdist_make_scheduler(config, log):
    """Load balancing test by test, except that each of SHARED_FIXTURE_MODULES goes whole to one worker (and those go
    first, the largest first). pytest-xdist's own `xdist_group` marks do nothing under pytest 9: the node ids they
    rewrite are no longer what pytest reads."""
    from xdist.scheduler import LoadScopeScheduling

    class SharedFixtureScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            module = nodeid.split("::", 1)[0]
            return module if module in SHARED_FIXTURE_MODULES else nodeid

    return SharedFixtureScheduling(config, log)


def pytest_collection_modifyitems(config, items):
    """The fast tier (`-m fast`): every test in tests/unit (pure functions and small programs), and the tests elsewhere
    marked `fast` themselves (the CLI's parsing and refusals, through main(argv) in this process). Then the order."""
    unit = ROOT / "tests" / "unit"
    for item in items:
        if unit in item.path.parents:
            item.add_marker(pytest.mark.fast)
    # the slow tests first (a stable sort): xdist hands out tests in this order, so the longest ones do not start last
    # and leave one worker running alone at the end
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_unconfigure(config):
    shutil.rmtree(getattr(config, "swarm_sim_cache", ""), ignore_errors=True)


NO_CACHE = {"JAX_ENABLE_COMPILATION_CACHE": "false"}
"""The environment entries that turn the test cache off in a process (for processes run side by side)."""


def subprocess_env(**extra: str) -> dict[str, str]:
    """The environment of a child Python: it imports this checkout's swarm_sim (ROOT first on PYTHONPATH), whatever
    the working folder or an installed copy; XLA_FLAGS given in `extra` are added to the test session's."""
    path = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    if "XLA_FLAGS" in extra:
        extra = dict(extra, XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} {extra['XLA_FLAGS']}".strip())
    return dict(os.environ, PYTHONPATH=path, PYTHONUNBUFFERED="1", **extra)


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 600, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """`swarm-sim ARGS` through the CLI's `main(argv)` in this test process (`in_process`), or in a subprocess as a
    user runs it when `env` (extra environment variables, read when a process starts) is given (`run_process`)."""
    if env is not None:
        return run_process(*args, cwd=cwd, timeout=timeout, env=env)
    return in_process(*args, cwd=cwd)


def run_process(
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


def in_process(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """`swarm-sim ARGS` through `swarm_sim.cli.main(argv)` here: its exit code and what it printed on sys.stdout and
    sys.stderr, with the working folder, sys.argv and the SIGTERM handler (`main` installs its own) put back after.
    It compiles in this process, so the programs of earlier tests are reused. What it cannot see: output that
    bypasses sys.stderr (XLA's C++ logging) and warnings, which pytest collects; a handful of tests run the real
    process (`run_process`, `python -m swarm_sim.cli` in test_cli, test_hostile_inputs, test_interrupts)."""
    import contextlib
    import io
    import signal

    from swarm_sim.cli.main import main

    out, err, here, argv = io.StringIO(), io.StringIO(), os.getcwd(), sys.argv
    handler = signal.getsignal(signal.SIGTERM)
    try:
        os.chdir(cwd or ROOT)
        sys.argv = ["swarm-sim", *args]
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse's errors and --help
                code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    finally:
        os.chdir(here)
        sys.argv = argv
        signal.signal(signal.SIGTERM, handler)
    return subprocess.CompletedProcess(["swarm-sim", *args], code, out.getvalue(), err.getvalue())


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
