"""Flying a formation: scenario from user choices, a controller, one rollout, a summary.

Host-side shell around the pure env: layouts come from `formations.py`
(seeded NumPy), the rollout is one jitted `lax.scan`, and the summary is
plain Python numbers ready for JSON.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim import checkpoint, formations, graph, metrics, scenarios
from swarm_sim.config import GraphConfig, SwarmConfig
from swarm_sim.env import EnvState, PolicyFn, SwarmEnv, episode_summary, rollout
from swarm_sim.errors import UserError
from swarm_sim.policy import gcn_policy_fn, goto_policy_fn, init_params, make_policy
from swarm_sim.scenarios import fixed_scenario_fn

POLICY_DIR = Path(__file__).resolve().parent.parent / "policies"
DEFAULT_POLICY = POLICY_DIR / "gcn_3robots.msgpack"
CONTROLLERS = ("gcn", "goto")
BEST_NAME = "best.msgpack"  # in a run folder: the checkpoint with the best evaluation (train.BEST)


@dataclass(frozen=True)
class Scenario:
    """Where each robot starts and its goal, both (N, 2), plus how they were made."""

    starts: np.ndarray
    goals: np.ndarray
    formation: str
    start: str
    seed: int


def build_scenario(
    robots: int,
    formation: str = "arrowhead",
    start: str = "random",
    seed: int = 0,
    spacing: float = 2.0,
    distance: float = 10.0,
    assign: str = "optimal",
) -> Scenario:
    """Starts centred on the origin, the formation centred `distance` m along +x, goals assigned per robot.

    'swap' ignores `start` and `distance`: robots start on a circle and fly to the antipodal points.
    `formation` may also be the path of a .csv or .json file of goal points (used as given, not recentred).
    """
    if robots < 1:
        raise UserError(f"--robots must be a positive integer, got {robots}")
    rng = np.random.default_rng(seed)
    if formation == "swap":
        starts = formations.circle(robots, spacing)
        return Scenario(starts, -starts, formation, "circle", seed)
    if formation.lower().endswith((".csv", ".json")) or Path(formation).suffix:
        goals = formations.load_points(formation, robots)
    else:
        goals = formations.formation(formation, robots, spacing) + np.array([distance, 0.0])
    starts = formations.start_layout(start, robots, spacing, rng)
    goals = formations.assign_goals(starts, goals, assign)
    return Scenario(starts, goals, formation, start, seed)


def episode_steps(scn: Scenario, cfg: SwarmConfig, duration: float | None = None) -> int:
    """Control steps to fly: the given duration, or the longest straight path at v_max, x1.5, plus 15 s."""
    if duration is None:
        longest = float(np.max(np.linalg.norm(scn.goals - scn.starts, axis=1)))
        duration = 1.5 * longest / cfg.drone.v_max + 15.0
    return max(1, int(math.ceil(duration / cfg.drone.control_dt)))


PolicyOfParams = Callable[[Any], PolicyFn]  # params -> policy function


def load_controller(
    controller: str, policy_path: str | Path | None, cfg: SwarmConfig
) -> tuple[PolicyOfParams, Any, SwarmConfig, str]:
    """(policy builder, its parameters, swarm config to fly with, label).

    The GCN flies with its checkpoint's physics and graph rule, the graph rebuilt every step (test time).
    A run folder resolves to its best checkpoint.
    """
    if controller == "goto":
        return (lambda params: goto_policy_fn(cfg.drone)), None, cfg, "goto"
    if controller != "gcn":
        raise UserError(f"unknown controller {controller!r}: choose one of {', '.join(CONTROLLERS)}")
    path = policy_file(policy_path)
    blob = checkpoint.load(path)
    swarm: SwarmConfig = blob["swarm"]
    swarm = dataclasses.replace(swarm, graph=dataclasses.replace(swarm.graph, dynamic=True))
    model = make_policy(blob["policy"], swarm.drone.dim)
    template = init_params(model, jax.random.PRNGKey(0), 3 * swarm.drone.dim)
    params = checkpoint.restore_params(blob, template)
    return (lambda p: gcn_policy_fn(model, p, swarm.graph.shift, deterministic=True)), params, swarm, str(path)


def policy_file(policy_path: str | Path | None) -> Path:
    """The checkpoint to fly: the shipped policy by default; for a run folder its best.msgpack, else its checkpoint."""
    path = Path(policy_path) if policy_path else DEFAULT_POLICY
    if path.is_dir() and (path / BEST_NAME).is_file():
        return path / BEST_NAME
    return checkpoint.resolve(path)


STATUS_FLYING, STATUS_AT_GOAL, STATUS_COLLISION = 0, 1, 2


def flight_observer(max_degree: int, cfg: SwarmConfig):
    """Per-step record for summaries and recordings: positions, metrics, reward, graph edges, per-drone status."""

    def observe(state: EnvState) -> dict[str, Any]:
        dist = metrics.pairwise_distances(state.pos)
        idx, valid = graph.edge_list(state.adjacency, dist, max_degree)
        at_goal = jnp.linalg.norm(state.pos - state.goals, axis=-1) <= cfg.task.epsilon
        colliding = jnp.any(dist < cfg.task.delta, axis=-1)
        status = jnp.where(colliding, STATUS_COLLISION, jnp.where(at_goal, STATUS_AT_GOAL, STATUS_FLYING)).astype(jnp.int8)
        return {
            "pos": state.pos,
            "vel": state.vel,
            "reward": state.reward,
            "metrics": state.metrics,
            "edges": idx,
            "edge_valid": valid,
            "status": status,
        }

    return observe


def fly(
    scn: Scenario,
    controller: str = "gcn",
    policy_path: str | Path | None = None,
    cfg: SwarmConfig = SwarmConfig(),
    duration: float | None = None,
    keep_trajectory: bool = False,
) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """Fly one episode; returns the summary and, if asked, the per-step trajectory as NumPy arrays."""
    summaries, trajectory = fly_many([scn], controller, policy_path, cfg, duration, keep_trajectory)
    return summaries[0], trajectory


def fly_many(
    scns: list[Scenario],
    controller: str = "gcn",
    policy_path: str | Path | None = None,
    cfg: SwarmConfig = SwarmConfig(),
    duration: float | None = None,
    keep_trajectory: bool = False,
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray] | None]:
    """Fly scenarios of one swarm size as parallel worlds in one jitted rollout (the longest one sets the steps).

    With keep_trajectory, the first scenario's per-step trajectory comes back as NumPy arrays.
    """
    policy_of_params, params, swarm, label = load_controller(controller, policy_path, cfg)
    robots = len(scns[0].starts)
    env = SwarmEnv(robots, fixed_scenario_fn(scns[0].starts, scns[0].goals, swarm.drone.dim, swarm.drone.altitude), swarm)
    steps = max(episode_steps(s, swarm, duration) for s in scns)
    run = flight_fn(env, policy_of_params, steps, keep_trajectory)
    t0 = time.perf_counter()
    summ, traj = run_flights(run, params, scns, swarm)
    wall = time.perf_counter() - t0
    summaries = [
        {
            "robots": robots,
            **episode_numbers(summ, i, ndigits=4),
            "mean_dist_m": float(summ["mean_dist_m"][i]),
            "seed": s.seed,
            "policy": label,
            "controller": controller,
            "formation": s.formation,
            "start": s.start,
            "steps": steps,
            "sim_time_s": round(steps * swarm.drone.control_dt, 3),
            "wall_s": round(wall, 3),
        }
        for i, s in enumerate(scns)
    ]
    return summaries, traj


def flight_fn(env: SwarmEnv, policy_of_params: PolicyOfParams, steps: int, keep_trajectory: bool) -> Callable:
    """jit(params, starts (S, N, dim), goals (S, N, dim), keys (S, 2)) -> (first states, first world's trajectory, summaries).

    Parameters are an argument, so one compiled function serves every set of weights (training records with it).
    """
    observer = flight_observer(_max_degree(env.cfg.graph, env.robots), env.cfg) if keep_trajectory else (lambda s: ())

    def one(params, s, g, key):
        state = env.reset_to(s, g)
        final, traj = rollout(env, policy_of_params(params), state, key, steps, observer)
        return state, traj, episode_summary(final, env.robots, env.cfg.drone.control_dt)

    def run(params, starts, goals, keys):
        first, traj, summ = jax.vmap(one, in_axes=(None, 0, 0, 0))(params, starts, goals, keys)
        return first, jax.tree_util.tree_map(lambda x: x[0], traj), summ

    return jax.jit(run)


def run_flights(
    run: Callable, params, scns: list[Scenario], swarm: SwarmConfig
) -> tuple[dict[str, np.ndarray], dict[str, Any] | None]:
    """Call a `flight_fn` on scenarios; NumPy summaries and (if it keeps one) the first world's trajectory."""
    lift = lambda pts: scenarios.lift(jnp.asarray(np.stack(pts), jnp.float32), swarm.drone.dim, swarm.drone.altitude)  # noqa: E731
    keys = jnp.stack([jax.random.PRNGKey(s.seed) for s in scns])
    first, traj, summ = jax.block_until_ready(run(params, lift([s.starts for s in scns]), lift([s.goals for s in scns]), keys))
    summ = jax.tree_util.tree_map(np.asarray, summ)
    if not traj:
        return summ, None
    traj = jax.tree_util.tree_map(np.asarray, traj)
    traj.update(
        pos0=np.asarray(first.pos[0]),
        goals=np.asarray(first.goals[0]),
        control_dt=swarm.drone.control_dt,
        altitude=swarm.drone.altitude,
    )
    return summ, traj


def _max_degree(g: GraphConfig, robots: int) -> int:
    return min(robots - 1, 2 * g.k if g.kind == "knn" else 12) if robots > 1 else 1


def episode_numbers(summ: dict, i: int, ndigits: int | None = None) -> dict[str, Any]:
    """Episode i of batched env.episode_summary output as Python numbers; inf/nan (never formed, no pair) -> None.

    `ndigits` rounds the distances and times (what `fly` prints); None keeps full precision (eval's raw numbers).
    """

    def finite(x) -> float | None:
        x = float(x)
        return (x if ndigits is None else round(x, ndigits)) if math.isfinite(x) else None

    return {
        "robots_at_goal": int(summ["robots_at_goal"][i]),
        "success": bool(summ["success"][i]),
        "collisions": int(summ["collisions"][i]),
        "min_separation_m": finite(summ["min_separation_m"][i]),
        "time_to_formation_s": finite(summ["time_to_formation_s"][i]),
    }


__all__ = ["Scenario", "build_scenario", "fly", "load_controller", "episode_steps", "DEFAULT_POLICY"]
