"""One RGB frame of a world for PettingZoo's render(): `fly --video`'s renderer (apps/video.py) on the trajectory so far."""

from __future__ import annotations

import numpy as np

from swarm_sim.apps.video import FlightScene, VideoConfig
from swarm_sim.task.env import EnvState, SwarmEnv

FRAME = VideoConfig(size_px=480)
"""The frame's drawing settings: a GIF-sized frame."""


def frame(env: SwarmEnv, scenario: tuple[str, str], state: EnvState, history: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: the robots at `state` with their trails over `history` (T + 1, N, dim), goals and graph."""
    cfg = env.cfg
    edges, valid, status = env.flight_view(state)
    steps = max(len(history) - 1, 1)
    repeat = lambda x: np.broadcast_to(np.asarray(x), (steps, *np.shape(x)))  # noqa: E731  (the scene reads step -1)
    traj = {
        "pos0": history[0],
        "pos": history[1:] if len(history) > 1 else history,
        "goals": np.asarray(state.goals),
        "control_dt": cfg.drone.control_dt,
        "edges": repeat(edges),
        "edge_valid": repeat(valid),
        "status": repeat(status),
        "metrics": {k: repeat(v) for k, v in state.metrics.items()},
    }
    summary = {"formation": scenario[0], "start": scenario[1], "controller": "interop env"}
    return FlightScene(traj, summary, FRAME, cfg.task).frame(len(history) - 1)
