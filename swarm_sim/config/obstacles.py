"""Obstacles: how the generated layouts (`--obstacles forest|walls`) are drawn and how tall every obstacle stands."""

from __future__ import annotations

from dataclasses import dataclass

OBSTACLE_LAYOUTS = ("none", "forest", "walls")
"""`--obstacles` names; anything else is a .json or .csv file of circles, boxes and polygons (task/obstacle_files.py)."""
OBSTACLE_STREAM = 26
"""The obstacles' own stream of draws: the second word of a flight's layout seed sequence (its seed the first), and
what a training world's reset key is folded with: the starts and goals are the same with and without obstacles."""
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


SENSING_KINDS = ("none", "points", "rays")
"""SensingConfig.kind: no obstacle sensing, the nearest obstacles' surface points, or range rays."""
TRAINING_LAYOUTS = ("none", "forest")
"""TrainConfig.obstacles: training worlds fly empty, or among a forest drawn per episode (task/obstacle_draws.py)."""
MAX_SENSING_COUNT = 64
"""Surface points or rays a robot observes at most."""
MAX_SENSING_RANGE = 10.0
"""m a robot senses obstacles within at most: the grid lists every obstacle within the range per cell."""
MAX_TRAINING_DENSITY = 0.4
"""A training forest (one tree per grid cell at most, task/obstacle_draws.py) covers at most this share of the area."""


@dataclass(frozen=True)
class SensingConfig:
    """What a robot observes of obstacles (task/obstacle_sensing.py), appended to its observation; chosen when the env
    is built and stored in the checkpoint (SwarmConfig.sensing), so obs_dim follows it."""

    kind: str = "none"
    """'none'; 'points': the nearest point of each of the `count` nearest obstacles, as the vector toward it scaled
    by 1 - distance / range (0 beyond range, 1 at the surface), `dim` numbers each, nearest first; 'rays': `count`
    horizontal rays at equal angles from +x, each 1 - hit distance / range (0: nothing within range)."""
    count: int = 4
    """Points or rays per robot."""
    range: float = 1.5
    """m within which obstacles are sensed; the features saturate at it."""

    def __post_init__(self):
        if self.kind not in SENSING_KINDS:
            raise ValueError(f"unknown obstacle sensing {self.kind!r}: choose one of {', '.join(SENSING_KINDS)}")
        if not (1 <= self.count <= MAX_SENSING_COUNT and 0.0 < self.range <= MAX_SENSING_RANGE):
            raise ValueError(
                f"obstacle sensing takes 1 to {MAX_SENSING_COUNT} points or rays within 0 to {MAX_SENSING_RANGE:g} m, got "
                f"{self.count} within {self.range:g} m"
            )

    def width(self, dim: int) -> int:
        """Observation features it adds: count x dim for points, count for rays, 0 for none."""
        return {"none": 0, "points": self.count * dim, "rays": self.count}[self.kind]


TRAINING_SENSING = SensingConfig(kind="points")
"""The sensing of a run trained among obstacles when its flags choose none (SensingConfig's own default senses
nothing, so every checkpoint written before sensing existed flies as it did)."""
