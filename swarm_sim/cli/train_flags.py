"""`swarm-sim train`'s flags: TRAIN_FLAGS, one entry per settings field a flag sets (cli/flag_table.py), and the
flags that say how to run rather than what to train. Every table flag defaults to None in the parser, so a given flag
can be told from a default one (cli/train.py fills the rest from the config defaults, or from the resumed run)."""

from __future__ import annotations

import argparse

from swarm_sim.cli import argtypes, train_obstacles
from swarm_sim.cli.flag_table import Flag, add_flags
from swarm_sim.cli.flags import add_process_flags, dynamics_help
from swarm_sim.config import (
    DYNAMICS,
    GRAPH_KINDS,
    MAX_COMMAND_HISTORY,
    PROXIMITY,
    REWARDS,
    SHIFTS,
    TRAINING_SCENARIOS,
    PolicyConfig,
    SwarmConfig,
    TrainConfig,
)
from swarm_sim.config.agents import TEACHERS, GPPOConfig, PPOConfig
from swarm_sim.core import limits, registry

robots_type = argtypes.int_at_least(1, limits.MAX_ROBOTS)
updates_type = argtypes.int_at_least(1, limits.MAX_UPDATES)
worlds_type = argtypes.int_at_least(1, limits.MAX_WORLDS)  # also the episodes of an evaluation
horizon_type = argtypes.int_at_least(1, limits.MAX_STEPS)
_widths = argtypes.int_list(1, limits.MAX_WIDTH, unique=False)  # 32,32 is two layers


def layer_widths(text: str) -> tuple[int, ...]:
    widths = _widths(text)
    if len(widths) > limits.MAX_LAYERS:
        raise argparse.ArgumentTypeError(f"expected at most {limits.MAX_LAYERS} hidden layers, got {len(widths)}")
    return widths


def defaults() -> dict:
    """The settings tree TRAIN_FLAGS' paths point into, at its defaults (a run's config.json has the same keys)."""
    return {
        "algorithm": registry.DEFAULT_ALGORITHM,
        "train": TrainConfig(),
        "policy": PolicyConfig(),
        "swarm": SwarmConfig(),
        "agent": GPPOConfig(),  # the only algorithm config with flags (graph PPO's teacher)
    }


_ALGOS = "; ".join(f"{a.name}: {a.description}" for a in registry.ALGORITHMS.values())
_RANDOMISE = "domain randomisation (training worlds only; default: none)"
_below_one = argtypes.float_in(0.0, 1.0, include_high=False)
_penalty = argtypes.float_in(0.0, 1000.0)

TRAIN_FLAGS = (
    Flag("--algo", "algorithm", f"{_ALGOS} (default {{default}})"),
    Flag("--robots", "train.robots", "robots per world (default {default})", robots_type),
    Flag("--hops", "policy.hops", "K, taps per graph filter (default {default})", argtypes.int_at_least(1, limits.MAX_HOPS)),
    Flag("--hidden", "policy.hidden", "hidden layer widths, comma-separated (default {default})", layer_widths),
    Flag(
        "--init-log-std", "policy.init_log_std",
        "initial log std of the Gaussian head (default {default}; -1.5 trains 5+ robots)", argtypes.finite_float,
    ),
    Flag(
        "--odd", "policy.odd",
        "make the GCN actor odd, (f(x) - f(-x)) / 2: symmetric under turning the plane by 180 degrees, and a robot at "
        "rest on its goal commands exactly 0 (gpg and gppo; default off)", switch=True,
    ),
    Flag("--worlds", "train.worlds", "MJX worlds per update (default {default})", worlds_type),
    Flag("--updates", "train.updates", "total policy updates (default {default})", updates_type, on_resume=True),
    Flag("--horizon", "train.horizon", "control steps per episode (default {default})", horizon_type),
    Flag(
        "--lr", "train.lr",
        f"Adam learning rate (default {{default}}; graph PPO's {GPPOConfig.lr:g}, PPO's {PPOConfig.lr:g})",
        argtypes.positive_float,
    ),
    Flag("--seed", "train.seed", "training seed (default {default})", argtypes.seed),
    Flag(
        "--init-from", "train.init_from",
        "start from the parameters of this checkpoint (a policy file or run folder of the same algorithm and network): "
        "a fine-tune under these settings, its optimiser and schedules afresh (default: parameters from --seed)",
        metavar="CHECKPOINT",
    ),
    Flag("--eval-every", "train.eval_every", "updates between evaluations (default {default})", updates_type),
    Flag("--eval-episodes", "train.eval_episodes", "episodes per evaluation (default {default})", worlds_type),
    Flag(
        "--swap-fraction", "train.swap_fraction",
        "share of training worlds that are antipodal swaps (default {default})", argtypes.fraction,
    ),
    Flag(
        "--collision-margin", "train.collision_margin",
        "while training, robots closer than delta + M count as colliding (default {default} m; evaluations use delta)",
        argtypes.float_in(0.0, 2.0), metavar="M",
    ),
    Flag("--reward", "train.reward", "training reward (default {default})", choices=REWARDS),
    Flag(
        "--collision-penalty", "swarm.task.collision_penalty",
        "--reward per_robot: subtracted on each step a robot is too close to another (default {default})", _penalty,
        metavar="P",
    ),
    Flag(
        "--settle-penalty", "swarm.task.settle_penalty",
        "--reward per_robot: subtracted x speed / v_max on each step a robot ends at its goal, so resting on it pays "
        "more than circling it (default {default:g})", _penalty, metavar="P",
    ),
    Flag(
        "--goal-precision", "swarm.task.goal_precision",
        "--reward per_robot: subtracted x distance / epsilon on each step a robot ends at its goal, so resting on the "
        "goal itself pays more than beside it (default {default:g})", _penalty, metavar="P",
    ),
    Flag(
        "--shield", "train.shield",
        "train with the safety layer (task/shield.py) on every command; the policy then always flies with it "
        "(default off)", switch=True,
    ),
    Flag(
        "--scenario", "train.scenario",
        "training scenarios: swaps and lines of goals, or constant density (default {default})", choices=TRAINING_SCENARIOS,
    ),
    Flag(
        "--area-per-robot", "train.area_per_robot",
        "--scenario density: m^2 per robot of its grid layouts; less packs them tighter (default {default})",
        argtypes.float_in(1.0, 100.0), metavar="M2",
    ),
    Flag(
        "--curriculum", "train.curriculum",
        "train on these swarm sizes in turn, an equal share of the updates each; list them smallest first (8,4 is "
        "refused) and give at least one update per size (gppo; default: --robots)",
        argtypes.int_list(2, limits.MAX_ROBOTS, ascending=True), metavar="N1,N2,...",
    ),
    Flag(
        "--static-graph", "train.static_graph",
        "keep each world's first graph while training (the paper's choice; default: rebuilt every step)", switch=True,
    ),
    Flag("--graph", "swarm.graph.kind", "graph rule (default {default})", choices=GRAPH_KINDS),
    Flag("--k", "swarm.graph.k", "neighbours per robot for --graph knn (default {default})", robots_type),
    Flag(
        "--radius", "swarm.graph.radius", "connection radius in m for --graph radius (default {default})",
        argtypes.positive_float,
    ),
    Flag("--shift", "swarm.graph.shift", "graph shift operator S (default {default}: I - D^-1/2 A D^-1/2)", choices=SHIFTS),
    Flag(
        "--proximity", "swarm.graph.proximity",
        "weight of a neighbour at distance d in the observation: 1 - d/R or 1/d - 1/R (default {default})",
        choices=PROXIMITY,
    ),
    Flag(
        "--closing-velocity", "swarm.graph.closing_velocity",
        "add neighbours' relative velocities to the observation, weighted as their offsets (default off)", switch=True,
    ),
    Flag(
        "--command-history", "swarm.command_history",
        "add each robot's own last H commanded velocities to its observation: what a delayed or lagging airframe has "
        "yet to act on (default {default})", argtypes.int_in(0, MAX_COMMAND_HISTORY), metavar="H",
    ),
    Flag("--dynamics", "swarm.dynamics", dynamics_help("physics to train on", "default {default}"), choices=DYNAMICS),
    Flag(
        "--randomise-mass", "train.randomise.mass", "true mass x U(1-F, 1+F) per world", _below_one, metavar="F",
        group=_RANDOMISE,
    ),
    Flag(
        "--randomise-tau", "train.randomise.time_constant",
        "actuator time constant (velocity: tau; quadrotor: motor lag) x U(1-F, 1+F) per world", _below_one, metavar="F",
        group=_RANDOMISE,
    ),
    Flag(
        "--latency", "train.randomise.latency", "command latency of 0..L control steps (L <= 2)", argtypes.int_in(0, 2),
        metavar="L", group=_RANDOMISE,
    ),
    Flag(
        "--min-latency", "train.randomise.min_latency", "the smallest latency drawn (<= --latency; default {default})",
        argtypes.int_in(0, 2), metavar="L", group=_RANDOMISE,
    ),
    Flag(
        "--pos-noise", "train.randomise.position_noise", "observed position noise, std in m (<= 1)", argtypes.fraction,
        metavar="M", group=_RANDOMISE,
    ),
    Flag(
        "--vel-noise", "train.randomise.velocity_noise", "observed velocity noise, std in m/s (<= 1)", argtypes.fraction,
        metavar="M", group=_RANDOMISE,
    ),
    Flag(
        "--randomise-lag", "train.randomise.lag",
        "velocity mode: the actuator's time constant in s, uniform per world (instead of --randomise-tau)",
        argtypes.float_range(0.02, 2.0), metavar="LO,HI", group=_RANDOMISE,
    ),
    Flag(
        "--randomise-gain", "train.randomise.gain", "steady-state gain, uniform per world", argtypes.float_range(0.1, 2.0),
        metavar="LO,HI", group=_RANDOMISE,
    ),
    Flag(
        "--second-order-share", "train.randomise.second_order",
        "share of the worlds with a second-order stage on the command (damping 0.5-1, 8-20 rad/s)", argtypes.fraction,
        metavar="F", group=_RANDOMISE,
    ),
    Flag(
        "--quadrotor-share", "train.randomise.quadrotor",
        "share of the worlds flown on the rigid-body quadrotor (gppo, velocity-mode runs)", argtypes.fraction,
        metavar="F", group=_RANDOMISE,
    ),
    Flag(
        "--teacher", "agent.teacher",
        "gppo: also regress the actor on this controller's actions on the states it visits (DAgger), at a weight "
        "falling to 0 over --teacher-share of the updates (default {default})", choices=("none", *TEACHERS),
    ),
    Flag(
        "--teacher-share", "agent.teacher_share", "share of the updates the teacher's weight lasts (default {default})",
        argtypes.positive_float_at_most(1.0),
    ),
    Flag(
        "--teacher-coef", "agent.teacher_coef", "the teacher's weight at the first update (default {default})",
        argtypes.float_in(0.0, 100.0),
    ),
    Flag(
        "--barrier-coef", "agent.barrier_coef",
        "gppo: weight of the barrier loss, the squared shortfall of the actor's commands against the safety shield's "
        "constraints on every state it visits, so that it is safe without the shield (default {default}: off)",
        argtypes.float_in(0.0, 1000.0),
    ),
    Flag(
        "--barrier-margin", "agent.barrier_margin", "m the barrier loss adds to the collision distance (default {default})",
        argtypes.float_in(*limits.SHIELD_MARGIN_M),
    ),
    Flag(
        "--barrier-lookahead", "agent.barrier_lookahead",
        "s the barrier loss takes a command to hold: longer brakes earlier (default {default})",
        argtypes.float_in(*limits.SHIELD_LOOKAHEAD_S),
    ),
    Flag(
        "--barrier-predict", "agent.barrier_predict",
        "take the barrier loss's constraints where the commands each world issued but its airframe has not yet "
        "received (its latency) will carry the robots (default off)", switch=True,
    ),
    *train_obstacles.FLAGS,
)  # fmt: skip
"""Every flag that sets a training setting, by its path in `defaults()`'s tree."""


def add_train(sub) -> None:
    t = sub.add_parser("train", help="train a policy (GPG by default; --algo for the baselines)")
    add_flags(t, TRAIN_FLAGS, defaults())
    t.add_argument("--out", help="run folder (default runs/gcn-<robots>robots-k<hops>-seed<seed>)")
    t.add_argument("--resume", metavar="RUN", help="continue the run in this folder up to --updates, with its own settings")
    t.add_argument("--no-record", action="store_true", help="do not write Rerun recordings of evaluation rollouts")
    t.add_argument("--devices", type=argtypes.int_at_least(1), help="devices to split the worlds over (default: all visible)")
    t.add_argument(
        "--stop-after",
        type=updates_type,
        metavar="U",
        help="stop after update U of the --updates schedule, with a checkpoint that --resume continues (default: train to "
        "the end)",
    )
    add_process_flags(t)
