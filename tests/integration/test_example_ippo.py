"""docs/bring-your-own-algorithm.md's example, examples/ippo.py, at a tiny size: it trains through swarm_sim.interop
end to end, and its evaluation through the interface counts what swarm-sim's own evaluator counts."""

from __future__ import annotations

import importlib.util
import json
import sys

import jax
import numpy as np
import pytest

from swarm_sim import interop
from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.learn import acting
from swarm_sim.learn.agents import gppo
from tests.conftest import ROOT

pytestmark = pytest.mark.slow  # each compiles a 100-step rollout or evaluation of MJX worlds


def example():
    spec = importlib.util.spec_from_file_location("ippo_example", ROOT / "examples" / "ippo.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_example_trains_and_reports(tmp_path):
    out = tmp_path / "ippo.json"
    result = example().main(["--worlds", "2", "--updates", "2", "--eval-episodes", "2", "--out", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert result["config"]["updates"] == 2 and np.isfinite(result["last_robot_reward"])
    assert 0.0 <= result["ippo"]["success"] <= 1.0 and 0.0 <= result["ippo"]["robots_at_goal"] <= 3.0


def test_the_examples_evaluation_is_swarm_sims():
    """Go-to-goal evaluated by the example through the interface and by acting.evaluate_fn on graph PPO's test-time
    env: the same episodes, the same success, robots at goal and robots that collided."""
    horizon, episodes, seed = 40, 6, 7
    drone = SwarmConfig().drone
    act = lambda state, obs, key: goto_policy_fn(drone)(state, key)  # noqa: E731
    ours = example().evaluate(interop.jax_env(robots=3, horizon=horizon, test_time=True), act, episodes, seed)
    tc = TrainConfig(robots=3, horizon=horizon, reward="per_robot", eval_episodes=episodes)
    agent = gppo.build(tc, PolicyConfig(), SwarmConfig())
    native = acting.evaluate_fn(agent.eval_env, lambda params: goto_policy_fn(drone), horizon)
    summary = jax.device_get(native(None, jax.random.split(jax.random.PRNGKey(seed), episodes)))
    assert ours["success"] == pytest.approx(float(np.mean(summary["success"])))
    assert ours["robots_at_goal"] == pytest.approx(float(np.mean(summary["robots_at_goal"])))
    assert ours["robots_collided"] == int(np.sum(3 - summary["safe_robots"]))
    assert 0 < ours["success"] < 1 and ours["robots_collided"] > 0  # episodes of both kinds: each count is tested


def test_the_examples_ppo_settings_and_seed_are_swarm_sims_own():
    """The example keeps its own copies (it reads nothing of swarm-sim's internals); they must stay what it says they
    are: graph PPO's PPO settings, the training discount and log std, and the held-out evaluation's seed."""
    from swarm_sim.config.agents import GPPOConfig
    from swarm_sim.learn.agents.common import HELD_OUT_SEED

    ippo = example()
    mine, theirs = ippo.Config(), GPPOConfig()
    for name in ("lr", "epochs", "minibatches", "clip", "gae_lambda", "vf_coef"):
        assert getattr(mine, name) == getattr(theirs, name), name
    assert mine.hidden == theirs.critic_hidden
    assert mine.gamma == TrainConfig().gamma and mine.init_log_std == PolicyConfig().init_log_std
    assert ippo.HELD_OUT_SEED == HELD_OUT_SEED
