"""`fly --plot`: one static figure of a whole flight from its plain trajectory arrays.

Every robot's start (hollow circle), goal (cross) and path (a thin line from start to its final position), a red
dot wherever a robot was in collision (with another robot or an obstacle), and the obstacles as brown shapes. Written
to a temporary file and renamed, like every other output.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from swarm_sim.apps import palette
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import atomic_output

PLOT_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
PLOT_DPI = 150
PLOT_SIZE_IN = 8.0
"""Width and height of the figure in inches (1200 px at PLOT_DPI)."""


def check_plot_path(path: str | os.PathLike) -> Path:
    """`path` if it ends in a format `write_paths_plot` writes, else a UserError (before anything flies)."""
    path = Path(path)
    if path.suffix.lower() not in PLOT_FORMATS:
        raise UserError(f"plot {path} must end in .png, .svg or .pdf")
    return path


def write_paths_plot(
    path: str | os.PathLike, traj: dict[str, Any], summary: dict[str, Any], size_in: float = PLOT_SIZE_IN
) -> Path:
    """Draw the flight to `path` (.png, .svg or .pdf), atomically; returns `path`."""
    path = check_plot_path(path)
    fig = paths_figure(traj, summary, size_in)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format=PLOT_FORMATS[path.suffix.lower()], dpi=PLOT_DPI)  # the format by name: tmp ends in .tmp
    return path


def collision_points(pos: np.ndarray, status: np.ndarray) -> np.ndarray:
    """(K, 2) positions of robots at the steps they were in collision."""
    t, i = np.nonzero(np.asarray(status) == palette.IN_COLLISION)
    return pos[t, i, :2].reshape(-1, 2)


def add_obstacles(ax, traj: dict[str, Any]) -> int:
    """Draw the trajectory's obstacle outlines (traj["obstacles"], each (V, 2); none if absent) on `ax`, under
    everything else; returns how many."""
    outlines = traj.get("obstacles") or []
    if outlines:
        colour = palette.unit(palette.OBSTACLE)
        ax.add_collection(PolyCollection(outlines, facecolors=[(*colour, 0.55)], edgecolors=[colour], linewidths=0.5, zorder=0))
    return len(outlines)


def paths_figure(traj: dict[str, Any], summary: dict[str, Any], size_in: float = PLOT_SIZE_IN) -> Figure:
    pos = np.concatenate([traj["pos0"][None], traj["pos"]])[..., :2]  # (T + 1, N, 2)
    starts, goals = pos[0], np.asarray(traj["goals"])[:, :2]
    robots = pos.shape[1]
    fig = Figure(figsize=(size_in, size_in))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.8 if robots <= 200 else 0.4
    ax.add_collection(LineCollection(list(pos.transpose(1, 0, 2)), colors=[palette.unit(palette.TRAIL)], linewidths=width))
    ax.scatter(*starts.T, s=14, facecolors="none", edgecolors="black", linewidths=0.6, zorder=2)
    ax.scatter(*goals.T, s=18, marker="x", color=palette.unit(palette.GOAL), linewidths=0.9, zorder=2)
    hits = collision_points(pos[1:], traj["status"])
    red = palette.unit(palette.STATUS_COLOURS[palette.IN_COLLISION][1])
    ax.scatter(*hits.T, s=10, color=red, linewidths=0, zorder=3)
    obstacles = add_obstacles(ax, traj)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    s = summary
    touched = f", {s.get('obstacle_collisions', '?')} touched an obstacle" if "obstacles" in s else ""
    ax.set_title(
        f"{robots} robots, {s.get('formation', '')} from {s.get('start', '')} start, {s.get('controller', '')}: "
        f"{s.get('robots_at_goal', '?')}/{robots} at goal, {s.get('collisions', '?')} collision pairs{touched}",
        fontsize=10,
    )
    handles = [
        Line2D([], [], ls="", marker="o", mfc="none", mec="black", label="start"),
        Line2D([], [], ls="", marker="x", color=palette.unit(palette.GOAL), label="goal"),
        Line2D([], [], color=palette.unit(palette.TRAIL), label="path"),
        Line2D([], [], ls="", marker="o", color=red, label=f"in collision ({len(hits)} robot-steps)"),
    ]
    if obstacles:
        colour = palette.unit(palette.OBSTACLE)
        handles.append(Line2D([], [], ls="", marker="s", color=colour, label=f"obstacle ({obstacles})"))
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig
