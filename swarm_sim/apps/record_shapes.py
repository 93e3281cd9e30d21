"""The shapes a flight recording draws, as NumPy and Arrow arrays: trails, graph edges, goal circles, the quadrotor
mesh and obstacle prisms (apps/record.py logs them)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

from swarm_sim.apps import palette

TRAIL_STEPS = 50
"""A trail shows about this many past steps (5 s at 10 Hz)."""
TRAIL_STRIDE = 5
"""Trail vertices sit every TRAIL_STRIDE steps, plus the drone's current position: 11 vertices instead of 51 keeps
1001-drone recordings small, and vertices at fixed steps keep the trail from wriggling as it advances."""
LINE_STRIP_TYPE = rr.components.LineStrip3DBatch(np.zeros((1, 2, 3), np.float32)).as_arrow_array().type
"""Arrow type of a LineStrip3D column, taken from Rerun itself so it always matches."""


def prism_mesh(outlines: list[np.ndarray], height: float) -> rr.Mesh3D:
    """One mesh of vertical prisms on convex outlines (each (V, 2), counterclockwise) from z = 0 to `height`: their
    walls and tops (the floor hides the bottoms)."""
    vertices, triangles, base = [], [], 0
    for outline in outlines:
        v = len(outline)
        ring = np.asarray(outline, np.float32)
        vertices.append(np.concatenate([np.c_[ring, np.zeros(v)], np.c_[ring, np.full(v, height)]]))
        k, nxt = np.arange(v), (np.arange(v) + 1) % v  # bottom vertex k is row k, top vertex k is row v + k
        walls = np.concatenate([np.stack([k, nxt, v + nxt], 1), np.stack([k, v + nxt, v + k], 1)])
        top = np.stack([np.full(v - 2, v), v + k[1:-1], v + k[2:]], 1)
        triangles.append(np.concatenate([walls, top]) + base)
        base += 2 * v
    return rr.Mesh3D(
        vertex_positions=np.concatenate(vertices).astype(np.float32),
        triangle_indices=np.concatenate(triangles).astype(np.uint32),
        albedo_factor=palette.OBSTACLE,
    )


def quadrotor_mesh() -> rr.Mesh3D:
    """The scenes' quadrotor mesh, in its body frame."""
    from swarm_sim.sim.mesh import load_quadrotor_mesh  # here, not at the top: `view` needs no trimesh

    mesh = load_quadrotor_mesh()
    return rr.Mesh3D(
        vertex_positions=np.asarray(mesh.vertices, np.float32),
        triangle_indices=np.asarray(mesh.faces, np.uint32),
        vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
        albedo_factor=(200, 200, 210),
    )


def trail_strips(history: np.ndarray) -> np.ndarray:
    """(T + 1, N, 3) positions, start first -> (T, N, P, 3) trails, P = TRAIL_STEPS / TRAIL_STRIDE + 1.

    The trail after step t has vertices at the last TRAIL_STEPS // TRAIL_STRIDE multiples of TRAIL_STRIDE up to t, then t
    itself; before the first TRAIL_STEPS steps the early vertices repeat the start (zero-length segments).
    """
    steps = history.shape[0] - 1
    now = np.arange(1, steps + 1)  # index into history of the state after step t
    fixed = (now // TRAIL_STRIDE)[:, None] * TRAIL_STRIDE - TRAIL_STRIDE * np.arange(TRAIL_STEPS // TRAIL_STRIDE)[::-1]
    vertex_index = np.concatenate([np.maximum(fixed, 0), now[:, None]], axis=1)  # (T, P)
    return history[vertex_index].transpose(0, 2, 1, 3)


def graph_segments(
    pos: np.ndarray, edges: np.ndarray, valid: np.ndarray, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Each undirected edge once per step: (E, 2, 3) segments sorted by step, and (T,) edges per step.

    `edges[t, i, m]` is the m-th neighbour of drone i (of drone rows[i], if given) at step t where `valid[t, i, m]`;
    i -> j and j -> i become one segment, even if only one direction is listed (an edge list capped at its maximum
    degree may drop the other).
    """
    steps, robots = pos.shape[:2]
    t, i, m = np.nonzero(valid)
    j = edges[t, i, m].astype(np.int64)
    i = i if rows is None else np.asarray(rows, np.int64)[i]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    keys = np.sort((t * robots + lo) * robots + hi)  # sorted by step
    keys = keys[np.r_[True, keys[1:] != keys[:-1]]] if keys.size else keys  # each duplicate once (np.unique: 20x slower)
    t, lo, hi = keys // (robots * robots), (keys // robots) % robots, keys % robots
    segments = np.stack([pos[t, lo], pos[t, hi]], axis=1)
    return segments, np.bincount(t, minlength=steps)


def line_strips(points: np.ndarray) -> pa.Array:
    """(S, P, 3) -> S strips of P points as one Arrow array; Rerun's own conversion loops over strips in Python (~1 us each)."""
    strips, per_strip = points.shape[:2]
    vertices = pa.FixedSizeListArray.from_arrays(pa.array(points.reshape(-1), pa.float32()), type=LINE_STRIP_TYPE.value_type)
    offsets = pa.array(np.arange(strips + 1, dtype=np.int32) * per_strip)
    return pa.ListArray.from_arrays(offsets, vertices, type=LINE_STRIP_TYPE)


def circles(centres: np.ndarray, radius: float, vertices: int = 33) -> np.ndarray:
    """(N, 3) centres -> (N, vertices, 3) closed horizontal circles."""
    angle = np.linspace(0.0, 2 * np.pi, vertices)
    ring = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1) * radius  # (V, 3)
    return (centres[:, None, :] + ring[None]).astype(np.float32)
