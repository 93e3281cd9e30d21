"""GPG training: the paper's policy gradient with the centralised reward, batched over MJX worlds.

Estimator (say what we use): REINFORCE over W parallel worlds with discounted
reward-to-go, a per-time-step baseline (the mean over worlds) and advantages
scaled by their standard deviation; every robot's log-probability is weighted
by the same team advantage, as in the paper's Eq. (policy gradient) where the
joint policy factorises over robots. One `jit` covers sampling the
scenarios, the rollout, the gradient and the Adam step (`update`); the host
loop in `train()` only logs, evaluates and checkpoints.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.sharding import Mesh
from tqdm import tqdm

from swarm_sim import checkpoint, graph, parallel
from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig, to_dict
from swarm_sim.env import EnvState, SwarmEnv, episode_summary, rollout
from swarm_sim.io_utils import atomic_output, atomic_write_text
from swarm_sim.policy import GCNPolicy, gaussian_log_prob, gcn_policy_fn, init_params, make_policy
from swarm_sim.scenarios import training_scenario_fn

CHECKPOINT = checkpoint.CHECKPOINT_NAME
BEST = "best.msgpack"
METRICS = "metrics.jsonl"

Array = jax.Array


@struct.dataclass
class TrainState:
    params: Any
    opt_state: Any
    key: Array
    update: Array  # () updates done


@struct.dataclass
class Batch:
    obs: Array  # (T, W, N, F)
    adjacency: Array  # (T, W, N, N) graph each action was taken on
    actions: Array  # (T, W, N, D)
    rewards: Array  # (T, W)


@dataclass(frozen=True, eq=False)
class GPG:
    """The pieces of one GPG run, fixed when it is built."""

    env: SwarmEnv
    model: GCNPolicy
    optimizer: optax.GradientTransformation
    shift: str
    worlds: int
    horizon: int
    gamma: float
    shard: Callable[[Array], Array] = lambda x: x  # parallel.shard_worlds_fn: splits the world axis over devices

    def init(self, params, key: Array) -> TrainState:
        return TrainState(params=params, opt_state=self.optimizer.init(params), key=key, update=jnp.array(0))

    def collect(self, params, key: Array) -> Batch:
        """Sample W scenarios and roll the stochastic policy out for `horizon` steps (worlds split over devices)."""
        policy = gcn_policy_fn(self.model, params, self.shift, deterministic=False)

        def one(key):
            k_reset, k_run = jax.random.split(key)

            def body(state: EnvState, key):
                action = policy(state, key)
                record = (state.obs, state.adjacency, action)
                state = self.env.step(state, action)
                return state, record + (state.reward,)

            _, (obs, adj, act, rew) = jax.lax.scan(body, self.env.reset(k_reset), jax.random.split(k_run, self.horizon))
            return obs, adj, act, rew

        keys = self.shard(jax.random.split(key, self.worlds))
        obs, adj, act, rew = jax.vmap(one, out_axes=1)(keys)
        return Batch(obs=obs, adjacency=adj, actions=act, rewards=rew)

    def loss(self, params, batch: Batch) -> tuple[Array, dict[str, Array]]:
        adv = advantages(batch.rewards, self.gamma)
        shift_fn = graph.shift_operator_fn(self.shift)

        def logp(obs, adj, act):
            mean, log_std = self.model.apply(params, obs, shift_fn(adj))
            return jnp.sum(gaussian_log_prob(mean, log_std, act))  # joint over robots

        lp = jax.vmap(jax.vmap(logp))(batch.obs, batch.adjacency, batch.actions)  # (T, W)
        loss = -jnp.mean(lp * jax.lax.stop_gradient(adv))
        return loss, {"loss": loss, "reward": jnp.mean(batch.rewards)}

    def update(self, ts: TrainState) -> tuple[TrainState, dict[str, Array]]:
        """One GPG update: collect, differentiate, step Adam. Jit this."""
        key, k_collect = jax.random.split(ts.key)
        batch = self.collect(ts.params, k_collect)
        grads, stats = jax.grad(self.loss, has_aux=True)(ts.params, batch)
        updates, opt_state = self.optimizer.update(grads, ts.opt_state, ts.params)
        params = optax.apply_updates(ts.params, updates)
        stats["collision_rate"] = jnp.mean(batch.rewards == -self.env.cfg.task.beta)
        return TrainState(params=params, opt_state=opt_state, key=key, update=ts.update + 1), stats


def advantages(rewards: Array, gamma: float) -> Array:
    """Discounted reward-to-go (T, W), minus the mean over worlds at each step, over its std."""

    def back(carry, r):
        carry = r + gamma * carry
        return carry, carry

    _, rtg = jax.lax.scan(back, jnp.zeros(rewards.shape[1:]), rewards, reverse=True)
    centred = rtg - jnp.mean(rtg, axis=1, keepdims=True)
    return centred / (jnp.std(centred) + 1e-8)


def evaluate_fn(env: SwarmEnv, policy_fn_of_params: Callable, steps: int, shard: Callable = lambda x: x) -> Callable:
    """jit(params, keys (E, 2)) -> per-episode summaries (plus the mean reward per step), episodes from env.reset."""

    def one(params, key):
        k_reset, k_run = jax.random.split(key)
        state, rewards = rollout(env, policy_fn_of_params(params), env.reset(k_reset), k_run, steps, lambda s: s.reward)
        return {**episode_summary(state, env.robots, env.cfg.drone.control_dt), "mean_reward": jnp.mean(rewards)}

    return jax.jit(lambda params, keys: jax.vmap(one, in_axes=(None, 0))(params, shard(keys)))


# ---------------------------------------------------------------------------- host loop
EVAL_SEED = 12345  # evaluation scenarios during training are drawn from this seed, never from the training key
HELD_OUT_SEED = 54321  # the final evaluation of the best checkpoint uses fresh scenarios from this seed


def build(train_cfg: TrainConfig, policy_cfg: PolicyConfig, swarm: SwarmConfig, mesh: Mesh | None = None):
    """(GPG, evaluate function, eval keys) for a run; the training env keeps its first graph if static_graph.

    With a mesh, training and evaluation worlds are split over its devices.
    """
    parallel.check_divisible(train_cfg.worlds, mesh)
    shard = parallel.shard_worlds_fn(mesh)
    # evaluation episodes split over the devices when they divide evenly, else every device runs all (same numbers)
    eval_shard = shard if mesh is None or train_cfg.eval_episodes % mesh.size == 0 else parallel.shard_worlds_fn(None)
    train_graph = dataclasses.replace(swarm.graph, dynamic=not train_cfg.static_graph)
    train_task = dataclasses.replace(swarm.task, delta=swarm.task.delta + train_cfg.collision_margin)
    train_env = SwarmEnv(
        train_cfg.robots,
        training_scenario_fn(train_cfg.robots, swarm.drone.dim, swarm.drone.altitude, swap_fraction=train_cfg.swap_fraction),
        dataclasses.replace(swarm, graph=train_graph, task=train_task),
    )
    eval_env = SwarmEnv(
        train_cfg.robots,
        train_env.scenario_fn,
        dataclasses.replace(swarm, graph=dataclasses.replace(swarm.graph, dynamic=True)),
        train_env.mx,
    )
    model = make_policy(policy_cfg, swarm.drone.dim)
    schedule = optax.cosine_decay_schedule(train_cfg.lr, max(1, train_cfg.updates), alpha=0.1)
    optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))
    gpg = GPG(train_env, model, optimizer, swarm.graph.shift, train_cfg.worlds, train_cfg.horizon, train_cfg.gamma, shard)
    policy_of = lambda p: gcn_policy_fn(model, p, swarm.graph.shift, deterministic=True)  # noqa: E731
    ev = evaluate_fn(eval_env, policy_of, train_cfg.horizon, eval_shard)
    eval_keys = jax.random.split(jax.random.PRNGKey(EVAL_SEED), train_cfg.eval_episodes)
    return gpg, ev, eval_keys


def eval_stats(summary: dict[str, Array], prefix: str = "eval_") -> dict[str, float]:
    return {
        f"{prefix}success": float(jnp.mean(summary["success"])),
        f"{prefix}collisions": int(jnp.sum(summary["collisions"])),
        f"{prefix}at_goal": float(jnp.mean(summary["robots_at_goal"])),
        f"{prefix}reward": float(jnp.mean(summary["mean_reward"])),
    }


def better(a: dict, b: dict | None) -> bool:
    """Is evaluation `a` at least as good as `b`: higher success, then fewer collisions (ties go to the later one)."""
    return b is None or (a["eval_success"], -a["eval_collisions"]) >= (b["eval_success"], -b["eval_collisions"])


def train(
    run_dir: str | Path,
    train_cfg: TrainConfig = TrainConfig(),
    policy_cfg: PolicyConfig = PolicyConfig(),
    swarm: SwarmConfig = SwarmConfig(),
    resume: bool = False,
    progress: bool = True,
    record: bool = True,
    devices: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) a GPG run in `run_dir`, its worlds split over `devices` devices (default: all visible).

    Writes config.json, metrics.jsonl, checkpoint.msgpack (latest, for --resume), best.msgpack (best
    evaluation so far, what `fly --policy RUN` uses), curve.png, summary.json and, with `record`, Rerun
    recordings: training.rrd (scalars) and recordings/eval-update<N>.rrd (one evaluation flight per
    evaluation). Returns the summary. Ctrl-C saves a checkpoint and re-raises KeyboardInterrupt.
    """
    run = Path(run_dir)
    gpg, ev, eval_keys = build(train_cfg, policy_cfg, swarm, parallel.world_mesh(devices))
    params = init_params(gpg.model, jax.random.PRNGKey(train_cfg.seed), gpg.env.obs_dim, train_cfg.robots)
    ts = gpg.init(params, jax.random.PRNGKey(train_cfg.seed + 1))
    best = None
    if resume:
        blob = checkpoint.load(run / CHECKPOINT)
        ts = TrainState(
            params=checkpoint.restore_params(blob, ts.params),
            opt_state=checkpoint.restore_opt_state(blob, ts.opt_state),
            key=jnp.asarray(blob["key"], jnp.uint32),
            update=jnp.array(blob["update"]),
        )
        best = blob["meta"].get("best_eval")
    else:
        run.mkdir(parents=True, exist_ok=False)
        config = {"train": to_dict(train_cfg), "policy": to_dict(policy_cfg), "swarm": to_dict(swarm)}
        atomic_write_text(run / "config.json", json.dumps(config, indent=2))
    update_fn = jax.jit(gpg.update)
    recorder = EvalRecorder(run, gpg, swarm) if record else None
    start = int(ts.update)
    last_eval: dict[str, Any] = {}
    t0 = time.perf_counter()
    bar = tqdm(total=train_cfg.updates, initial=start, disable=not progress, desc="train", unit="upd", dynamic_ncols=True)

    def save(path: Path, state: TrainState) -> None:
        meta = {"last_eval": last_eval, "best_eval": best}
        checkpoint.save(path, state.params, policy_cfg, swarm, train_cfg, state.opt_state, int(state.update), state.key, meta)

    # `ts` is the last state whose metrics row is written: Ctrl-C anywhere saves a checkpoint that matches the log.
    try:
        with open(run / METRICS, "a") as log:
            for u in range(start, train_cfg.updates):
                new_ts, stats = update_fn(ts)
                row = {"update": u + 1, "time_s": round(time.perf_counter() - t0, 2), **{k: float(v) for k, v in stats.items()}}
                evaluate_now = (u + 1) % train_cfg.eval_every == 0 or u + 1 == train_cfg.updates
                if evaluate_now:
                    last_eval = {"update": u + 1, **eval_stats(ev(new_ts.params, eval_keys))}
                    row.update(last_eval)
                log.write(json.dumps(row) + "\n")
                log.flush()
                ts = new_ts
                if evaluate_now:
                    if better(last_eval, best):
                        best = last_eval
                        save(run / BEST, ts)
                    save(run / CHECKPOINT, ts)  # a crash or kill loses at most eval_every updates
                    if recorder is not None:
                        recorder.record(u + 1, ts.params)
                bar.update(1)
                bar.set_postfix(
                    reward=f"{row['reward']:.2f}",
                    success=f"{last_eval.get('eval_success', float('nan')):.2f}",
                    collisions=last_eval.get("eval_collisions", "-"),
                )
    except KeyboardInterrupt:
        bar.close()
        save(run / CHECKPOINT, ts)
        raise
    bar.close()
    save(run / CHECKPOINT, ts)
    summary = finish(run, gpg, ev, best, train_cfg, time.perf_counter() - t0)
    if recorder is not None:
        recorder.training_scalars()
    return summary


def finish(run: Path, gpg: GPG, ev: Callable, best: dict | None, train_cfg: TrainConfig, wall: float) -> dict[str, Any]:
    """Held-out evaluation of the best checkpoint on fresh scenarios, summary.json and the curve."""
    blob = checkpoint.load(run / BEST)
    template = init_params(gpg.model, jax.random.PRNGKey(0), gpg.env.obs_dim, train_cfg.robots)
    params = checkpoint.restore_params(blob, template)
    held_keys = jax.random.split(jax.random.PRNGKey(HELD_OUT_SEED), train_cfg.eval_episodes)
    summary = {
        "updates": train_cfg.updates,
        "wall_s": round(wall, 1),
        "best": best,
        **eval_stats(ev(params, held_keys), prefix="held_out_"),
        "held_out_episodes": train_cfg.eval_episodes,
        "held_out_seed": HELD_OUT_SEED,
    }
    atomic_write_text(run / "summary.json", json.dumps(summary, indent=2))
    write_curve(run)
    return summary


class EvalRecorder:
    """Rerun recordings of a training run: one evaluation flight per evaluation, and the training scalars."""

    def __init__(self, run: Path, gpg: GPG, swarm: SwarmConfig):
        from swarm_sim import fly  # the flight machinery; imported here to keep train importable without it

        self.run, self.swarm, self.fly = run, swarm, fly
        eval_env = dataclasses.replace(swarm, graph=dataclasses.replace(swarm.graph, dynamic=True))
        starts, goals = gpg.env.scenario_fn(jax.random.PRNGKey(EVAL_SEED))
        self.scenario = fly.Scenario(np.asarray(starts)[:, :2], np.asarray(goals)[:, :2], "training", "training", EVAL_SEED)
        env = SwarmEnv(gpg.env.robots, gpg.env.scenario_fn, eval_env, gpg.env.mx)
        policy_of = lambda p: gcn_policy_fn(gpg.model, p, swarm.graph.shift, deterministic=True)  # noqa: E731
        self.flight = fly.flight_fn(env, policy_of, gpg.horizon, keep_trajectory=True)

    def record(self, update: int, params) -> None:
        from swarm_sim import record

        summ, traj = self.fly.run_flights(self.flight, params, [self.scenario], self.swarm)
        folder = self.run / "recordings"
        folder.mkdir(exist_ok=True)
        info = {"update": update, "success": bool(summ["success"][0]), "collisions": int(summ["collisions"][0])}
        record.write_flight(folder / f"eval-update{update:05d}.rrd", traj, info, self.swarm.task)

    def training_scalars(self) -> None:
        from swarm_sim import record

        record.write_training(self.run / "training.rrd", read_metrics(self.run))


def read_metrics(run: Path) -> list[dict]:
    path = run / METRICS
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def write_curve(run: Path) -> Path:
    """Training-curve PNG: mean reward per update and evaluation success."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(run)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot([r["update"] for r in rows], [r["reward"] for r in rows], lw=0.8)
    ax[0].set(xlabel="update", ylabel="mean reward per step", title="GPG training reward")
    ev_rows = [r for r in rows if "eval_success" in r]
    ax[1].plot([r["update"] for r in ev_rows], [r["eval_success"] for r in ev_rows], marker="o")
    ax[1].set(xlabel="update", ylabel="success rate", ylim=(-0.02, 1.02), title="evaluation (mean action)")
    fig.tight_layout()
    out = run / "curve.png"
    with atomic_output(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out
