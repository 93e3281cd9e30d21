"""The quadrotor controller's pure pieces (frames, attitude error, hover equilibrium) and the new flag parsers."""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from swarm_sim.cli import argtypes
from swarm_sim.config import DYNAMICS, DroneConfig, QuadrotorConfig, RandomisationConfig, SwarmConfig
from swarm_sim.sim import quadrotor

DRONE, QUAD = DroneConfig(), QuadrotorConfig()


def random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_body_axes_are_mujocos_rotation_matrix():
    quats = random_quats(16)
    b1, b2, b3 = (np.asarray(a) for a in quadrotor.body_axes(jnp.asarray(quats)))
    for i, q in enumerate(quats):
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(np.stack([b1[i], b2[i], b3[i]], axis=1), mat.reshape(3, 3), atol=1e-6)


def test_attitude_error_vanishes_at_the_desired_attitude_and_points_back_to_it():
    level = jnp.array([[1.0, 0.0, 0.0, 0.0]])
    up = jnp.array([[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(quadrotor._attitude_error(up, quadrotor.body_axes(level)), 0.0, atol=1e-7)
    # rolled by +0.2 rad about x while level is desired: the error is +0.2-ish about x, so the command rolls back
    rolled = jnp.array([[np.cos(0.1), np.sin(0.1), 0.0, 0.0]])
    err = np.asarray(quadrotor._attitude_error(up, quadrotor.body_axes(rolled)))[0]
    assert err[0] == pytest.approx(np.sin(0.2), rel=1e-5) and abs(err[1]) < 1e-7 and abs(err[2]) < 1e-7
    # yawed by 0.1 rad: a pure yaw error
    yawed = jnp.array([[np.cos(0.05), 0.0, 0.0, np.sin(0.05)]])
    err = np.asarray(quadrotor._attitude_error(up, quadrotor.body_axes(yawed)))[0]
    assert err[2] == pytest.approx(np.sin(0.1), rel=1e-5) and np.allclose(err[:2], 0.0, atol=1e-7)


def test_hovering_drone_commanded_to_hover_gets_hover_thrust_and_keeps_its_state():
    control = quadrotor.controller_fn(DRONE, QUAD)
    qpos = jnp.array([[1.0, 2.0, DRONE.altitude, 1.0, 0.0, 0.0, 0.0]])
    hover = quadrotor.hover_thrust(DRONE)
    onboard = quadrotor.init_onboard(jnp.zeros((1, 2)), jnp.full((1, 4), hover))
    thrusts, nxt = jax.jit(control)(qpos, jnp.zeros((1, 6)), jnp.zeros((1, 2)), onboard)
    np.testing.assert_allclose(thrusts, hover, rtol=1e-5)
    for a, b in zip(jax.tree_util.tree_leaves(nxt), jax.tree_util.tree_leaves(onboard), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-9)


def test_configs_check_their_values():
    assert SwarmConfig().dynamics == DYNAMICS[0] == "velocity"
    with pytest.raises(ValueError):
        SwarmConfig(dynamics="helicopter")
    for bad in ({"mass": 1.0}, {"time_constant": -0.1}, {"latency": 3}, {"position_noise": float("nan")}):
        with pytest.raises(ValueError):
            RandomisationConfig(**bad)
    assert not RandomisationConfig().enabled and RandomisationConfig(latency=1).enabled
    assert RandomisationConfig(mass=0.1).physical and not RandomisationConfig(velocity_noise=0.1).physical


def test_range_parsers():
    below_one = argtypes.float_in(0.0, 1.0, include_high=False)
    assert below_one("0") == 0.0 and below_one("0.99") == 0.99
    for bad in ("1", "-0.1", "nan", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            below_one(bad)
    assert argtypes.fraction("1") == 1.0
    latency = argtypes.int_in(0, 2)
    assert [latency(t) for t in ("0", "2")] == [0, 2]
    for bad in ("3", "-1", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError):
            latency(bad)
