"""Static obstacles: vertical prisms standing on the floor, in three shapes, and their MJCF geoms.

  circles   (C, 3) x, y, radius (m): cylinders (a forest's trees)
  boxes     (B, 5) x, y, half length, half width (m), yaw (rad): rotated rectangles (walls)
  polygons  convex polygons, each (V, 2) vertices counterclockwise (files)

`Obstacles` is the host form (NumPy, any number of each; layouts and files make it, the scene and the pictures read
it). `ObstacleArrays` is the fixed-size form the traced code reads (task/obstacle_geometry.py): circles and every box
and polygon as one padded (P, V, 2) array of convex polygons, each followed by a far-away stand-in (so shapes never
depend on which kinds a layout has), and a static grid over them: a uniform grid of cells, each listing the circles
and polygons that come within ObstacleConfig.reach of any point in it (the stand-in fills the rest of a row; cells
outside the grid read an empty row). A robot reads its cell's lists only, so a step costs O(N m) with m the most
obstacles one cell lists, not O(N M). It is a pytree: it rides in the env state (`EnvState.obstacles`), one per world,
so worlds of one batch may later fly different layouts of the same padded sizes.

In the MJCF the obstacles are geoms of the world body (cylinder, box, and a mesh prism per polygon), so MuJoCo, MJX
and `python -m mujoco.viewer` load them. They collide with the drones' collision spheres only (contype 0, conaffinity
1; a drone's sphere then has conaffinity 0, so drones never touch each other physically): in quadrotor mode, where
the scene turns contacts on for them, drones hit them; velocity-mode drones fly through and the metrics score it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import numpy as np
from flax import struct

from swarm_sim.config.obstacles import MAX_GRID_CELLS, ObstacleConfig

FAR = 1.0e6
"""m from the origin of the stand-in obstacle of an absent kind: beyond every coordinate a scenario may reach
(limits.MAX_COORDINATE_M), so no robot ever comes near it; float32 still resolves it to 6 cm."""
CIRCLE_SIDES = 48
"""Sides of the polygon a circle is drawn as (pictures); ORCA gets a coarser circumscribed one (control/orca.py)."""


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Static obstacles in the plane, each a prism from the floor to `height`."""

    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (C, 3) x, y, radius, m
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))  # (B, 5) x, y, half length, half width (m), yaw (rad)
    polygons: tuple[np.ndarray, ...] = ()  # each (V, 2), convex, counterclockwise, m
    height: float = ObstacleConfig.height
    """Height of every prism (m)."""
    source: str = ""
    """What laid them out: 'forest', 'walls' or a file's path (flight summaries name it)."""

    @property
    def count(self) -> int:
        return len(self.circles) + len(self.boxes) + len(self.polygons)

    def convex_polygons(self) -> list[np.ndarray]:
        """Every box and polygon as a counterclockwise convex polygon (V, 2), boxes first."""
        return [box_corners(b) for b in self.boxes] + [np.asarray(p, float) for p in self.polygons]

    def outlines(self, sides: int = CIRCLE_SIDES) -> list[np.ndarray]:
        """Every obstacle's outline as a counterclockwise polygon (V, 2): circles as `sides`-gons, then boxes and
        polygons. What the pictures draw."""
        return [circle_polygon(c, sides) for c in self.circles] + self.convex_polygons()

    def arrays(self, cfg: ObstacleConfig = ObstacleConfig()) -> ObstacleArrays:
        """The fixed-size form for traced code, with its grid of cfg.grid_cell cells seeing cfg.reach around."""
        return jax.tree_util.tree_map(lambda x: x[0], stack_arrays([self], cfg))

    def _shapes(self) -> tuple[np.ndarray, list[np.ndarray], list]:
        """(circles (C + 1, 3) with the far stand-in last, convex polygons with the stand-in last, the bounding box
        (lo, hi) of each circle and then each polygon but the stand-ins)."""
        circles = np.concatenate([np.asarray(self.circles, float).reshape(-1, 3), [FAR_CIRCLE]])
        polys = [*self.convex_polygons(), FAR_POLYGON]
        bounds = [(c[:2] - c[2], c[:2] + c[2]) for c in circles[:-1]] + [(p.min(0), p.max(0)) for p in polys[:-1]]
        return circles, polys, bounds

    def describe(self) -> dict:
        """What a flight summary says of them."""
        return {"source": self.source, "circles": len(self.circles), "boxes": len(self.boxes), "polygons": len(self.polygons)}


@struct.dataclass
class ObstacleArrays:
    """Obstacles as fixed-size arrays and their grid (see the module docstring)."""

    circles: np.ndarray  # (C + 1, 3) x, y, radius (m); the last a far-away stand-in
    polygons: np.ndarray  # (P + 1, V, 2) convex, counterclockwise, padded with each one's last vertex; the last a stand-in
    origin: np.ndarray  # (2,) m, the grid's lower-left corner
    near_circles: np.ndarray  # (rows x cols + 1, Kc) int32 circles each cell lists (C: none); the last row: outside
    near_polygons: np.ndarray  # (rows x cols + 1, Kp) int32 polygons each cell lists (P: none); the last row: outside
    height: float = struct.field(pytree_node=False, default=ObstacleConfig.height)  # m, the prisms' top
    cell: float = struct.field(pytree_node=False, default=ObstacleConfig.grid_cell)  # m, side of a grid cell
    cols: int = struct.field(pytree_node=False, default=1)  # grid cells along x
    rows: int = struct.field(pytree_node=False, default=1)  # grid cells along y


FAR_CIRCLE = np.array([FAR, FAR, 1.0])
"""The stand-in circle: what a slot holds where a layout has no circle (or fewer than another layout it is stacked
with)."""
FAR_POLYGON = np.array([[FAR, -FAR], [FAR + 1.0, -FAR], [FAR, 1.0 - FAR]])
"""The stand-in polygon, likewise."""


def stack_arrays(layouts: list[Obstacles], cfg: ObstacleConfig = ObstacleConfig()) -> ObstacleArrays:
    """The ObstacleArrays of several layouts stacked on a leading axis (F, ...), all of one shape so that the worlds
    of one batch fly different layouts: one grid frame over all of them, and circles, polygons (and their vertices)
    and each cell's lists padded with the far stand-ins to the most any layout has. One layout: its own arrays."""
    shapes = [o._shapes() for o in layouts]
    origin, cell, cols, rows = grid_frame([b for _, _, bounds in shapes for b in bounds], cfg)
    count_c = max(len(c) for c, _, _ in shapes)
    count_p, width = max(len(p) for _, p, _ in shapes), max(len(q) for _, p, _ in shapes for q in p)
    circles, polygons, near = [], [], []
    for c, polys, bounds in shapes:
        circles.append(np.concatenate([c, np.repeat([FAR_CIRCLE], count_c - len(c), axis=0)]))
        stand_ins = (len(c) - 1, len(polys) - 1)  # where each kind's stand-in sits (the padding after it is far too)
        polys = polys + [FAR_POLYGON] * (count_p - len(polys))
        polygons.append(np.stack([np.concatenate([q, np.repeat(q[-1:], width - len(q), axis=0)]) for q in polys]))
        near.append(list(zip(cell_lists(bounds, c, origin, cell, cols, rows, cfg.reach), stand_ins, strict=True)))
    tables = [_padded([kind[k] for kind in near]) for k in (0, 1)]
    return ObstacleArrays(
        np.stack(circles).astype(np.float32), np.stack(polygons).astype(np.float32),
        np.repeat(origin[None].astype(np.float32), len(layouts), axis=0), *tables,
        float(layouts[0].height), cell, cols, rows,
    )  # fmt: skip


def _padded(tables: list[tuple[np.ndarray, int]]) -> np.ndarray:
    """(F, cells + 1, K) the cell tables (each with its stand-in's index) padded with the stand-in to the widest."""
    width = max(t.shape[1] for t, _ in tables)
    return np.stack([np.pad(t, ((0, 0), (0, width - t.shape[1])), constant_values=far) for t, far in tables])


def grid_frame(bounds: list, cfg: ObstacleConfig) -> tuple[np.ndarray, float, int, int]:
    """(origin (2,), cell side, columns, rows) of a grid over the obstacles' boxes `bounds` ((lo (2,), hi (2,)) each)
    and cfg.reach around them, its cells cfg.grid_cell wide or doubled until there are at most MAX_GRID_CELLS."""
    if not bounds:
        return np.zeros(2), cfg.grid_cell, 1, 1
    lo = np.min([b[0] for b in bounds], axis=0) - cfg.reach
    hi = np.max([b[1] for b in bounds], axis=0) + cfg.reach
    cell = cfg.grid_cell
    while np.prod(np.ceil((hi - lo) / cell)) > MAX_GRID_CELLS:
        cell *= 2
    cols, rows = (max(1, int(v)) for v in np.ceil((hi - lo) / cell))
    return lo, cell, cols, rows


def cell_lists(bounds: list, circles: np.ndarray, origin: np.ndarray, cell: float, cols: int, rows: int, reach: float):
    """(near_circles, near_polygons) of ObstacleArrays: a cell lists obstacle j when j's surface (a circle's exactly,
    a polygon's bounding box, which holds it) comes within reach plus half the cell's diagonal of the cell's centre,
    so every obstacle within `reach` of any point of the cell is listed."""
    count_c = len(circles) - 1
    pairs: list[list[np.ndarray]] = [[], []]  # per kind: (cells, obstacle) rows
    within = reach + cell * np.sqrt(0.5)
    for j, (lo, hi) in enumerate(bounds):
        (x0, y0), (x1, y1) = (np.clip(np.floor((b - origin) / cell).astype(int), 0, [cols - 1, rows - 1]) for b in
                              (lo - within, hi + within))  # fmt: skip
        ix, iy = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1), indexing="ij")
        centre = origin + (np.stack([ix, iy], -1) + 0.5) * cell
        if j < count_c:
            gap = np.linalg.norm(centre - circles[j, :2], axis=-1) - circles[j, 2]
        else:
            gap = np.linalg.norm(np.maximum(np.maximum(lo - centre, centre - hi), 0.0), axis=-1)
        kind, index = (0, j) if j < count_c else (1, j - count_c)
        cells = (iy * cols + ix)[gap <= within]
        pairs[kind].append(np.stack([cells, np.full(len(cells), index)], axis=1))
    stand_ins = (count_c, len(bounds) - count_c)
    return tuple(_table(p, stand_in, rows * cols) for p, stand_in in zip(pairs, stand_ins, strict=True))


def _table(pairs: list[np.ndarray], stand_in: int, cells: int) -> np.ndarray:
    """(cells + 1, K) int32: each cell's obstacles from (cell, obstacle) rows, padded with `stand_in` to the most
    any cell has, and an empty last row for positions outside the grid."""
    rows = np.concatenate(pairs) if pairs else np.zeros((0, 2), int)
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    count = np.bincount(rows[:, 0], minlength=cells)
    rank = np.arange(len(rows)) - (np.cumsum(count) - count)[rows[:, 0]]  # place of each row within its cell
    out = np.full((cells + 1, max(1, int(count.max(initial=0)))), stand_in, np.int32)
    out[rows[:, 0], rank] = rows[:, 1]
    return out


def box_corners(box: np.ndarray) -> np.ndarray:
    """(4, 2) corners, counterclockwise, of a box (x, y, half length, half width, yaw)."""
    x, y, hx, hy, yaw = (float(v) for v in box)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def circle_polygon(circle: np.ndarray, sides: int, circumscribed: bool = False) -> np.ndarray:
    """(sides, 2) counterclockwise polygon on a circle (x, y, r): inscribed, or circumscribed (containing it)."""
    x, y, r = (float(v) for v in circle)
    reach = r / np.cos(np.pi / sides) if circumscribed else r
    ang = 2 * np.pi * np.arange(sides) / sides
    return np.stack([x + reach * np.cos(ang), y + reach * np.sin(ang)], axis=1)


def mjcf_assets(obstacles: Obstacles) -> list[str]:
    """Asset lines: the obstacles' material and one mesh prism per polygon."""
    lines = ['    <material name="obstacle" rgba=".55 .45 .35 1"/>']
    for i, poly in enumerate(obstacles.polygons):
        ring = [(x, y, z) for z in (0.0, obstacles.height) for x, y in np.asarray(poly, float)]
        vertex = " ".join(f"{v:.6g}" for point in ring for v in point)
        lines.append(f'    <mesh name="obstacle_polygon{i}" vertex="{vertex}"/>')
    return lines


def mjcf_geoms(obstacles: Obstacles) -> list[str]:
    """World-body geom lines of every obstacle (collide with drones' spheres, not with each other or the floor)."""
    h, common = obstacles.height, 'material="obstacle" contype="0" conaffinity="1"'
    lines = [
        f'    <geom name="obstacle_circle{i}" type="cylinder" pos="{x:.6g} {y:.6g} {h / 2:.6g}" '
        f'size="{r:.6g} {h / 2:.6g}" {common}/>'
        for i, (x, y, r) in enumerate(np.asarray(obstacles.circles, float))
    ]
    lines += [
        f'    <geom name="obstacle_box{i}" type="box" pos="{x:.6g} {y:.6g} {h / 2:.6g}" size="{hx:.6g} {hy:.6g} {h / 2:.6g}" '
        f'euler="0 0 {yaw:.9g}" {common}/>'
        for i, (x, y, hx, hy, yaw) in enumerate(np.asarray(obstacles.boxes, float))
    ]
    lines += [
        f'    <geom name="obstacle_polygon{i}" type="mesh" mesh="obstacle_polygon{i}" {common}/>'
        for i in range(len(obstacles.polygons))
    ]
    return lines
