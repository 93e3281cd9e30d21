"""Obstacle layouts for a scenario (host-side NumPy, seeded): a forest, walls with doors, or a file's obstacles.

  forest  non-overlapping cylinders, radii uniform in ObstacleConfig.tree_radius, centres uniform in the box around
          every start and goal (ObstacleConfig.margin beyond it), until they cover `density` of its area; no tree
          comes closer to a start or a goal than the robot's collision radius plus ObstacleConfig.clearance
  walls   one wall (two where there is room) across the flight, between the start and the goal regions, doors every
          ObstacleConfig.door_spacing, a second wall's doors half a spacing along (a zigzag)
  FILE    task/obstacle_files.py; obstacles that cover a start or a goal are refused

The draws come from the flight's seed through their own stream, so they never change the start layout's.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_sim.config.obstacles import MAX_OBSTACLE_DENSITY, OBSTACLE_LAYOUTS, OBSTACLE_STREAM, ObstacleConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.limits import MAX_OBSTACLES
from swarm_sim.sim.obstacles import Obstacles

FOREST_DRAWS_PER_TREE = 400
"""Candidate trees drawn per tree the forest needs before it counts as not fitting (a one-line error, not a hang)."""


def layout_obstacles(
    kind: str, starts: np.ndarray, goals: np.ndarray, seed: int, keep: float, cfg: ObstacleConfig = ObstacleConfig()
) -> Obstacles | None:
    """The obstacles of `--obstacles kind` (a layout name or a file) for robots flying from `starts` to `goals`
    (N, 2+), each start and goal at least `keep` m (collision radius plus clearance) from every surface; None for
    'none'."""
    if not 0.0 <= cfg.density <= MAX_OBSTACLE_DENSITY:
        raise UserError(f"--obstacle-density must be from 0 to {MAX_OBSTACLE_DENSITY:g}, got {cfg.density:g}")
    starts, goals = np.asarray(starts, float)[:, :2], np.asarray(goals, float)[:, :2]
    if kind == "none":
        return None
    if kind in ("forest", "walls"):
        if kind == "forest":
            obstacles = forest(starts, goals, np.random.default_rng([seed, OBSTACLE_STREAM]), keep, cfg)
        else:
            obstacles = walls(starts, goals, keep, cfg)
        if obstacles.count > MAX_OBSTACLES:
            raise UserError(
                f"the {kind} would hold {obstacles.count:,} obstacles, over the {MAX_OBSTACLES:,} one layout may have: "
                "lower --obstacle-density, --robots or --distance"
            )
        return obstacles
    if not kind.lower().endswith((".json", ".csv")):
        raise UserError(f"unknown obstacle layout {kind!r}: choose one of {', '.join(OBSTACLE_LAYOUTS)} or a .json/.csv file")
    from swarm_sim.task.obstacle_files import load_obstacles

    obstacles = load_obstacles(kind, cfg.height)
    check_clear(obstacles, starts, goals, keep - cfg.clearance, f"obstacle file {kind}")
    return obstacles


def forest(starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator, keep: float, cfg: ObstacleConfig) -> Obstacles:
    """Trees covering cfg.density of the box around `starts` and `goals` (see the module docstring)."""
    from scipy.spatial import cKDTree

    points = np.concatenate([starts, goals])
    lo, hi = points.min(axis=0) - cfg.margin, points.max(axis=0) + cfg.margin
    target = cfg.density * float(np.prod(hi - lo))
    r_lo, r_hi = cfg.tree_radius
    near_points = cKDTree(points)
    kept: list[tuple[float, float, float]] = []
    cells: dict[tuple[int, int], list[int]] = {}  # kept trees by cell of side 2 r_hi: only the 3 x 3 block can overlap
    covered, budget = 0.0, FOREST_DRAWS_PER_TREE * (math.ceil(target / (math.pi * r_lo**2)) + 1)
    while covered < target:
        if budget <= 0:
            raise UserError(
                f"a forest covering {cfg.density:.0%} of the area does not fit between the starts and goals (trees "
                f"{keep:.2g} m clear of each): lower --obstacle-density or raise --spacing"
            )
        r = rng.uniform(r_lo, r_hi, size=256)
        r = np.maximum(np.minimum(r, math.sqrt(max(target - covered, 0.0) / math.pi)), r_lo)  # the last tree: just enough
        centre = rng.uniform(lo + r[:, None], hi - r[:, None])
        clear = near_points.query(centre)[0] >= r + keep
        budget -= len(r)
        for (x, y), radius in zip(centre[clear].tolist(), r[clear].tolist(), strict=True):
            if covered >= target:
                break
            if _apart_from_trees(x, y, radius, kept, cells, 2 * r_hi):
                cells.setdefault((math.floor(x / (2 * r_hi)), math.floor(y / (2 * r_hi))), []).append(len(kept))
                kept.append((x, y, radius))
                covered += math.pi * radius**2
    return Obstacles(circles=np.array(kept, float).reshape(-1, 3), height=cfg.height, source="forest")


def _apart_from_trees(x: float, y: float, r: float, kept: list, cells: dict, cell: float) -> bool:
    """No kept tree overlaps a tree of radius r at (x, y)."""
    cx, cy = math.floor(x / cell), math.floor(y / cell)
    for i in (cx - 1, cx, cx + 1):
        for j in (cy - 1, cy, cy + 1):
            for k in cells.get((i, j), ()):
                kx, ky, kr = kept[k]
                if (kx - x) ** 2 + (ky - y) ** 2 < (kr + r) ** 2:
                    return False
    return True


def walls(starts: np.ndarray, goals: np.ndarray, keep: float, cfg: ObstacleConfig) -> Obstacles:
    """Walls with doors across the flight between the start and goal regions (see the module docstring)."""
    axis = goals.mean(axis=0) - starts.mean(axis=0)
    if np.linalg.norm(axis) < 1e-9:
        raise UserError(
            "walls go between the start and the goal regions, but these share a centre (a swap or a circle around "
            "the starts): choose another --formation or --obstacles forest"
        )
    u = axis / np.linalg.norm(axis)
    v = np.array([-u[1], u[0]])
    near, far = float(np.max(starts @ u)) + keep, float(np.min(goals @ u)) - keep
    t = cfg.wall_thickness
    if far - near + 2 * keep <= 0:
        raise UserError(
            "walls go between the start and the goal regions, but these overlap along the flight (random pairs, or "
            "goals beside the starts): raise --distance, choose another --formation or --obstacles forest"
        )
    if far - near < t:
        need = t + 2 * keep
        raise UserError(
            f"walls need {need:.2g} m between the start and goal regions along the flight; they have "
            f"{far - near + 2 * keep:.2g} m: raise --distance or choose --obstacles forest"
        )
    across = np.concatenate([starts, goals]) @ v
    lo, hi = float(across.min()) - cfg.margin, float(across.max()) + cfg.margin
    mid = (near + far) / 2
    two = far - near >= 2 * t + cfg.wall_gap
    rows = [mid - (cfg.wall_gap + t) / 2, mid + (cfg.wall_gap + t) / 2] if two else [mid]
    yaw = math.atan2(v[1], v[0])
    boxes = []
    for j, at in enumerate(rows):
        for a, b in wall_pieces(lo, hi, cfg.door_width, cfg.door_spacing, (1 + j) * cfg.door_spacing / 2):
            centre = at * u + (a + b) / 2 * v
            boxes.append([centre[0], centre[1], (b - a) / 2, t / 2, yaw])
    return Obstacles(boxes=np.array(boxes, float).reshape(-1, 5), height=cfg.height, source="walls")


def wall_pieces(lo: float, hi: float, door: float, spacing: float, first: float) -> list[tuple[float, float]]:
    """(start, end) of the solid pieces of a wall from lo to hi with doors `door` wide centred every `spacing` from
    lo + first (at least one door, at the middle when the wall is shorter than `first`)."""
    centres = list(np.arange(lo + first, hi - door / 2, spacing)) or [(lo + hi) / 2]
    pieces, at = [], lo
    for c in centres:
        if c - door / 2 > at:
            pieces.append((at, c - door / 2))
        at = c + door / 2
    if hi > at:
        pieces.append((at, hi))
    return pieces


def check_clear(obstacles: Obstacles, starts: np.ndarray, goals: np.ndarray, radius: float, what: str) -> None:
    """A UserError naming the first start or goal closer than `radius` to an obstacle's surface (inside one too)."""
    from swarm_sim.task.obstacle_geometry import nearest_surface

    arrays = obstacles.arrays()
    for points, name in ((starts, "start"), (goals, "goal")):
        gap = np.asarray(nearest_surface(np.asarray(points, np.float32), arrays))
        if gap.size and gap.min() < radius:
            i = int(np.argmin(gap))
            x, y = points[i]
            raise UserError(
                f"{what} covers the {name} of robot {i} at ({x:.3g}, {y:.3g}) (within {radius:g} m of an obstacle's "
                "surface): move the obstacle, or fly another formation"
            )
