"""The algorithms as Agents: what each builds (networks, envs, evaluator), VPG's update is GPG's estimator on an MLP,
a static training graph is kept, a few GPG updates raise the reward, graph PPO's extra loss terms enter its update,
and the shipped policies fly where go-to-goal or the previous default collide."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import AirframeConfig, PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.config.agents import PPOConfig, VPGConfig
from swarm_sim.core.compiling import jit_for
from swarm_sim.learn import acting, losses
from swarm_sim.learn.agents import gpg, ppo, vpg
from swarm_sim.learn.agents.common import EVAL_SEED
from swarm_sim.learn.networks import MLPPolicy, actor_policy_of, gaussian_log_prob, make_policy

CFG = SwarmConfig()

# Ten GPG updates of a 3-robot GCN on 16 worlds must raise the mean training reward (the last three updates' against
# the first two's) by this much (measured when written: -16.8 -> -10.8). It trains with the shipped policy's
# exploration noise (-0.7): at 3 robots that learns fastest (the -1.5 default is for 5+ robots).
LEARNED_REWARD_GAIN = 3.0
SHIPPED_LOG_STD = -0.7


def top_level(params) -> set[str]:
    return set(params["params"])


def test_each_algorithm_builds_its_networks_and_envs():
    tc = TrainConfig(robots=3, worlds=2, horizon=3, updates=1, eval_episodes=5)
    agents = {
        "gpg": gpg.build(tc, PolicyConfig(hidden=(8,)), CFG),
        "vpg": vpg.build(tc, PolicyConfig(), CFG, VPGConfig(hidden=(8,))),
        "ppo": ppo.build(tc, PolicyConfig(), CFG, PPOConfig(hidden=(8,))),
    }
    assert top_level(agents["gpg"].init(0).params) == {"GraphFilter_0", "GraphFilter_1", "log_std"}
    assert top_level(agents["vpg"].init(0).params) == {"Dense_0", "Dense_1", "log_std"}  # a per-robot MLP, no graph filter
    assert set(agents["ppo"].init(0).params) == {"actor", "critic"}
    for name, agent in agents.items():
        assert agent.algorithm == name
        ts = agent.init(0)
        assert int(ts.update) == 0
        np.testing.assert_array_equal(np.asarray(ts.key), np.asarray(jax.random.PRNGKey(1)))  # training key: seed + 1
        again = agent.init(0)
        for a, b in zip(jax.tree_util.tree_leaves(ts.params), jax.tree_util.tree_leaves(again.params), strict=True):
            np.testing.assert_array_equal(a, b)
        # training counts collisions with the margin; every evaluation uses the true delta and rebuilds the graph
        assert agent.env.cfg.task.delta == pytest.approx(CFG.task.delta + tc.collision_margin)
        assert agent.eval_env.cfg.task.delta == CFG.task.delta and agent.eval_env.cfg.graph.dynamic
        keys = agent.eval_keys()
        assert keys.shape == (5, 2)
        np.testing.assert_array_equal(np.asarray(keys), np.asarray(jax.random.split(jax.random.PRNGKey(EVAL_SEED), 5)))
    assert agents["vpg"].agent_cfg == VPGConfig(hidden=(8,)) and agents["gpg"].agent_cfg is None


def test_vpg_update_is_gpgs_estimator_with_a_per_robot_mlp():
    tc = TrainConfig(robots=3, worlds=2, horizon=3, updates=1)
    cfg = VPGConfig(hidden=(8,))
    agent = vpg.build(tc, PolicyConfig(), CFG, cfg)
    ts = agent.init(0)
    new_ts, stats = jax.jit(agent.update)(ts)
    assert int(new_ts.update) == 1
    assert {"loss", "reward", "collision_rate"} <= set(stats)
    # the same loss by hand: collect with the sampling policy and the update's key, REINFORCE on the joint log-prob
    model = MLPPolicy(action_dim=2, hidden=cfg.hidden)

    def joint_log_prob(p, obs, adjacency, action):
        mean, log_std = model.apply(p, obs, adjacency)
        return jnp.sum(gaussian_log_prob(mean, log_std, action))

    @jax.jit  # one program, not one per operation
    def by_hand(ts):
        _, k_collect = jax.random.split(ts.key)
        sample = actor_policy_of(model, CFG.graph.shift, False)(ts.params)
        batch = acting.collect(agent.env, sample, k_collect, tc.worlds, tc.horizon)
        return losses.policy_gradient_loss(ts.params, batch, joint_log_prob, tc.gamma)[0], batch

    loss, batch = by_hand(ts)
    assert float(stats["loss"]) == pytest.approx(float(loss), rel=1e-4, abs=1e-6)
    assert float(stats["reward"]) == pytest.approx(float(jnp.mean(batch.rewards)), rel=1e-5)
    old, new = jax.tree_util.tree_leaves(ts.params), jax.tree_util.tree_leaves(new_ts.params)
    assert any(not np.array_equal(a, b) for a, b in zip(old, new, strict=True))  # the Adam step moved the parameters


@pytest.mark.slow
def test_static_graph_is_kept_during_training():
    tc = dataclasses.replace(TrainConfig(), robots=4, worlds=2, horizon=5, static_graph=True)
    pc = PolicyConfig()
    agent = gpg.build(tc, pc, CFG)
    sample = actor_policy_of(make_policy(pc, 2), CFG.graph.shift, deterministic=False)
    collect = jax.jit(lambda params, key: acting.collect(agent.env, sample(params), key, tc.worlds, tc.horizon))
    batch = jax.device_get(collect(agent.init(0).params, jax.random.PRNGKey(0)))
    np.testing.assert_array_equal(batch.adjacency[0], batch.adjacency[-1])
    assert not agent.env.cfg.graph.dynamic and agent.eval_env.cfg.graph.dynamic
    moved = np.abs(np.asarray(batch.obs[-1, :, :, :2]) - np.asarray(batch.obs[0, :, :, :2])).max()
    assert moved > 0  # the robots moved, the graph stayed


def test_a_few_gpg_updates_raise_the_training_reward():
    """The learning mechanism, cheaply: ten updates of 16 worlds (3 robots, the shipped policy's exploration noise)
    raise the training reward well past where it started. Whether the trained GCN beats go-to-goal is a benchmark,
    not a test: `swarm-sim eval` trains GPG and reports it beside go-to-goal and the reactive rule (the training
    table of docs/results.md; a run of 60 updates of 64 worlds beat go-to-goal's held-out reward by more than 1)."""
    tc = TrainConfig(robots=3, worlds=16, updates=10)
    agent = gpg.build(tc, PolicyConfig(init_log_std=SHIPPED_LOG_STD), CFG)
    ts, step, rewards = agent.init(0), jit_for(agent.update, tc.updates), []
    for _ in range(tc.updates):
        ts, stats = step(ts)
        rewards.append(float(stats["reward"]))
    assert np.mean(rewards[-3:]) > np.mean(rewards[:2]) + LEARNED_REWARD_GAIN, rewards


@pytest.mark.slow
def test_shipped_policy_flies_arrowhead_without_collisions():
    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly_many
    from swarm_sim.learn.controllers import DEFAULT_POLICY

    assert DEFAULT_POLICY.is_file()
    swap = build_scenario(11, "swap", "circle", 0)
    # one program: the three arrowheads and the swap as four worlds (each flown for the longest one's steps)
    *runs, swap_gcn = fly_many([*(build_scenario(11, "arrowhead", "random", seed) for seed in range(3)), swap])[0]
    assert all(r["robots_at_goal"] == 11 and r["collisions"] == 0 for r in runs), runs
    (swap_goto,), _ = fly_many([swap], FlightRequest("goto"))
    assert swap_gcn["collisions"] < swap_goto["collisions"]


@pytest.mark.slow
def test_the_default_policy_flies_the_swap_on_a_late_airframe_where_the_previous_one_collides():
    """The 16-robot swap a control step late: the default crosses cleanly, the previous default collides. The same
    comparison on the rigid-body quadrotor (and on every other airframe cell) is a benchmark, not a test:
    `swarm-sim eval --suite robustness` (docs/robustness.md, its quadrotor rows). A learned policy flown by `fly` on
    the quadrotor: tests/cli/test_dynamics_cli.py."""
    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly_many
    from swarm_sim.learn.controllers import PREVIOUS_POLICY

    scenario = [build_scenario(16, "swap", "circle", 0)]
    request = FlightRequest(airframe=AirframeConfig(latency=1))
    (default,), _ = fly_many(scenario, request)
    (previous,), _ = fly_many(scenario, dataclasses.replace(request, policy=PREVIOUS_POLICY))
    assert default["robots_at_goal"] == 16 and default["collisions"] == 0, default
    assert previous["collisions"] > 0, previous


@pytest.mark.parametrize("name", ["gppo_closing_16robots", "gppo_16robots"])
def test_shipped_graph_ppo_policies_fly_the_16_robot_swap_without_collisions(name):
    """The shipped graph-PPO policies (ORCA teacher, inverse-distance channel; the default with the closing-velocity
    channel too) cross the swap cleanly, where go-to-goal collides."""
    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly_many

    scenario = [build_scenario(16, "swap", "circle", 0)]
    policy = Path(__file__).resolve().parents[2] / "policies" / f"{name}.msgpack"
    learned, _ = fly_many(scenario, FlightRequest(policy=policy))
    goto, _ = fly_many(scenario, FlightRequest("goto"))
    assert learned[0]["robots_at_goal"] == 16 and learned[0]["collisions"] == 0, learned
    assert goto[0]["collisions"] > 0


def test_graph_ppo_adds_the_teachers_and_the_barriers_loss_to_its_update():
    """Each extra term of graph PPO's loss enters its update: with GPPOConfig.teacher the update logs the imitation
    loss at the teacher's full weight (update 0), with barrier_coef the barrier loss, and each term's gradient moves
    the actor: the same seed and batch without it end elsewhere. Whether a short run with the teacher beats go-to-goal
    on safety is a benchmark, not a test: `swarm-sim eval --suite density` flies the policies trained so (gppo_16robots:
    ORCA teaching) against go-to-goal and the classical rules (docs/learning.md); measured when this was a test, 25
    updates of 32 worlds at 4 robots collided in 5 of 64 held-out episodes where go-to-goal collided in 43."""
    from swarm_sim.config.agents import GPPOConfig
    from swarm_sim.learn.agents import gppo

    tc = TrainConfig(robots=3, worlds=2, horizon=8, updates=1, eval_episodes=1, reward="per_robot", scenario="density")
    variants = {
        "bare": GPPOConfig(),
        "taught": GPPOConfig(teacher="reactive"),
        "barrier": GPPOConfig(barrier_coef=50.0, barrier_margin=1.0),
    }
    runs = {}
    for name, cfg in variants.items():
        agent = gppo.build(tc, PolicyConfig(hidden=(8,)), CFG, cfg)
        runs[name] = jax.jit(agent.update)(agent.init(0))
    stats = {name: run[1] for name, run in runs.items()}
    assert not {"barrier", "imitation"} & set(stats["bare"])
    assert float(stats["taught"]["imitation"]) > 0 and float(stats["taught"]["teacher_weight"]) == 1.0
    assert float(stats["barrier"]["barrier"]) > 0  # a 1 m margin: the robots start inside it
    actor = lambda name: jax.tree_util.tree_leaves(runs[name][0].params["actor"])  # noqa: E731
    for name in ("taught", "barrier"):
        assert any(not np.allclose(a, b) for a, b in zip(actor("bare"), actor(name), strict=True)), name


def test_graph_ppos_delay_aware_barrier_reads_each_worlds_commands_in_flight():
    """GPPOConfig.barrier_predict: the barriers graph PPO collects in a world with latency are the shield's constraints
    at the positions its pending commands lead to (the env's own airframe queue after two steps), not at the robots'
    positions; without the flag, at the positions themselves."""
    from swarm_sim.config import RandomisationConfig
    from swarm_sim.config.agents import GPPOConfig
    from swarm_sim.learn.agents import gppo
    from swarm_sim.task.env import SwarmEnv
    from swarm_sim.task.scenarios import fixed_scenario_fn
    from swarm_sim.task.shield import ShieldConfig, barrier_fn

    starts = np.array([[0.0, 0.0], [0.6, 0.0], [0.0, 0.7]])
    env = SwarmEnv(3, fixed_scenario_fn(starts, -starts), CFG, randomise=RandomisationConfig(latency=2, min_latency=2))
    state = env.reset(jax.random.PRNGKey(0))
    for action in np.random.default_rng(0).uniform(-1.0, 1.0, (2, 3, 2)):  # robots commanded apart: offsets change
        state = env.step(state, jnp.asarray(action, jnp.float32))
    pending = np.asarray(state.airframe.pending)  # (2, robots, dim): both commands still in flight
    assert np.abs(pending).sum() > 0
    cfg = GPPOConfig(barrier_coef=1.0)
    shield = ShieldConfig(margin=cfg.barrier_margin, lookahead=cfg.barrier_lookahead)
    ahead = CFG.drone.control_dt * float(state.airframe.gain) * pending.sum(axis=0)
    moved = barrier_fn(shield, CFG.task.delta, env.topology.nearest, lambda s: jnp.asarray(ahead))(state)
    plain = barrier_fn(shield, CFG.task.delta, env.topology.nearest)(state)
    for predict, want in ((True, moved), (False, plain)):
        got = gppo.barriers_fn(dataclasses.replace(cfg, barrier_predict=predict), CFG)(env)(state)
        np.testing.assert_allclose(np.asarray(got.bounds), np.asarray(want.bounds), rtol=1e-5, atol=1e-6)
    assert not np.allclose(np.asarray(moved.bounds), np.asarray(plain.bounds))
