"""VPG, the paper's vanilla policy gradient baseline: GPG's estimator and optimiser with a per-robot MLP.

The MLP sees each robot's own observation (which includes the neighbour-offset channel) and no graph.
"""

from __future__ import annotations

import jax
from jax.sharding import Mesh

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.config.agents import VPGConfig
from swarm_sim.core.types import PolicyOf
from swarm_sim.learn import checkpoint
from swarm_sim.learn.agents.common import Agent
from swarm_sim.learn.agents.gpg import policy_gradient_agent
from swarm_sim.learn.networks import MLPPolicy, actor_policy_of, init_params


def network(cfg: VPGConfig, dim: int) -> MLPPolicy:
    return MLPPolicy(action_dim=dim, hidden=tuple(cfg.hidden))


def build(
    tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg: VPGConfig | None = None, mesh: Mesh | None = None
) -> Agent:
    cfg = agent_cfg or VPGConfig()
    return policy_gradient_agent("vpg", network(cfg, swarm.drone.dim), tc, pc, swarm, cfg, mesh)


def flight_policy(blob: dict, robots: int) -> tuple[PolicyOf, object]:
    """(policy builder, parameters) of a VPG checkpoint: the per-robot MLP flies any number of robots."""
    swarm = blob["swarm"]
    model = network(blob["agent"], swarm.drone.dim)
    params = checkpoint.restore_params(blob, jax.eval_shape(lambda: init_params(model, jax.random.PRNGKey(0), swarm.obs_dim)))
    return actor_policy_of(model, swarm.graph.shift, deterministic=True), params
