"""Acting: THE unroll, and what training and evaluation build on it (learn/flights.py builds the flights on it).

`unroll` is the only loop over control steps in swarm-sim. Around it:
  collect       W worlds of a stochastic policy for training (obs, graph, action, reward per step)
  evaluate_fn   the evaluator every algorithm uses: episodes from env.reset, episode summaries, mean reward

With a `limit`, a world whose limit is reached keeps its state unchanged for the remaining steps, so flights of
different lengths share one compiled program.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.core.types import Array, PolicyFn, PolicyOf
from swarm_sim.task.env import EnvState, SwarmEnv
from swarm_sim.task.shield import Barriers
from swarm_sim.task.worlds import WORLDS

Observe = Callable[[EnvState, Array, EnvState], Any]
"""(state before, action, state after) -> what the unroll keeps of a step."""


def next_reward(state: EnvState, action: Array, nxt: EnvState) -> Array:
    return nxt.reward


def unroll(
    env: SwarmEnv,
    policy_fn: PolicyFn,
    state: EnvState,
    key: Array,
    steps: int,
    observe: Observe = next_reward,
    limit: Array | None = None,
) -> tuple[EnvState, Any]:
    """Run `steps` control steps of one world under `lax.scan`: (final state, observe(...) stacked per step).

    Step t draws its policy key from split(key, steps)[t]. With `limit` (a traced int), steps from `limit` on leave
    the state unchanged, its step count `t` too (observe still runs; mask what it returns with `state.t < limit`
    where that matters).
    """
    return unroll_keys(env, policy_fn, state, jax.random.split(key, steps), observe, limit)


def unroll_keys(
    env: SwarmEnv, policy_fn: PolicyFn, state: EnvState, keys: Array, observe: Observe = next_reward, limit: Array | None = None
) -> tuple[EnvState, Any]:
    """`unroll` with the policy keys given, one per step (S, 2): a flight run in segments passes each its slice."""

    def body(state: EnvState, k: Array):
        action = policy_fn(state, k)
        nxt = env.step(state, action)
        if limit is not None:
            active = state.t < limit
            nxt = jax.tree_util.tree_map(lambda new, old: jnp.where(active, new, old), nxt, state)
        return nxt, observe(state, action, nxt)

    return jax.lax.scan(body, state, keys)


# ---------------------------------------------------------------------------- training collection
@struct.dataclass
class Transitions:
    obs: Array  # (T, W, N, F) observation each action was taken on
    adjacency: Array  # (T, W, N, N) graph each action was taken on
    actions: Array  # (T, W, N, D)
    rewards: Array  # (T, W) team reward (EnvState.reward) of the step the action led to
    robot_rewards: Array | None = None  # (T, W, N) or (T, W): collect's `reward` of each step, if it was given one
    labels: Array | None = None  # (T, W, N, D) a teacher's action on each state, if collect was given a teacher
    barriers: Barriers | None = None  # (T, W, ...) each state's shield constraints, if collect was given barriers


def collect(
    env: SwarmEnv,
    policy_fn: PolicyFn,
    key: Array,
    worlds: int,
    horizon: int,
    shard=lambda x: x,
    reward=None,
    teacher: PolicyFn | None = None,
    teaching: Array | None = None,
    barriers=None,
) -> Transitions:
    """Sample `worlds` scenarios from env.reset and unroll a (stochastic) policy `horizon` steps in each; `reward`
    (task/rewards.py, (state, action, next) -> reward) adds that reward of every step as robot_rewards, `teacher` (a
    deterministic controller) adds its action on every state the policy visited as labels (DAgger's data). With
    `teaching` (a traced bool, the same for every world) the teacher is asked only while it is true; the labels are
    zero otherwise (a loss that no longer weighs them skips the teacher's cost). `barriers` (state -> Barriers,
    task/shield.py) adds every state's shield constraints, for a loss on the commands that break them."""

    def label(state: EnvState, action: Array) -> Array:
        ask = lambda: jnp.clip(teacher(state, jax.random.PRNGKey(0)), -1.0, 1.0)  # noqa: E731  (the env clips so)
        return ask() if teaching is None else jax.lax.cond(teaching, ask, lambda: jnp.zeros_like(action))

    def record(state: EnvState, action: Array, nxt: EnvState) -> dict[str, Array]:
        kept = {"obs": state.obs, "adjacency": state.adjacency, "actions": action, "rewards": nxt.reward}
        if reward is not None:
            kept["robot_rewards"] = reward(state, action, nxt)
        if teacher is not None:
            kept["labels"] = label(state, action)
        if barriers is not None:
            kept["barriers"] = barriers(state)
        return kept

    def one(state, k_run):
        return unroll(env, policy_fn, state, k_run, horizon, record)[1]

    states, k_run = reset_worlds(env, shard(jax.random.split(key, worlds)))
    return Transitions(**jax.vmap(one, out_axes=1, axis_name=WORLDS)(states, k_run))


def reset_worlds(env: SwarmEnv, keys: Array) -> tuple[EnvState, Array]:
    """(first states, batched over worlds; run keys (W, 2)): each world's key (W, 2) split into its reset key and its
    run key. The states come out of a vmap of their own, so every leaf is batched over the worlds, and an unroll
    vmapped over them has JAX batch its step's program once: a scan whose carry has a leaf that is the same in every
    world is batched a second time."""
    k_reset, k_run = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
    return jax.vmap(env.reset, axis_name=WORLDS)(k_reset), k_run


def collect_worlds(
    parts, policy_fn: PolicyFn, key: Array, horizon: int, shard=lambda x: x, reward_of=None, teacher=None, teaching=None,
    barriers_of=None,
):  # fmt: skip
    """`collect` over envs of one task with different physics, ((env, worlds), ...), their batches joined along the
    worlds axis; `reward_of(env)` is the reward of each, `barriers_of(env)` its barriers. One env collects exactly as
    `collect` does."""

    def one(env, worlds, k):
        of = lambda f: f(env) if f else None  # noqa: E731
        return collect(env, policy_fn, k, worlds, horizon, shard, of(reward_of), teacher, teaching, of(barriers_of))

    if len(parts) == 1:
        return one(*parts[0], key)
    batches = [one(env, worlds, k) for (env, worlds), k in zip(parts, jax.random.split(key, len(parts)), strict=True)]
    return jax.tree_util.tree_map(lambda *x: jnp.concatenate(x, axis=1), *batches)


# ---------------------------------------------------------------------------- episodes and evaluation
def episode_summary(env: SwarmEnv, state: EnvState) -> dict[str, Array]:
    """End-of-episode numbers of one world of `env`."""
    collided_pairs, unsafe = state.contacts.collided_pairs(), state.contacts.collided_robots()
    at_goal = state.metrics["at_goal"]
    success = (at_goal == env.robots) & (collided_pairs == 0)
    touched = jnp.zeros((), jnp.int32)
    if env.among_obstacles:
        touched = jnp.sum(state.ever_touched).astype(jnp.int32)
        success, unsafe = success & (touched == 0), unsafe | state.ever_touched
    out = {
        "robots_at_goal": at_goal,
        "success": success,
        "collisions": collided_pairs,
        "obstacle_collisions": touched,  # robots that ever came closer to an obstacle's surface than their radius
        "safe_robots": jnp.sum(~unsafe),  # never closer than delta to another, nor touched an obstacle
        "min_separation_m": state.min_separation,
        "time_to_formation_s": jnp.where(state.formation_step >= 0, state.formation_step * env.cfg.drone.control_dt, jnp.nan),
        "mean_dist_m": state.metrics["mean_dist"],
    }
    return {**out, "load": state.load} if state.load else out  # the sparse path: how full its cell list got


def evaluate_fn(env: SwarmEnv, policy_of: PolicyOf, steps: int, shard: Callable = lambda x: x) -> Callable:
    """jit(params, keys (E, 2)) -> per-episode summaries plus the mean reward per step, episodes from env.reset."""

    def one(params, first, k_run):
        state, rewards = unroll(env, policy_of(params), first, k_run, steps)
        return {**episode_summary(env, state), "mean_reward": jnp.mean(rewards)}

    def run(params, keys):
        states, k_run = reset_worlds(env, shard(keys))
        return jax.vmap(one, in_axes=(None, 0, 0), axis_name=WORLDS)(params, states, k_run)

    return jax.jit(run)


def eval_stats(summary: dict[str, Array], prefix: str = "eval_") -> dict[str, float]:
    """An evaluation's summaries as the four numbers the trainer logs."""
    return {
        f"{prefix}success": float(jnp.mean(summary["success"])),
        f"{prefix}collisions": int(jnp.sum(summary["collisions"])),
        f"{prefix}at_goal": float(jnp.mean(summary["robots_at_goal"])),
        f"{prefix}reward": float(jnp.mean(summary["mean_reward"])),
    }
