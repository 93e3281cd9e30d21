"""The algorithms' own settings (stored in checkpoints as `agent`): frozen, typed config dataclasses, one per
algorithm that has any (GPG has none: TrainConfig and PolicyConfig are all it uses). The settings every run shares
are in config/swarm.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarm_sim.core.limits import SHIELD_LOOKAHEAD_S, SHIELD_MARGIN_M


@dataclass(frozen=True)
class VPGConfig:
    """VPG: GPG's estimator and optimiser with a per-robot MLP in place of the graph filters."""

    hidden: tuple[int, ...] = (64, 64)
    """Widths of the MLP's hidden layers (ReLU)."""


@dataclass(frozen=True)
class PPOConfig:
    """Centralised PPO; worlds, horizon, gamma and the update count are TrainConfig's (the same env-step budget)."""

    lr: float = 3e-4
    """Adam learning rate (cosine decay over every minibatch step of the run)."""
    epochs: int = 4
    """Passes over each batch."""
    minibatches: int = 4
    """Minibatches per pass."""
    clip: float = 0.2
    """Clip range epsilon of the surrogate."""
    gae_lambda: float = 0.95
    """GAE's lambda."""
    vf_coef: float = 0.5
    """Weight of the value regression in the loss."""
    hidden: tuple[int, ...] = (64, 64)
    """Widths of the actor's and the critic's hidden layers (tanh)."""


@dataclass(frozen=True)
class GPPOConfig:
    """Graph PPO: the GCN actor of PolicyConfig, a GCN critic with a value per robot, per-robot GAE and clipped updates."""

    lr: float = 1e-3
    """Adam learning rate of actor and critic (cosine decay over every minibatch step of the run)."""
    epochs: int = 4
    """Passes over each batch."""
    minibatches: int = 4
    """Minibatches per pass (of whole world-steps: the graph couples a step's robots)."""
    clip: float = 0.2
    """Clip range epsilon of the per-robot probability ratio."""
    gae_lambda: float = 0.95
    """GAE's lambda."""
    vf_coef: float = 0.5
    """Weight of the value regression in the loss."""
    ent_coef: float = 0.0
    """Weight of the Gaussian head's entropy bonus."""
    critic_hidden: tuple[int, ...] = (64, 64)
    """Widths of the critic's hidden graph filters (its taps are PolicyConfig.hops)."""
    teacher: str = "none"
    """'none', or a classical controller (TEACHERS) whose action on every state the learner visits is a regression
    target added to the loss (DAgger): the actor starts from the teacher's behaviour and PPO improves on it. Flights
    never run the teacher."""
    teacher_coef: float = 1.0
    """Weight of the teacher regression at the first update."""
    teacher_share: float = 0.4
    """Share of the run's updates over which the teacher's weight falls linearly to 0; PPO alone trains the rest."""
    barrier_coef: float = 0.0
    """Weight of the barrier loss (learn/losses.barrier_loss) over the whole run: on every state the learner visits,
    how far the command its mean action makes falls short of the safety shield's constraints (task/shield.py) at
    barrier_margin and barrier_lookahead. It teaches the actor to keep the constraints itself, so that it is safe
    without the filter (`fly --no-shield`). 0: off."""
    barrier_margin: float = 0.25
    """m added to the collision distance in the barrier loss's constraints (the flight shield adds ShieldConfig.margin):
    without the filter a command moves at most dv_max a step, so the policy has to brake sooner than the filter does."""
    barrier_lookahead: float = 0.5
    """T in s of the barrier loss's constraints (the flight shield's is ShieldConfig.lookahead): longer brakes earlier."""
    barrier_predict: bool = False
    """Take the barrier loss's constraints where the commands each world has issued but its airframe has not yet
    received (its latency) will carry the robots, not where they are now: a delay-aware barrier. The actor learns
    it from what it observes (its command history); worlds without latency are unchanged."""

    def __post_init__(self):
        if self.teacher not in ("none", *TEACHERS):
            raise ValueError(f"unknown teacher {self.teacher!r}: choose none or one of {', '.join(TEACHERS)}")
        if not (0.0 < self.teacher_share <= 1.0 and math.isfinite(self.teacher_coef) and self.teacher_coef >= 0.0):
            raise ValueError("the teacher's weight must be finite and >= 0, its share of the updates in (0, 1]")
        (m_lo, m_hi), (t_lo, t_hi) = SHIELD_MARGIN_M, SHIELD_LOOKAHEAD_S
        if not (0.0 <= self.barrier_coef <= 1000.0 and m_lo <= self.barrier_margin <= m_hi):
            raise ValueError(f"the barrier loss's weight must be in [0, 1000], its margin in [{m_lo:g}, {m_hi:g}] m")
        if not t_lo <= self.barrier_lookahead <= t_hi:
            raise ValueError(f"the barrier loss's lookahead must be in [{t_lo:g}, {t_hi:g}] s")


TEACHERS = ("reactive", "orca")
"""Controllers graph PPO can learn from (GPPOConfig.teacher), labelling a batch inside the update: the reactive rule
in pure JAX, ORCA through its host callback (RVO2 via pyrvo, one world after the other: slower, CPU-bound)."""
