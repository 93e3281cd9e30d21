"""swarm_sim.interop's pure pieces: settings read into the project's configs, spaces, agent names, and the one
sentence every bad action or setting gets."""

from __future__ import annotations

import importlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim import interop
from swarm_sim.config import GraphConfig, SwarmConfig, TrainConfig
from swarm_sim.interop.jax_env import agent_names, stack_actions
from swarm_sim.interop.task import build_task

AGENTS = agent_names(3)


def test_agents_are_named_in_robot_order():
    env = interop.jax_env(robots=4)
    assert env.agents == ("drone_0", "drone_1", "drone_2", "drone_3")
    assert env.num_agents == 4
    rows = jnp.arange(8.0).reshape(4, 2)
    assert np.array_equal(env.stacked(env.per_agent(rows)), rows)


def test_settings_go_to_the_project_configs():
    task = build_task(4, horizon=7, graph=GraphConfig(k=3), dynamics="quadrotor", collision_margin=0.1)
    assert (task.robots, task.horizon, task.train.collision_margin) == (4, 7, 0.1)
    assert task.env.cfg.graph.k == 3 and task.env.cfg.dynamics == "quadrotor"
    assert task.env.cfg.task.delta == pytest.approx(SwarmConfig().task.delta + 0.1)  # the training env's margin
    assert build_task(4, test_time=True).env.cfg.task.delta == SwarmConfig().task.delta
    assert task.train.reward == "per_robot" and build_task(3, reward="team").train.reward == "team"
    assert build_task().robots == TrainConfig().robots


def test_spaces_follow_the_observation_and_action_definitions():
    closing = GraphConfig(closing_velocity=True)
    plain = interop.jax_env(robots=3)
    wide = interop.jax_env(robots=3, graph=closing, command_history=2)
    assert plain.observation_space("drone_0").shape == (SwarmConfig().obs_dim,)
    assert wide.observation_space("drone_1").shape == (SwarmConfig(graph=closing, command_history=2).obs_dim,)
    assert wide.observation_space("drone_1").shape[0] > plain.observation_space("drone_0").shape[0]
    box = plain.action_space("drone_2")
    assert box.shape == (SwarmConfig().drone.dim,) and (box.low, box.high) == (-1.0, 1.0)
    draws = box.sample(jax.random.PRNGKey(0))
    assert draws.shape == box.shape and bool(jnp.all(jnp.abs(draws) <= 1.0))


def test_a_formation_fixes_the_layout_and_the_episode_length():
    task = build_task(4, "swap", spacing=1.5)
    starts_a, goals_a = task.env.scenario_fn(jax.random.PRNGKey(0))
    starts_b, _ = task.env.scenario_fn(jax.random.PRNGKey(1))
    assert np.array_equal(starts_a, starts_b) and np.allclose(goals_a, -starts_a)
    assert task.horizon > TrainConfig().horizon  # as long as `fly` flies it
    assert build_task(4, "swap", horizon=9).horizon == 9


@pytest.mark.parametrize(
    "settings, words",
    [
        ({"robots": 3, "warp": 1}, "unknown swarm-sim setting warp"),
        ({"robots": 3, "worlds": 64}, "worlds set how swarm-sim's trainer runs"),
        ({"robots": 3, "spacing": 1.0}, "pass formation="),
        ({"robots": 2000}, "robots must be from 1 to"),
        ({"robots": 3, "horizon": 0}, "horizon must be at least 1"),
    ],
)
def test_bad_settings_are_one_sentence(settings, words):
    with pytest.raises((TypeError, ValueError), match=words):
        build_task(**settings)


def actions(**rows):
    return {**{a: np.zeros(2, np.float32) for a in AGENTS}, **rows}


@pytest.mark.parametrize(
    "given, error, words",
    [
        ({**actions(), "drone_9": np.zeros(2)}, ValueError, "unknown agent 'drone_9'"),
        ({a: np.zeros(2) for a in AGENTS[:2]}, ValueError, "no action for agent drone_2"),
        (actions(drone_1=np.zeros(3)), ValueError, r"action of drone_1 has shape \(3,\), expected \(2,\)"),
        (actions(drone_0=np.zeros((1, 2))), ValueError, r"action of drone_0 has shape \(1, 2\)"),
        (actions(drone_2=np.array([np.nan, 0.0])), ValueError, "action of drone_2 is not finite"),
        (np.zeros((3, 2)), ValueError, "actions must be a dict"),
    ],
)
def test_bad_actions_name_the_agent_and_the_shape(given, error, words):
    with pytest.raises(error, match=words):
        stack_actions(given, AGENTS, 2)


def test_a_step_after_the_end_is_refused():
    with pytest.raises(RuntimeError, match="call reset"):
        stack_actions(actions(), AGENTS, 2, ended=True)


def test_good_actions_stack_in_agent_order():
    got = stack_actions(actions(drone_1=[0.5, -0.5]), AGENTS, 2)
    assert got.dtype == jnp.float32 and np.array_equal(got, [[0, 0], [0.5, -0.5], [0, 0]])


def test_without_pettingzoo_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # an import of it now fails, as when it is not installed
    monkeypatch.delitem(sys.modules, "swarm_sim.interop.parallel", raising=False)
    with pytest.raises(ImportError, match=r'pip install -e "\.\[interop\]"'):
        interop.parallel_env(robots=3)
    monkeypatch.undo()
    importlib.import_module("swarm_sim.interop.parallel")  # back for the tests after this one
