"""Data parallelism: the world axis sharded over devices with JAX's own `jax.sharding`.

A 1-D mesh whose axis is task/worlds.py's WORLDS over the first `devices` visible devices. Jitted code
marks its per-world arrays with `shard_worlds` (a sharding constraint), and
XLA's SPMD partitioner splits every vmapped world computation across the mesh
and inserts the all-reduce for the gradient mean. On one device the
constraint is the identity. Several processes (learn/distributed.py starts them
before any device is touched): jax.devices() lists every process's devices, so
the mesh and the all-reduce span them all; what leaves jit comes back through
`to_host`, which also gathers arrays whose pieces live in other processes.

One world can be split too: `robot_mesh` and `shard_robots_fn` split its robots (axis 1 of a batch of worlds) over
the devices, for a swarm too large for one; the partitioner gathers what a robot reads across shard borders.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from swarm_sim.core.errors import UserError
from swarm_sim.task.worlds import WORLDS

Array = jax.Array


def world_mesh(devices: int | None = None) -> Mesh:
    """A mesh over the first `devices` devices (all visible ones by default)."""
    available = jax.devices()
    n = len(available) if devices is None else devices
    if not 1 <= n <= len(available):
        raise UserError(f"--devices {n} asked for, but {len(available)} visible: pass a number from 1 to {len(available)}")
    return Mesh(available[:n], (WORLDS,))


def shard_worlds_fn(mesh: Mesh | None) -> Callable[[Array], Array]:
    """x (W, ...) -> x constrained to be split along its first axis over the mesh."""
    if mesh is None or mesh.size == 1:
        return lambda x: x
    sharding = NamedSharding(mesh, P(WORLDS))
    return lambda x: jax.lax.with_sharding_constraint(x, sharding)


def replicated_fn(init: Callable, mesh: Mesh | None) -> Callable:
    """`init` with its result placed whole on every device of `mesh`, as an update returns its state: the update's
    first call then compiles the program every later call runs (from a state on one device it compiled one of its
    own). On one device, `init` itself."""
    if mesh is None or mesh.size == 1:
        return init
    whole = NamedSharding(mesh, P())
    return lambda *args: jax.device_put(init(*args), whole)


def check_divisible(worlds: int, mesh: Mesh | None, what: str = "--worlds") -> None:
    if mesh is None or worlds % mesh.size == 0:
        return
    processes = len({d.process_index for d in mesh.devices.flat})
    if processes > 1:
        where = f"{mesh.size} devices of the {processes} processes"
        raise UserError(f"{what} {worlds} is not a multiple of the {where}: use a multiple of {mesh.size}")
    raise UserError(f"{what} {worlds} is not a multiple of the {mesh.size} devices: use a multiple or --devices")


def to_host(tree):
    """A pytree of jit outputs as NumPy arrays on this host, also where an array's pieces live in other processes.

    Replicated arrays are read here; an array split over processes is gathered, a collective: then every process
    must call this at the same point.
    """
    from jax.experimental import multihost_utils

    def fetch(x):
        if not isinstance(x, jax.Array) or x.is_fully_addressable:
            return np.asarray(x)
        if x.is_fully_replicated:
            return np.asarray(x.addressable_data(0))
        return multihost_utils.process_allgather(x, tiled=True)  # every process gets the whole array

    return jax.tree_util.tree_map(fetch, tree)


ROBOTS = "robots"
"""The axis of the device mesh one world's robots are split over (`robot_mesh`)."""


def robot_mesh(robots: int, devices: int | None = None) -> Mesh:
    """A mesh over the first `devices` devices (all visible ones by default) that one world's `robots` are split over:
    a UserError unless the robots divide evenly."""
    mesh = Mesh(world_mesh(devices).devices, (ROBOTS,))
    check_divisible(robots, mesh, "--robots")
    return mesh


def robot_shardings(tree, robots: int, mesh: Mesh):
    """The sharding of each array of `tree` (a batch of worlds: axis 0 worlds, axis 1 robots where an array has one
    per robot) that splits its robot axis over `mesh`; arrays without one are replicated. A sharding is where data
    lives, never what is computed: XLA's SPMD partitioner adds the gathers of neighbours across shard borders."""
    split, whole = NamedSharding(mesh, P(None, ROBOTS)), NamedSharding(mesh, P())
    return jax.tree_util.tree_map(lambda x: split if np.ndim(x) >= 2 and np.shape(x)[1] == robots else whole, tree)


def shard_robots_fn(robots: int, mesh: Mesh | None) -> Callable:
    """tree -> tree constrained to `robot_shardings` inside jit (the identity without a mesh or on one device)."""
    if mesh is None or mesh.size == 1:
        return lambda tree: tree
    return lambda tree: jax.lax.with_sharding_constraint(tree, robot_shardings(tree, robots, mesh))
