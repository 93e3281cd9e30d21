"""Regression guards. The jax 0.10.2 deadlock: a lax.scan over a vmapped mjx.step hung (all threads
waiting on a futex) at 11 robots x 64 worlds on a 2-core CPU. Run that program in a subprocess with a
timeout so a hang fails the test instead of stalling CI."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from tests.conftest import ROOT, subprocess_env

PROGRAM = textwrap.dedent(
    """
    import jax, jax.numpy as jnp
    from swarm_sim.sim._mjx import mjx
    from swarm_sim.sim.scene import compile_model
    from swarm_sim.sim import physics as sim
    from swarm_sim.config import DroneConfig
    m = compile_model(11)
    mx = mjx.put_model(m)
    d = jax.vmap(lambda _: mjx.make_data(mx))(jnp.arange(64))
    d = d.replace(ctrl=jnp.full((64, m.nu), 0.5))
    body = lambda d, _: (jax.vmap(mjx.step, in_axes=(None, 0))(mx, d), None)
    out = jax.jit(lambda d: jax.lax.scan(body, d, None, length=50)[0])(d)
    out = jax.jit(lambda d: jax.lax.fori_loop(0, 20, lambda i, d: jax.vmap(mjx.step, in_axes=(None, 0))(mx, d), d))(out)
    # the blocks engine: the same loop shape over 11 x 64 one-drone blocks
    drone = DroneConfig()
    _, bx = sim.drone_block_model(drone)
    data = sim.init_blocks(bx, drone, jnp.zeros((704, 2)), jnp.zeros((704, 2)))
    data = jax.jit(lambda d: sim.step_blocks(bx, d, jnp.full((704, 2), 0.5), 50))(data)
    assert bool(jnp.all(jnp.isfinite(out.qpos))) and bool(jnp.all(jnp.isfinite(data.qpos)))
    print("OK", jax.__version__)
    """
)


@pytest.mark.slow
def test_scan_over_vmapped_mjx_step_does_not_hang():
    try:
        proc = subprocess.run(
            [sys.executable, "-c", PROGRAM], cwd=ROOT, env=subprocess_env(), capture_output=True, text=True, timeout=300
        )
    except subprocess.TimeoutExpired:
        pytest.fail("lax.scan over vmapped mjx.step (11 robots x 64 worlds) hung for 300 s: check the jax pin")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "OK" in proc.stdout
