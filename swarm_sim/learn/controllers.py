"""Controllers by name (swarm_sim.core.registry): a classical rule, or a learned policy from a checkpoint of any algorithm.

What `fly`, `eval` and the tests fly: `load_controller(name, policy, swarm, robots)` gives a policy builder and its
parameters for learn/flights.py's flight program.
"""

from __future__ import annotations

from pathlib import Path

from swarm_sim.config import SwarmConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.control.reactive import REACTIVE, reactive_policy_of
from swarm_sim.core import registry
from swarm_sim.learn import checkpoint
from swarm_sim.learn.trainer import BEST
from swarm_sim.task.shield import ShieldConfig

POLICY_DIR = Path(__file__).resolve().parents[2] / "policies"
DEFAULT_POLICY = POLICY_DIR / registry.DEFAULT_POLICY_FILE
"""Graph PPO trained on randomised airframes in dense crowds, quadrotor worlds among them, with the safety shield in
its training loop, so it flies with that shield (flight_shield) (docs/robustness.md): one default for both physics
modes. The airframe policies before it, gppo_airframe2_16robots and gppo_airframe_16robots, are shipped beside it."""
PREVIOUS_POLICY = POLICY_DIR / "gppo_closing_16robots.msgpack"  # the default before the airframe policies: velocity only
PAPER_POLICY = POLICY_DIR / "gcn_3robots.msgpack"  # the paper's GPG reproduction: fly it with --policy


def load_controller(
    controller: str, policy_path: str | Path | None, cfg: SwarmConfig, robots: int = 3, dynamics: str | None = None
):
    """(policy builder, its parameters, swarm config to fly with, label) for a controller name of the registry.

    The learned controller (`learned`, alias `gcn`) flies its checkpoint's policy, whatever algorithm trained it,
    with its physics and graph rule and the graph rebuilt every step (test time). A run folder resolves to its best checkpoint.
    `dynamics` (a config.DYNAMICS name) flies any controller on that physics instead of its own.
    """
    controller = registry.check_controller(controller)
    if controller == "goto":
        return (lambda params: goto_policy_fn(cfg.drone)), None, cfg.with_dynamics(dynamics), "goto"
    if controller == "reactive":
        return reactive_policy_of(cfg.drone, cfg.task.delta), REACTIVE, cfg.with_dynamics(dynamics), "reactive"
    if controller == "orca":
        from swarm_sim.control.orca import ORCA, orca_policy_of  # imports pyrvo only when ORCA flies

        return orca_policy_of(cfg.drone, cfg.task.delta), ORCA, cfg.with_dynamics(dynamics), "orca"
    path = policy_file(policy_path)
    blob = checkpoint.load(path)
    policy_of, params = registry.algorithm(blob["algorithm"]).flight_policy(blob, robots)
    return policy_of, params, blob["swarm"].at_test_time().with_dynamics(dynamics), str(path)


def policy_key(controller: str, policy_path: str | Path | None, cfg: SwarmConfig, robots: int, dynamics: str | None) -> tuple:
    """What the policy builder `load_controller` gives for these arguments depends on, its parameters aside: two
    calls with equal keys give builders of the same program (learn/flights.shared reuses it). A checkpoint counts by
    its settings, not its path: a file trained again in place is another policy."""
    controller = registry.check_controller(controller)
    if controller != registry.LEARNED:
        return controller, cfg, dynamics
    blob = checkpoint.load(policy_file(policy_path))
    settings = ("format", "version", "algorithm", "swarm", "policy", "agent", "train")
    return controller, robots, dynamics, *(blob[k] for k in settings)


def flight_shield(controller: str, policy_path: str | Path | None, requested: ShieldConfig | None) -> ShieldConfig | None:
    """The safety layer a flight flies under: the one asked for, else a learned policy's own (a checkpoint trained with
    `train --shield` flies with its filter wherever it flies), else none."""
    if requested is not None or registry.check_controller(controller) != registry.LEARNED:
        return requested
    train = checkpoint.load(policy_file(policy_path))["train"]
    return ShieldConfig() if train is not None and train.shield else None


def policy_file(policy_path: str | Path | None) -> Path:
    """The checkpoint to fly: the shipped policy by default; for a run folder its best.msgpack, else its checkpoint."""
    path = Path(policy_path) if policy_path else DEFAULT_POLICY
    if path.is_dir() and (path / BEST).is_file():
        return path / BEST
    return checkpoint.resolve(path)
