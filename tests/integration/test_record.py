"""Rerun recordings: read back with Rerun's own reader, checked against the simulation; `view` without a display."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from swarm_sim.apps import palette, record, viewer
from swarm_sim.config import TaskConfig
from swarm_sim.core.errors import UserError

ROBOTS, SECONDS = 5, 5.0
TEMPORAL = [
    "/world/drones",
    "/world/drone_status",
    "/world/drone_spheres",
    "/world/trails",
    "/world/graph",
    *(f"/metrics/{name}" for name in ["reward", "mean_dist", "max_dist", "min_separation", "collisions", "robots_at_goal"]),
]
STATIC = ["/world", "/world/goals", "/world/goal_zones", "/summary"]


@pytest.fixture(scope="module")
def flight():
    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly

    return fly(build_scenario(ROBOTS, "arrowhead", "random", 0), FlightRequest("goto", duration=SECONDS, keep_trajectory=True))


@pytest.fixture(scope="module")
def flight_rrd(flight, tmp_path_factory) -> Path:
    summary, traj = flight
    return record.write_flight(tmp_path_factory.mktemp("rec") / "flight.rrd", traj, summary)


def temporal_table(path: Path, entity: str, timeline: str = "step") -> pa.Table:
    """All temporal rows of one entity in time order (a long recording may split an entity over several chunks)."""
    chunks = [c for c in RrdReader(path).store().stream() if c.entity_path == entity and not c.is_static]
    return pa.concat_tables([pa.Table.from_batches([c.to_record_batch()]) for c in chunks]).sort_by(timeline)


def flat_values(table: pa.Table, column: str) -> np.ndarray:
    """Every number of a (nested) list column, in order."""
    values = table.column(column).combine_chunks()
    while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    return np.asarray(values)


def points(table: pa.Table, column: str, per_row: int) -> np.ndarray:
    """A column of Vec3 lists -> (rows, per_row, 3)."""
    return flat_values(table, column).reshape(len(table), per_row, 3)


def scalars(table: pa.Table) -> np.ndarray:
    return flat_values(table, "Scalars:scalars")


def world(traj: dict, key: str = "pos") -> np.ndarray:
    """Planar (T, N, 2) positions at the flight altitude -> (T, N, 3) float32."""
    xy = traj[key]
    return np.concatenate([xy, np.full((*xy.shape[:-1], 1), traj["altitude"])], axis=-1).astype(np.float32)


def test_flight_recording_holds_every_entity_and_a_blueprint(flight_rrd):
    reader = RrdReader(flight_rrd)
    assert set(TEMPORAL + STATIC) <= set(reader.store().schema().entity_paths())
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    assert flight_rrd.read_bytes()[:4] == record.RRD_MAGIC


def test_every_temporal_entity_has_one_row_per_step_on_both_timelines(flight, flight_rrd):
    _, traj = flight
    steps = len(traj["pos"])
    for entity in TEMPORAL:
        table = temporal_table(flight_rrd, entity)
        assert len(table) == steps, entity
        np.testing.assert_array_equal(table.column("step").to_numpy(), np.arange(steps))
        sim_ns = table.column("sim_time").cast(pa.int64()).to_numpy()
        np.testing.assert_allclose(sim_ns, (np.arange(steps) + 1) * traj["control_dt"] * 1e9, atol=1)


def test_logged_drone_poses_and_status_equal_the_simulation(flight, flight_rrd):
    _, traj = flight
    pos = world(traj)  # (T, N, 3)
    poses = points(temporal_table(flight_rrd, "/world/drones"), "InstancePoses3D:translations", ROBOTS)
    np.testing.assert_array_equal(poses, pos)

    status = temporal_table(flight_rrd, "/world/drone_status")
    lights = points(status, "Points3D:positions", ROBOTS)
    np.testing.assert_allclose(lights, pos + [0, 0, record.STATUS_LIGHT_HEIGHT], rtol=0, atol=1e-6)
    class_ids = flat_values(status, "Points3D:class_ids").reshape(pos.shape[:2])
    np.testing.assert_array_equal(class_ids, traj["status"])


def test_collision_spheres_follow_the_drones_in_their_status_colours(flight, flight_rrd):
    _, traj = flight
    spheres = temporal_table(flight_rrd, "/world/drone_spheres")
    np.testing.assert_array_equal(points(spheres, "Ellipsoids3D:centers", ROBOTS), world(traj))
    np.testing.assert_array_equal(flat_values(spheres, "Ellipsoids3D:class_ids").reshape(-1, ROBOTS), traj["status"])
    sizes = static_row(flight_rrd, "/world/drone_spheres", "Ellipsoids3D:half_sizes")
    np.testing.assert_allclose(np.reshape(sizes, (-1, 3)), np.full((ROBOTS, 3), TaskConfig().delta / 2))  # one per drone


def test_goals_are_not_the_colour_of_arrived_drones(flight_rrd):
    (goal_rgba,) = set(static_row(flight_rrd, "/world/goals", "Points3D:colors"))
    (context,) = static_row(flight_rrd, "/world", "AnnotationContext:context")  # for the status dots and spheres below
    colours = {entry["class_id"]: entry["class_description"]["info"]["color"] for entry in context}
    assert set(colours) == set(palette.STATUS_COLOURS)
    assert goal_rgba != colours[palette.AT_GOAL]
    assert goal_rgba == int.from_bytes(bytes([*palette.GOAL, 255]), "big")


def test_blueprint_plots_one_unit_per_view_and_plays_from_the_start(flight_rrd):
    views = blueprint_entities(flight_rrd)
    plots = {
        row["ViewBlueprint:display_name"][0]: views[f"{path}/ViewContents"]["ViewContents:query"]
        for path, row in views.items()
        if row.get("ViewBlueprint:class_identifier") == ["TimeSeries"]
    }
    assert plots == {title: [f"$origin/{name}" for name in names] for title, names in record.METRIC_PLOTS.items()}
    metrics = {name for names in record.METRIC_PLOTS.values() for name in names}
    assert metrics == {"reward", *record.FLIGHT_METRICS}  # every metric in exactly one plot
    assert sum(len(names) for names in record.METRIC_PLOTS.values()) == len(metrics)
    panel = views["/time_panel"]
    assert panel["TimePanelBlueprint:timeline"] == ["sim_time"]
    assert panel["TimePanelBlueprint:play_state"] == [rrb.components.PlayState.Playing.value]  # not Following (the end)


def test_blueprint_puts_the_summary_on_top_closes_the_side_panels_and_plots_the_whole_flight(flight, flight_rrd):
    _, traj = flight
    views = blueprint_entities(flight_rrd)
    collapsed = [rrb.components.PanelState.Collapsed.value]
    assert views["/blueprint_panel"]["PanelBlueprint:state"] == collapsed  # streams and blueprint, on the left
    assert views["/selection_panel"]["PanelBlueprint:state"] == collapsed
    by_name = {row["ViewBlueprint:display_name"][0]: path for path, row in views.items() if "ViewBlueprint:display_name" in row}
    (column,) = [row for row in views.values() if len(row.get("ContainerBlueprint:contents", [])) == 1 + len(record.METRIC_PLOTS)]
    assert column["ContainerBlueprint:contents"][0] == by_name["summary"].lstrip("/")  # first in its column
    assert column["ContainerBlueprint:row_shares"][0] == max(column["ContainerBlueprint:row_shares"])
    end_ns = round(len(traj["pos"]) * traj["control_dt"] * 1e9)
    for title, names in record.METRIC_PLOTS.items():
        view = by_name[title]
        assert views[f"{view}/VisibleTimeRanges"]["VisibleTimeRanges:ranges"] == [
            {"timeline": "sim_time", "range": {"start": None, "end": None}}  # unbounded: every row, not a window
        ]
        (axis,) = views[f"{view}/TimeAxis"]["TimeAxis:view_range"]
        assert axis["start"] == 0 and axis["end"] == pytest.approx(end_ns, abs=1)  # take-off to the last step
        legend = views[f"{view}/PlotLegend"]
        assert legend["PlotLegend:visible"] == [len(names) > 1]
        assert legend["PlotLegend:corner"] == [rrb.components.Corner2D[record.LEGEND_CORNERS[title]].value]


def static_row(path: Path, entity: str, column: str) -> list:
    """The one static value of `column` on `entity`, as a Python list."""
    (value,) = [
        c.to_record_batch().column(column).to_pylist()[-1]
        for c in RrdReader(path).store().stream()
        if c.entity_path == entity and c.is_static and column in c.to_record_batch().schema.names
    ]
    return value


def blueprint_entities(path: Path) -> dict[str, dict[str, list]]:
    """Every blueprint entity's components (latest value each), by entity path."""
    reader = RrdReader(path)
    out: dict[str, dict[str, list]] = {}
    for chunk in reader.store(store=reader.blueprints()[0]).stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:  # components, not row ids or timelines
                out.setdefault(chunk.entity_path, {})[name] = batch.column(name).to_pylist()[-1]
    return out


def test_trails_end_at_the_drone_and_start_at_take_off(flight, flight_rrd):
    _, traj = flight
    pos = world(traj)
    per_trail = record.TRAIL_STEPS // record.TRAIL_STRIDE + 1
    trails = points(temporal_table(flight_rrd, "/world/trails"), "LineStrips3D:strips", ROBOTS * per_trail)
    trails = trails.reshape(len(pos), ROBOTS, per_trail, 3)
    np.testing.assert_array_equal(trails[:, :, -1], pos)
    np.testing.assert_array_equal(trails[0, :, 0], world(traj, "pos0"))


def test_graph_has_each_undirected_edge_once_per_step(flight, flight_rrd):
    _, traj = flight
    pos = world(traj)
    table = temporal_table(flight_rrd, "/world/graph")
    segments = table.column("LineStrips3D:strips").to_pylist()  # per step: list of [[x, y, z], [x, y, z]]
    for t in [0, len(pos) // 2, len(pos) - 1]:
        i, m = np.nonzero(traj["edge_valid"][t])
        j = traj["edges"][t, i, m]
        expected = {(min(a, b), max(a, b)) for a, b in zip(i.tolist(), j.tolist(), strict=True)}
        assert expected, "a knn graph of five drones has edges"
        drone_at = {tuple(p): k for k, p in enumerate(pos[t].tolist())}
        logged = [tuple(sorted((drone_at[tuple(a)], drone_at[tuple(b)]))) for a, b in segments[t]]
        assert sorted(logged) == sorted(expected)


def test_metrics_equal_the_simulation(flight, flight_rrd):
    _, traj = flight
    expected = {"reward": traj["reward"], "robots_at_goal": traj["metrics"]["at_goal"]}
    expected |= {k: traj["metrics"][k] for k in ["mean_dist", "max_dist", "min_separation", "collisions"]}
    for name, values in expected.items():
        np.testing.assert_allclose(scalars(temporal_table(flight_rrd, f"/metrics/{name}")), values, rtol=1e-6, err_msg=name)


def test_three_d_trajectories_are_logged_as_given(flight, tmp_path):
    summary, traj = flight
    z = 1.0 + 0.01 * np.arange(len(traj["pos"]))[:, None, None] * np.ones((1, ROBOTS, 1))
    traj3 = traj | {"pos": np.concatenate([traj["pos"], z], -1).astype(np.float32)}
    traj3 |= {k: np.concatenate([traj[k], np.full((ROBOTS, 1), 2.0)], -1) for k in ["pos0", "goals"]}
    path = record.write_flight(tmp_path / "flight3d.rrd", traj3, summary)
    poses = points(temporal_table(path, "/world/drones"), "InstancePoses3D:translations", ROBOTS)
    np.testing.assert_array_equal(poses, traj3["pos"])


def test_a_failed_write_leaves_the_old_file_and_no_temporary(flight, tmp_path):
    summary, traj = flight
    out = tmp_path / "flight.rrd"
    out.write_bytes(b"old")
    broken = traj | {"status": traj["status"][:, :1]}  # one status per step for five drones
    with pytest.raises(ValueError):
        record.write_flight(out, broken, summary)
    assert [p.name for p in tmp_path.iterdir()] == ["flight.rrd"] and out.read_bytes() == b"old"


def test_write_training_round_trip(tmp_path):
    rows = [{"update": u, "time_s": 0.3 * u, "reward": -2.0 + 0.1 * u, "loss": 0.01, "collision_rate": 0.0} for u in range(1, 7)]
    for row in rows[2::3]:
        row |= {"eval_success": 1.0, "eval_collisions": 0, "eval_at_goal": 3.0}
    path = record.write_training(tmp_path / "train.rrd", rows, "training runs/x: gppo, 3 robots", "# runs/x\n")
    entities = set(RrdReader(path).store().schema().entity_paths())
    assert {f"/train/{k}" for k in rows[2] if k not in ("update", *record.UNPLOTTED)} <= entities
    assert "/train/time_s" not in entities  # wall time since the start: noise as a curve
    assert static_row(path, "/__properties", "RecordingInfo:name") == ["training runs/x: gppo, 3 robots"]
    assert static_row(path, "/run", "TextDocument:text") == ["# runs/x\n"]
    views = blueprint_entities(path)
    ranges = [row["TimeAxis:view_range"] for name, row in views.items() if name.endswith("/TimeAxis")]
    assert ranges and all(r == [{"start": 0, "end": rows[-1]["update"]}] for r in ranges)  # every update shown
    reward = temporal_table(path, "/train/reward", "update")
    assert len(reward) == len(rows)
    np.testing.assert_array_equal(reward.column("update").to_numpy(), [r["update"] for r in rows])
    np.testing.assert_allclose(scalars(reward), [r["reward"] for r in rows])
    np.testing.assert_array_equal(temporal_table(path, "/train/eval_success", "update").column("update").to_numpy(), [3, 6])


def test_view_without_a_display_points_to_the_web_viewer(flight_rrd, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer, "run_child", lambda command: pytest.fail(f"launched {command}"))
    with pytest.raises(UserError, match="--web"):
        viewer.view(flight_rrd)


def test_view_opens_several_recordings_together(flight_rrd, tmp_path, monkeypatch):
    other = record.write_training(tmp_path / "training.rrd", [{"update": 1, "reward": -1.0}])
    launched = []
    monkeypatch.setattr(viewer, "run_child", lambda command: launched.append(command) or 0)
    assert viewer.view([other, flight_rrd], web=True) == 0
    assert launched[0][1:3] == [str(other), str(flight_rrd)]
    with pytest.raises(UserError, match="missing.rrd"):
        viewer.view([other, tmp_path / "missing.rrd"], web=True)  # every file is checked before the viewer starts
    assert len(launched) == 1


def test_large_flights_are_recorded_decimated_and_say_so(flight, tmp_path, monkeypatch):
    summary, traj = flight
    steps = len(traj["pos"])
    monkeypatch.setattr(record, "RECORD_ROBOT_ROWS", steps * ROBOTS / 3)  # every 3rd step
    monkeypatch.setattr(record, "RECORD_TRAILS", 2)  # trails and edges of drones 0, 3
    path = record.write_flight(tmp_path / "small.rrd", traj, summary)
    kept = np.arange(0, steps, 3)
    for entity in TEMPORAL:
        np.testing.assert_array_equal(temporal_table(path, entity).column("step").to_numpy(), kept)
    poses = points(temporal_table(path, "/world/drones"), "InstancePoses3D:translations", ROBOTS)
    np.testing.assert_array_equal(poses, world(traj)[kept])  # every drone, at the kept steps
    per_trail = record.TRAIL_STEPS // record.TRAIL_STRIDE + 1
    trails = points(temporal_table(path, "/world/trails"), "LineStrips3D:strips", 2 * per_trail).reshape(
        len(kept), 2, per_trail, 3
    )
    np.testing.assert_array_equal(trails[:, :, -1], world(traj)[kept][:, [0, 3]])
    segments = temporal_table(path, "/world/graph").column("LineStrips3D:strips").to_pylist()
    drone_at = {tuple(p): k for k, p in enumerate(world(traj)[kept[-1]].tolist())}
    assert {drone_at[tuple(a)] for a, b in segments[-1]} | {drone_at[tuple(b)] for a, b in segments[-1]} >= {0, 3}
    doc = [c for c in RrdReader(path).store().stream() if c.entity_path == "/summary"]
    text = str(pa.Table.from_batches([doc[0].to_record_batch()]).to_pylist())
    assert "every 3th control step" in text and "every 3th drone (2 of 5)" in text
    # a trajectory that kept only the traced drones' edges (a large flight's, learn/flights.py) records the same
    cut = {**traj, "edges": traj["edges"][:, [0, 3]], "edge_valid": traj["edge_valid"][:, [0, 3]], "edge_rows": np.array([0, 3])}
    again = record.write_flight(tmp_path / "cut.rrd", cut, summary)
    for entity in ("/world/graph", "/world/trails"):
        column = "LineStrips3D:strips"
        assert temporal_table(again, entity).column(column).to_pylist() == temporal_table(path, entity).column(column).to_pylist()
