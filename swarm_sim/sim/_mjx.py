"""Import `mujoco.mjx` once, quietly.

mujoco-mjx prints "Failed to import warp" on stdout when the optional Warp
backend is absent; that would corrupt `--json` output, so the import runs with
stdout captured. Everything else imports mjx from here.
"""

import contextlib
import io

import jax

from swarm_sim.core import interrupts

# SIGINT and SIGTERM are held while mjx imports: it imports trimesh, whose soft imports catch BaseException, so a
# signal arriving then would be swallowed and resurface as an unrelated TypeError instead of stopping the command
# (sim/mesh.py, the other place trimesh comes in, holds them too)
with contextlib.redirect_stdout(io.StringIO()), interrupts.deferred():
    from mujoco import mjx  # noqa: F401

step = jax.jit(mjx.step)
"""`mjx.step(model, data)` as one jitted function for the whole process, which every program that steps drones calls
(under its own vmaps and scans). Tracing MuJoCo's step takes seconds; JAX keeps this function's trace per model
layout and reuses it in each later flight, training or evaluation program of the process, where a bare mjx.step would
be traced again every time. The compiled code is the same: XLA inlines the call."""

__all__ = ["mjx", "step"]
