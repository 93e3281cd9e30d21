"""Obstacle files (`--obstacles FILE`): circles, boxes and convex polygons in JSON or CSV, metres and degrees.

JSON, every key optional but at least one obstacle in all:

    {"circles": [[x, y, radius], ...],
     "boxes": [[x, y, length, width], [x, y, length, width, yaw_degrees], ...],
     "polygons": [[[x, y], [x, y], [x, y], ...], ...]}

CSV, one obstacle a row, '#' comments and a header row starting with 'kind' allowed:

    circle,x,y,radius
    box,x,y,length,width[,yaw_degrees]
    polygon,x1,y1,x2,y2,x3,y3[,...]

A box's length runs along its yaw (0: along x). Polygons must be convex (either winding; they are stored
counterclockwise). Anything else is a UserError of one line: a malformed file, a non-finite or boolean number, a
size not above zero, a polygon that is not convex or has no area, too many obstacles or vertices, coordinates beyond
limits.MAX_COORDINATE_M, no obstacle at all.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import read_user_text
from swarm_sim.core.limits import MAX_COORDINATE_M, MAX_OBSTACLE_FILE_BYTES, MAX_OBSTACLES, MAX_POLYGON_VERTICES
from swarm_sim.sim.obstacles import Obstacles

KINDS = {"circles": "circle", "boxes": "box", "polygons": "polygon"}
"""JSON key -> CSV kind."""
FIELDS = "circle,x,y,radius / box,x,y,length,width[,yaw_degrees] / polygon,x1,y1,x2,y2,x3,y3,..."


def load_obstacles(path: str | Path, height: float) -> Obstacles:
    """The obstacles of a .json or .csv file (module docstring), prisms `height` tall."""
    path = Path(path)
    text = read_user_text(path, "obstacle file", MAX_OBSTACLE_FILE_BYTES, f"at most {MAX_OBSTACLES:,} obstacles")
    try:
        rows = _json_rows(text) if path.suffix.lower() == ".json" else _csv_rows(text)
        circles = np.array([_circle(r) for r in rows["circle"]], float).reshape(-1, 3)
        boxes = np.array([_box(r) for r in rows["box"]], float).reshape(-1, 5)
        polygons = tuple(_polygon(r) for r in rows["polygon"])
    except (ValueError, TypeError, csv.Error, RecursionError) as exc:
        raise UserError(f"obstacle file {path} is malformed ({exc}): write rows of {FIELDS} (docs/obstacles.md)") from None
    count = len(circles) + len(boxes) + len(polygons)
    if count == 0:
        raise UserError(f"obstacle file {path} holds no obstacles: add some, or fly --obstacles none")
    if count > MAX_OBSTACLES:
        raise UserError(f"obstacle file {path} holds {count:,} obstacles, over the {MAX_OBSTACLES:,} one layout may have")
    obstacles = Obstacles(circles, boxes, polygons, height, source=str(path))
    far = max(float(np.max(np.abs(p))) for p in obstacles.outlines(4))
    if not far <= MAX_COORDINATE_M:
        raise UserError(f"obstacle file {path} reaches {far:.3g} m from the origin, beyond {MAX_COORDINATE_M:g} m: move it in")
    return obstacles


def _json_rows(text: str) -> dict[str, list]:
    data = json.loads(text)
    if not isinstance(data, dict):
        raise ValueError("expected an object with circles, boxes and polygons")
    unknown = set(data) - set(KINDS)
    if unknown:
        raise ValueError(f"unknown key {sorted(unknown)[0]!r}; the keys are {', '.join(KINDS)}")
    out = {}
    for key, kind in KINDS.items():
        rows = data.get(key, [])
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
            raise ValueError(f"{key} should be a list of lists")
        out[kind] = [[v for point in r for v in point] if kind == "polygon" else r for r in rows]
        if kind == "polygon" and not all(isinstance(p, list) and len(p) == 2 for r in rows for p in r):
            raise ValueError("every polygon should be a list of [x, y] points")
    return out


def _csv_rows(text: str) -> dict[str, list]:
    out: dict[str, list] = {kind: [] for kind in KINDS.values()}
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if rows and rows[0][0].strip().lower() == "kind":
        rows = rows[1:]  # header
    for r in rows:
        kind = r[0].strip().lower()
        if kind not in out:
            raise ValueError(f"unknown kind {r[0]!r}; the kinds are {', '.join(out)}")
        out[kind].append(r[1:])
    return out


def _numbers(row: list, counts: tuple[int, ...], what: str) -> list[float]:
    if len(row) not in counts:
        takes = " or ".join(map(str, counts)) if len(counts) <= 2 else f"an even {counts[0]} to {counts[-1]}"
        raise ValueError(f"a {what} takes {takes} numbers, got {len(row)}")
    values = []
    for v in row:
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ValueError(f"{json.dumps(v)} is not a number")
        number = float(v)
        if not math.isfinite(number):
            raise ValueError(f"{v} is not a finite number")
        values.append(number)
    return values


def _circle(row: list) -> list[float]:
    x, y, r = _numbers(row, (3,), "circle")
    if r <= 0:
        raise ValueError(f"circle at ({x:g}, {y:g}) has radius {r:g}: radii are above 0")
    return [x, y, r]


def _box(row: list) -> list[float]:
    x, y, length, width, *yaw = _numbers(row, (4, 5), "box")
    if length <= 0 or width <= 0:
        raise ValueError(f"box at ({x:g}, {y:g}) is {length:g} x {width:g}: sizes are above 0")
    return [x, y, length / 2, width / 2, math.radians(yaw[0] if yaw else 0.0)]


def _polygon(row: list) -> np.ndarray:
    values = _numbers(row, tuple(range(6, 2 * MAX_POLYGON_VERTICES + 1, 2)), "polygon (x, y per vertex)")
    pts = np.array(values, float).reshape(-1, 2)
    edges = np.roll(pts, -1, axis=0) - pts
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    area = 0.5 * float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    if abs(area) < 1e-9:
        raise ValueError(f"polygon at ({pts[0, 0]:g}, {pts[0, 1]:g}) has no area")
    if np.any(turns * np.sign(area) < -1e-12):
        raise ValueError(f"polygon at ({pts[0, 0]:g}, {pts[0, 1]:g}) is not convex: split it into convex polygons")
    return pts if area > 0 else pts[::-1].copy()
