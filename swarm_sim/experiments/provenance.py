"""Where the numbers came from: the machine, the code version, the machine each training run trained on, and
JAX's persistent compilation cache (which changes wall times, never numbers).

JAX and MuJoCo are imported inside the functions that need them.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from swarm_sim.core.errors import UserError


def machine_info() -> dict[str, Any]:
    import jax
    import mujoco

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "jax_devices": [f"{d.platform}:{getattr(d, 'device_kind', '')}:{d.id}" for d in jax.devices()],
    }


def code_version() -> dict[str, Any]:
    """The swarm-sim version and git commit the numbers came from (read-only git; None outside a checkout)."""
    import subprocess

    import swarm_sim

    root = Path(__file__).resolve().parents[2]

    def git(*cmd: str) -> str | None:
        try:
            proc = subprocess.run(["git", *cmd], cwd=root, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return proc.stdout.strip() if proc.returncode == 0 else None

    status = git("status", "--porcelain", "--untracked-files=no")
    return {
        "version": swarm_sim.__version__,
        "commit": git("rev-parse", "HEAD"),
        "local_changes": bool(status) if status is not None else None,
    }


def training_machine() -> str:
    """Where a run trained (runs reused by --resume may come from another machine), from machine_info:
    host CPUs and the JAX devices' platform:kind."""
    info = machine_info()
    kinds = ", ".join(dict.fromkeys(d.rsplit(":", 1)[0] for d in info["jax_devices"]))
    return f"{info['cpu_count']} CPUs, {len(info['jax_devices'])} x {kinds}"


def training_machines(runs: list[dict]) -> str:
    """'<machine> (n runs); ...' over the runs, 'not recorded' for runs written before records held it."""
    from collections import Counter

    counts = Counter(r.get("machine", "not recorded") for r in runs)
    return "; ".join(f"{k} ({v} runs)" for k, v in counts.items())


def enable_compile_cache(folder: str, create: bool = True) -> str | None:
    """Turn on JAX's persistent compilation cache (compiled programs only; numbers are unaffected). The folder is
    created and a file written and removed in it first: JAX would otherwise skip an unwritable cache silently.

    Without `create` (a process that writes nothing) only a folder that already exists is used, neither created nor
    probed (JAX itself writes cache entries from process 0 only).

    Off on the CPU backend (returns None; the folder is still checked): XLA:CPU rejects every cached program it wrote
    itself, because tuning flags (+prefer-no-gather) count as machine features (openxla/xla#44565), and logs a page of
    errors per load, so the cache only costs time and noise there.
    """
    if folder.lower() == "none":
        return None
    import tempfile

    path = Path(folder).expanduser()
    if not create and not path.is_dir():
        return None
    if create:
        try:
            path.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path, prefix=".swarm-sim-probe."):
                pass
        except OSError as exc:
            raise UserError(f"cannot use compile cache {path} ({exc.strerror}): pass --compile-cache DIR or none") from None
    import jax

    if jax.default_backend() == "cpu":
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return str(path)
