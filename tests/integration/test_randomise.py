"""Domain randomisation and the dynamics choice in the env: seeded draws, latency, observation noise, physics scales,
and the default env left exactly as it was."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import RandomisationConfig, SwarmConfig, TrainConfig, from_dict, to_dict
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.learn import acting, checkpoint
from swarm_sim.learn.controllers import PAPER_POLICY
from swarm_sim.sim.dynamics import Physical, VelocityDynamics
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import fixed_scenario_fn, training_scenario_fn

CFG = SwarmConfig()
FULL = RandomisationConfig(mass=0.2, time_constant=0.3, latency=2, position_noise=0.05, velocity_noise=0.05)


def rollout(env: SwarmEnv, keys, steps: int, policy=None):
    """(final states, per-step true positions (W, T, N, dim), per-step observations) of worlds from env.reset(key)."""
    policy = policy or goto_policy_fn(env.cfg.drone)

    def one(key):
        return acting.unroll(env, policy, env.reset(key), key, steps, lambda s, a, n: (n.pos, n.obs))

    final, (pos, obs) = jax.jit(jax.vmap(one))(keys)
    return final, np.asarray(pos), np.asarray(obs)


def test_default_env_draws_its_scenario_from_the_reset_key_and_randomises_nothing():
    env = SwarmEnv(4, training_scenario_fn(4), CFG)
    key = jax.random.PRNGKey(3)
    state = jax.jit(env.reset)(key)
    np.testing.assert_array_equal(state.pos, training_scenario_fn(4)(key)[0])
    assert state.airframe == () and state.onboard == ()
    assert not RandomisationConfig().enabled and not TrainConfig().randomise.enabled


def test_randomisation_is_seeded_per_world():
    env = SwarmEnv(3, training_scenario_fn(3), CFG, randomise=FULL)
    keys = jax.random.split(jax.random.PRNGKey(0), 12)
    # traced twice (a draw that did not come from the key would differ between the traces), compiled once: the
    # second finds the first's program in the compilation cache; op by op (eagerly) each took longer than that
    a, b = (jax.jit(jax.vmap(env.reset))(keys) for _ in range(2))
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    mass, tau = np.asarray(a.airframe.physical.mass), np.asarray(a.airframe.physical.time_constant)
    assert len(set(mass.tolist())) == 12 and np.all((mass >= 0.8) & (mass <= 1.2)) and np.all((tau >= 0.7) & (tau <= 1.3))
    assert set(np.asarray(a.airframe.latency).tolist()) == {0, 1, 2}


def test_latency_delays_the_command_by_the_drawn_steps():
    """One action at step 0, none after: the drone starts moving L + 1 steps later, L the world's drawn latency."""
    env = SwarmEnv(1, fixed_scenario_fn(np.zeros((1, 2)), np.ones((1, 2))), CFG, randomise=RandomisationConfig(latency=2))
    keys = jax.random.split(jax.random.PRNGKey(1), 16)

    def kick(state, key):
        return jnp.where(state.t == 0, 1.0, 0.0) * jnp.ones((1, 2))

    final, pos, _ = rollout(env, keys, 6, kick)
    first_move = np.argmax(np.abs(pos[:, :, 0, 0]) > 1e-6, axis=1)  # index of the first step whose result moved
    np.testing.assert_array_equal(first_move, np.asarray(final.airframe.latency))


def test_min_latency_puts_a_delay_in_every_world():
    """Latencies drawn from min_latency..latency: with 1..2 no world is undelayed, and both delays occur."""
    env = SwarmEnv(1, fixed_scenario_fn(np.zeros((1, 2)), np.ones((1, 2))), CFG,
                   randomise=RandomisationConfig(latency=2, min_latency=1))  # fmt: skip
    drawn = np.asarray(jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(3), 64)).airframe.latency)
    assert set(drawn.tolist()) == {1, 2}
    with pytest.raises(ValueError, match="smallest latency"):
        RandomisationConfig(latency=1, min_latency=2)


def test_observation_noise_reaches_the_policy_only():
    """Noisy observations, true positions: the physics, metrics and graph are those of the noiseless env."""
    starts = np.stack([2.0 * np.arange(5), np.zeros(5)], axis=1)
    scenario = fixed_scenario_fn(starts, starts + 0.5)  # goals within goal_clip: the offsets are not saturated
    noisy = SwarmEnv(5, scenario, CFG, randomise=RandomisationConfig(position_noise=0.05, velocity_noise=0.1))
    keys = jax.random.split(jax.random.PRNGKey(2), 16)
    clean_final, clean_pos, clean_obs = rollout(SwarmEnv(5, scenario, CFG), keys, 20)
    final, pos, obs = rollout(noisy, keys, 20)
    np.testing.assert_allclose(pos, clean_pos, atol=1e-6)  # goto reads the true state: the same flight
    offset_noise = (obs - clean_obs)[..., :2] * CFG.task.goal_clip  # goal offsets are divided by goal_clip
    velocity_noise = (obs - clean_obs)[..., 2:4] * CFG.drone.v_max
    assert np.std(offset_noise) == pytest.approx(0.05, rel=0.1)
    assert np.std(velocity_noise) == pytest.approx(0.1, rel=0.1)
    np.testing.assert_array_equal(final.contacts.ever, clean_final.contacts.ever)


def test_physical_scales_change_the_velocity_mode_time_constant():
    """Velocity mode: the actuator gain stays the onboard one, so tau becomes tau x mass scale x time-constant scale."""
    dyn = VelocityDynamics(CFG.drone)
    data, onboard = dyn.init(jnp.zeros((1, 2)), jnp.zeros((1, 2)))
    physical = Physical(mass=jnp.float32(1.2), time_constant=jnp.float32(0.9))
    data, _ = jax.jit(lambda d: dyn.advance(d, onboard, jnp.array([[1.0, 0.0]]), 7, physical))(data)
    tau = CFG.drone.tau * 1.2 * 0.9
    expected = 1 - (1 - CFG.drone.physics_dt / tau) ** 7  # Euler step of dv/dt = (cmd - v) / tau
    assert float(dyn.velocities(data)[0, 0]) == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("dynamics", ["velocity", "quadrotor"])
def test_goto_flies_a_randomised_world_in_either_mode(dynamics):
    starts = np.array([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0]])
    scenario = fixed_scenario_fn(starts, starts + np.array([2.0, 1.0]))
    env = SwarmEnv(3, scenario, SwarmConfig(dynamics=dynamics), randomise=FULL)
    final, pos, _ = rollout(env, jax.random.split(jax.random.PRNGKey(4), 4), 60)
    assert np.all(np.isfinite(pos))
    assert np.all(np.asarray(final.metrics["mean_dist"]) < 0.05)


def test_configs_from_before_the_dynamics_field_load_as_velocity():
    old = to_dict(SwarmConfig())
    del old["dynamics"], old["quadrotor"]
    assert from_dict(SwarmConfig, old) == SwarmConfig()
    old_train = to_dict(TrainConfig())
    del old_train["randomise"]
    assert from_dict(TrainConfig, old_train).randomise == RandomisationConfig()
    blob = checkpoint.load(PAPER_POLICY)  # written before either field existed
    assert blob["swarm"].dynamics == "velocity" and not blob["train"].randomise.enabled
    with pytest.raises(ValueError):
        from_dict(TrainConfig, {**to_dict(TrainConfig()), "randomise": {"latency": 3}})


def test_an_env_refuses_dynamics_of_another_mode():
    with pytest.raises(ValueError, match="dynamics"):
        SwarmEnv(2, training_scenario_fn(2), dataclasses.replace(CFG, dynamics="quadrotor"), VelocityDynamics(CFG.drone))
