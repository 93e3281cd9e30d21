"""Every default of swarm-sim, in one place: frozen, typed config dataclasses.

Physical defaults are Crazyflie-class (27 g, 92 mm motor-to-motor); the rigid-body quadrotor's airframe numbers
(QuadrotorConfig) are the Crazyflie 2.x's, with their sources. Change a default here and every command, test and
recording follows.

  drone     DroneConfig (mass, clock, limits), the physics modes, QuadrotorConfig (airframe, onboard controller)
  airframe  AirframeConfig (a flight's perturbed airframe), RandomisationConfig (training worlds' draws)
  swarm     TaskConfig, GraphConfig, PolicyConfig, TrainConfig and SwarmConfig: what a checkpoint records; the names
            of every choice (rewards, graph kinds, shift operators, formations, start layouts)
  agents    GPPOConfig, PPOConfig, VPGConfig: each algorithm's own settings (checkpointed beside the swarm's)
  serial    to_dict / from_dict
  scale     ScaleConfig: from which swarm size the graph is sparse and the physics linear. It is the run-time
            layout of a computation, never what is computed, so no checkpoint records it.
"""

from swarm_sim.config.airframe import MAX_LATENCY, AirframeConfig, RandomisationConfig
from swarm_sim.config.drone import DYNAMICS, DroneConfig, QuadrotorConfig
from swarm_sim.config.serial import from_dict, to_dict
from swarm_sim.config.swarm import (
    FORMATIONS,
    GRAPH_KINDS,
    MAX_COMMAND_HISTORY,
    PROXIMITY,
    REWARDS,
    SHIFTS,
    STARTS,
    TRAINING_SCENARIOS,
    GraphConfig,
    PolicyConfig,
    SwarmConfig,
    TaskConfig,
    TrainConfig,
)

__all__ = [
    "FORMATIONS", "GRAPH_KINDS", "MAX_COMMAND_HISTORY", "MAX_LATENCY", "DYNAMICS", "PROXIMITY", "REWARDS", "SHIFTS",
    "STARTS", "TRAINING_SCENARIOS", "AirframeConfig", "DroneConfig", "GraphConfig",
    "PolicyConfig", "QuadrotorConfig", "RandomisationConfig", "SwarmConfig", "TaskConfig", "TrainConfig", "from_dict",
    "to_dict",
]  # fmt: skip
