"""Rerun recordings of flights and training runs: written headlessly (no viewer) with the columnar API, opened by `view`.

A flight recording's entities (timelines `step` and `sim_time` on every temporal row):

    world                  view coordinates, z up (static)
    world/drones           the quadrotor mesh (static Mesh3D) drawn once per InstancePoses3D translation: N per step
    world/drone_status     Points3D just above each drone, class id = status (0 flying, 1 at goal, 2 in collision)
    world/drone_spheres    Ellipsoids3D wireframe spheres of the collision radius (delta / 2: two touch exactly when
                           their drones collide), class id = status: what shows at swarm scale, where the 92 mm
                           mesh is under a pixel, without hiding the mesh when zoomed in
    world/trails           LineStrips3D, one strip per drone: its last ~TRAIL_STEPS steps, a vertex every TRAIL_STRIDE
    world/graph            LineStrips3D, one 2-point strip per undirected communication edge
    world/goals            Points3D at the goals (static), purple: an arrived (green) drone doesn't hide its goal
    world/goal_zones       LineStrips3D circles of radius TaskConfig.epsilon around the goals (static)
    world/obstacles        Mesh3D of every obstacle's prism, floor to top (static, logged once; only among obstacles)
    metrics/<name>         Scalars: reward, mean_dist, max_dist, min_separation, collisions, robots_at_goal
    summary                TextDocument (markdown) of the flight summary (static)

A training recording holds train/<key> Scalars on the `update` timeline and `run`, a TextDocument of notes: which
run, what its evaluation numbers count, and the evaluation flights' recordings with the command that opens them
beside it.

Every temporal entity holds exactly one row per control step, so scrubbing to any step shows the whole state. The
blueprint puts the summary at the top of the right column, plots the metrics by unit below it (METRIC_PLOTS:
distances in m, counts, reward), each on its own y-axis over the whole flight, legends in a corner the curves leave
free, closes the viewer's side panels, and starts playback from the first step (TimePanel play_state "playing":
Rerun 0.41's viewer then starts a timeline at its beginning instead of following to the last frame; there is no
blueprint field for the time cursor itself).
"""

from __future__ import annotations

import math
import numbers
import os
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.error_utils import catch_and_log_exceptions

from swarm_sim.apps import palette
from swarm_sim.apps.record_shapes import (  # noqa: F401  (TRAIL_*: re-exported)
    TRAIL_STEPS,
    TRAIL_STRIDE,
    circles,
    graph_segments,
    line_strips,
    prism_mesh,
    quadrotor_mesh,
    trail_strips,
)
from swarm_sim.apps.viewer import RRD_MAGIC, check_recording, rerun_executable, view  # noqa: F401  (re-exported)
from swarm_sim.config import TaskConfig
from swarm_sim.core.io_utils import atomic_output
from swarm_sim.core.limits import MAX_TRACED_DRONES

APPLICATION_ID = "swarm-sim"

RECORD_ROBOT_ROWS = 10_000_000
"""Robot-steps a recording holds per drone entity: a longer or larger flight is recorded every k-th step."""
RECORD_TRAILS = MAX_TRACED_DRONES
"""Drones with a trail and graph edges drawn: of larger swarms every k-th drone (the recording's summary says so)."""
STATUS_LIGHT_HEIGHT = 0.02
"""Status points float this far (m) above the drone's centre so the hull does not hide them when zoomed in."""

METRIC_PLOTS = {  # plot title -> entities under metrics/: one y-axis per unit, so the reward doesn't flatten the rest
    "distances (m)": ["mean_dist", "max_dist", "min_separation"],
    "robots and pairs": ["robots_at_goal", "collisions"],
    "reward": ["reward"],
}
LEGEND_CORNERS = {  # plot title -> where its legend sits: the corner a flight's curves leave empty
    "distances (m)": "RightTop",  # distances to goal start high on the left and fall
    "robots and pairs": "LeftTop",  # robots at goal rise to N on the right; pairs stay near 0
    "reward": "LeftTop",  # one curve, no legend: the title names it
}
FLIGHT_METRICS = {  # entity name under metrics/ -> key of traj["metrics"]
    "mean_dist": "mean_dist",
    "max_dist": "max_dist",
    "min_separation": "min_separation",
    "collisions": "collisions",
    "robots_at_goal": "at_goal",
}


UNPLOTTED = ("time_s",)
"""metrics.jsonl keys the training recording does not plot: wall time since the start (its steps are noise: compiles,
evaluations, other jobs on the machine); the run's notes give the total."""


def write_flight(path: str | os.PathLike, traj: dict[str, Any], summary: dict[str, Any], task: TaskConfig | None = None) -> Path:
    """Write one flight (`fly(..., keep_trajectory=True)`'s trajectory and summary) to a .rrd file, atomically."""
    task = task or TaskConfig()
    blueprint = flight_blueprint(len(traj["pos"]) * float(traj["control_dt"]))
    return _write_atomically(path, blueprint, lambda rec: _log_flight(rec, traj, summary, task))


def write_training(path: str | os.PathLike, rows: list[dict[str, Any]], name: str | None = None, notes: str = "") -> Path:
    """Write training scalars (one dict per update, as in metrics.jsonl) to a .rrd file, atomically: recording `name`
    (say which run), `notes` (markdown) as the document `run` above the plots.

    Each numeric key but `update` (and UNPLOTTED) becomes `train/<key>` on the `update` timeline, with a row wherever
    a dict has it.
    """
    keys = [k for k in _scalar_keys(rows) if k not in UNPLOTTED]
    last = max((int(r["update"]) for r in rows), default=1)
    shown = whole_timeline("update", rrb.TimeRangeBoundary.absolute(seq=0), rrb.TimeRangeBoundary.absolute(seq=last))
    legend = rrb.PlotLegend(visible=False)  # one curve a plot, named by its title
    plots = rrb.Grid(*[rrb.TimeSeriesView(origin=f"train/{k}", name=k, plot_legend=legend, **shown) for k in keys])
    blueprint = rrb.Blueprint(
        rrb.Vertical(rrb.TextDocumentView(origin="run", name="run"), plots, row_shares=[1, 4]),
        rrb.TimePanel(timeline="update"),
        *COLLAPSED_PANELS,
    )
    return _write_atomically(path, blueprint, lambda rec: _log_training(rec, rows, keys, name, notes))


COLLAPSED_PANELS = (rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))
"""The viewer's side panels (streams and blueprint on the left, selection on the right) closed: they took a fifth of
the width from the views; one click opens them."""


def whole_timeline(timeline: str, start: rrb.TimeRangeBoundary, end: rrb.TimeRangeBoundary) -> dict[str, Any]:
    """A time series view's settings that show every row from `start` to `end` of `timeline`, wherever the time
    cursor is: Rerun's default follows the cursor with a window, and its y-axis rescales to the window."""
    every = rrb.TimeRangeBoundary.infinite()
    return {
        "time_ranges": rrb.VisibleTimeRange(timeline, start=every, end=every),
        "axis_x": rrb.TimeAxis(view_range=rr.encodings.TimeRange(start=start, end=end)),
    }


def flight_blueprint(duration_s: float | None = None) -> rrb.Blueprint:
    """3-D world beside the summary and the metric plots, one per unit, each over the whole flight (`duration_s`),
    played from the start in simulated time."""
    end = rrb.TimeRangeBoundary.infinite() if duration_s is None else rrb.TimeRangeBoundary.absolute(seconds=duration_s)
    shown = whole_timeline("sim_time", rrb.TimeRangeBoundary.absolute(seconds=0.0), end)
    plots = [
        rrb.TimeSeriesView(
            origin="metrics", name=title, contents=[f"$origin/{name}" for name in names],
            plot_legend=rrb.PlotLegend(corner=LEGEND_CORNERS[title], visible=len(names) > 1), **shown,
        )
        for title, names in METRIC_PLOTS.items()
    ]  # fmt: skip
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="swarm"),
            rrb.Vertical(rrb.TextDocumentView(origin="summary", name="summary"), *plots, row_shares=[3, 2, 2, 2]),
            column_shares=[2, 1],
        ),
        rrb.TimePanel(timeline="sim_time", play_state="playing"),
        *COLLAPSED_PANELS,
    )


def _write_atomically(path: str | os.PathLike, blueprint: rrb.Blueprint, log: Callable[[rr.RecordingStream], None]) -> Path:
    """Record into a temporary file beside `path`, then rename it over `path`; readers never see half a recording."""
    path = Path(path)
    with atomic_output(path) as tmp:
        # A stream of our own, not the global one: two recordings in one process stay apart. Its id is derived
        # from the output path, not drawn at random, so the same flight gives the same recording.
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid5(uuid.NAMESPACE_URL, str(path.resolve()))))
        try:
            rec.save(str(tmp), default_blueprint=blueprint)
            # Strict (for this thread only): Rerun otherwise turns malformed data into a warning and a partial recording.
            with catch_and_log_exceptions(strict=True):
                log(rec)
            rec.flush()
        finally:
            rec.disconnect()  # closes the file (and writes its footer) before it is renamed or deleted
    return path


def decimation(steps: int, robots: int) -> tuple[int, int]:
    """(step stride, drone stride) of a recording: 1, 1 up to RECORD_ROBOT_ROWS robot-steps and RECORD_TRAILS drones."""
    return max(1, math.ceil(steps * robots / RECORD_ROBOT_ROWS)), max(1, math.ceil(robots / RECORD_TRAILS))


def _log_flight(rec: rr.RecordingStream, traj: dict[str, Any], summary: dict[str, Any], task: TaskConfig) -> None:
    full = world_positions(traj["pos"], traj["altitude"])  # (T, N, 3)
    start = world_positions(traj["pos0"][None], traj["altitude"])[0]  # (N, 3)
    goals = world_positions(traj["goals"][None], traj["altitude"])[0]  # (N, 3)
    robots = full.shape[1]
    every, drones = decimation(full.shape[0], robots)
    kept = np.arange(0, full.shape[0], every)  # the steps recorded
    pos = full[kept]
    steps = len(kept)
    indexes = step_indexes(len(full), traj["control_dt"], kept)
    per_step = np.full(steps, robots)  # rows of N instances each
    if every > 1 or drones > 1:
        summary = {**summary, "recording_decimated": decimation_note(every, drones, robots)}

    rec.send_recording_name(recording_name(summary, robots))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/drones", quadrotor_mesh(), static=True)
    rec.send_columns("world/drones", indexes, rr.InstancePoses3D.columns(translations=pos.reshape(-1, 3)).partition(per_step))

    rec.log("world", status_annotations(), static=True)  # applies to every entity below: status dots and spheres
    rec.log("world/drone_status", rr.Points3D.from_fields(radii=rr.Radius.ui_points(5.0), show_labels=False), static=True)
    lights = pos + np.array([0.0, 0.0, STATUS_LIGHT_HEIGHT], np.float32)
    class_ids = traj["status"][kept].reshape(-1).astype(np.uint16)
    status_columns = rr.Points3D.columns(positions=lights.reshape(-1, 3), class_ids=class_ids)
    rec.send_columns("world/drone_status", indexes, status_columns.partition(per_step))
    _log_spheres(rec, indexes, pos, class_ids, task.delta / 2)

    rec.log("world/trails", rr.LineStrips3D.from_fields(radii=rr.Radius.ui_points(1.0), colors=palette.TRAIL), static=True)
    traced = traj.get("edge_rows", np.arange(0, robots, drones))  # drones with a trail and their graph edges drawn
    trails = trail_strips(np.concatenate([start[None, traced], full[:, traced]]))[kept]  # (T, n, P, 3)
    trail_columns = rr.LineStrips3D.columns(strips=line_strips(trails.reshape(-1, *trails.shape[2:])))
    rec.send_columns("world/trails", indexes, trail_columns.partition(np.full(steps, len(traced))))

    rec.log("world/graph", rr.LineStrips3D.from_fields(radii=rr.Radius.ui_points(1.0), colors=palette.GRAPH), static=True)
    edges, valid = traj["edges"][kept], traj["edge_valid"][kept]
    if "edge_rows" not in traj:  # a trajectory that holds every drone's edges
        edges, valid = edges[:, traced], valid[:, traced]
    segments, edges_per_step = graph_segments(pos, edges, valid, traced)  # (E, 2, 3), (T,)
    rec.send_columns("world/graph", indexes, rr.LineStrips3D.columns(strips=line_strips(segments)).partition(edges_per_step))

    rec.log("world/goals", rr.Points3D(goals, radii=rr.Radius.ui_points(3.0), colors=palette.GOAL), static=True)
    zones = rr.LineStrips3D(circles(goals, task.epsilon), radii=rr.Radius.ui_points(1.0), colors=palette.GOAL)
    rec.log("world/goal_zones", zones, static=True)
    if traj.get("obstacles"):
        rec.log("world/obstacles", prism_mesh(traj["obstacles"], traj["obstacle_height"]), static=True)

    rec.send_columns("metrics/reward", indexes, rr.Scalars.columns(scalars=finite_or_nan(traj["reward"][kept])))
    for name, key in FLIGHT_METRICS.items():
        scalars = finite_or_nan(traj["metrics"][key][kept])
        rec.send_columns(f"metrics/{name}", indexes, rr.Scalars.columns(scalars=scalars))
    rec.log("summary", rr.TextDocument(summary_markdown(summary), media_type=rr.MediaType.MARKDOWN), static=True)


def _log_spheres(rec: rr.RecordingStream, indexes: list, pos: np.ndarray, class_ids: np.ndarray, radius: float) -> None:
    """Wireframe spheres of `radius` around every drone, coloured by status: the sizes are static (one per drone, which
    also sets how many spheres each step draws); centres and class ids change every step."""
    steps, robots = pos.shape[:2]
    rec.log(
        "world/drone_spheres",
        rr.Ellipsoids3D.from_fields(
            half_sizes=np.full((robots, 3), radius, np.float32), fill_mode="majorwireframe",
            line_radii=rr.Radius.ui_points(1.0), show_labels=False,
        ),
        static=True,
    )  # fmt: skip
    columns = rr.Ellipsoids3D.columns(centers=pos.reshape(-1, 3), class_ids=class_ids)
    rec.send_columns("world/drone_spheres", indexes, columns.partition(np.full(steps, robots)))


def recording_name(summary: dict[str, Any], robots: int) -> str:
    """What flew where: 'gcn (gcn_3robots.msgpack): arrowhead from random start, seed 0, 11 robots' for `fly`, or the
    summary's own 'policy' and 'scenario' (training's evaluation flights)."""
    if "scenario" in summary:
        return f"{summary.get('policy', 'policy')}: {summary['scenario']}, {robots} robots"
    who = summary.get("controller", "flight")
    policy = summary.get("policy")
    if policy and policy != who:
        who += f" ({Path(str(policy)).name})"
    where = f"{summary.get('formation', 'formation')} from {summary.get('start', 'its')} start, seed {summary.get('seed', 0)}"
    return f"{who}: {where}, {robots} robots"


def _log_training(rec: rr.RecordingStream, rows: list[dict[str, Any]], keys: list[str], name: str | None, notes: str) -> None:
    if name:
        rec.send_recording_name(name)
    if notes:
        rec.log("run", rr.TextDocument(notes, media_type=rr.MediaType.MARKDOWN), static=True)
    for key in keys:
        logged = [r for r in rows if _is_number(r.get(key))]  # eval_* keys appear only on evaluation rows
        updates = np.array([int(r["update"]) for r in logged], np.int64)
        values = np.array([float(r[key]) for r in logged], np.float64)
        index = rr.TimeColumn("update", sequence=updates)
        rec.send_columns(f"train/{key}", [index], rr.Scalars.columns(scalars=finite_or_nan(values)))


def _scalar_keys(rows: list[dict[str, Any]]) -> list[str]:
    """Numeric keys other than `update`, in first-seen order."""
    keys = {k: None for r in rows for k, v in r.items() if k != "update" and _is_number(v)}
    return list(keys)


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real)  # ints and floats, Python or NumPy (and Python bools); not None or strings


def decimation_note(every: int, drones: int, robots: int) -> str:
    """What a decimated recording left out, for its summary document."""
    parts = [f"every {every}th control step" if every > 1 else "every control step"]
    if drones > 1:
        parts.append(f"trails and graph edges of every {drones}th drone ({math.ceil(robots / drones):,} of {robots:,})")
    return "recorded " + "; ".join(parts) + " (the flight's numbers cover every step and drone)"


def step_indexes(steps: int, control_dt: float, kept: np.ndarray | None = None) -> list[rr.TimeColumn]:
    """Row t is the state after control step t, i.e. at (t + 1) * control_dt seconds of simulated time (`kept`: only
    those steps, a decimated recording)."""
    step = np.arange(steps, dtype=np.int64) if kept is None else np.asarray(kept, np.int64)
    return [rr.TimeColumn("step", sequence=step), rr.TimeColumn("sim_time", duration=(step + 1) * float(control_dt))]


def world_positions(pos: np.ndarray, altitude: float) -> np.ndarray:
    """(T, N, dim) -> (T, N, 3) float32: planar trajectories (dim 2) fly at `altitude`."""
    pos = np.asarray(pos, np.float32)
    if pos.shape[-1] == 3:
        return pos
    z = np.full((*pos.shape[:-1], 1), altitude, np.float32)
    return np.concatenate([pos, z], axis=-1)


def status_annotations() -> rr.AnnotationContext:
    """Colour and label of each drone status class (apps/palette.py: the same as videos and plots)."""
    return rr.AnnotationContext(
        [rr.AnnotationInfo(id=code, label=label, color=rgb) for code, (label, rgb) in palette.STATUS_COLOURS.items()]
    )


def finite_or_nan(values: np.ndarray) -> np.ndarray:
    """Scalars as float64; inf (e.g. the min separation of a lone drone) becomes NaN: no value rather than an infinite one."""
    values = np.asarray(values, np.float64)
    return np.where(np.isfinite(values), values, np.nan)


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = ["# Flight summary", "", "| key | value |", "|---|---|"]
    lines += [f"| {key} | {value} |" for key, value in summary.items()]
    return "\n".join(lines) + "\n"
