"""Start layouts, goal formations and goal assignment (host-side NumPy, seeded).

All layouts are 2-D (x, y) in metres, centred on the origin; 3-D mode puts
them at the flight altitude. Every generator returns exactly N points at
least `spacing` apart (figure8: about 0.65 x spacing where its two lobes cross).
"""

from __future__ import annotations

import csv
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from swarm_sim.config import FORMATIONS, STARTS, SwarmConfig, TaskConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import read_user_text
from swarm_sim.core.limits import MAX_COORDINATE_M, MAX_FORMATION_FILE_BYTES, MAX_STEPS
from swarm_sim.core.phases import Phases
from swarm_sim.task.dart_throw import dart_throw

ARROW_HALF_ANGLE = math.radians(35.0)  # > 30 deg keeps the two arms' points >= spacing apart


def line(n: int, spacing: float) -> np.ndarray:
    x = (np.arange(n) - (n - 1) / 2) * spacing
    return np.stack([x, np.zeros(n)], axis=1)


def arrowhead(n: int, spacing: float) -> np.ndarray:
    """A V pointing along +x: the tip at the front, robots alternating between the two arms."""
    pts = np.zeros((n, 2))
    for i in range(1, n):
        along = math.ceil(i / 2) * spacing
        side = 1.0 if i % 2 else -1.0
        pts[i] = (-along * math.cos(ARROW_HALF_ANGLE), side * along * math.sin(ARROW_HALF_ANGLE))
    return pts - pts.mean(axis=0)


def circle(n: int, spacing: float) -> np.ndarray:
    radius = _circle_radius(n, spacing)
    ang = 2 * np.pi * np.arange(n) / n
    return radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _circle_radius(n: int, spacing: float) -> float:
    # chord between neighbours = 2 r sin(pi / n) >= spacing
    return spacing if n < 2 else max(spacing, spacing / (2 * math.sin(math.pi / n)))


def figure8(n: int, spacing: float) -> np.ndarray:
    """Points evenly spaced in arc length on a lemniscate of Gerono (x = a sin t, y = a sin t cos t)."""
    t = np.linspace(0, 2 * np.pi, 20001)
    unit = np.stack([np.sin(t), np.sin(t) * np.cos(t)], axis=1)
    seg = np.linalg.norm(np.diff(unit, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    # An even number of slots puts both lobes' points half a slot either side of the
    # crossing (0.7 x spacing apart there); odd n leaves one slot empty.
    slots = n + (n % 2)
    scale = max(slots * spacing / arc[-1], 2.0 * spacing)
    targets = (np.arange(n) + 0.5) / slots * arc[-1]
    idx = np.searchsorted(arc, targets)
    return unit[np.clip(idx, 0, len(t) - 1)] * scale


def grid(n: int, spacing: float) -> np.ndarray:
    cols = math.ceil(math.sqrt(n))
    idx = np.arange(n)
    pts = np.stack([idx % cols, idx // cols], axis=1).astype(float) * spacing
    return pts - pts.mean(axis=0)


def random_rectangle(n: int, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform random points in a square sized for n robots, at least `spacing` apart (dart throwing)."""
    return dart_throw(n, spacing * math.sqrt(n) * 1.6 + spacing, spacing, rng)


RANDOM_AREA_PER_ROBOT = 4.0  # m^2: the constant density of the `random` scenario (side grows as sqrt(N))
RANDOM_MIN_GAP = 1.0  # m between any two starts and between any two goals


def random_pairs(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The `random` benchmark scenario: starts and goals uniform in a square of side sqrt(4 N) m, each set at
    least 1 m apart, robot i flying to the i-th goal drawn (paths cross: nothing is assigned)."""
    side = math.sqrt(RANDOM_AREA_PER_ROBOT * n)
    return dart_throw(n, side, RANDOM_MIN_GAP, rng), dart_throw(n, side, RANDOM_MIN_GAP, rng)


def formation(name: str, n: int, spacing: float) -> np.ndarray:
    """Goal points (n, 2) of a named formation ('swap' goals are antipodal points of the start circle)."""
    builders = {"line": line, "arrowhead": arrowhead, "circle": circle, "figure8": figure8, "grid": grid}
    if name == "swap":
        return -circle(n, spacing)
    if name not in builders:
        raise UserError(f"unknown formation {name!r}: choose one of {', '.join(FORMATIONS)} or a .csv/.json file")
    return builders[name](n, spacing)


def start_layout(name: str, n: int, spacing: float, rng: np.random.Generator) -> np.ndarray:
    if name == "random":
        return random_rectangle(n, spacing, rng)
    if name == "line":
        return line(n, spacing)
    if name == "circle":
        return circle(n, spacing)
    raise UserError(f"unknown start layout {name!r}: choose one of {', '.join(STARTS)}")


def load_points(path: str | Path, n: int, delta: float = TaskConfig.delta) -> np.ndarray:
    """Exactly n goal points (n, 2) from a CSV file (x,y per row, optional header, '#' comments) or a JSON file (a list
    of [x, y] or {"points": [...]}). Anything else is a UserError: a third value per point, more or fewer points than
    robots, booleans, non-finite numbers, two points closer than `delta` (robots there would collide), a file over
    MAX_FORMATION_FILE_BYTES."""
    path = Path(path)
    text = read_user_text(path, "formation file", MAX_FORMATION_FILE_BYTES, "one x,y pair per robot")
    try:
        rows = _json_rows(text) if path.suffix.lower() == ".json" else _csv_rows(text)
        pts = np.asarray([[_coordinate(v) for v in r] for r in rows], dtype=float)
    except (ValueError, TypeError, csv.Error, RecursionError) as exc:
        raise UserError(
            f"formation file {path} is malformed ({exc}): write one 'x,y' pair per row or a JSON list of [x, y]"
        ) from None
    if pts.ndim != 2 or len(pts) == 0 or pts.shape[1] != 2:
        raise UserError(f"formation file {path} is malformed: expected [x, y] points, two numbers each")
    if len(pts) != n:
        fix = "add points" if len(pts) < n else "remove points"
        raise UserError(f"formation file {path} has {len(pts)} points but {n} robots fly: {fix} or use --robots {len(pts)}")
    pair = closest_pair(pts)
    if pair is not None and pair[2] < delta:
        i, j, d = pair
        raise UserError(
            f"points {i + 1} and {j + 1} of formation file {path} are {d:.3g} m apart, closer than the {delta:g} m "
            "collision distance (robots there would collide): move them apart"
        )
    return pts


def _json_rows(text: str) -> list:
    data = json.loads(text)
    if isinstance(data, dict):
        data = data.get("points")
    if not isinstance(data, list) or not all(isinstance(r, list) for r in data):
        raise ValueError("expected a list of [x, y] points")
    return data


def _csv_rows(text: str) -> list[list[str]]:
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # header
    return rows


def _coordinate(value) -> float:
    """One coordinate: a finite number (CSV text or a JSON number, never a JSON boolean or string)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{json.dumps(value)} is not a number")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{value} is not a finite number")
    return number


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def assign_goals(starts: np.ndarray, goals: np.ndarray, method: str = "optimal") -> np.ndarray:
    """Goals reordered so row i is robot i's goal.

    'optimal' minimises the summed straight-line distance (linear assignment);
    in the plane such an assignment has no two straight paths crossing.
    'index' keeps the given order.
    """
    if method == "index":
        return goals
    if method != "optimal":
        raise UserError(f"unknown assignment {method!r}: choose 'optimal' or 'index'")
    if len(starts) > ASSIGN_EXACT_MAX:
        return goals[blocked_assignment(starts, goals)]
    return linear_sum_assignment_goals(starts, goals)


def linear_sum_assignment_goals(starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Goals reordered by the exact linear assignment of least summed distance (O(N^3))."""
    _, cols = linear_sum_assignment(np.linalg.norm(starts[:, None, :] - goals[None, :, :], axis=-1))
    return goals[cols]


ASSIGN_EXACT_MAX = 2048
"""Robots up to which 'optimal' is the exact linear assignment (O(N^3): 2.6 s at 2,000 robots, 15 s at 4,000 and
about 5 minutes at 10,000 on the 2-core CPU); beyond it, `blocked_assignment`."""
ASSIGN_BLOCK = 512
"""Robots per block of `blocked_assignment`."""


def blocked_assignment(starts: np.ndarray, goals: np.ndarray, block: int = ASSIGN_BLOCK) -> np.ndarray:
    """cols with goals[cols[i]] robot i's goal: starts and goals are split alike, at the median of their wider axis,
    into halves of equal count until at most `block` robots remain, and each block is assigned exactly (the blocks
    side by side on every core: SciPy's solver releases the GIL).

    O(N log N + N block^2). Optimal within blocks only: on 2,000- and 4,000-robot grid flights its total path was 0.08%
    and 0.01% longer than the exact optimum (docs/scale.md); straight paths of different blocks may cross.
    """
    leaves, stack = [], [(np.arange(len(starts)), np.arange(len(goals)))]
    while stack:
        rs, gs = stack.pop()
        if len(rs) <= block:
            leaves.append((rs, gs))
            continue
        both = np.concatenate([starts[rs], goals[gs]])
        axis = int(np.argmax(both.max(axis=0) - both.min(axis=0)))
        half = len(rs) // 2
        rs, gs = rs[np.argsort(starts[rs, axis], kind="stable")], gs[np.argsort(goals[gs, axis], kind="stable")]
        stack += [(rs[:half], gs[:half]), (rs[half:], gs[half:])]

    def solve(leaf: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        rs, gs = leaf
        r, c = linear_sum_assignment(np.linalg.norm(starts[rs][:, None, :] - goals[gs][None, :, :], axis=-1))
        return rs[r], gs[c]

    cols = np.empty(len(starts), np.int64)
    with ThreadPoolExecutor(max_workers=min(len(leaves), os.cpu_count() or 1)) as pool:
        for rows, picked in pool.map(solve, leaves):
            cols[rows] = picked
    return cols


def min_spacing(points: np.ndarray) -> float:
    """Smallest pairwise distance (inf for a single point)."""
    if len(points) < 2:
        return math.inf
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    d[np.diag_indices(len(points))] = np.inf
    return float(d.min())


# ---------------------------------------------------------------------------- scenarios from user choices
named_formation = formation  # build_scenario's argument `formation` shadows the function


@dataclass(frozen=True)
class Scenario:
    """Where each robot starts and its goal, both (N, 2), plus how they were made."""

    starts: np.ndarray
    goals: np.ndarray
    formation: str
    start: str
    seed: int


def build_scenario(
    robots: int,
    formation: str = "arrowhead",
    start: str = "random",
    seed: int = 0,
    spacing: float = 2.0,
    distance: float = 10.0,
    assign: str = "optimal",
    delta: float = TaskConfig.delta,
    phases: Phases | None = None,
) -> Scenario:
    """Starts centred on the origin, the formation centred `distance` m along +x, goals assigned per robot.

    'swap' ignores `start` and `distance`: robots start on a circle and fly to the antipodal points. 'random' ignores
    `start`, `distance`, `spacing` and `assign`: random_pairs, constant density.
    `formation` may also be the path of a .csv or .json file of goal points (used as given, not recentred).
    A UserError if any coordinate is beyond MAX_COORDINATE_M or two starts or two goals are closer than `delta`
    (those robots would be in collision from the start, or certainly collide at their goals). `phases` takes the
    goal assignment's time (phase "assignment").
    """
    if robots < 1:
        raise UserError(f"--robots must be a positive integer, got {robots}")
    if not (math.isfinite(spacing) and 0 < spacing <= MAX_COORDINATE_M and math.isfinite(distance)):
        raise UserError(f"--spacing must be from 0 to {MAX_COORDINATE_M:g} m and --distance finite")
    rng = np.random.default_rng(seed)
    if formation == "swap":
        starts = _near(circle(robots, spacing), "lower --spacing or --robots")
        return _apart(Scenario(starts, -starts, formation, "circle", seed), delta)
    if formation == "random":
        starts, goals = random_pairs(robots, rng)
        return _apart(Scenario(_near(starts, "lower --robots"), _near(goals, "lower --robots"), formation, "random", seed), delta)
    if formation.lower().endswith((".csv", ".json")) or Path(formation).suffix:
        goals = _near(load_points(formation, robots, delta), f"move the points of {formation} closer to it")
    else:
        goals = _near(
            named_formation(formation, robots, spacing) + np.array([distance, 0.0]), "lower --distance, --spacing or --robots"
        )
    starts = _near(start_layout(start, robots, spacing, rng), "lower --spacing or --robots")
    goals = (phases or Phases()).call("assignment", assign_goals, starts, goals, assign)
    return _apart(Scenario(starts, goals, formation, start, seed), delta)


def _near(points: np.ndarray, fix: str) -> np.ndarray:
    """`points`, if every coordinate is within MAX_COORDINATE_M of the origin (else a UserError naming `fix`)."""
    far = float(np.max(np.abs(points)))
    if not far <= MAX_COORDINATE_M:  # also catches NaN
        raise UserError(
            f"the scenario reaches {far:.3g} m from the origin, beyond the {MAX_COORDINATE_M:g} m that float32 positions "
            f"resolve to the centimetre: {fix}"
        )
    return points


def _apart(scn: Scenario, delta: float) -> Scenario:
    """The scenario, if no two starts and no two goals are closer than `delta`."""
    for points, what in ((scn.starts, "start"), (scn.goals, "goal")):
        pair = closest_pair(points)
        if pair is not None and pair[2] < delta:
            raise UserError(
                f"{what}s of robots {pair[0]} and {pair[1]} are {pair[2]:.3g} m apart, closer than the {delta:g} m "
                "collision distance (they would collide): raise --spacing"
            )
    return scn


def closest_pair(points: np.ndarray) -> tuple[int, int, float] | None:
    """(i, j, distance) of the two closest points, i < j (a k-d tree: O(N log N), no N x N matrix); None for one point."""
    if len(points) < 2:
        return None
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(points).query(points, k=2, workers=-1)  # every core: each query alone, the same answers
    own = idx[:, 0] == np.arange(len(points))  # with duplicates, the first hit may be the other copy, not the point
    other, gap = np.where(own, idx[:, 1], idx[:, 0]), np.where(own, dist[:, 1], dist[:, 0])
    i = int(np.argmin(gap))
    j = int(other[i])
    return min(i, j), max(i, j), float(gap[i])


def episode_steps(scn: Scenario, cfg: SwarmConfig, duration: float | None = None) -> int:
    """Control steps to fly: the given duration, or the longest straight path at v_max, x1.5, plus 15 s.

    More than MAX_STEPS is a UserError.
    """
    if duration is None:
        longest = float(np.max(np.linalg.norm(scn.goals - scn.starts, axis=1)))
        duration = 1.5 * longest / cfg.drone.v_max + 15.0
    steps = duration / cfg.drone.control_dt
    if not steps <= MAX_STEPS:
        raise UserError(
            f"the flight would take {steps:,.0f} control steps ({duration:,.0f} s), over the limit of {MAX_STEPS:,}: "
            "lower --duration or --distance"
        )
    return max(1, int(math.ceil(steps)))
