"""A safety layer under any controller (`fly --shield`): a discrete-time control barrier function on the commanded
velocity over each robot's nearest neighbours.

For robots i and j at offset p = p_i - p_j (distance d, direction n = p / d) the barrier is h = d - D, with D the
collision distance plus a margin for tracking error and latency. If every robot's velocity over the next `lookahead`
seconds T were its command u, h would change by about T n.(u_i - u_j); a discrete-time CBF asks
h(t + T) >= (1 - gamma) h(t). Split reciprocally (each robot takes half, as in Wang, Ames and Egerstedt's
reciprocal CBFs for multi-robot systems), robot i's constraint involves its own command only:

    n_ij . u_i >= -gamma h_ij / (2 T)        for each of its k nearest neighbours j

so it may close on a neighbour at most at gamma h / (2 T) and must back away once inside D. The same constraints
serve training without the filter (`barrier_fn`, `shortfall`): a loss on how far a command falls short of them teaches
a policy to keep them itself. Whenever every h >= 0
the command u_i = 0 satisfies all of them, so the filter always has an answer there:

  1. the proposed command, projected onto the half-planes in turn (`rounds` passes), clipped to [-v_max, v_max];
  2. if a constraint is still violated, scaled toward 0 just enough to satisfy every one (exact when every h >= 0).

The filtered command replaces the controller's, so the shield may change the command by more than dv_max in one
step: it is a brake, not a policy. The tests check the constraints on random states (tests/unit/test_shield.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.core.limits import SHIELD_LOOKAHEAD_S, SHIELD_MARGIN_M
from swarm_sim.core.types import Array


@dataclass(frozen=True)
class ShieldConfig:
    """The safety layer's settings."""

    neighbours: int = 8
    """Nearest neighbours each robot keeps a constraint for."""
    margin: float = 0.15
    """m added to the collision distance: room for the airframe's tracking error and latency."""
    gamma: float = 0.5
    """Share of the barrier's value a step may use up (0 < gamma <= 1): smaller brakes earlier."""
    lookahead: float = 0.3
    """T in s: how long the command is taken to hold (a control step plus the airframe's lag and latency)."""
    rounds: int = 3
    """Passes of projections onto the half-planes before the scaling that makes the command safe."""

    def __post_init__(self):
        (m_lo, m_hi), (t_lo, t_hi) = SHIELD_MARGIN_M, SHIELD_LOOKAHEAD_S
        if not (self.neighbours >= 1 and m_lo <= self.margin <= m_hi and 0.0 < self.gamma <= 1.0):
            raise ValueError(f"shield: neighbours >= 1, margin {m_lo:g}-{m_hi:g} m, gamma in (0, 1]")
        if not (t_lo <= self.lookahead <= t_hi and self.rounds >= 0):
            raise ValueError(f"shield: lookahead {t_lo:g}-{t_hi:g} s, rounds >= 0")


def constraints(pos: Array, nbr: Array, valid: Array, distance: float, cfg: ShieldConfig) -> tuple[Array, Array]:
    """(normals (N, k, dim), bounds (N, k)): robot i's constraints normals[i, j] . u_i >= bounds[i, j] for its neighbours
    nbr (N, k) (invalid slots get a zero normal and bound -inf: never active)."""
    offset = pos[:, None, :] - pos[nbr]
    dist = jnp.linalg.norm(offset, axis=-1)
    normal = offset / jnp.maximum(dist, 1e-9)[..., None]
    bound = -cfg.gamma * (dist - distance) / (2.0 * cfg.lookahead)
    return jnp.where(valid[..., None], normal, 0.0), jnp.where(valid, bound, -jnp.inf)


def filter_commands(u: Array, normals: Array, bounds: Array, v_max: float, rounds: int) -> Array:
    """Commands (N, dim) made to satisfy normals . u >= bounds (see the module docstring): projected, clipped, then
    scaled toward 0 where a constraint is still violated."""

    def project(u, j):
        a, b = normals[:, j], bounds[:, j]
        short = jnp.maximum(b - jnp.sum(a * u, axis=-1), 0.0)
        return u + short[:, None] * a, None

    order = jnp.tile(jnp.arange(normals.shape[1]), rounds)
    u = jax.lax.scan(project, u, order)[0] if rounds else u
    u = jnp.clip(u, -v_max, v_max)
    along = jnp.einsum("nkd,nd->nk", normals, u)
    violated = (along < bounds) & (along < 0)
    # the largest s in [0, 1] with s (a . u) >= b for every violated constraint (b <= 0 there while h >= 0)
    ratio = jnp.where(violated, jnp.clip(bounds / jnp.where(violated, along, -1.0), 0.0, 1.0), 1.0)
    return u * jnp.min(ratio, axis=-1, initial=1.0)[:, None]


def nearest(dist: Array, k: int) -> tuple[Array, Array]:
    """(indices (N, k), valid (N, k)) of each robot's k nearest others from the (N, N) distance matrix."""
    n = dist.shape[0]
    k = min(k, n - 1)
    if k <= 0:
        return jnp.zeros((n, 1), jnp.int32), jnp.zeros((n, 1), bool)
    masked = jnp.where(jnp.eye(n, dtype=bool), jnp.inf, dist)
    _, idx = jax.lax.top_k(-masked, k)
    return idx, jnp.ones((n, k), bool)


def shield_fn(cfg: ShieldConfig, delta: float, v_max: float):
    """(cmd (N, dim), pos (N, dim), nbr (N, k), valid (N, k)) -> the filtered command."""
    distance = delta + cfg.margin

    def shield(cmd: Array, pos: Array, nbr: Array, valid: Array) -> Array:
        normals, bounds = constraints(pos, nbr, valid, distance, cfg)
        return filter_commands(cmd, normals, bounds, v_max, cfg.rounds)

    return shield


@struct.dataclass
class Barriers:
    """One world's shield constraints on each robot's next command, normals . u >= bounds (see `constraints`)."""

    cmd: Array  # (N, dim) the command the next action adds to (EnvState.cmd)
    normals: Array  # (N, k, dim)
    bounds: Array  # (N, k)


def barrier_fn(cfg: ShieldConfig, distance: float, nearest, ahead=None):
    """state -> Barriers over each robot's cfg.neighbours nearest others at collision distance `distance` (plus
    cfg.margin); nearest(state, k) -> (indices (N, k), valid (N, k)) is the env's (Topology.nearest). With
    `ahead` (state -> (N, dim) displacements) the constraints are taken at pos + ahead(state) instead of pos: where
    the robots will be when the next command takes effect (a delay-aware barrier)."""

    def barriers(state) -> Barriers:
        nbr, valid = nearest(state, cfg.neighbours)
        pos = state.pos if ahead is None else state.pos + ahead(state)
        normals, bounds = constraints(pos, nbr, valid, distance + cfg.margin, cfg)
        return Barriers(cmd=state.cmd, normals=normals, bounds=bounds)

    return barriers


def shortfall(u: Array, barriers: Barriers) -> Array:
    """(..., N) the summed squared amount by which commands u (..., N, dim) fall short of their constraints: 0 for a
    command the shield would pass unchanged, the squared distance to the constraint's half-plane for one violated."""
    along = jnp.einsum("...nkd,...nd->...nk", barriers.normals, u)
    return jnp.sum(jnp.maximum(barriers.bounds - along, 0.0) ** 2, axis=-1)
