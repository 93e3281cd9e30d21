"""The batch axis of worlds. Programs vmap one world's functions over it by this name, so that a world can ask
whether any world of its batch needs a branch: `lax.cond` on such a flag stays a branch under vmap, where a flag
of each world's own would turn it into a select that runs both sides in every world."""

from __future__ import annotations

import jax

from swarm_sim.core.types import Array

WORLDS = "worlds"
"""The `axis_name` of every vmap over worlds (learn/acting.py, learn/flights.py, apps/fly.py) and the axis of the device
mesh the worlds are split over (learn/parallel.py)."""


def in_any_world(flag: Array) -> Array:
    """`flag` (a bool scalar) or-ed over the worlds of the batch; `flag` itself outside a vmap over WORLDS."""
    try:
        return jax.lax.pmax(flag, WORLDS)
    except NameError:  # JAX's error for an axis name no enclosing vmap binds: one world, or a vmap without the name
        return flag
