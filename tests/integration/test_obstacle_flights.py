"""Flights among obstacles: the obstacle metric against brute force on the dense and the sparse path, the baselines
around a tree and a wall where go-to-goal hits them (one program per controller), quadrotors stopped by a wall, and
the scene in MJX."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_sim.apps.fly import FlightRequest, fly_many, fly_scenarios
from swarm_sim.config import DroneConfig, SwarmConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.learn.controllers import load_controller
from swarm_sim.sim.obstacles import Obstacles
from swarm_sim.task.formations import Scenario

RADIUS = DroneConfig().collision_radius
TREES = Obstacles(
    circles=np.array([[0.0, 0.1, 0.5], [0.0, 3.2, 0.4], [2.5, -2.0, 0.3]]), boxes=np.array([[0.0, -3.0, 0.6, 0.3, 0.4]])
)


def crossing() -> Scenario:
    """Four robots far apart flying +x across the obstacles: some straight through one, some past."""
    starts = np.array([[-5.0, 0.0], [-5.0, 3.0], [-5.0, -3.0], [-5.0, 6.0]])
    return Scenario(starts, starts + np.array([10.0, 0.0]), "crossing", "line", 0)


def brute_touched(traj: dict, obstacles: Obstacles) -> np.ndarray:
    """(N,) bool: robots ever closer than their radius to a circle or box surface (inside too), in float64."""
    pos = np.concatenate([traj["pos0"][None], traj["pos"]]).astype(np.float64)[..., :2]  # (T + 1, N, 2)
    gaps = [np.linalg.norm(pos - c[:2], axis=-1) - c[2] for c in obstacles.circles]
    for x, y, hx, hy, yaw in obstacles.boxes:
        c, s = np.cos(yaw), np.sin(yaw)
        d = pos - [x, y]
        local = np.abs(np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)) - [hx, hy]
        outside = np.linalg.norm(np.maximum(local, 0.0), axis=-1)
        gaps.append(outside + np.minimum(np.max(local, axis=-1), 0.0))
    return (np.min(np.stack(gaps), axis=0) < RADIUS).any(axis=0)


@pytest.mark.parametrize("sparse", [False, True])
def test_obstacle_collisions_equal_brute_force(sparse):
    swarm = SwarmConfig()
    policy_of, params, swarm, _ = load_controller("goto", None, swarm, 4)
    scale = ScaleConfig(sparse_from=1 if sparse else 10**9, linear_from=10**9)
    request = FlightRequest("goto", obstacles=TREES)
    (numbers,), traj = fly_scenarios(policy_of, params, [crossing()], swarm, 150, True, scale, request=request)
    want = brute_touched(traj, TREES)
    assert 0 < want.sum() < 4  # some robots hit a tree or the box, some did not
    assert numbers["obstacle_collisions"] == int(want.sum())
    assert numbers["collisions"] == 0 and numbers["safe_robots"] == 4 - int(want.sum())
    assert not numbers["success"] and numbers["robots_at_goal"] == 4  # goto flies through: at goal, not a success
    status = np.asarray(traj["status"])
    assert ((status == 2).any(axis=0) == want).all()  # shown in collision exactly where it touched


# A tree in one world's path, a wall across both paths of another: each controller flies both worlds in one program
TREE_AND_WALL = Obstacles(circles=np.array([[0.0, 8.05, 0.5]]), boxes=np.array([[0.0, 0.0, 0.1, 1.0, 0.0]]))
WALL_PAIR = Scenario(np.array([[-4.0, 0.3], [-4.0, -0.6]]), np.array([[6.0, 0.3], [6.0, -0.6]]), "wall", "line", 0)
TREE_PAIR = Scenario(np.array([[-4.0, 8.0], [-4.0, 11.0]]), np.array([[4.0, 8.0], [4.0, 11.0]]), "tree", "line", 0)


def test_reactive_and_orca_pass_a_tree_and_orca_goes_round_a_wall_that_goto_hits():
    """The tree is 0.05 m off the first robot's straight path (the second flies clear of it); the wall is 2 m across
    both straight paths. ORCA slides along the wall (its preferred velocity turned right) and round its end. A wall
    much wider than the goal's distance x tan(ORCAParams.turn) would hold it where that slide stops: a local minimum
    of ORCA's, not of the obstacle handling."""
    flown = {}
    for controller in ("goto", "reactive", "orca"):
        request = FlightRequest(controller, duration=30.0, obstacles=TREE_AND_WALL, keep_trajectory=controller != "reactive")
        flown[controller] = fly_many([WALL_PAIR, TREE_PAIR], request)
    (wall, tree), traj = flown["goto"]
    assert tree["obstacle_collisions"] == 1 and tree["safe_robots"] == 1
    assert wall["obstacle_collisions"] == 2 and (traj["pos"][-1, :, 0] > 5.9).all()  # through the wall: scored
    for controller in ("reactive", "orca"):
        (_, tree), _ = flown[controller]
        assert tree["obstacle_collisions"] == 0 and tree["success"], (controller, tree)
    (orca, _), traj = flown["orca"]
    assert orca["obstacle_collisions"] == 0 and orca["collisions"] == 0
    assert orca["robots_at_goal"] == 2 and orca["success"]
    wall_outline = traj["obstacles"][-1]  # circles first, then boxes
    assert np.allclose(np.sort(wall_outline, axis=0)[[0, -1]], [[-0.1, -1.0], [0.1, 1.0]])


def test_a_wall_stops_quadrotors():
    """The contact holds the quadrotors' spheres at the wall's face (velocity drones fly through a wall, and the metric
    scores it: the go-to-goal flight above)."""
    wall = Obstacles(boxes=np.array([[0.0, 0.0, 0.1, 4.0, 0.0]]))
    scn = Scenario(np.array([[-2.0, 0.0], [-2.0, 1.5]]), np.array([[2.0, 0.0], [2.0, 1.5]]), "wall", "line", 0)
    request = FlightRequest("goto", dynamics="quadrotor", duration=8.0, obstacles=wall, keep_trajectory=True)
    (s,), traj = fly_many([scn], request)
    assert s["obstacle_collisions"] == 2 and s["dynamics"] == "quadrotor"
    assert (traj["pos"][-1, :, 0] < -0.1 + 0.02).all()


def test_the_quadrotor_scene_with_obstacles_steps_in_mjx_like_mujoco_c():
    import jax
    import mujoco

    from swarm_sim.sim._mjx import mjx
    from swarm_sim.sim.scene import compile_model

    m = compile_model(1, DroneConfig(), home=np.zeros((1, 2)), dynamics="quadrotor", obstacles=TREES)
    d = mujoco.MjData(m)
    d.qpos[:3] = [0.0, -0.35, 1.0]  # inside the first tree's surface by 0.05 m plus the sphere
    mujoco.mj_forward(m, d)
    assert d.ncon == 1 and m.geom(d.contact[0].geom2).name == "obstacle_circle0"
    mx = mjx.put_model(m)
    dx = jax.jit(mjx.forward)(mx, mjx.make_data(mx).replace(qpos=jax.numpy.asarray(d.qpos, jax.numpy.float32)))
    contact = dx._impl.contact if hasattr(dx, "_impl") else dx.contact
    assert float(np.min(np.asarray(contact.dist))) == pytest.approx(
        d.contact[0].dist, abs=1e-3
    )  # MJX: sphere-cylinder approximated


def test_recordings_videos_and_plots_draw_the_obstacles(tmp_path):
    from rerun.chunk import RrdReader

    from swarm_sim.apps import palette, record
    from swarm_sim.apps.paths_plot import paths_figure
    from swarm_sim.apps.video import FlightScene, VideoConfig
    from swarm_sim.config import TaskConfig

    triangle = np.array([[0.0, -1.0], [1.0, -1.0], [0.5, 0.0]])
    obstacles = Obstacles(circles=np.array([[0.0, 2.0, 0.5]]), polygons=(triangle,), height=2.5)
    scn = Scenario(np.array([[-3.0, 0.0], [-3.0, 3.0]]), np.array([[3.0, 0.0], [3.0, 3.0]]), "pair", "line", 0)
    summary, traj = fly_many([scn], FlightRequest("goto", duration=2.0, obstacles=obstacles, keep_trajectory=True))
    summary = summary[0]
    path = record.write_flight(tmp_path / "flight.rrd", traj, summary)
    (mesh,) = [c for c in RrdReader(path).store().stream() if c.entity_path == "/world/obstacles"]
    assert mesh.is_static  # logged once
    vertices = np.asarray(mesh.to_record_batch().column("Mesh3D:vertex_positions").to_pylist()[-1])
    sides = 2 * (len(triangle) + len(traj["obstacles"][0]))  # floor and top ring of each prism
    assert vertices.shape == (sides, 3) and set(np.round(vertices[:, 2], 6)) == {0.0, 2.5}
    assert np.allclose(vertices[vertices[:, 2] == 2.5][-3:, :2], triangle)

    frame = FlightScene(traj, summary, VideoConfig(size_px=320), TaskConfig()).frame(0)
    brown = np.all(np.abs(frame.astype(int) - np.array(palette.OBSTACLE)) < 40, axis=-1)
    assert brown.sum() > 50  # the obstacles fill part of the frame
    ax = paths_figure(traj, summary).axes[0]
    assert any(type(c).__name__ == "PolyCollection" and len(c.get_paths()) == 2 for c in ax.collections)
