"""Independent PPO (IPPO) on swarm-sim through its JaxMARL-form interface, in one file.

What a user with their own algorithm writes: nothing here reads swarm-sim's internals. The env is
`swarm_sim.interop.jax_env` (reset/step over dicts keyed by agent, auto-reset on done), vmapped over worlds; the
learner is JaxMARL's IPPO recipe (CleanRL-style PPO, one set of actor-critic weights shared by every robot, each
robot a separate sample that sees only its own observation, no graph). Evaluation runs the deterministic policy on
the test-time env (true collision distance, no training margin) over the episodes swarm-sim's held-out evaluation
draws (seed 54321), and `--compare RUN` evaluates a swarm-sim run's best checkpoint (graph PPO) the same way.

    python examples/ippo.py --robots 3 --worlds 64 --updates 60 --compare runs/gppo3

docs/bring-your-own-algorithm.md gives the numbers and the graph PPO run they are compared with.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from swarm_sim import interop

HELD_OUT_SEED = 54321
"""swarm-sim's held-out evaluation seed (learn/agents/common.py): the same 100 episodes as a run's summary.json."""


@dataclass(frozen=True)
class Config:
    """IPPO's settings; the PPO numbers are graph PPO's defaults (GPPOConfig), so the two differ in the network."""

    robots: int = 3
    worlds: int = 64
    updates: int = 60
    epochs: int = 4
    minibatches: int = 4
    lr: float = 1e-3
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    vf_coef: float = 0.5
    hidden: tuple[int, ...] = (64, 64)
    init_log_std: float = -1.5
    seed: int = 0
    eval_episodes: int = 100


class ActorCritic(nn.Module):
    """One robot's observation -> (action mean, log std, value): two tanh MLPs."""

    action_dim: int
    hidden: tuple[int, ...]
    init_log_std: float

    @nn.compact
    def __call__(self, obs):
        actor, critic = obs, obs
        for width in self.hidden:
            actor = jnp.tanh(nn.Dense(width)(actor))
            critic = jnp.tanh(nn.Dense(width)(critic))
        mean = nn.Dense(self.action_dim, kernel_init=nn.initializers.normal(0.01))(actor)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,))
        return mean, jnp.broadcast_to(log_std, mean.shape), nn.Dense(1)(critic)[..., 0]


def log_prob(mean, log_std, action):
    return jnp.sum(-0.5 * ((action - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def stacked(env, per_agent: dict):
    """A dict of agent -> (W, ...) arrays as one (W, N, ...) array in agent order."""
    return jnp.stack([per_agent[a] for a in env.agents], axis=1)


def unstacked(env, rows):
    """(W, N, ...) -> a dict of agent -> (W, ...)."""
    return {a: rows[:, i] for i, a in enumerate(env.agents)}


def make_train(cfg: Config, env):
    """jit-able train(key) -> (params, per-update stats), JaxMARL's structure: one rollout of env.task.horizon steps
    in every world per update (auto-reset keeps the worlds going), GAE, epochs of shuffled minibatches."""
    net = ActorCritic(env.action_space(env.agents[0]).shape[0], cfg.hidden, cfg.init_log_std)
    steps = env.task.horizon
    optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(cfg.lr))
    reset = jax.vmap(env.reset)
    step = jax.vmap(env.step)

    def rollout(carry, key):
        params, states, obs = carry
        k_act, k_env = jax.random.split(key)
        mean, log_std, value = net.apply(params, obs)
        action = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
        keys = jax.random.split(k_env, cfg.worlds)
        nobs, states, rewards, dones, _ = step(keys, states, unstacked(env, action))
        sample = (obs, action, log_prob(mean, log_std, action), value, stacked(env, rewards), dones["__all__"])
        return (params, states, stacked(env, nobs)), sample

    def advantages(values, rewards, dones, last_value):
        def back(carry, x):
            gae, next_value = carry
            value, reward, done = x
            not_done = 1.0 - done[:, None]
            delta = reward * (1 - cfg.gamma) + cfg.gamma * next_value * not_done - value
            gae = delta + cfg.gamma * cfg.gae_lambda * not_done * gae
            return (gae, value), gae

        _, adv = jax.lax.scan(back, (jnp.zeros_like(last_value), last_value), (values, rewards, dones), reverse=True)
        return adv, adv + values

    def loss(params, batch):
        obs, action, old_logp, adv, target = batch
        mean, log_std, value = net.apply(params, obs)
        ratio = jnp.exp(log_prob(mean, log_std, action) - old_logp)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv).mean()
        return -surrogate + cfg.vf_coef * jnp.mean((value - target) ** 2)

    def minibatch(carry, batch):
        params, opt_state = carry
        grads = jax.grad(loss)(params, batch)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), None

    def update(carry, key):
        params, opt_state, states, obs = carry
        k_roll, k_perm = jax.random.split(key)
        (_, states, obs), (o, a, lp, v, r, d) = jax.lax.scan(rollout, (params, states, obs), jax.random.split(k_roll, steps))
        adv, target = advantages(v, r, d, net.apply(params, obs)[2])
        flat = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[3:]), (o, a, lp, adv, target))  # (T*W*N, ...)

        def epoch(carry, k):
            idx = jax.random.permutation(k, flat[0].shape[0]).reshape(cfg.minibatches, -1)
            return jax.lax.scan(minibatch, carry, jax.tree_util.tree_map(lambda x: x[idx], flat))[0], None

        (params, opt_state), _ = jax.lax.scan(epoch, (params, opt_state), jax.random.split(k_perm, cfg.epochs))
        return (params, opt_state, states, obs), {"robot_reward": r.mean(), "episodes_ended": d.sum()}

    def train(key):
        k_init, k_reset, k_train = jax.random.split(key, 3)
        params = net.init(k_init, jnp.zeros(env.observation_space(env.agents[0]).shape))
        obs, states = reset(jax.random.split(k_reset, cfg.worlds))
        carry = (params, optimizer.init(params), states, stacked(env, obs))
        (params, *_), stats = jax.lax.scan(update, carry, jax.random.split(k_train, cfg.updates))
        return params, stats

    return net, train


def evaluate(env, act, episodes: int, seed: int = HELD_OUT_SEED) -> dict[str, float]:
    """The deterministic policy `act(state, obs (N, F), key) -> (N, D)` over `episodes` episodes of env.task.horizon
    steps, each drawn as swarm-sim's evaluator draws it: success (every robot at its goal at the end, none ever
    closer than delta to another), robots at goal, robots that ever collided."""

    def episode(key):
        k_reset, k_run = jax.random.split(key)
        obs, state = env.reset(k_reset)

        def body(carry, k):
            state, obs, collided = carry
            action = act(state, jnp.stack([obs[a] for a in env.agents]), k)
            obs, state, _, _, infos = env.step_env(k, state, env.per_agent(action))
            return (state, obs, collided | infos["collided"]), infos["at_goal"]

        init = (state, obs, env.infos(state)["collided"])
        (_, _, collided), at_goal = jax.lax.scan(body, init, jax.random.split(k_run, env.task.horizon))
        return {"success": jnp.all(at_goal[-1]) & ~jnp.any(collided), "at_goal": at_goal[-1].sum(), "collided": collided.sum()}

    out = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(seed), episodes))
    return {
        "success": float(out["success"].mean()),
        "robots_at_goal": float(out["at_goal"].mean()),
        "robots_collided": int(out["collided"].sum()),
    }


def graph_ppo_act(run: str, robots: int):
    """A swarm-sim run's best checkpoint as act(state, obs, key): its policy reads the graph in the env state."""
    from swarm_sim.core import registry
    from swarm_sim.learn import checkpoint

    blob = checkpoint.load(f"{run}/best.msgpack")
    policy_of, params = registry.algorithm(blob["algorithm"]).flight_policy(blob, robots)
    policy = policy_of(params)
    return lambda state, obs, key: policy(state, key)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, default in asdict(Config()).items():
        if not isinstance(default, tuple):
            parser.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default)
    parser.add_argument("--compare", help="a swarm-sim run folder (graph PPO) to evaluate on the same episodes")
    parser.add_argument("--out", help="write the numbers to this JSON file")
    args = vars(parser.parse_args(argv))
    compare, out = args.pop("compare"), args.pop("out")
    cfg = Config(**args)
    env = interop.jax_env(robots=cfg.robots, seed=cfg.seed)
    net, train = make_train(cfg, env)
    start = time.perf_counter()
    params, stats = jax.block_until_ready(jax.jit(train)(jax.random.PRNGKey(cfg.seed)))
    wall = time.perf_counter() - start
    test_env = interop.jax_env(robots=cfg.robots, seed=cfg.seed, test_time=True)
    act = lambda state, obs, key: net.apply(params, obs)[0]  # noqa: E731  (the mean: deterministic)
    result = {"config": asdict(cfg), "train_s": round(wall, 1), "last_robot_reward": float(stats["robot_reward"][-1])}
    result["ippo"] = evaluate(test_env, act, cfg.eval_episodes)
    if compare:
        result["graph_ppo"] = evaluate(test_env, graph_ppo_act(compare, cfg.robots), cfg.eval_episodes)
    print(json.dumps(result, indent=1))
    if out:
        with open(out, "w") as f:
            json.dump(result, f, indent=1)
    return result


if __name__ == "__main__":
    main()
