"""A swarm-sim task as a PettingZoo `ParallelEnv`: NumPy in and out, one world, reset and step compiled once.

It steps the JaxMARL form (interop/jax_env.py) under `jax.jit`, so its trajectories are swarm-sim's own. Seeding:
`reset(seed=s)` starts the world SwarmEnv.reset(PRNGKey(s)) would, and re-seeds the chain that draws the worlds of
later `reset()` calls; the first `reset()` without a seed continues from TrainConfig.seed. For many worlds at once,
vmap the JAX form instead: this class is the lock-step, one-swarm view that PyTorch libraries consume.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.interop.jax_env import SwarmJaxEnv, stack_actions

MISSING = 'swarm_sim.interop.parallel_env needs pettingzoo and gymnasium: pip install -e ".[interop]"'
try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as exc:  # the one place they are imported
    raise ImportError(MISSING) from exc


class SwarmParallelEnv(ParallelEnv):
    """Agents drone_0 .. drone_{N-1}; each observes its row of EnvState.obs and acts with a change of commanded
    velocity in [-1, 1] per axis. Rewards are each robot's (Task.robot_reward); an episode is truncated for every
    agent at the horizon (no robot terminates: the task goes on); infos say at_goal, collided and the robot's graph
    neighbours (agent indices, nearest first is not promised). `graph()` and `shift()` give the whole graph."""

    metadata = {"name": "swarm_sim_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, env: SwarmJaxEnv, render_mode: str | None = None):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not offered: use 'rgb_array' or None")
        self.jax_env, self.render_mode = env, render_mode
        self.possible_agents = list(env.agents)
        self.agents: list[str] = []
        obs, act = env.observation_space(env.agents[0]), env.action_space(env.agents[0])
        self._observation_space = spaces.Box(obs.low, obs.high, obs.shape, np.float32)
        self._action_space = spaces.Box(act.low, act.high, act.shape, np.float32)
        self._reset, self._step = env.jitted["reset"], env.jitted["step_env"]
        self._next_key = jax.random.PRNGKey(env.task.train.seed)
        self._state = None
        self._history: list[np.ndarray] = []  # positions since reset, for render()

    def observation_space(self, agent: str):
        return self._observation_space  # one object for every agent and call, as PettingZoo asks

    def action_space(self, agent: str):
        return self._action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._next_key = jax.random.PRNGKey(seed)
        key, self._next_key = self._next_key, jax.random.split(self._next_key)[0]
        obs, self._state = self._reset(key)
        self.agents = list(self.possible_agents)
        self._history = [np.asarray(self._state.pos)]
        infos = self._infos(self.jax_env.infos(self._state))
        return self._numpy(obs), infos

    def step(self, actions: dict):
        if self._state is None:
            raise RuntimeError("step before reset: call reset() first")
        action = stack_actions(actions, self.jax_env.agents, self.jax_env.task.env.dim, ended=not self.agents)
        obs, self._state, rewards, dones, infos = self._step(jax.random.PRNGKey(0), self._state, self.jax_env.per_agent(action))
        truncated = bool(dones["__all__"])
        self._history.append(np.asarray(self._state.pos))
        rewards = {a: float(r) for a, r in jax.device_get(rewards).items()}
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, truncated)
        out = self._numpy(obs), rewards, terminations, truncations, self._infos(infos)
        if truncated:
            self.agents = []
        return out

    def _numpy(self, per_agent: dict) -> dict[str, np.ndarray]:
        return {a: np.asarray(v, np.float32) for a, v in jax.device_get(per_agent).items()}

    def _infos(self, infos: dict) -> dict[str, dict]:
        host = jax.device_get(infos)
        return {
            name: {
                "at_goal": bool(host["at_goal"][i]),
                "collided": bool(host["collided"][i]),
                "neighbours": np.flatnonzero(host["adjacency"][i] > 0),
            }
            for i, name in enumerate(self.possible_agents)
        }

    def graph(self) -> np.ndarray:
        """The (N, N) 0/1 adjacency the current observations were built on (rows and columns in agent order)."""
        return np.asarray(self._state.adjacency)

    def shift(self) -> np.ndarray:
        """The graph's shift operator S (N, N) that swarm-sim's GCN policies multiply by (GraphConfig.shift)."""
        return np.asarray(self.jax_env.shift(self._state))

    def state(self) -> np.ndarray:
        """The global state: every robot's observation, concatenated in agent order (N * obs_dim,)."""
        return np.asarray(jnp.ravel(self._state.obs), np.float32)

    def render(self):
        """An RGB frame (H, W, 3) uint8 of the world now, drawn by `fly --video`'s renderer (apps/video.py); None
        without render_mode='rgb_array'."""
        if self.render_mode is None or self._state is None:
            return None
        from swarm_sim.interop.render import frame

        task = self.jax_env.task
        return frame(task.env, task.scenario, self._state, np.stack(self._history))

    def close(self) -> None:
        self._state = None
