"""Obstacles: how the generated layouts (`--obstacles forest|walls`) are drawn and how tall every obstacle stands."""

from __future__ import annotations

from dataclasses import dataclass

OBSTACLE_LAYOUTS = ("none", "forest", "walls")
"""`--obstacles` names; anything else is a .json or .csv file of circles, boxes and polygons (task/obstacle_files.py)."""
MAX_GRID_CELLS = 1 << 20
"""Cells of an obstacle grid at most: a few MB of indices, whatever area a layout spans."""
MAX_OBSTACLE_DENSITY = 0.5
"""`--obstacle-density` at most this share of the area: denser forests leave no room to fly between the trees."""


@dataclass(frozen=True)
class ObstacleConfig:
    """Sizes of the generated obstacle layouts (task/obstacle_layouts.py) and of every obstacle in the scene."""

    height: float = 3.0
    """Every obstacle is a vertical prism from the floor to this height (m), above the 1 m flight altitude."""
    reach: float = 1.0
    """m from a robot within which the traced code sees every obstacle (sim/obstacles.py's grid lists them per cell):
    at least the collision radius and the reactive rule's obstacle_radius, which it covers."""
    grid_cell: float = 1.0
    """Side (m) of the cells of that grid; doubled until the grid has at most MAX_GRID_CELLS."""
    density: float = 0.1
    """Forest: the share of the layout's area the trees cover."""
    tree_radius: tuple[float, float] = (0.2, 0.5)
    """Forest: tree (cylinder) radii in m, uniform in this range."""
    clearance: float = 0.3
    """m kept free beyond a robot's collision radius between every start or goal and the nearest obstacle surface."""
    margin: float = 2.0
    """Forest: m the layout's area reaches beyond the box around every start and goal."""
    wall_thickness: float = 0.2
    """Walls: thickness in m."""
    door_width: float = 1.5
    """Walls: width in m of every door."""
    door_spacing: float = 5.0
    """Walls: m from one door's centre to the next along a wall."""
    wall_gap: float = 3.0
    """Walls: m between two parallel walls; a second wall, its doors half a spacing along, goes in where the space
    between the start and goal regions holds it."""
