"""How a flown airframe departs from its physics mode's nominal response (a flight's fixed perturbations), and the
domain randomisation that draws such departures per training world."""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_LATENCY = 5
"""Most control steps of command latency an airframe may have (0.5 s at 10 Hz)."""


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@dataclass(frozen=True)
class AirframeConfig:
    """How a flown airframe departs from its physics mode's nominal response to a command (`fly --latency ...` and
    the robustness suite's cells; training draws the same quantities per world from RandomisationConfig). The
    defaults are the nominal airframe: nothing is added.

    The command path: the command the policy issues reaches the airframe `latency` control steps later, multiplied by
    `gain`, through a second-order stage (`damping`, `natural_frequency`) if `damping` is set, into the physics
    mode's own response (the velocity actuator, with time constant `lag` if set, or the quadrotor's onboard
    controller). The policy observes positions and velocities with `position_noise` and `velocity_noise` added."""

    latency: int = 0
    """Control steps between the policy issuing a command and the airframe receiving it (0 to MAX_LATENCY); until
    then the airframe holds the commands issued before (zero at the start: hover)."""
    lag: float = 0.0
    """Velocity mode: the actuator's first-order time constant in s (0: the nominal DroneConfig.tau, 0.135 s). The
    quadrotor's response is its rotors' and controller's own: it takes no lag."""
    damping: float = 0.0
    """Damping ratio of a second-order stage between the command and the airframe (0: no such stage). Below 1 the
    response overshoots: by 16% at 0.5, 5% at 0.7."""
    natural_frequency: float = 12.0
    """Natural frequency of that stage in rad/s (used when `damping` is set)."""
    gain: float = 1.0
    """Steady-state gain: the airframe receives gain x the command (0.9 settles at 90% of it)."""
    position_noise: float = 0.0
    """Standard deviation (m) of Gaussian noise on every position the policy observes (fresh every step)."""
    velocity_noise: float = 0.0
    """Standard deviation (m/s) of Gaussian noise on every velocity the policy observes."""

    def __post_init__(self):
        if not (isinstance(self.latency, int) and 0 <= self.latency <= MAX_LATENCY):
            raise ValueError(f"latency must be 0 to {MAX_LATENCY} control steps, got {self.latency}")
        numbers = (self.lag, self.damping, self.natural_frequency, self.gain, self.position_noise, self.velocity_noise)
        if not _finite(*numbers):
            raise ValueError("airframe perturbations must be finite numbers")
        if not (0.0 <= self.lag <= 2.0 and 0.0 <= self.damping <= 5.0 and 1.0 <= self.natural_frequency <= 100.0):
            raise ValueError("lag takes 0-2 s, damping 0-5 and natural_frequency 1-100 rad/s")
        if not (0.1 <= self.gain <= 2.0 and 0.0 <= self.position_noise <= 1.0 and 0.0 <= self.velocity_noise <= 1.0):
            raise ValueError("gain takes 0.1-2, the noise standard deviations 0-1")

    @property
    def nominal(self) -> bool:
        return self == AirframeConfig()


@dataclass(frozen=True)
class RandomisationConfig:
    """Domain randomisation of a training env (off by default; evaluations and flights never randomise).

    Drawn per world at every reset, from the world's reset key: the true mass (the onboard controller keeps the
    nominal one) and the actuator's time constant, a command latency, a steady-state gain, a second-order stage in
    some worlds (AirframeConfig says what each does), noise on what the policy observes, and which worlds fly the
    rigid-body quadrotor instead of the velocity mode.
    """

    mass: float = 0.0
    """Relative half-range: the mass (and inertia) is nominal x U(1 - mass, 1 + mass). Below 1."""
    time_constant: float = 0.0
    """Relative half-range of the actuator time constant: tau of the velocity mode, motor_tau of the quadrotor.
    Below 1."""
    latency: int = 0
    """Largest command latency in control steps (0-2): a world applies the command issued L steps earlier, L drawn
    uniformly from min_latency..latency."""
    min_latency: int = 0
    """Smallest command latency in control steps (0 to `latency`): 1 puts a delay in every training world."""
    position_noise: float = 0.0
    """Standard deviation (m) of Gaussian noise on every position the policy observes (fresh every step)."""
    velocity_noise: float = 0.0
    """Standard deviation (m/s) of Gaussian noise on every velocity the policy observes."""
    lag: tuple[float, ...] = ()
    """(low, high): the velocity actuator's time constant in s, uniform per world (AirframeConfig.lag); empty: the
    nominal tau (or `time_constant`'s half-range). The quadrotor worlds keep their own response."""
    gain: tuple[float, ...] = ()
    """(low, high): the steady-state gain on the command, uniform per world; empty: 1."""
    second_order: float = 0.0
    """Share of the worlds whose command passes a second-order stage (AirframeConfig.damping), damping and natural
    frequency uniform in `damping` and `natural_frequency`."""
    damping: tuple[float, ...] = (0.5, 1.0)
    """(low, high) damping ratio of the second-order stage."""
    natural_frequency: tuple[float, ...] = (8.0, 20.0)
    """(low, high) natural frequency (rad/s) of the second-order stage."""
    quadrotor: float = 0.0
    """Share of the training worlds flown on the rigid-body quadrotor (SwarmConfig.quadrotor) while the rest fly the
    velocity mode (graph PPO only; a velocity-mode run only)."""

    def __post_init__(self):
        if not (0.0 <= self.mass < 1.0 and 0.0 <= self.time_constant < 1.0):
            raise ValueError(f"randomised mass and time constant take half-ranges in [0, 1): {self.mass}, {self.time_constant}")
        if self.latency not in (0, 1, 2):
            raise ValueError(f"command latency must be 0, 1 or 2 control steps, got {self.latency}")
        if not (isinstance(self.min_latency, int) and 0 <= self.min_latency <= self.latency):
            raise ValueError(f"the smallest latency takes 0 to the largest ({self.latency}), got {self.min_latency}")
        if not all(_finite(v) and v >= 0.0 for v in (self.position_noise, self.velocity_noise)):
            raise ValueError("observation noise must be a finite non-negative number")
        bounds = {"lag": (0.02, 2.0), "gain": (0.1, 2.0), "damping": (0.05, 5.0), "natural_frequency": (1.0, 100.0)}
        for name, (lo, hi) in bounds.items():
            span = getattr(self, name)
            if span and not (len(span) == 2 and _finite(*span) and lo <= span[0] <= span[1] <= hi):
                raise ValueError(f"randomised {name} takes (low, high) with {lo} <= low <= high <= {hi}, got {span}")
        if self.lag and self.time_constant:
            raise ValueError("randomise the velocity actuator's time constant by lag or by time_constant, not both")
        if not all(_finite(v) and 0.0 <= v <= 1.0 for v in (self.second_order, self.quadrotor)):
            raise ValueError("the second-order and quadrotor shares are fractions of the worlds, 0 to 1")

    @property
    def physical(self) -> bool:
        """Are the physics randomised (mass or time constant)?"""
        return self.mass > 0 or self.time_constant > 0 or bool(self.lag)

    @property
    def enabled(self) -> bool:
        command = self.latency > 0 or bool(self.gain) or self.second_order > 0 or self.quadrotor > 0
        return self.physical or command or self.position_noise > 0 or self.velocity_noise > 0
