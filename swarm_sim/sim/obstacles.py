"""Static obstacles: vertical prisms standing on the floor, in three shapes, and their MJCF geoms.

  circles   (C, 3) x, y, radius (m): cylinders (a forest's trees)
  boxes     (B, 5) x, y, half length, half width (m), yaw (rad): rotated rectangles (walls)
  polygons  convex polygons, each (V, 2) vertices counterclockwise (files)

`Obstacles` is the host form (NumPy, any number of each; layouts and files make it, the scene and the pictures read
it). `ObstacleArrays` is the fixed-size form the traced code reads (task/obstacle_geometry.py): circles and every box
and polygon as one padded (P, V, 2) array of convex polygons, with a far-away stand-in where a kind is absent, so
shapes never depend on which kinds a layout has. It is a pytree: it rides in the env state (`EnvState.obstacles`), one
set per world, so worlds of one batch may later fly different layouts of the same padded size.

In the MJCF the obstacles are geoms of the world body (cylinder, box, and a mesh prism per polygon), so MuJoCo, MJX
and `python -m mujoco.viewer` load them. They collide with the drones' collision spheres only (contype 0, conaffinity
1; a drone's sphere then has conaffinity 0, so drones never touch each other physically): in quadrotor mode, where
the scene turns contacts on for them, drones hit them; velocity-mode drones fly through and the metrics score it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from flax import struct

from swarm_sim.config.obstacles import ObstacleConfig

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

    def arrays(self) -> ObstacleArrays:
        """The fixed-size form for traced code."""
        circles = np.asarray(self.circles, np.float32).reshape(-1, 3)
        if len(circles) == 0:
            circles = np.array([[FAR, FAR, 1.0]], np.float32)
        polys = self.convex_polygons() or [np.array([[FAR, -FAR], [FAR + 1.0, -FAR], [FAR, 1.0 - FAR]])]
        width = max(len(p) for p in polys)
        padded = np.stack([np.concatenate([p, np.repeat(p[-1:], width - len(p), axis=0)]) for p in polys])
        return ObstacleArrays(circles, padded.astype(np.float32), float(self.height))

    def describe(self) -> dict:
        """What a flight summary says of them."""
        return {"source": self.source, "circles": len(self.circles), "boxes": len(self.boxes), "polygons": len(self.polygons)}


@struct.dataclass
class ObstacleArrays:
    """Obstacles as fixed-size arrays (see the module docstring); a kind that is absent holds one far-away stand-in."""

    circles: np.ndarray  # (C, 3) x, y, radius (m), C >= 1
    polygons: np.ndarray  # (P, V, 2) convex, counterclockwise, each padded to V vertices with its last one, P >= 1
    height: float = struct.field(pytree_node=False, default=ObstacleConfig.height)  # m, the prisms' top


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
