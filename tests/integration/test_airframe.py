"""The airframe's command path against its analytic responses: latency, gain, the actuator's first-order lag and the
second-order stage, alone and in series; what a fixed airframe refuses; the commands a robot observes; the safety
layer in the env."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import AirframeConfig, RandomisationConfig, SwarmConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.learn import acting
from swarm_sim.task import airframe
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import fixed_scenario_fn
from swarm_sim.task.shield import ShieldConfig

CFG = SwarmConfig()
DT = CFG.drone.physics_dt


def env_of(cfg: AirframeConfig, swarm: SwarmConfig = CFG, robots: int = 1) -> SwarmEnv:
    starts = np.stack([2.0 * np.arange(robots), np.zeros(robots)], axis=1)
    return SwarmEnv(robots, fixed_scenario_fn(starts, starts + 50.0), swarm, airframe=cfg)


def velocities(env: SwarmEnv, actions: np.ndarray) -> np.ndarray:
    """The first robot's x velocity after each control step under the actions (T, robots, dim)."""

    def body(state, action):
        nxt = env.step(state, action)
        return nxt, nxt.vel[0, 0]

    return np.asarray(jax.jit(lambda a: jax.lax.scan(body, env.reset(jax.random.PRNGKey(0)), a)[1])(jnp.asarray(actions)))


def step_to(speed: float, steps: int, robots: int = 1) -> np.ndarray:
    """Actions that raise the command to `speed` along x on step 0 and hold it (speed <= dv_max)."""
    actions = np.zeros((steps, robots, 2), np.float32)
    actions[0, :, 0] = speed / CFG.drone.dv_max
    return actions


def euler_lag(setpoints: np.ndarray, tau: float) -> np.ndarray:
    """MuJoCo's Euler step of dv/dt = (u - v) / tau, one setpoint per physics step: v after each."""
    v, out = 0.0, []
    for u in setpoints:
        v = v + DT / tau * (u - v)
        out.append(v)
    return np.asarray(out)


def second_order(t: np.ndarray, damping: float, w: float) -> np.ndarray:
    """Unit step response of y'' + 2 z w y' + w^2 y = w^2 u (z < 1)."""
    wd = w * math.sqrt(1 - damping**2)
    decay = np.exp(-damping * w * t)
    return 1 - decay * (np.cos(wd * t) + damping / math.sqrt(1 - damping**2) * np.sin(wd * t))


def test_latency_holds_each_command_back_by_k_control_steps():
    nominal = velocities(env_of(AirframeConfig()), step_to(0.5, 6))
    for k in (1, 2):
        late = velocities(env_of(AirframeConfig(latency=k)), step_to(0.5, 6))
        np.testing.assert_array_equal(late[:k], 0.0)
        np.testing.assert_allclose(late[k:], nominal[: 6 - k], atol=1e-7)


def test_the_gain_scales_the_steady_state():
    v = velocities(env_of(AirframeConfig(gain=0.8)), step_to(0.5, 40))
    assert v[-1] == pytest.approx(0.8 * 0.5, rel=1e-4)
    assert velocities(env_of(AirframeConfig()), step_to(0.5, 40))[-1] == pytest.approx(0.5, rel=1e-4)


@pytest.mark.parametrize("lag", [0.1, 0.3])
def test_a_lag_is_the_actuator_time_constant(lag):
    v = velocities(env_of(AirframeConfig(lag=lag)), step_to(1.0 * CFG.drone.dv_max, 10))
    substeps = CFG.drone.substeps
    expected = euler_lag(np.full(10 * substeps, CFG.drone.dv_max), lag)[substeps - 1 :: substeps]
    np.testing.assert_allclose(v, expected, rtol=1e-4)


def test_the_second_order_stage_steps_exactly():
    damping, w = 0.5, 12.0
    model = airframe.fixed_model(AirframeConfig(damping=damping, natural_frequency=w), CFG.drone)
    af = model.draw(jax.random.PRNGKey(0), 1, 2)
    out = []
    for _ in range(60):
        y, af = model.shape(af, jnp.array([[1.0, 0.0]]))
        out.append(float(y[0, 0]))
    t = DT * np.arange(1, 61)
    np.testing.assert_allclose(out, second_order(t, damping, w), atol=1e-5)
    assert max(out) == pytest.approx(1 + math.exp(-math.pi * damping / math.sqrt(1 - damping**2)), abs=0.01)  # 16%


@pytest.mark.parametrize("lag", [0.0, 0.02])
def test_the_second_order_stage_drives_the_actuator_in_series(lag):
    """The velocity is the analytic second-order response through the actuator's Euler-stepped lag: the nominal
    0.135 s lag filters most of the overshoot (2%); cut to one physics step (0.02 s: under Euler the actuator then
    follows its setpoint) it keeps all 16%."""
    damping, w, speed = 0.5, 12.0, CFG.drone.dv_max
    v = velocities(env_of(AirframeConfig(damping=damping, natural_frequency=w, lag=lag)), step_to(speed, 12))
    setpoints = speed * second_order(DT * np.arange(1, 61), damping, w)
    expected = euler_lag(setpoints, lag or CFG.drone.tau)[CFG.drone.substeps - 1 :: CFG.drone.substeps]
    np.testing.assert_allclose(v, expected, atol=1e-5)
    assert v.max() > (1.10 if lag else 1.01) * speed  # it overshoots


def test_worlds_without_a_second_order_stage_pass_the_command_unchanged():
    rand = RandomisationConfig(second_order=0.5)
    model = airframe.randomised_model(rand, CFG.drone)
    afs = jax.vmap(lambda k: model.draw(k, 1, 2))(jax.random.split(jax.random.PRNGKey(0), 32))
    shaped = np.asarray(jnp.any(afs.shaping.step != 0, axis=(1, 2)))
    assert 4 < shaped.sum() < 28
    y, _ = jax.vmap(lambda a: model.shape(a, jnp.array([[0.7, -0.2]])))(afs)
    np.testing.assert_allclose(np.asarray(y)[~shaped], np.tile([[0.7, -0.2]], (int((~shaped).sum()), 1, 1)))


def test_the_airframe_refuses_what_it_cannot_fly():
    with pytest.raises(ValueError, match="lag is for the velocity mode"):
        env_of(AirframeConfig(lag=0.2), SwarmConfig(dynamics="quadrotor"))
    with pytest.raises(ValueError, match="not both"):
        SwarmEnv(2, fixed_scenario_fn(np.zeros((2, 2)), np.ones((2, 2))), CFG, randomise=RandomisationConfig(latency=1),
                 airframe=AirframeConfig(latency=1))  # fmt: skip
    for bad in ({"latency": -1}, {"latency": 6}, {"gain": math.inf}, {"damping": math.nan}, {"lag": 5.0}):
        with pytest.raises(ValueError):
            AirframeConfig(**bad)


def test_a_robot_observes_its_last_commands():
    swarm = SwarmConfig(command_history=3)
    env = env_of(AirframeConfig(), swarm)
    assert env.obs_dim == 12
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(state.obs[:, 6:], 0.0)
    step = jax.jit(env.step)
    for a in (0.2, 0.4, -0.6):
        state = step(state, jnp.array([[a, 0.0]]))
    cmds = np.asarray(state.obs[0, 6:]).reshape(3, 2)[:, 0] * CFG.drone.v_max
    np.testing.assert_allclose(cmds, [0.0, 0.3, 0.1], atol=1e-6)  # newest first: 0.1, then 0.3, then 0.0


def test_the_shield_stops_a_head_on_collision_of_go_to_goal():
    starts = np.array([[-3.0, 0.0], [3.0, 0.0]])
    scenario = fixed_scenario_fn(starts, starts[::-1].copy())
    plain = SwarmEnv(2, scenario, CFG)
    guarded = SwarmEnv(2, scenario, CFG, plain.physics, shield=ShieldConfig())
    policy = goto_policy_fn(CFG.drone)
    for env, collided in ((plain, True), (guarded, False)):
        final, _ = jax.jit(lambda e=env: acting.unroll(e, policy, e.reset(jax.random.PRNGKey(0)), jax.random.PRNGKey(1), 80))()
        assert bool(jnp.any(final.contacts.collided_robots())) == collided
    assert float(final.min_separation) > CFG.task.delta
