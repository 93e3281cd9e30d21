"""`swarm-sim train`'s flags: every one defaults to None in the parser, so a given flag can be told from a default one
(cli/train.py fills the rest from the config defaults, or from the resumed run)."""

from __future__ import annotations

import argparse

from swarm_sim import argtypes, limits, registry
from swarm_sim.cli import train_obstacles
from swarm_sim.cli.flags import add_dynamics_flag, add_randomisation_flags
from swarm_sim.config import GRAPH_KINDS, PROXIMITY, REWARDS, SHIFTS, TRAINING_SCENARIOS
from swarm_sim.learn import distributed

robots_type = argtypes.int_at_least(1, limits.MAX_ROBOTS)
_widths = argtypes.int_list(1, limits.MAX_WIDTH, unique=False)  # 32,32 is two layers


def layer_widths(text: str) -> tuple[int, ...]:
    widths = _widths(text)
    if len(widths) > limits.MAX_LAYERS:
        raise argparse.ArgumentTypeError(f"expected at most {limits.MAX_LAYERS} hidden layers, got {len(widths)}")
    return widths


def add_train(sub) -> None:
    from swarm_sim.config import PolicyConfig, TrainConfig

    t = sub.add_parser("train", help="train a policy (GPG by default; --algo for the baselines)")
    tc, pc = TrainConfig(), PolicyConfig()
    algos = "; ".join(f"{a.name}: {a.description}" for a in registry.ALGORITHMS.values())
    t.add_argument("--algo", help=f"{algos} (default gpg)")
    t.add_argument("--robots", type=robots_type, help=f"robots per world (default {tc.robots})")
    t.add_argument("--hops", type=argtypes.int_at_least(1, limits.MAX_HOPS), help=f"K, taps per graph filter (default {pc.hops})")
    t.add_argument(
        "--hidden", type=layer_widths, help=f"hidden layer widths, comma-separated (default {','.join(map(str, pc.hidden))})"
    )
    t.add_argument(
        "--init-log-std",
        type=argtypes.finite_float,
        help=f"initial log std of the Gaussian head (default {pc.init_log_std}; -1.5 trains 5+ robots)",
    )
    t.add_argument(
        "--odd",
        action="store_true",
        default=None,
        help="make the GCN actor odd, (f(x) - f(-x)) / 2: symmetric under turning the plane by 180 degrees, and a robot "
        "at rest on its goal commands exactly 0 (gpg and gppo; default off)",
    )
    t.add_argument(
        "--worlds", type=argtypes.int_at_least(1, limits.MAX_WORLDS), help=f"MJX worlds per update (default {tc.worlds})"
    )
    t.add_argument(
        "--updates", type=argtypes.int_at_least(1, limits.MAX_UPDATES), help=f"total policy updates (default {tc.updates})"
    )
    t.add_argument(
        "--horizon", type=argtypes.int_at_least(1, limits.MAX_STEPS), help=f"control steps per episode (default {tc.horizon})"
    )
    t.add_argument("--lr", type=argtypes.positive_float, help=f"Adam learning rate (default {tc.lr})")
    t.add_argument("--seed", type=argtypes.seed, help=f"training seed (default {tc.seed})")
    every = argtypes.int_at_least(1, limits.MAX_UPDATES)
    t.add_argument("--eval-every", type=every, help=f"updates between evaluations (default {tc.eval_every})")
    episodes = argtypes.int_at_least(1, limits.MAX_WORLDS)
    t.add_argument("--eval-episodes", type=episodes, help=f"episodes per evaluation (default {tc.eval_episodes})")
    add_scenario_flags(t, tc)
    add_graph_flags(t)
    add_dynamics_flag(t, "physics to train on", default=None, shown_default="default velocity")
    add_randomisation_flags(t)
    train_obstacles.add_flags(t)
    add_teacher_flags(t)
    t.add_argument("--out", help="run folder (default runs/gcn-<robots>robots-k<hops>-seed<seed>)")
    t.add_argument("--resume", metavar="RUN", help="continue the run in this folder up to --updates, with its own settings")
    t.add_argument("--no-record", action="store_true", help="do not write Rerun recordings of evaluation rollouts")
    t.add_argument("--devices", type=argtypes.int_at_least(1), help="devices to split the worlds over (default: all visible)")
    distributed.add_arguments(t)


def add_scenario_flags(t, tc) -> None:
    """What training worlds look like: scenarios, reward, sizes, the graph kept or rebuilt."""
    from swarm_sim.config import TaskConfig

    swaps = f"share of training worlds that are antipodal swaps (default {tc.swap_fraction})"
    t.add_argument("--swap-fraction", type=argtypes.fraction, help=swaps)
    t.add_argument(
        "--collision-margin",
        type=argtypes.float_in(0.0, 2.0),
        metavar="M",
        help=f"while training, robots closer than delta + M count as colliding (default {tc.collision_margin} m; "
        "evaluations use delta)",
    )
    t.add_argument("--reward", choices=REWARDS, help=f"training reward (default {tc.reward})")
    t.add_argument(
        "--collision-penalty",
        type=argtypes.float_in(0.0, 1000.0),
        metavar="P",
        help=f"--reward per_robot: subtracted on each step a robot is too close to another (default "
        f"{TaskConfig().collision_penalty})",
    )
    t.add_argument(
        "--settle-penalty",
        type=argtypes.float_in(0.0, 1000.0),
        metavar="P",
        help="--reward per_robot: subtracted x speed / v_max on each step a robot ends at its goal, so resting on it pays "
        f"more than circling it (default {TaskConfig().settle_penalty:g})",
    )
    t.add_argument(
        "--scenario",
        choices=TRAINING_SCENARIOS,
        help=f"training scenarios: swaps and lines of goals, or constant density (default {tc.scenario})",
    )
    t.add_argument(
        "--area-per-robot",
        type=argtypes.float_in(1.0, 100.0),
        metavar="M2",
        help=f"--scenario density: m^2 per robot of its grid layouts; less packs them tighter (default {tc.area_per_robot})",
    )
    t.add_argument(
        "--curriculum",
        type=argtypes.int_list(2, limits.MAX_ROBOTS, ascending=True),
        metavar="N1,N2,...",
        help="train on these swarm sizes in turn, an equal share of the updates each; list them smallest first (8,4 is "
        "refused) and give at least one update per size (gppo; default: --robots)",
    )
    t.add_argument(
        "--static-graph",
        action="store_true",
        default=None,
        help="keep each world's first graph while training (the paper's choice; default: rebuilt every step)",
    )


def add_teacher_flags(t) -> None:
    from swarm_sim.agent_config import TEACHERS, GPPOConfig

    g = GPPOConfig()
    t.add_argument(
        "--teacher",
        choices=("none", *TEACHERS),
        help=f"gppo: also regress the actor on this controller's actions on the states it visits (DAgger), at a weight "
        f"falling to 0 over --teacher-share of the updates (default {g.teacher})",
    )
    t.add_argument(
        "--teacher-share",
        type=argtypes.positive_float_at_most(1.0),
        help=f"share of the updates the teacher's weight lasts (default {g.teacher_share})",
    )
    t.add_argument(
        "--teacher-coef",
        type=argtypes.float_in(0.0, 100.0),
        help=f"the teacher's weight at the first update (default {g.teacher_coef})",
    )


def add_graph_flags(t) -> None:
    from swarm_sim.config import GraphConfig

    gc = GraphConfig()
    t.add_argument("--graph", choices=GRAPH_KINDS, help=f"graph rule (default {gc.kind})")
    t.add_argument("--k", type=robots_type, help=f"neighbours per robot for --graph knn (default {gc.k})")
    t.add_argument(
        "--radius", type=argtypes.positive_float, help=f"connection radius in m for --graph radius (default {gc.radius})"
    )
    t.add_argument("--shift", choices=SHIFTS, help=f"graph shift operator S (default {gc.shift}: I - D^-1/2 A D^-1/2)")
    t.add_argument(
        "--proximity",
        choices=PROXIMITY,
        help=f"weight of a neighbour at distance d in the observation: 1 - d/R or 1/d - 1/R (default {gc.proximity})",
    )
    t.add_argument(
        "--closing-velocity",
        action="store_true",
        default=None,
        help="add neighbours' relative velocities to the observation, weighted as their offsets (default off)",
    )
    from swarm_sim.config import MAX_COMMAND_HISTORY

    t.add_argument(
        "--command-history",
        type=argtypes.int_in(0, MAX_COMMAND_HISTORY),
        metavar="H",
        help="add each robot's own last H commanded velocities to its observation: what a delayed or lagging airframe "
        "has yet to act on (default 0)",
    )
