"""Procedural MJCF scenes: one quadrotor body per robot, in either physics mode.

  velocity   two or three slide joints, gravcomp, one MuJoCo <velocity> actuator per axis (kv = mass / tau)
  quadrotor  a free joint (a rigid body in 3-D), Crazyflie 2.x inertia, gravity uncompensated, and four rotor
             actuators on sites at the rotor hubs: <general> with gear (0 0 1 0 0 +-c) gives each rotor's thrust
             along the body z axis and its yaw (drag) torque, ctrlrange the motor limit, and `filterexact`
             dynamics a first-order motor lag (the rotor's thrust is the actuator's activation)

Each drone is its own kinematic tree, so the mass matrix is block-diagonal; the scene asks for a sparse Jacobian
and the Euler integrator, which keep MJX's cost per robot flat as N grows (see docs/benchmarks.md). Drone-drone
collisions are scored from positions (`metrics.py`), not simulated as impacts: contacts are disabled, which also
spares MJX an all-pairs collision pass. Static obstacles (sim/obstacles.py) are geoms of the world body; a quadrotor
scene with obstacles turns contacts on for drone-obstacle pairs only, so its drones hit them.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import mujoco
import numpy as np

from swarm_sim.config import DroneConfig, QuadrotorConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import atomic_output, atomic_write_bytes
from swarm_sim.sim.mesh import ASSET_DIR, MESH_FILE, mesh_bytes
from swarm_sim.sim.obstacles import Obstacles, mjcf_assets, mjcf_geoms

AXES = ("x", "y", "z")


def default_home(robots: int, spacing: float = 0.5) -> np.ndarray:
    """Grid positions (N, 2) where drones sit when qpos = 0, so a viewer shows them apart."""
    cols = max(1, math.ceil(math.sqrt(robots)))
    idx = np.arange(robots)
    grid = np.stack([idx % cols, idx // cols], axis=1).astype(float) * spacing
    return grid - grid.mean(axis=0)


def rotor_layout(arm_length: float) -> tuple[np.ndarray, np.ndarray]:
    """(hub positions (4, 2) in the body frame, spin signs (4,)): an X frame with rotors on the mesh's arms at
    45 + 90 k degrees, alternate rotors spinning the other way (sign +1: yaw torque +c x thrust about body z)."""
    yaw = np.pi / 4 + np.arange(4) * np.pi / 2
    return arm_length * np.stack([np.cos(yaw), np.sin(yaw)], axis=1), np.array([1.0, -1.0, 1.0, -1.0])


def scene_xml(
    robots: int,
    drone: DroneConfig = DroneConfig(),
    home: np.ndarray | None = None,
    dynamics: str = "velocity",
    quad: QuadrotorConfig = QuadrotorConfig(),
    obstacles: Obstacles | None = None,
) -> str:
    """MJCF text for a swarm of `robots` quadrotors in physics mode `dynamics` among `obstacles` (None or none: the
    empty world, the same text as before obstacles existed); the mesh file is referenced by name."""
    if robots < 1:
        raise ValueError("robots must be at least 1")
    if dynamics not in ("velocity", "quadrotor"):
        raise ValueError(f"unknown dynamics {dynamics!r}")
    home = default_home(robots) if home is None else np.asarray(home, float)
    obstacles = obstacles if obstacles is not None and obstacles.count else None
    lines = _header(drone, obstacles, physical=dynamics == "quadrotor")
    bodies, actuators = [], []
    for i in range(robots):
        if dynamics == "velocity":
            body, acts = _velocity_drone(i, home[i], drone, obstacles is not None)
        else:
            body, acts = _quadrotor_drone(i, home[i], drone, quad, obstacles is not None)
        bodies += body
        actuators += acts
    lines += bodies + ["  </worldbody>", "  <actuator>", *actuators, "  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def _header(drone: DroneConfig, obstacles: Obstacles | None, physical: bool) -> list[str]:
    """Everything before the drones: options, assets, light, floor and the obstacles; contacts stay off unless the
    obstacles are `physical` (quadrotor mode)."""
    contact = "" if obstacles is not None and physical else 'contact="disable" '
    return [
        '<mujoco model="swarm">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{drone.physics_dt}" integrator="Euler" jacobian="sparse">',
        f'    <flag {contact}eulerdamp="disable"/>',
        "  </option>",
        '  <visual><global offwidth="1280" offheight="720"/></visual>',
        "  <asset>",
        f'    <mesh name="quadrotor" file="{MESH_FILE}"/>',
        '    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".1 .2 .3" width="512" height="512"/>',
        '    <material name="grid" texture="grid" texrepeat="8 8" reflectance=".1"/>',
        '    <material name="hull" rgba=".15 .15 .18 1"/>',
        *(mjcf_assets(obstacles) if obstacles is not None else []),
        "  </asset>",
        "  <worldbody>",
        '    <light pos="0 0 30" dir="0 0 -1" directional="true"/>',
        '    <geom name="floor" type="plane" size="0 0 0.1" material="grid" contype="0" conaffinity="0"/>',
        *(mjcf_geoms(obstacles) if obstacles is not None else []),
    ]


def _geoms(i: int, drone: DroneConfig, among_obstacles: bool) -> list[str]:
    """The drone's mesh and collision sphere; among obstacles the sphere has conaffinity 0: it touches obstacles
    (conaffinity 1), never another drone's sphere."""
    affinity = ' contype="1" conaffinity="0"' if among_obstacles else ""
    return [
        f'      <geom name="drone{i}_visual" type="mesh" mesh="quadrotor" material="hull" '
        'contype="0" conaffinity="0" group="2" mass="0"/>',
        f'      <geom name="drone{i}_collision" type="sphere" size="{drone.collision_radius}" '
        f'rgba=".9 .5 .1 .15" group="3" mass="0"{affinity}/>',
    ]


def _velocity_drone(i: int, home: np.ndarray, drone: DroneConfig, among_obstacles: bool) -> tuple[list[str], list[str]]:
    """The velocity-mode body (slide joints, gravcomp) and its velocity actuators."""
    axes = AXES[: drone.dim]
    inertia = drone.mass * (2 * drone.arm_length) ** 2 / 12
    body = [
        f'    <body name="drone{i}" pos="{home[0]:.6g} {home[1]:.6g} {drone.altitude:.6g}" gravcomp="1">',
        f'      <inertial pos="0 0 0" mass="{drone.mass}" diaginertia="{inertia:.6g} {inertia:.6g} {2 * inertia:.6g}"/>',
    ]
    for axis in axes:
        vec = " ".join("1" if a == axis else "0" for a in AXES)
        body.append(f'      <joint name="drone{i}_{axis}" type="slide" axis="{vec}"/>')
    body += _geoms(i, drone, among_obstacles) + ["    </body>"]
    acts = [
        f'    <velocity name="drone{i}_v{axis}" joint="drone{i}_{axis}" kv="{drone.kv:.6g}" '
        f'ctrlrange="{-drone.v_max} {drone.v_max}"/>'
        for axis in axes
    ]
    return body, acts


def _quadrotor_drone(
    i: int, home: np.ndarray, drone: DroneConfig, quad: QuadrotorConfig, among_obstacles: bool
) -> tuple[list[str], list[str]]:
    """The quadrotor-mode body (free joint, rotor sites) and its four rotor actuators."""
    hubs, spin = rotor_layout(drone.arm_length)
    ixx, iyy, izz = quad.inertia
    body = [
        f'    <body name="drone{i}" pos="{home[0]:.6g} {home[1]:.6g} {drone.altitude:.6g}">',
        f'      <freejoint name="drone{i}_free"/>',
        f'      <inertial pos="0 0 0" mass="{drone.mass}" diaginertia="{ixx:.6g} {iyy:.6g} {izz:.6g}"/>',
        *_geoms(i, drone, among_obstacles),
        *(f'      <site name="drone{i}_rotor{k}" pos="{x:.6g} {y:.6g} 0" size="0.004"/>' for k, (x, y) in enumerate(hubs)),
        "    </body>",
    ]
    acts = [
        f'    <general name="drone{i}_rotor{k}" site="drone{i}_rotor{k}" gear="0 0 1 0 0 {s * quad.torque_per_thrust:.9g}" '
        f'ctrlrange="0 {quad.rotor_thrust_max:.6g}" dyntype="filterexact" dynprm="{quad.motor_tau:.6g}" '
        'gaintype="fixed" gainprm="1" biastype="none"/>'
        for k, s in enumerate(spin)
    ]
    return body, acts


def compile_model(
    robots: int,
    drone: DroneConfig = DroneConfig(),
    home: np.ndarray | None = None,
    dynamics: str = "velocity",
    quad: QuadrotorConfig = QuadrotorConfig(),
    obstacles: Obstacles | None = None,
) -> mujoco.MjModel:
    """Compile the swarm scene in memory (the mesh comes from assets/)."""
    xml = scene_xml(robots, drone, home, dynamics, quad, obstacles)
    return mujoco.MjModel.from_xml_string(xml, assets={MESH_FILE: mesh_bytes()})


def write_scene(
    path: str | os.PathLike,
    robots: int,
    drone: DroneConfig = DroneConfig(),
    dynamics: str = "velocity",
    quad: QuadrotorConfig = QuadrotorConfig(),
    obstacles: Obstacles | None = None,
    home: np.ndarray | None = None,
) -> Path:
    """Write scene XML and the mesh beside it, both or neither (each to a temporary file, then both renamed).

    A `quadrotor.stl` already beside it is replaced only if it is swarm-sim's own mesh (the same bytes: nothing
    changes); any other file or a folder of that name is the user's, and is a UserError, before anything is written.
    """
    path = Path(path)
    xml = scene_xml(robots, drone, home, dynamics, quad, obstacles)
    mesh_target = path.parent / MESH_FILE
    ours = mesh_bytes()
    if mesh_target.resolve() == (ASSET_DIR / MESH_FILE).resolve() or _holds(mesh_target, ours):
        atomic_write_bytes(path, xml.encode())
        return path
    if mesh_target.is_dir() or mesh_target.exists():
        what = "a folder" if mesh_target.is_dir() else "a file that is not swarm-sim's quadrotor mesh"
        raise UserError(
            f"cannot write the scene's mesh beside {path}: {mesh_target} is {what}; move it, or write the scene to another folder"
        )
    with atomic_output(path) as xml_tmp, atomic_output(mesh_target) as mesh_tmp:
        xml_tmp.write_bytes(xml.encode())
        mesh_tmp.write_bytes(ours)
    return path


def _holds(path: Path, data: bytes) -> bool:
    """Is `path` a file with exactly these bytes (read only if its size matches)?"""
    try:
        return path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False
