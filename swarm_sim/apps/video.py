"""`fly --video`: a top-down animation of a flight from its plain trajectory arrays, written as .mp4 or .gif.

Each frame shows the drones as discs of the collision radius coloured by status (flying, at goal, in collision), the
goals, the obstacles, fading trails, the communication graph, a clock and the live metrics. Speed at 1001 drones
comes from drawing little: the static part (axes, goals, obstacles, legend) is rendered once and restored every frame
(blitting), and each moving layer is one compound path (all trails of one age, all graph edges) rather than thousands
of small artists. Frames stream to ffmpeg (the binary bundled with imageio-ffmpeg) or Pillow, into a temporary file
renamed at the end.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.path import Path as MplPath

from swarm_sim.apps import palette
from swarm_sim.apps.paths_plot import add_obstacles
from swarm_sim.config import TaskConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import atomic_output
from swarm_sim.core.limits import traced_drones


@dataclass(frozen=True)
class VideoConfig:
    """How `fly --video` draws a flight (apps/video.py; its layout and trails are constants there)."""

    fps: int = 20
    """Frames per second of an .mp4."""
    size_px: int = 720
    """Width and height of an .mp4 frame in pixels (a multiple of 16, as H.264 wants)."""
    gif_fps: int = 10
    """Frames per second of a .gif: GIF frames are large, so fewer of them."""
    gif_size_px: int = 480
    """Width and height of a .gif frame in pixels."""
    speed: float = 2.0
    """Simulated seconds per second of video: a 60 s flight plays in 30 s (frames sample the 10 Hz steps)."""
    min_disc_px: float = 2.5
    """Drones are discs of the collision radius (delta / 2) but at least this many pixels wide, so 1001 still show."""


VIDEO_SUFFIXES = (".mp4", ".gif")
TRAIL_S = 5.0
"""A drone's trail shows this many seconds of its past path, fading with age."""
TRAIL_STRIDE_S = 0.5
"""Trail vertices sit every this many simulated seconds: ten fading segments per drone keep 1001 drones fast."""
DPI = 100
AXES_BOX = (0.07, 0.085, 0.9, 0.79)
"""Where the map sits in the frame (left, bottom, width, height as fractions): title and clock above it, the legend
below, so neither covers a drone."""


def check_video_path(path: str | os.PathLike) -> Path:
    """`path` if it ends in a format `write_video` writes, else a UserError (before anything flies)."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(f"video {path} must end in .mp4 or .gif")
    return path


def for_format(cfg: VideoConfig, suffix: str) -> VideoConfig:
    """`cfg` for a file ending in `suffix`: a .gif takes the GIF frame rate and size."""
    if suffix.lower() == ".gif":
        return dataclasses.replace(cfg, fps=cfg.gif_fps, size_px=cfg.gif_size_px)
    return cfg


def frame_steps(steps: int, control_dt: float, cfg: VideoConfig) -> np.ndarray:
    """Index into the history (start, then the state after each of `steps` steps) of every frame: frames sample the
    flight every speed / fps simulated seconds, from take-off; the last frame is always the final state."""
    every_s = cfg.speed / cfg.fps
    count = int(np.floor(steps * control_dt / every_s + 1e-9)) + 1
    index = np.minimum(np.rint(np.arange(count) * every_s / control_dt).astype(np.int64), steps)
    return index if index[-1] == steps else np.append(index, steps)


def write_video(
    path: str | os.PathLike,
    traj: dict[str, Any],
    summary: dict[str, Any],
    cfg: VideoConfig = VideoConfig(),
    task: TaskConfig = TaskConfig(),
    progress: bool = True,
) -> Path:
    """Render `fly(..., keep_trajectory=True)`'s trajectory to `path` (.mp4 or .gif), atomically; returns `path`."""
    path = check_video_path(path)
    cfg = for_format(cfg, path.suffix)
    scene = FlightScene(traj, summary, cfg, task)
    frames = frame_steps(len(traj["pos"]), traj["control_dt"], cfg)
    from tqdm import tqdm

    with atomic_output(path) as tmp, _writer(tmp, path.suffix.lower(), cfg.size_px, cfg.fps) as write:
        for h in tqdm(frames, desc="video", unit="frame", disable=not progress, dynamic_ncols=True, leave=False):
            write(scene.frame(int(h)))
    return path


class _writer:
    """Context manager yielding write(rgb frame): ffmpeg through imageio-ffmpeg (H.264, yuv420p: plays everywhere) or
    imageio's Pillow plugin for GIF. Formats are named explicitly because the temporary file's name ends in .tmp."""

    def __init__(self, tmp: Path, suffix: str, size_px: int, fps: int):
        self.suffix, self.tmp, self.size_px, self.fps = suffix, tmp, size_px, fps

    def __enter__(self):
        if self.suffix == ".mp4":
            import imageio_ffmpeg

            self._w = imageio_ffmpeg.write_frames(
                str(self.tmp), (self.size_px, self.size_px), fps=self.fps, codec="libx264", quality=None,
                output_params=["-f", "mp4", "-preset", "veryfast", "-crf", "26"], ffmpeg_log_level="error",
            )  # fmt: skip
            with warnings.catch_warnings():
                # JAX warns on every fork; this one is subprocess's fork-then-exec of ffmpeg, which runs no JAX code.
                warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
                self._w.send(None)  # starts ffmpeg
            return self._w.send
        import imageio.v3 as iio

        self._w = iio.imopen(self.tmp, "w", plugin="pillow", extension=".gif")
        return lambda frame: self._w.write(frame, is_batch=False, duration=1000.0 / self.fps, loop=0)

    def __exit__(self, *exc) -> None:
        self._w.close()  # on an error too: ffmpeg ends, and atomic_output removes the temporary file


class FlightScene:
    """One matplotlib figure of a flight; `frame(h)` draws history index h (0 = take-off) and returns (H, W, 3) uint8."""

    def __init__(self, traj: dict[str, Any], summary: dict[str, Any], cfg: VideoConfig, task: TaskConfig):
        self.pos = np.concatenate([traj["pos0"][None], traj["pos"]])[..., :2].astype(np.float32)  # (T + 1, N, 2)
        self.goals = np.asarray(traj["goals"])[:, :2]
        self.traj, self.summary, self.cfg, self.task = traj, summary, cfg, task
        self.stride = max(1, round(TRAIL_STRIDE_S / traj["control_dt"]))
        robots = self.pos.shape[1]
        # trails and edges of limits.traced_drones only (every disc is drawn): a frame of 100,000 drones draws as
        # many lines as one of 1,000
        self.traced = np.asarray(traj.get("edge_rows", traced_drones(robots)))
        self.rows_kept = "edge_rows" in traj  # the trajectory holds the edges of the traced drones only
        self.ages = max(1, round(TRAIL_S / TRAIL_STRIDE_S))
        self.fig = Figure(figsize=(cfg.size_px / DPI, cfg.size_px / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes(AXES_BOX)
        self._static()
        self._moving()
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def _static(self) -> None:
        ax, robots = self.ax, self.pos.shape[1]
        lo, hi = np.minimum(self.pos.min((0, 1)), self.goals.min(0)), np.maximum(self.pos.max((0, 1)), self.goals.max(0))
        centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.05, 1.0)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.set_facecolor("white")
        px_per_m = self.cfg.size_px * AXES_BOX[3] / (2 * half)
        self.disc_px = max(self.task.delta / 2 * px_per_m, self.cfg.min_disc_px)
        ax.scatter(*self.goals.T, s=(self.disc_px * 1.6 * 72 / DPI) ** 2, marker="x", color=palette.unit(palette.GOAL),
                   linewidths=1.0, zorder=1)  # fmt: skip
        add_obstacles(ax, self.traj)
        s = self.summary
        title = f"{robots} robots · {s.get('formation', '')} from {s.get('start', '')} · {s.get('controller', '')}"
        self.fig.text(0.01, 0.975, title, fontsize=10, weight="bold", va="center")
        handles = [
            Line2D([], [], ls="", marker="o", color=palette.unit(c), label=lab) for lab, c in palette.STATUS_COLOURS.values()
        ]
        handles.append(Line2D([], [], ls="", marker="x", color=palette.unit(palette.GOAL), label="goal"))
        if self.traj.get("obstacles"):
            handles.append(Line2D([], [], ls="", marker="s", color=palette.unit(palette.OBSTACLE), label="obstacle"))
        self.fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), fontsize=7, frameon=False, ncols=4)

    def _moving(self) -> None:
        trail = palette.unit(palette.TRAIL)
        alphas = np.linspace(0.9, 0.1, self.ages)  # newest segment first
        self.trails = PathCollection([], facecolors="none", edgecolors=[(*trail, a) for a in alphas], linewidths=1.0)
        self.edges = PathCollection([], facecolors="none", edgecolors=[(*palette.unit(palette.GRAPH), 0.6)], linewidths=0.6)
        self.status_rgb = np.array([palette.unit(palette.STATUS_COLOURS[code][1]) for code in range(len(palette.STATUS_COLOURS))])
        self.discs = self.ax.scatter(*self.pos[0].T, s=(2 * self.disc_px * 72 / DPI) ** 2, linewidths=0, zorder=3)
        self.clock = self.fig.text(0.01, 0.915, "", fontsize=8, family="monospace", va="center", linespacing=1.3)
        for artist in (self.trails, self.edges):
            artist.set_transform(self.ax.transData)
            self.ax.add_collection(artist, autolim=False)
        for artist in (self.trails, self.edges, self.discs, self.clock):
            artist.set_animated(True)  # left out of the static render; drawn per frame

    def frame(self, h: int) -> np.ndarray:
        step = max(h - 1, 0)  # traj rows are the state after each step; take-off shows step 0's status and metrics
        traced = self.traced
        self.trails.set_paths(trail_paths(self.pos[:, traced], h, self.stride, self.ages))
        edges, valid = self.traj["edges"][step], self.traj["edge_valid"][step]
        if not self.rows_kept:
            edges, valid = edges[traced], valid[traced]
        self.edges.set_paths([edge_path(self.pos[h], edges, valid, traced)])
        self.discs.set_offsets(self.pos[h])
        self.discs.set_facecolors(self.status_rgb[np.asarray(self.traj["status"][step], np.int64)])
        self.clock.set_text(clock_text(self.traj, step, h * self.traj["control_dt"], self.pos.shape[1]))
        self.canvas.restore_region(self.background)
        for artist in (self.trails, self.edges, self.discs, self.clock):
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def trail_paths(pos: np.ndarray, h: int, stride: int, ages: int) -> list[MplPath]:
    """One compound path per age: segment k joins the drones' positions k and k + 1 strides back (vertices at fixed
    multiples of `stride`, so trails don't wriggle as they advance; the newest segment ends at the drone)."""
    fixed = (h // stride) * stride - stride * np.arange(ages)  # newest vertex first
    index = np.maximum(np.concatenate([[h], fixed]), 0)
    # Zero-length segments (a trail shorter than its full length) draw nothing but keep each age's colour in place.
    return [segments_path(pos[index[k]], pos[index[k + 1]]) for k in range(ages)]


def edge_path(pos: np.ndarray, edges: np.ndarray, valid: np.ndarray, rows: np.ndarray | None = None) -> MplPath:
    """Every undirected graph edge once, as one compound path (`edges[i]` lists the neighbours of drone rows[i], if
    given, else of drone i)."""
    robots = len(pos)
    i, m = np.nonzero(valid)
    j = edges[i, m].astype(np.int64)
    i = i if rows is None else np.asarray(rows, np.int64)[i]
    keys = np.unique(np.minimum(i, j) * robots + np.maximum(i, j))
    return segments_path(pos[keys // robots], pos[keys % robots])


def segments_path(a: np.ndarray, b: np.ndarray) -> MplPath:
    """Segments a[k] -> b[k] as one path of MOVETO/LINETO pairs: one artist, drawn in one call."""
    vertices = np.stack([a, b], axis=1).reshape(-1, 2)
    codes = np.tile(np.array([MplPath.MOVETO, MplPath.LINETO], MplPath.code_type), len(a))
    return MplPath(vertices, codes)


def clock_text(traj: dict[str, Any], step: int, t: float, robots: int) -> str:
    m = traj["metrics"]
    sep = float(m["min_separation"][step])
    sep_text = f"{sep:5.2f} m" if np.isfinite(sep) else "  n/a  "
    hits = f"   on obstacles {int(m['obstacle_contacts'][step])}" if "obstacle_contacts" in m else ""
    return (
        f"t {t:6.1f} s   at goal {int(m['at_goal'][step])}/{robots}   pairs in collision {int(m['collisions'][step])}{hits}\n"
        f"min separation {sep_text}   mean distance to goal {float(m['mean_dist'][step]):6.2f} m"
    )
