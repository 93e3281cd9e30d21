"""The colours every picture of a flight uses (Rerun recordings, videos, path plots), so they read the same everywhere.

Goals are purple, not green: a drone at its goal is green and would otherwise hide the goal it sits on.
"""

from __future__ import annotations

RGB = tuple[int, int, int]

FLYING, AT_GOAL, IN_COLLISION = 0, 1, 2
"""task.metrics' STATUS_FLYING, STATUS_AT_GOAL, STATUS_COLLISION, written out so that checking a --video or --plot path
imports no JAX (tests/unit/test_video.py checks they agree)."""
STATUS_COLOURS: dict[int, tuple[str, RGB]] = {
    FLYING: ("flying", (80, 150, 255)),
    AT_GOAL: ("at goal", (40, 200, 80)),
    IN_COLLISION: ("in collision", (240, 40, 40)),
}
"""Status code -> (label, colour) of a drone."""
GOAL: RGB = (150, 70, 210)
TRAIL: RGB = (150, 150, 150)
GRAPH: RGB = (255, 170, 0)
OBSTACLE: RGB = (140, 115, 90)


def unit(rgb: RGB) -> tuple[float, float, float]:
    """0-255 RGB as matplotlib's 0-1 floats."""
    return (rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0)
