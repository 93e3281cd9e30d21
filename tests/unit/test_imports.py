"""Importing swarm-sim touches no JAX device: a multi-process run (`train --coordinator`) must call
jax.distributed.initialize before the first device exists, and a module-level array made one at import (the
coordinator then never listened and every process waited out its timeout)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from tests.conftest import ROOT

IMPORT_EVERYTHING = textwrap.dedent(
    """
    import importlib, pkgutil
    import jax._src.xla_bridge as xla_bridge
    import swarm_sim
    names = [m.name for m in pkgutil.walk_packages(swarm_sim.__path__, "swarm_sim.") if not m.name.endswith("__main__")]
    for name in names:
        importlib.import_module(name)
        assert not xla_bridge._backends, f"importing {name} made a JAX device"
    print(len(names))
    """
)


def test_importing_every_module_makes_no_jax_device():
    proc = subprocess.run([sys.executable, "-c", IMPORT_EVERYTHING], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout.split()[-1]) > 50  # every module was imported, not none
