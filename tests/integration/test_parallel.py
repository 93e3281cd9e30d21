"""Data parallelism on the CPU with two forced host devices (two prove the split as four would, for less): sharded
training equals one device, for every algorithm's
shared machinery (GPG here) and the evaluator."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tests.conftest import ROOT, subprocess_env

PROGRAM = textwrap.dedent(
    """
    import json
    import jax, numpy as np
    from jax.sharding import NamedSharding, PartitionSpec
    from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
    from swarm_sim.learn import acting, parallel
    from swarm_sim.learn.agents import gpg
    from swarm_sim.learn.networks import actor_policy_of, make_policy
    assert len(jax.devices()) == 2, jax.devices()
    tc, pc, swarm = TrainConfig(robots=3, worlds=4, horizon=10, eval_episodes=4), PolicyConfig(hidden=(8,)), SwarmConfig()
    sample_of = actor_policy_of(make_policy(pc, 2), swarm.graph.shift, deterministic=False)
    out = {}
    for n in (1, 2):
        mesh = parallel.world_mesh(n)
        agent = gpg.build(tc, pc, swarm, mesh=mesh)
        # the state replicated over the mesh, as every update returns it: one program serves both updates
        ts = jax.device_put(agent.init(0), NamedSharding(mesh, PartitionSpec()))
        step = jax.jit(agent.update)
        for _ in range(2):
            ts, stats = step(ts)
        summary = agent.evaluate(ts.params, agent.eval_keys())
        out[n] = {
            "params": [np.asarray(x).ravel().tolist() for x in jax.tree_util.tree_leaves(ts.params)],
            "reward": float(stats["reward"]),
            "eval": float(np.mean(summary["mean_reward"])),
            # the evaluation really ran split over the devices: its per-episode summaries live on all of them
            "eval_devices": len(summary["mean_reward"].sharding.device_set),
        }
    # so did a training rollout: its per-world rewards live on both devices
    shard = parallel.shard_worlds_fn(mesh)
    collect = jax.jit(lambda p, k: acting.collect(agent.env, sample_of(p), k, tc.worlds, tc.horizon, shard))
    out["collect_devices"] = len(collect(ts.params, jax.random.PRNGKey(2)).rewards.sharding.device_set)
    print(json.dumps(out))
    """
)


@pytest.mark.slow  # two updates on each mesh, in a process of its own
def test_sharded_training_matches_single_device():
    env = subprocess_env(XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", PROGRAM], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    one, two = out["1"], out["2"]
    for a, b in zip(one["params"], two["params"], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)  # equal up to reduction order
    assert abs(one["reward"] - two["reward"]) < 1e-4
    assert abs(one["eval"] - two["eval"]) < 1e-4
    assert one["eval_devices"] == 1 and two["eval_devices"] == 2 and out["collect_devices"] == 2
