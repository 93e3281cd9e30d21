"""The one list of algorithms and controllers by name, used by the CLI, `eval`, checkpoints and the report.

Importing this module costs nothing (config dataclasses only), so `swarm-sim --help` stays instant; `algorithm`
imports an algorithm's module when it is asked for.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType

from swarm_sim.config.agents import GPPOConfig, PPOConfig, VPGConfig
from swarm_sim.core.errors import UserError


@dataclass(frozen=True)
class Algorithm:
    name: str
    module: str
    """Module with build(train_cfg, policy_cfg, swarm, agent_cfg, mesh) -> Agent and flight_policy(blob, robots)."""
    config: type | None
    """Its own config dataclass (stored in checkpoints as `agent`), None if it has none."""
    description: str
    gcn_actor: bool = False
    """Its actor is the GCN that PolicyConfig shapes (hops, widths, `odd`); the others bring their own networks."""


ALGORITHMS = {
    a.name: a
    for a in (
        Algorithm(
            "gpg",
            "swarm_sim.learn.agents.gpg",
            None,
            "graph policy gradients: the GCN with REINFORCE on the team reward",
            gcn_actor=True,
        ),
        Algorithm("vpg", "swarm_sim.learn.agents.vpg", VPGConfig, "GPG's estimator with a per-robot MLP (no graph)"),
        Algorithm("ppo", "swarm_sim.learn.agents.ppo", PPOConfig, "centralised PPO: one MLP on the joint state"),
        Algorithm(
            "gppo",
            "swarm_sim.learn.agents.gppo",
            GPPOConfig,
            "graph PPO: the GCN actor, a GCN critic with a value per robot, per-robot GAE and clipped updates",
            gcn_actor=True,
        ),  # fmt: skip
    )
}

DEFAULT_ALGORITHM = "gpg"
"""What `train` trains unless --algo says otherwise."""

LEARNED = "learned"
"""The controller that flies a checkpoint, whatever algorithm trained it."""
DEFAULT_POLICY_FILE = "gppo_airframe3_16robots.msgpack"
"""The checkpoint in policies/ that `learned` flies when no --policy is given (learn/controllers.py DEFAULT_POLICY)."""
CONTROLLERS = {
    LEARNED: "the learned policy of --policy (a checkpoint or run folder of any algorithm; default: the shipped one)",
    "goto": "go-to-goal: straight at the goal, no communication",
    "reactive": "go-to-goal plus a sideways-biased push from neighbours within 1.2 m",
    "orca": "ORCA (optimal reciprocal collision avoidance, RVO2 through pyrvo) toward go-to-goal's velocity",
}
"""Controllers `fly` and `eval` fly, by name."""
CONTROLLER_ALIASES = {"gcn": LEARNED}
"""Other names a controller is accepted by: `gcn`, the learned controller's name when every policy was a GCN."""
CLASSICAL = ("goto", "reactive", "orca")


def algorithm(name: str) -> ModuleType:
    """The module of algorithm `name`; an unknown name is a UserError listing the known ones."""
    return importlib.import_module(ALGORITHMS[check_algorithm(name)].module)


def check_algorithm(name: str) -> str:
    """`name` if it is an algorithm's (without importing it: no JAX), else a UserError listing the known ones."""
    if name not in ALGORITHMS:
        raise UserError(f"unknown algorithm {name!r}: choose one of {', '.join(ALGORITHMS)}")
    return name


def refuse_unsensed(controller: str, obstacles, swarm) -> None:
    """A UserError if `controller` would fly among `obstacles` (any value but None: a layout, or the name of one)
    without sensing them: a learned policy whose swarm config (its checkpoint's) has SwarmConfig.sensing none."""
    if obstacles is not None and controller not in CLASSICAL and swarm.sensing.kind == "none":
        raise UserError(
            f"the {controller} policy does not sense obstacles (trained without --sensing): fly --controller orca, "
            "reactive or goto among them, a policy trained with swarm-sim train --obstacles forest, or drop --obstacles"
        )


def check_controller(name: str) -> str:
    """The controller's name in CONTROLLERS (an alias gives the name it stands for), else a UserError listing them."""
    name = CONTROLLER_ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise UserError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
    return name
