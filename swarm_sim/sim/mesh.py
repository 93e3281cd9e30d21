"""The quadrotor mesh: a hull, four arms and four rotors, built with trimesh.

Deterministic: the same code gives the same vertices, so `tools/dev/make_assets.py`
regenerates `assets/quadrotor.stl` byte for byte. The MJCF scenes and the Rerun
recordings both draw this one mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_sim.core import interrupts

with interrupts.deferred():  # trimesh's soft imports catch BaseException: a signal now would be swallowed (sim/_mjx.py)
    import trimesh

ASSET_DIR = Path(__file__).resolve().parents[2] / "assets"
MESH_FILE = "quadrotor.stl"


def build_quadrotor_mesh(arm_length: float = 0.046) -> trimesh.Trimesh:
    """A Crazyflie-like quadrotor in its body frame (x forward, z up), metres."""
    parts = []
    hull = trimesh.creation.box(extents=(0.032, 0.032, 0.012))
    parts.append(hull)
    for i in range(4):
        yaw = np.pi / 4 + i * np.pi / 2
        arm = trimesh.creation.box(extents=(arm_length, 0.006, 0.004))
        arm.apply_translation((arm_length / 2, 0.0, 0.0))
        arm.apply_transform(trimesh.transformations.rotation_matrix(yaw, (0, 0, 1)))
        parts.append(arm)
        rotor = trimesh.creation.cylinder(radius=0.022, height=0.003, sections=24)
        motor = trimesh.creation.cylinder(radius=0.004, height=0.012, sections=12)
        tip = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * arm_length
        rotor.apply_translation(tip + (0, 0, 0.008))
        motor.apply_translation(tip + (0, 0, 0.002))
        parts.extend([motor, rotor])
    mesh = trimesh.util.concatenate(parts)
    mesh.merge_vertices()
    return mesh


def load_quadrotor_mesh() -> trimesh.Trimesh:
    """The shipped mesh from `assets/` (what the scenes reference)."""
    return trimesh.load_mesh(ASSET_DIR / MESH_FILE, file_type="stl")


def mesh_bytes() -> bytes:
    """Raw bytes of the shipped STL, for in-memory MJCF compilation."""
    return (ASSET_DIR / MESH_FILE).read_bytes()
