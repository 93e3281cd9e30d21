"""The largest sizes and magnitudes swarm-sim accepts, and why. A flag or file past one is a user mistake: a run
that large cannot fit in memory, cannot finish, or loses the precision its metrics need, so it is refused with a
one-line error before anything is built or written.

Each bound is far above what the experiments use (1001 robots, 256 worlds, 15,000-step flights), so only absurd
values meet them. The checks here are pure arithmetic; callers turn a message into a UserError.
"""

from __future__ import annotations

MAX_ROBOTS = 1_000_000
"""Robots in one world. From ScaleConfig.sparse_from robots on, graph and metrics come from a cell list in O(N k)
memory (about DEVICE_BYTES_PER_ROBOT: a million-robot world needs about 4.2 GB on a GPU, docs/scale.md) and every
host step before the flight is O(N log N); `fly`'s optimal goal assignment is exact up to ASSIGN_EXACT_MAX robots
and blockwise beyond (task/formations.py)."""
DEVICE_BYTES_PER_ROBOT = 10_000
"""Device memory one robot of a sparse flight takes, an upper estimate: XLA's own account of the compiled flight
program is 4.2 kB a robot on an H100 and 7.7-8.1 kB on the CPU, at 10,000 and 100,000 robots alike (docs/scale.md)."""
MAX_PERTURBED_ROBOTS = 4096
"""Robots of one flight on a perturbed airframe (`fly --latency ...`): its per-world physics need MJX and the dense path,
whose N x N distances take 64 MB per world at this size."""
MAX_PHYSICS_HZ = 2000
"""`--physics-hz` at most this: a Crazyflie's fastest onboard loop (rate control) runs at 500-1000 Hz."""
MAX_WORLDS = 1 << 20
"""Parallel worlds per update or benchmark batch (and evaluation episodes)."""
MAX_SEED = 2**31 - 1
"""A seed at most this: training also uses seed + 1, and jax.random.PRNGKey wraps values past 2**32 - 1 silently."""
MAX_BATCH_ROBOTS = 1 << 24
"""Worlds x robots simulated at once (16.8 M drones): the MJX state alone is about 4 GB."""
MAX_ROBOT_STEPS_PER_UPDATE = 1 << 30
"""Worlds x robots x horizon of one training update: the collected transitions (about 40 bytes per robot-step) must fit
in the device's memory; 2**30 is about 43 GB."""
MAX_STEPS = 1_000_000
"""Control steps of one flight or training episode, and physics steps of one benchmark measurement (27.8 h of
simulated flight at 10 Hz)."""
MAX_BENCH_ROBOT_STEPS = 1 << 30
"""Worlds x robots x steps of one benchmark measurement: MuJoCo C's control array holds 16 bytes per robot-step."""
MAX_RECORDED_ROBOT_STEPS = 100_000_000
"""Robots x steps of a flight that `fly --record` keeps and writes: the trails alone take about 130 bytes per
robot-step in memory (13 GB at this size)."""
MAX_TRACED_DRONES = 1_000
"""Drones whose trails and graph edges a kept trajectory, a recording and a video hold and draw: of a larger swarm
every k-th drone (`traced_drones`), so a kept step costs about 17 bytes a robot (position, velocity, status), not 77."""
MAX_UPDATES = 10_000_000
"""Training updates of one run (months at a few updates per second)."""
MAX_HOPS = 64
"""K, taps of one graph filter: each tap is one more product with the N x N shift operator."""
MAX_WIDTH = 65_536
"""Width of one hidden layer."""
MAX_LAYERS = 64
"""Hidden layers of one policy."""
MAX_COORDINATE_M = 1e5
"""Largest |x| or |y| in m of a start or goal. Positions are float32: at 100 km their resolution is 8 mm, still well
below the 0.2 m goal radius and 0.3 m collision distance; beyond it distances lose the precision the metrics need."""
MAX_FORMATION_FILE_BYTES = 64 << 20
"""A formation file holds one x,y pair per robot: 64 MiB holds MAX_ROBOTS rows of 60 characters."""
MAX_OBSTACLES = 10_000
"""Obstacles of one layout: its grid is built on the host obstacle by obstacle (sim/obstacles.py), ORCA's solver takes
every one each step, and in quadrotor mode each drone's MJX block holds every one as a geom."""
MAX_POLYGON_VERTICES = 64
"""Vertices of one obstacle polygon: every polygon is padded to the largest's count in the traced arrays."""
MAX_OBSTACLE_FILE_BYTES = 16 << 20
"""An obstacle file holds at most MAX_OBSTACLES shapes: 16 MiB is far more."""


def robots_memory(robots: int) -> str:
    """The device memory one world of `robots` robots needs, in words (what a refused --robots is told)."""
    need = gigabytes(robots * DEVICE_BYTES_PER_ROBOT)
    return f"limits.MAX_ROBOTS: one world of {robots:,} robots would need about {need} of device memory"


def gigabytes(size: float) -> str:
    return f"{size / 1e9:,.1f} GB" if size >= 1e8 else f"{size / 1e6:,.0f} MB"


def device_memory_problem(robots: int, worlds: int, available: int | None) -> str | None:
    """Why `worlds` sparse worlds of `robots` robots do not fit `available` bytes of device memory, or None (also when
    the device does not say how much it has)."""
    need = robots * worlds * DEVICE_BYTES_PER_ROBOT
    if available is None or need <= available:
        return None
    return (
        f"{worlds:,} world(s) of {robots:,} robots need about {gigabytes(need)} of device memory "
        f"({DEVICE_BYTES_PER_ROBOT / 1e3:g} kB a robot), more than the {gigabytes(available)} this device has"
    )


def traced_drones(robots: int) -> list[int] | range:
    """The drones of a swarm whose trails and edges are kept and drawn: all up to MAX_TRACED_DRONES, else every k-th."""
    return range(0, robots, -(-robots // MAX_TRACED_DRONES))


def training_size_problem(robots: int, worlds: int, horizon: int, eval_episodes: int) -> str | None:
    """What is too large about a training run of these sizes, or None. Single flags are bounded by their parsers;
    these are their products."""
    if worlds * robots > MAX_BATCH_ROBOTS or eval_episodes * robots > MAX_BATCH_ROBOTS:
        many = max(worlds, eval_episodes)
        return f"{many:,} worlds x {robots:,} robots is over the {MAX_BATCH_ROBOTS:,} drones simulated at once"
    if worlds * robots * horizon > MAX_ROBOT_STEPS_PER_UPDATE:
        return (
            f"{worlds:,} worlds x {robots:,} robots x {horizon:,} steps per update is over the "
            f"{MAX_ROBOT_STEPS_PER_UPDATE:,} robot-steps an update may collect"
        )
    return None


def bench_size_problem(robots: int, worlds: int, steps: int) -> str | None:
    """What is too large about one benchmark measurement, or None."""
    if worlds * robots > MAX_BATCH_ROBOTS:
        return f"{worlds:,} worlds x {robots:,} robots is over the {MAX_BATCH_ROBOTS:,} drones simulated at once"
    if worlds * robots * steps > MAX_BENCH_ROBOT_STEPS:
        return (
            f"{worlds:,} worlds x {robots:,} robots x {steps:,} steps is over the {MAX_BENCH_ROBOT_STEPS:,} robot-steps "
            "of one measurement"
        )
    return None


def perturbed_flight_problem(robots: int) -> str | None:
    """Why a flight of `robots` on a perturbed airframe cannot fly, or None."""
    if robots > MAX_PERTURBED_ROBOTS:
        return f"a perturbed airframe flies the dense path, at most {MAX_PERTURBED_ROBOTS:,} robots, not {robots:,}"
    return None


SHIELD_MARGIN_M = (0.0, 2.0)
"""Range of a safety-shield constraint's margin beyond the collision distance, in m (the flight shield's and the
barrier loss's)."""
SHIELD_LOOKAHEAD_S = (0.01, 5.0)
"""Range of the time T a shield constraint takes a command to hold, in s."""
