"""The safety layer: on random states its filtered command satisfies every barrier constraint (a property test over
seeds), leaves commands that already do alone and stays inside the velocity box (in the env:
tests/integration/test_airframe.py)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import SwarmConfig
from swarm_sim.task import shield
from swarm_sim.task.metrics import pairwise_distances

CFG = SwarmConfig()
SHIELD = shield.ShieldConfig()
DISTANCE = CFG.task.delta + SHIELD.margin


def random_state(seed: int, robots: int = 24, dim: int = 2):
    """Positions at least DISTANCE apart (every barrier h >= 0), some pairs just outside it, and random commands."""
    rng = np.random.default_rng(seed)
    pos = []
    while len(pos) < robots:
        p = rng.uniform(-2.0, 2.0, dim)
        if all(np.linalg.norm(p - q) >= DISTANCE for q in pos):
            pos.append(p)
    return jnp.asarray(np.array(pos), jnp.float32), jnp.asarray(rng.uniform(-1.5, 1.5, (robots, dim)), jnp.float32)


def filtered(pos, cmd):
    nbr, valid = shield.nearest(pairwise_distances(pos), SHIELD.neighbours)
    normals, bounds = shield.constraints(pos, nbr, valid, DISTANCE, SHIELD)
    return shield.shield_fn(SHIELD, CFG.task.delta, CFG.drone.v_max)(cmd, pos, nbr, valid), normals, bounds


@pytest.mark.parametrize("seed", range(12))
def test_the_filtered_command_satisfies_every_constraint(seed):
    pos, cmd = random_state(seed, dim=2 + seed % 2)
    u, normals, bounds = filtered(pos, cmd)
    along = np.einsum("nkd,nd->nk", np.asarray(normals), np.asarray(u))
    assert np.all(along >= np.asarray(bounds) - 1e-5)
    assert np.all(np.abs(np.asarray(u)) <= CFG.drone.v_max + 1e-6)
    # the raw commands break some constraints: the property is not met by doing nothing
    raw = np.einsum("nkd,nd->nk", np.asarray(normals), np.clip(np.asarray(cmd), -1, 1))
    assert np.any(raw < np.asarray(bounds) - 1e-3)


def test_a_safe_command_passes_unchanged():
    """A command that satisfies every constraint (the filter's own output) comes out as it went in."""
    pos, cmd = random_state(3)
    safe, _, _ = filtered(pos, cmd)
    again, _, _ = filtered(pos, safe)
    np.testing.assert_allclose(np.asarray(again), np.asarray(safe), atol=1e-6)
    assert not np.allclose(np.asarray(safe), np.clip(np.asarray(cmd), -1, 1))  # the first pass did change some
