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


@pytest.mark.parametrize("seed", range(4))
def test_the_barrier_shortfall_is_zero_exactly_where_the_shield_would_pass_a_command(seed):
    """shortfall, the barrier loss's term, vanishes on the filter's output and is positive for a robot whose raw
    command breaks one of its constraints; a gradient step on it moves the commands toward the constraints."""
    import jax

    pos, cmd = random_state(seed)
    safe, normals, bounds = filtered(pos, cmd)
    barriers = shield.Barriers(cmd=jnp.zeros_like(cmd), normals=normals, bounds=bounds)
    np.testing.assert_allclose(np.asarray(shield.shortfall(safe, barriers)), 0.0, atol=1e-8)
    raw = jnp.clip(cmd, -1, 1)
    broken = np.any(np.einsum("nkd,nd->nk", np.asarray(normals), np.asarray(raw)) < np.asarray(bounds), axis=1)
    short = np.asarray(shield.shortfall(raw, barriers))
    assert broken.any() and np.all((short > 0) == broken)
    total = lambda u: jnp.sum(shield.shortfall(u, barriers))  # noqa: E731
    grad = jax.grad(total)(raw)
    assert np.all(np.isfinite(np.asarray(grad)))  # the -inf bounds of unused slots give no gradient
    assert float(total(raw - 0.1 * grad)) < float(total(raw))


def test_barrier_fn_reads_the_state_the_env_keeps():
    """barrier_fn builds the same constraints as the shield over the state's positions, and carries its command."""
    from types import SimpleNamespace

    pos, cmd = random_state(5)
    state = SimpleNamespace(pos=pos, cmd=cmd)
    nearest = lambda s, k: shield.nearest(pairwise_distances(s.pos), k)  # noqa: E731
    barriers = shield.barrier_fn(SHIELD, CFG.task.delta, nearest)(state)
    _, normals, bounds = filtered(pos, cmd)
    np.testing.assert_array_equal(np.asarray(barriers.normals), np.asarray(normals))
    np.testing.assert_array_equal(np.asarray(barriers.bounds), np.asarray(bounds))
    np.testing.assert_array_equal(np.asarray(barriers.cmd), np.asarray(cmd))


def test_a_delay_aware_barrier_takes_the_constraints_where_the_commands_in_flight_carry_the_robots():
    """in_flight sums the pending commands that reach the airframe before a new one (its latency, times its gain),
    and barrier_fn with `ahead` builds the shield's constraints at the positions they lead to."""
    from types import SimpleNamespace

    from swarm_sim.config import AirframeConfig
    from swarm_sim.task import airframe

    model = airframe.fixed_model(AirframeConfig(latency=2, gain=0.9), CFG.drone)
    af = model.draw(jnp.zeros(2, jnp.uint32), robots=24, dim=2)
    rng = np.random.default_rng(0)
    pending = jnp.asarray(rng.uniform(-1, 1, af.pending.shape), jnp.float32)  # (2, 24, 2): issued 1 and 2 steps ago
    dt = CFG.drone.control_dt
    af = af.replace(pending=pending)
    np.testing.assert_allclose(model.in_flight(af, dt), 0.9 * dt * (pending[0] + pending[1]), rtol=1e-6)
    np.testing.assert_allclose(model.in_flight(af.replace(latency=jnp.int32(1)), dt), 0.9 * dt * pending[0], rtol=1e-6)
    nominal = airframe.fixed_model(AirframeConfig(gain=0.9), CFG.drone)
    np.testing.assert_array_equal(nominal.in_flight(nominal.draw(jnp.zeros(2, jnp.uint32), 24, 2), dt), 0.0)

    pos, cmd = random_state(7)
    state = SimpleNamespace(pos=pos, cmd=cmd, airframe=af)
    nearest = lambda s, k: shield.nearest(pairwise_distances(s.pos), k)  # noqa: E731
    ahead = lambda s: model.in_flight(s.airframe, dt)  # noqa: E731
    barriers = shield.barrier_fn(SHIELD, CFG.task.delta, nearest, ahead)(state)
    nbr, valid = nearest(state, SHIELD.neighbours)
    normals, bounds = shield.constraints(pos + ahead(state), nbr, valid, DISTANCE, SHIELD)
    np.testing.assert_array_equal(np.asarray(barriers.bounds), np.asarray(bounds))
    np.testing.assert_array_equal(np.asarray(barriers.normals), np.asarray(normals))
    assert not np.allclose(np.asarray(bounds), np.asarray(shield.barrier_fn(SHIELD, CFG.task.delta, nearest)(state).bounds))
