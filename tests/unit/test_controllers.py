"""The classical controllers: go-to-goal, and the reactive rule (zero gain is go-to-goal exactly; it pushes apart
and veers right); the registry's names."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import SwarmConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.control.reactive import GOTO_AS_REACTIVE, REACTIVE, avoidance_velocity, reactive_policy_fn, reactive_policy_of
from swarm_sim.core import registry
from swarm_sim.core.errors import UserError
from swarm_sim.learn.controllers import DEFAULT_POLICY, PAPER_POLICY, policy_key
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import fixed_scenario_fn

CFG = SwarmConfig()


@pytest.fixture(scope="module")
def crowded_state():
    rng = np.random.default_rng(0)
    env = SwarmEnv(7, fixed_scenario_fn(np.zeros((7, 2)), np.zeros((7, 2))), CFG)
    pos = jnp.asarray(rng.uniform(-2, 2, (7, 2)), jnp.float32)  # close together: the avoidance term is active
    state = env.reset_to(pos, jnp.asarray(rng.uniform(-9, 9, (7, 2)), jnp.float32))
    return state.replace(cmd=jnp.asarray(rng.uniform(-1, 1, (7, 2)), jnp.float32))


def test_goto_flies_straight_at_the_goal_within_v_max(crowded_state):
    state = crowded_state
    action = goto_policy_fn(CFG.drone)(state, jax.random.PRNGKey(0))
    v_des = np.asarray(state.goals - state.pos)
    v_des = v_des * np.minimum(1.0, CFG.drone.v_max / np.abs(v_des).max(axis=1, keepdims=True))
    np.testing.assert_allclose(np.asarray(action), (v_des - np.asarray(state.cmd)) / CFG.drone.dv_max, rtol=1e-5, atol=1e-6)


def test_reactive_with_zero_gain_is_exactly_goto(crowded_state):
    state, key = crowded_state, jax.random.PRNGKey(0)
    goto = goto_policy_fn(CFG.drone)(state, key)
    as_reactive = reactive_policy_fn(CFG.drone, GOTO_AS_REACTIVE)(state, key)
    np.testing.assert_array_equal(np.asarray(as_reactive), np.asarray(goto))
    reactive = reactive_policy_fn(CFG.drone, REACTIVE)(state, key)
    assert float(jnp.max(jnp.abs(reactive - goto))) > 0.1
    # reactive_policy_of: the gains are the parameters
    np.testing.assert_array_equal(
        np.asarray(reactive_policy_of(CFG.drone, CFG.task.delta)(REACTIVE)(state, key)), np.asarray(reactive)
    )


def test_avoidance_pushes_apart_and_veers_right():
    pos = jnp.array([[0.0, 0.0], [0.6, 0.0], [10.0, 0.0]])
    v = avoidance_velocity(pos, REACTIVE, CFG.task.delta)
    assert v[0, 0] < 0 < v[1, 0]  # apart along the line
    assert v[0, 1] < 0 < v[1, 1]  # robot 0 faces +x and veers to -y (its right); robot 1 faces -x, veers to +y
    np.testing.assert_allclose(v[2], 0.0)  # nobody within the radius


def test_registry_names():
    assert {"gpg", "vpg", "ppo"} <= set(registry.ALGORITHMS)
    assert {"learned", "goto", "reactive"} <= set(registry.CONTROLLERS)
    for name in registry.ALGORITHMS:
        module = registry.algorithm(name)
        assert callable(module.build) and callable(module.flight_policy)
    with pytest.raises(UserError, match=f"unknown algorithm 'nope': choose one of {', '.join(registry.ALGORITHMS)}$"):
        registry.algorithm("nope")
    with pytest.raises(UserError, match=f"unknown controller 'nope': choose one of {', '.join(registry.CONTROLLERS)}$"):
        registry.check_controller("nope")
    assert registry.check_controller("gcn") == registry.check_controller("learned") == "learned"  # the older name


def test_a_policy_key_names_what_its_program_depends_on(tmp_path):
    """learn/flights.shared reuses a flight program by this key: a checkpoint counts by its settings (a copy of a file
    is the same policy, another file another one), a classical controller by its swarm and physics."""
    copy = tmp_path / "copy.msgpack"
    copy.write_bytes(DEFAULT_POLICY.read_bytes())
    key = lambda *args: policy_key(*args, CFG, 11, None)  # noqa: E731
    assert key("learned", copy) == key("gcn", DEFAULT_POLICY) == key("learned", None)
    assert key("learned", PAPER_POLICY) != key("learned", DEFAULT_POLICY)
    assert policy_key("learned", None, CFG, 11, None) != policy_key("learned", None, CFG, 5, None)
    assert policy_key("goto", None, CFG, 3, None) == policy_key("goto", None, CFG, 11, None)
    assert policy_key("goto", None, CFG, 3, None) != policy_key("goto", None, CFG, 3, "quadrotor")
    assert isinstance(hash(key("learned", None)), int)  # a key shared() can keep
