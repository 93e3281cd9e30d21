"""The safety layer as part of a learned policy (`train --shield`): its training worlds filter every command, the
checkpoint records it, and every flight of that policy flies with it; the goal-precision term of the per-robot reward."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import PolicyConfig, SwarmConfig, TaskConfig, TrainConfig
from swarm_sim.learn import checkpoint
from swarm_sim.learn.controllers import flight_shield
from swarm_sim.learn.networks import init_params, make_policy
from swarm_sim.task import rewards
from swarm_sim.task.shield import ShieldConfig


def saved(tmp_path, train: TrainConfig, name: str = "p.msgpack"):
    pc = PolicyConfig(hidden=(4,))
    params = init_params(make_policy(pc, 2), jax.random.PRNGKey(0), 6)
    return checkpoint.save(tmp_path / name, params=params, policy=pc, swarm=SwarmConfig(), train=train)


def test_a_shield_trained_policy_flies_with_its_shield(tmp_path):
    trained = saved(tmp_path, TrainConfig(shield=True))
    assert checkpoint.load(trained)["train"].shield
    assert flight_shield("learned", trained, None) == ShieldConfig()
    asked = ShieldConfig(margin=0.3)
    assert flight_shield("learned", trained, asked) is asked  # what the flight asks for wins
    assert flight_shield("learned", saved(tmp_path, TrainConfig(), "bare.msgpack"), None) is None  # trained without one: none
    assert flight_shield("orca", None, None) is None and flight_shield("goto", None, asked) is asked


def test_training_envs_filter_every_command_with_the_shield():
    from swarm_sim.learn.agents.common import training_envs

    tc = TrainConfig(robots=3, shield=True)
    train_env, test_env = training_envs(tc, SwarmConfig())
    assert train_env.shield == ShieldConfig() and test_env.shield == ShieldConfig()
    bare_env, _ = training_envs(dataclasses.replace(tc, shield=False), SwarmConfig())
    assert bare_env.shield is None


class _State:
    def __init__(self, pos, goals, vel):
        self.pos, self.goals, self.vel = jnp.asarray(pos), jnp.asarray(goals), jnp.asarray(vel)
        self.obstacles = ()  # EnvState's value in a world without obstacles


@pytest.mark.parametrize("precision", [0.5, 2.0])
def test_goal_precision_charges_the_distance_within_epsilon_only(precision):
    """Robots resting 0.1 m off (inside epsilon) pay precision x 0.1 / epsilon a step; one 1 m off pays nothing more."""
    goals = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    pos = goals + np.array([[0.1, 0.0], [0.0, 0.0], [1.0, 0.0]])
    state = _State(pos, goals, np.zeros_like(pos))
    plain = rewards.per_robot_reward_fn(SwarmConfig())(state, None, state)
    task = dataclasses.replace(TaskConfig(), goal_precision=precision)
    charged = rewards.per_robot_reward_fn(SwarmConfig(task=task))(state, None, state)
    np.testing.assert_allclose(plain - charged, [precision * 0.1 / task.epsilon, 0.0, 0.0], rtol=1e-5, atol=1e-7)
