"""How a swarm's per-step work is laid out as N grows (dense or sparse graph, MJX or linear physics): chosen when an
env is built, never stored in checkpoints: the run-time layout, apart from the checkpointed settings beside it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ScaleConfig:
    """How a swarm's per-step work is laid out as N grows. Not part of SwarmConfig (nor of checkpoints): it changes
    how the same dynamics, graph and metrics are computed, never what they are (tested against the dense path)."""

    sparse_from: int = 1024
    """Robots from which graph, observations and metrics use the cell list (O(N k)) instead of N x N matrices: the
    measured crossover on the 2-core CPU (docs/scale.md)."""
    linear_from: int = 1024
    """Robots from which the physics is the `linear` engine (sim/linear.py, MuJoCo's own step as one linear map)
    instead of MJX; below it MJX runs, so small swarms keep their numbers to the last bit."""
    cell: float = 0.0
    """Side of a cell in m; 0 chooses it from the start and goal layouts (neighbour_plan.plan)."""
    cell_capacity: int = 8
    """Robots read per cell; a flight that finds more runs again with more."""
    stragglers: int = 64
    """Robots searched at a time (one pass; as many passes as there are) among those whose k nearest neighbours lie
    outside their cell block, in the 5^dim block around: the work follows their number, and none is cut off."""
    loners: int = 16
    """Robots searched at a time, by brute force over all N, among those whose k nearest neighbours lie outside even
    that block (as many passes as there are)."""
    list_size: int = 24
    """Candidates per robot in the Verlet list a knn graph reads between rebuilds (0: read the cell block every step)."""
    list_skin_steps: int = 6
    """The Verlet list's skin in control steps at full speed: it is rebuilt from the cell block once a robot has
    moved farther than these steps can take it (0.14 m a step at most), and never while the swarm is at rest."""
    relisted: int = 32
    """Robots searched at a time in their block among those whose list may be stale (a neighbour could have come
    from beyond it; as many passes as there are)."""
    partners: int = 8
    """Robots each robot's ever-collided set holds (the sparse `ever_collided`)."""
    step_partners: int = 4
    """Colliding partners a robot's set takes in per step (a robot in more pairs at once is an overflow)."""
    radius_capacity: int = 32
    """Neighbours per robot a radius graph holds."""
