"""Baselines for `swarm-sim eval`: a classical reactive controller, VPG and PPO.

Owns three things and the host loop that trains the two learned ones:
  reactive   potential fields: go-to-goal plus repulsion from neighbours within a radius, with a sideways
             ("swirl") component so that head-on pairs pass each other instead of stopping face to face.
  VPG        the paper's vanilla policy gradient: GPG's own estimator (`train.GPG`, unchanged) with an MLP
             applied to each robot's own observation instead of the graph filters (the shift is ignored).
  PPO        centralised PPO: one MLP maps the concatenated observations of all N robots to all N actions,
             a separate critic MLP gives the value; GAE, clipped surrogate, a few epochs of minibatches per
             batch. It collects with `train.GPG.collect`, so its batches are sampled exactly like GPG's.
  train_baseline  the host loop for VPG and PPO: writes a run folder in train.train's format
             (config.json, metrics.jsonl rows {update, time_s, reward, loss, collision_rate, eval_*},
             summary.json with the held-out evaluation of the best parameters), so one reader serves all.

Every algorithm spends the same environment steps per update (worlds x horizon); PPO's epochs reuse its batch.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import serialization, struct
from tqdm import tqdm

from swarm_sim import metrics, train
from swarm_sim.config import DroneConfig, PolicyConfig, SwarmConfig, TrainConfig, to_dict
from swarm_sim.env import EnvState, PolicyFn, SwarmEnv
from swarm_sim.io_utils import atomic_write_bytes, atomic_write_text
from swarm_sim.policy import gaussian_log_prob, gcn_policy_fn, goto_policy_fn

Array = jax.Array


# ============================================================================ reactive controller
@struct.dataclass
class ReactiveParams:
    """Gains of the reactive controller; a pytree, so several controllers can share one compiled flight."""

    radius: float = 1.2
    """Neighbours closer than this (m) push; below the 2 m formation spacing, so robots at their goals don't."""
    gain: float = 2.0
    """Push (m/s) at the collision distance; 0 turns the controller into go-to-goal exactly."""
    swirl: float = 0.5
    """Sideways share of the push, always to the same side: two robots meeting head-on both veer right."""


REACTIVE = ReactiveParams()
GOTO_AS_REACTIVE = ReactiveParams(gain=0.0)  # adds exactly 0 to goto_policy_fn's action (tests/test_eval.py)


def avoidance_velocity(pos: Array, params: ReactiveParams, delta: float) -> Array:
    """(N, dim) repulsive velocity: sum over neighbours j within `radius` of w(d) (u_ij + swirl * rot90(u_ij)).

    u_ij is the unit vector from j to i and w(d) = ((radius - d) / (radius - delta))^2 clipped to [0, 1], so
    the push grows smoothly from 0 at the radius to `gain` at the collision distance. rot90 turns in the x-y
    plane (a 3-D swarm keeps its height component).
    """
    dist = metrics.pairwise_distances(pos)  # +inf on the diagonal: no self-push
    near = dist < params.radius
    d = jnp.where(near, dist, 1.0)
    w = jnp.where(near, jnp.clip((params.radius - d) / (params.radius - delta), 0.0, 1.0) ** 2, 0.0)
    away = jnp.sum(w[..., None] * (pos[:, None, :] - pos[None, :, :]) / d[..., None], axis=1)
    side = jnp.zeros_like(away).at[:, 0].set(-away[:, 1]).at[:, 1].set(away[:, 0])
    return params.gain * (away + params.swirl * side)


def reactive_policy_fn(drone: DroneConfig, params: ReactiveParams = REACTIVE, delta: float = 0.3) -> PolicyFn:
    """Potential fields: goto_policy_fn's action plus the avoidance velocity in units of dv_max.

    Uses only state.pos, goals and cmd (through goto); no graph, no learning. The env clips the action to
    [-1, 1] and the commanded velocity to the v_max box, as for every controller.
    """
    goto = goto_policy_fn(drone)

    def policy(state: EnvState, key: Array) -> Array:
        return goto(state, key) + avoidance_velocity(state.pos, params, delta) / drone.dv_max

    return policy


def policy_of_reactive(drone: DroneConfig, delta: float) -> Callable[[ReactiveParams], PolicyFn]:
    """params -> reactive policy: the builder a flight takes, so goto and reactive share one compiled flight."""
    return lambda params: reactive_policy_fn(drone, params, delta)


# ============================================================================ VPG: per-robot MLP through GPG
class MLPPolicy(nn.Module):
    """The paper's VPG network: an MLP on each robot's own observation, ReLU, the GCN's Gaussian head.

    Same call signature as GCNPolicy, `(obs (N, F), shift (N, N)) -> (mean, log_std)`; the shift is ignored,
    so `train.GPG` trains it with its own estimator unchanged.
    """

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = PolicyConfig.init_log_std  # the GCN's exploration noise, for a fair comparison

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        del shift  # no communication
        z = obs
        for width in self.hidden:
            z = nn.relu(nn.Dense(width)(z))
        mean = nn.Dense(self.action_dim, kernel_init=nn.initializers.normal(0.01))(z)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


def eval_env_of(train_env: SwarmEnv, swarm: SwarmConfig) -> SwarmEnv:
    """The env train.build evaluates in: the training scenarios, `swarm` as given (no training collision margin),
    the graph rebuilt every step. (train.build does not return it; see the report on this module.)"""
    graph = dataclasses.replace(swarm.graph, dynamic=True)
    return SwarmEnv(train_env.robots, train_env.scenario_fn, dataclasses.replace(swarm, graph=graph), train_env.mx)


def build_vpg(train_cfg: TrainConfig, swarm: SwarmConfig, hidden: Sequence[int] = (64, 64)):
    """(GPG with the MLP as its model, evaluate function, eval keys): GPG's env, optimiser and estimator."""
    gpg, _, eval_keys = train.build(train_cfg, PolicyConfig(), swarm)
    model = MLPPolicy(action_dim=swarm.drone.dim, hidden=tuple(hidden))
    vpg = dataclasses.replace(gpg, model=model)
    ev = train.evaluate_fn(
        eval_env_of(gpg.env, swarm), lambda p: gcn_policy_fn(model, p, vpg.shift, deterministic=True), train_cfg.horizon
    )
    return vpg, ev, eval_keys


# ============================================================================ PPO: centralised actor-critic
@dataclass(frozen=True)
class PPOConfig:
    """PPO's own settings; worlds, horizon, gamma and the update count are GPG's (same env-step budget)."""

    lr: float = 3e-4
    epochs: int = 4
    minibatches: int = 4
    clip: float = 0.2
    gae_lambda: float = 0.95
    vf_coef: float = 0.5
    hidden: tuple[int, ...] = (64, 64)


class JointActor(nn.Module):
    """Centralised policy: the flattened observations of all N robots in, a Gaussian over all N actions out.

    Same call signature as GCNPolicy (the shift is ignored), so `train.GPG.collect` samples with it.
    """

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = PolicyConfig.init_log_std  # the GCN's exploration noise, for a fair comparison

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        del shift
        n = obs.shape[0]
        z = obs.reshape(-1)
        for width in self.hidden:
            z = jnp.tanh(nn.Dense(width)(z))
        mean = nn.Dense(n * self.action_dim, kernel_init=nn.initializers.normal(0.01))(z).reshape(n, self.action_dim)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (n, self.action_dim))
        return mean, log_std


class JointCritic(nn.Module):
    """Value of the joint state: the flattened observations in, one number out."""

    hidden: Sequence[int] = (64, 64)

    @nn.compact
    def __call__(self, obs: Array) -> Array:
        z = obs.reshape(-1)
        for width in self.hidden:
            z = jnp.tanh(nn.Dense(width)(z))
        return nn.Dense(1)(z)[0]


def gae(rewards: Array, values: Array, gamma: float, lam: float) -> Array:
    """Generalised advantage estimates (T, W) for rewards and values (T, W).

    Episodes end at the horizon, as in GPG's reward-to-go, so the value after the last step is 0.
    """
    next_values = jnp.concatenate([values[1:], jnp.zeros_like(values[:1])], axis=0)
    deltas = rewards + gamma * next_values - values

    def back(carry, delta):
        carry = delta + gamma * lam * carry
        return carry, carry

    _, adv = jax.lax.scan(back, jnp.zeros(rewards.shape[1:]), deltas, reverse=True)
    return adv


def clipped_surrogate(logp_new: Array, logp_old: Array, adv: Array, clip: float) -> Array:
    """PPO's objective (to maximise): mean of min(r A, clip(r, 1 - eps, 1 + eps) A), r = exp(logp_new - logp_old)."""
    ratio = jnp.exp(logp_new - logp_old)
    return jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - clip, 1.0 + clip) * adv))


@struct.dataclass
class PPOSamples:
    obs: Array  # (S, N, F)
    actions: Array  # (S, N, D)
    logp: Array  # (S,) joint log-probability under the collecting policy
    adv: Array  # (S,) advantages, standardised over the batch
    returns: Array  # (S,) value targets


@dataclass(frozen=True, eq=False)
class PPO:
    """The pieces of one PPO run. `collector` is a train.GPG whose model is the JointActor (used to collect only)."""

    collector: train.GPG
    critic: JointCritic
    optimizer: optax.GradientTransformation
    cfg: PPOConfig

    @property
    def env(self) -> SwarmEnv:
        return self.collector.env

    @property
    def value_scale(self) -> float:
        """Rewards are scaled by (1 - gamma) / beta for the critic, so value targets lie in [-1, 0]."""
        return (1.0 - self.collector.gamma) / self.env.cfg.task.beta

    def init(self, params, key: Array) -> train.TrainState:
        return train.TrainState(params=params, opt_state=self.optimizer.init(params), key=key, update=jnp.array(0))

    def joint_log_prob(self, actor_params, obs: Array, actions: Array) -> Array:
        """log pi(a | s) of the joint action of one world: (N, F), (N, D) -> ()."""
        mean, log_std = self.collector.model.apply(actor_params, obs, jnp.zeros((obs.shape[0], obs.shape[0])))
        return jnp.sum(gaussian_log_prob(mean, log_std, actions))

    def samples(self, params, batch: train.Batch) -> PPOSamples:
        """Flatten a (T, W) batch into samples with old log-probabilities, GAE advantages and value targets."""
        logp = jax.vmap(jax.vmap(lambda o, a: self.joint_log_prob(params["actor"], o, a)))(batch.obs, batch.actions)
        values = jax.vmap(jax.vmap(lambda o: self.critic.apply(params["critic"], o)))(batch.obs)
        adv = gae(batch.rewards * self.value_scale, values, self.collector.gamma, self.cfg.gae_lambda)
        returns = adv + values
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731
        adv = flat(adv)
        return PPOSamples(
            obs=flat(batch.obs),
            actions=flat(batch.actions),
            logp=flat(logp),
            adv=(adv - jnp.mean(adv)) / (jnp.std(adv) + 1e-8),
            returns=flat(returns),
        )

    def loss(self, params, mb: PPOSamples) -> tuple[Array, dict[str, Array]]:
        logp = jax.vmap(lambda o, a: self.joint_log_prob(params["actor"], o, a))(mb.obs, mb.actions)
        values = jax.vmap(lambda o: self.critic.apply(params["critic"], o))(mb.obs)
        surrogate = clipped_surrogate(logp, mb.logp, mb.adv, self.cfg.clip)
        value_loss = 0.5 * jnp.mean((values - mb.returns) ** 2)
        loss = -surrogate + self.cfg.vf_coef * value_loss
        log_ratio = logp - mb.logp
        return loss, {
            "loss": loss,
            "value_loss": value_loss,
            "approx_kl": jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio),
            "clip_fraction": jnp.mean(jnp.abs(jnp.exp(log_ratio) - 1.0) > self.cfg.clip),
        }

    def update(self, ts: train.TrainState) -> tuple[train.TrainState, dict[str, Array]]:
        """One PPO update: collect a batch (worlds x horizon steps), then epochs x minibatches Adam steps. Jit this."""
        key, k_collect, k_perm = jax.random.split(ts.key, 3)
        batch = self.collector.collect(ts.params["actor"], k_collect)
        data = self.samples(ts.params, batch)
        size = data.adv.shape[0] // self.cfg.minibatches * self.cfg.minibatches

        def epoch(carry, k):
            idx = jax.random.permutation(k, data.adv.shape[0])[:size].reshape(self.cfg.minibatches, -1)
            return jax.lax.scan(minibatch_step, carry, idx)

        def minibatch_step(carry, idx):
            params, opt_state = carry
            mb = jax.tree_util.tree_map(lambda x: x[idx], data)
            grads, stats = jax.grad(self.loss, has_aux=True)(params, mb)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), stats

        (params, opt_state), stats = jax.lax.scan(epoch, (ts.params, ts.opt_state), jax.random.split(k_perm, self.cfg.epochs))
        stats = {k: jnp.mean(v) for k, v in stats.items()}
        stats["reward"] = jnp.mean(batch.rewards)
        stats["collision_rate"] = jnp.mean(batch.rewards == -self.env.cfg.task.beta)
        return train.TrainState(params=params, opt_state=opt_state, key=key, update=ts.update + 1), stats


def build_ppo(train_cfg: TrainConfig, swarm: SwarmConfig, cfg: PPOConfig = PPOConfig()):
    """(PPO, evaluate function of the full params, eval keys) on GPG's training env and scenarios."""
    gpg, _, eval_keys = train.build(train_cfg, PolicyConfig(), swarm)
    actor = JointActor(action_dim=swarm.drone.dim, hidden=cfg.hidden)
    steps = max(1, train_cfg.updates * cfg.epochs * cfg.minibatches)  # Adam steps over the run
    schedule = optax.cosine_decay_schedule(cfg.lr, steps, alpha=0.1)
    optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))  # GPG's optimiser, PPO's lr
    ppo = PPO(dataclasses.replace(gpg, model=actor), JointCritic(cfg.hidden), optimizer, cfg)
    ev_actor = train.evaluate_fn(
        eval_env_of(gpg.env, swarm), lambda p: gcn_policy_fn(actor, p, gpg.shift, deterministic=True), train_cfg.horizon
    )
    return ppo, (lambda params, keys: ev_actor(params["actor"], keys)), eval_keys


def init_ppo_params(ppo: PPO, key: Array) -> dict[str, Any]:
    robots, obs_dim = ppo.env.robots, ppo.env.obs_dim
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros((robots, obs_dim))
    return {"actor": ppo.collector.model.init(k_actor, obs, jnp.eye(robots)), "critic": ppo.critic.init(k_critic, obs)}


# ============================================================================ host loop for the baselines
ALGORITHMS = ("gpg", "vpg", "ppo")


def train_baseline(
    run_dir: str | Path,
    algo: str,
    train_cfg: TrainConfig,
    swarm: SwarmConfig = SwarmConfig(),
    ppo_cfg: PPOConfig = PPOConfig(),
    vpg_hidden: Sequence[int] = (64, 64),
    progress: bool = True,
    compiled: dict | None = None,
) -> dict[str, Any]:
    """Train VPG or PPO into `run_dir` with train.train's files and row format; returns the summary.

    Seeds follow train.train: parameters from PRNGKey(seed), the training key PRNGKey(seed + 1), evaluation
    scenarios from train.EVAL_SEED and the final held-out ones from train.HELD_OUT_SEED. `compiled` (a dict
    the caller keeps) caches the jitted update and evaluation per (algo, settings) so that further seeds
    reuse one compilation.
    """
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=False)
    update_fn, ev, eval_keys, init_fn = _built(algo, train_cfg, swarm, ppo_cfg, tuple(vpg_hidden), compiled)
    ts = init_fn(train_cfg.seed)
    config = {
        "algorithm": algo,
        "train": to_dict(train_cfg),
        "swarm": to_dict(swarm),
        **({"ppo": to_dict(ppo_cfg)} if algo == "ppo" else {"vpg_hidden": list(vpg_hidden)}),
    }
    atomic_write_text(run / "config.json", json.dumps(config, indent=2))
    best, best_params, last_eval = None, ts.params, {}
    t0 = time.perf_counter()
    bar = tqdm(total=train_cfg.updates, disable=not progress, desc=f"train {algo}", unit="upd", dynamic_ncols=True, leave=False)
    with open(run / train.METRICS, "w") as log:
        for u in range(train_cfg.updates):
            ts, stats = update_fn(ts)
            row = {"update": u + 1, "time_s": round(time.perf_counter() - t0, 2), **{k: float(v) for k, v in stats.items()}}
            if (u + 1) % train_cfg.eval_every == 0 or u + 1 == train_cfg.updates:
                last_eval = {"update": u + 1, **train.eval_stats(ev(ts.params, eval_keys))}
                row.update(last_eval)
                if train.better(last_eval, best):
                    best, best_params = last_eval, ts.params
            log.write(json.dumps(row) + "\n")
            log.flush()
            bar.update(1)
            bar.set_postfix(reward=f"{row['reward']:.2f}", success=f"{last_eval.get('eval_success', float('nan')):.2f}")
    bar.close()
    atomic_write_bytes(run / "best-params.msgpack", serialization.to_bytes(best_params))
    held_keys = jax.random.split(jax.random.PRNGKey(train.HELD_OUT_SEED), train_cfg.eval_episodes)
    summary = {
        "algorithm": algo,
        "updates": train_cfg.updates,
        "wall_s": round(time.perf_counter() - t0, 1),
        "best": best,
        **train.eval_stats(ev(best_params, held_keys), prefix="held_out_"),
        "held_out_episodes": train_cfg.eval_episodes,
        "held_out_seed": train.HELD_OUT_SEED,
    }
    atomic_write_text(run / "summary.json", json.dumps(summary, indent=2))
    return summary


def _built(algo: str, tc: TrainConfig, swarm: SwarmConfig, ppo_cfg: PPOConfig, vpg_hidden: tuple, compiled: dict | None):
    """(jitted update, evaluate, eval keys, seed -> TrainState), shared across seeds through `compiled`."""
    key = (algo, dataclasses.replace(tc, seed=0), swarm, ppo_cfg if algo == "ppo" else vpg_hidden)
    if compiled is not None and key in compiled:
        return compiled[key]
    if algo == "vpg":
        vpg, ev, eval_keys = build_vpg(tc, swarm, vpg_hidden)

        def init_fn(seed: int) -> train.TrainState:
            params = vpg.model.init(jax.random.PRNGKey(seed), jnp.zeros((tc.robots, vpg.env.obs_dim)), jnp.eye(tc.robots))
            return vpg.init(params, jax.random.PRNGKey(seed + 1))

        built = (jax.jit(vpg.update), ev, eval_keys, init_fn)
    elif algo == "ppo":
        ppo, ev, eval_keys = build_ppo(tc, swarm, ppo_cfg)
        built = (
            jax.jit(ppo.update),
            ev,
            eval_keys,
            lambda seed: ppo.init(init_ppo_params(ppo, jax.random.PRNGKey(seed)), jax.random.PRNGKey(seed + 1)),
        )
    else:
        raise ValueError(f"train_baseline trains vpg or ppo, not {algo!r} (GPG trains with train.train)")
    if compiled is not None:
        compiled[key] = built
    return built
