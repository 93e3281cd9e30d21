"""Bring your own algorithm: swarm-sim's task behind the two interfaces multi-agent libraries consume.

  jax_env       JaxMARL's MultiAgentEnv form: reset(key), step(key, state, actions), pure, jit- and vmap-able
  parallel_env  a PettingZoo ParallelEnv (NumPy, one world), for BenchMARL, TorchRL, RLlib and the like
  task          the env, per-robot reward and horizon both wrap, from the project's config dataclasses
  render        PettingZoo's render(): a frame from `fly --video`'s renderer

An outer layer, like the CLI: it builds on task/, learn/ and apps/, and nothing in swarm_sim imports it. pettingzoo
and gymnasium (the `interop` extra) are imported only by parallel_env; jax_env needs neither.
See docs/bring-your-own-algorithm.md.
"""

from __future__ import annotations

from swarm_sim.interop.jax_env import SwarmJaxEnv, jax_env


def parallel_env(robots: int | None = None, formation: str | None = None, dynamics: str | None = None,
                 render_mode: str | None = None, **config):  # fmt: skip
    """A swarm-sim task as a PettingZoo ParallelEnv (interop/parallel.py); the arguments are jax_env's, plus
    render_mode ('rgb_array' or None)."""
    from swarm_sim.interop.parallel import SwarmParallelEnv  # pettingzoo is imported here, on first use

    return SwarmParallelEnv(jax_env(robots, formation, dynamics, **config), render_mode)


__all__ = ["SwarmJaxEnv", "jax_env", "parallel_env"]
