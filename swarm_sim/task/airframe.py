"""The airframe between a policy's command and the physics, per world, as pure functions over a small pytree.

An env is built with a fixed airframe (config.AirframeConfig: `fly`'s perturbation flags, the robustness suite's
cells) or with domain randomisation (config.RandomisationConfig: training worlds draw theirs at every reset, from
the world's reset key). Which stages exist is a Python value fixed then (`Stages`); what they hold is traced.

  command   the issued command reaches the airframe L control steps later (the pending commands start at zero,
            i.e. hover), times a steady-state gain
  shaping   a second-order stage (damping ratio, natural frequency) filters it every physics step, stepped exactly
            (the matrix exponential of the stage over one physics step); a world without one passes it unchanged
  physics   the mass and actuator time-constant scales (sim.dynamics.Physical) of the drone block
  sensing   fresh Gaussian noise on the positions and velocities the policy observes
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import jax.scipy.linalg
import numpy as np
from flax import struct

from swarm_sim.config import AirframeConfig, DroneConfig, RandomisationConfig
from swarm_sim.core.types import Array
from swarm_sim.sim.dynamics import Physical


@struct.dataclass
class Shaping:
    """A second-order stage's exact step over one physics step, and its state per robot and axis."""

    step: Array  # (2, 2) transition of the state (output, its rate) over one physics step with the input held
    drive: Array  # (2,) the state's response to a unit input held over that step
    state: Array  # (robots, dim, 2) output and rate


@struct.dataclass
class Airframe:
    """One world's airframe and what it carries between steps."""

    physical: Physical | None  # mass and time-constant scales of the drone block; None where neither varies
    latency: Array  # () int: control steps between issuing a command and the airframe receiving it
    pending: Array  # (slots, robots, dim) commands issued 1, 2, ... steps ago, newest first
    gain: Array  # () steady-state gain on the command
    shaping: Shaping | None  # the second-order stage; None where no world has one
    key: Array  # the key of the next step's observation noise


@dataclass(frozen=True)
class Stages:
    """Which stages an env's airframe has, and the observation noise (Python values, fixed when it is built)."""

    slots: int  # the largest latency: length of the pending-command queue
    gain: bool
    shaping: bool
    physical: bool
    position_noise: float
    velocity_noise: float

    @property
    def noisy(self) -> bool:
        return self.position_noise > 0 or self.velocity_noise > 0


def second_order_step(damping: Array, natural_frequency: Array, dt: float) -> tuple[Array, Array]:
    """(step (2, 2), drive (2,)): the exact zero-order-hold step of y'' + 2 z w y' + w^2 y = w^2 u over dt."""
    w2 = natural_frequency**2
    z = jnp.zeros_like(w2)
    augmented = jnp.stack(
        [jnp.stack([z, z + 1.0, z]), jnp.stack([-w2, -2.0 * damping * natural_frequency, w2]), jnp.stack([z, z, z])]
    )
    exact = jax.scipy.linalg.expm(augmented * dt)
    return exact[:2, :2], exact[:2, 2]


PASS_THROUGH = (np.zeros((2, 2), np.float32), np.array([1.0, 0.0], np.float32))
"""A stage whose output is its input: the state becomes (input, 0) every step. NumPy, so that importing this module
touches no JAX device (a multi-process run must join its peers before the first device is made)."""


@dataclass(frozen=True)
class AirframeModel:
    """The airframe of an env: its stages and how a world draws its values."""

    stages: Stages
    draw_values: object  # (key) -> dict of traced draws: mass, time_constant, latency, gain, damping, frequency, shaped
    physics_dt: float

    def draw(self, key: Array, robots: int, dim: int) -> Airframe:
        """A world's airframe from its reset key."""
        k_values, k_noise = jax.random.split(key)
        v = self.draw_values(k_values)
        s = self.stages
        physical = Physical(mass=v["mass"], time_constant=v["time_constant"]) if s.physical else None
        shaping = None
        if s.shaping:
            step, drive = second_order_step(v["damping"], v["natural_frequency"], self.physics_dt)
            step = jnp.where(v["shaped"], step, PASS_THROUGH[0])
            drive = jnp.where(v["shaped"], drive, PASS_THROUGH[1])
            shaping = Shaping(step=step, drive=drive, state=jnp.zeros((robots, dim, 2)))
        return Airframe(
            physical=physical,
            latency=v["latency"],
            pending=jnp.zeros((s.slots, robots, dim)),
            gain=v["gain"],
            shaping=shaping,
            key=k_noise,
        )

    def command(self, af: Airframe, cmd: Array) -> tuple[Array, Airframe]:
        """(what the airframe receives this control step (robots, dim), the airframe with `cmd` queued)."""
        applied = cmd
        if self.stages.slots:
            history = jnp.concatenate([cmd[None], af.pending], axis=0)  # history[l]: issued l steps ago
            applied, af = history[af.latency], af.replace(pending=history[: self.stages.slots])
        return (af.gain * applied if self.stages.gain else applied), af

    def in_flight(self, af: Airframe, control_dt: float) -> Array:
        """(robots, dim) how far the commands issued but not yet received carry each robot before the next command
        reaches the airframe: control_dt x the sum of the `latency` newest pending ones (times the gain), taking
        the velocity to follow each command; zeros without latency."""
        if not self.stages.slots:
            return jnp.zeros(af.pending.shape[1:], af.pending.dtype)  # pending is (0, robots, dim)
        due = jnp.arange(self.stages.slots) < af.latency  # pending[l] reaches the airframe before a new command
        moved = control_dt * jnp.einsum("s,srd->rd", due.astype(af.pending.dtype), af.pending)
        return af.gain * moved if self.stages.gain else moved

    def shape(self, af: Airframe, applied: Array) -> tuple[Array, Airframe]:
        """(the setpoint of one physics step, the airframe with its stage stepped): the stage's output after it."""
        sh = af.shaping
        state = sh.state @ sh.step.T + applied[..., None] * sh.drive
        return state[..., 0], af.replace(shaping=sh.replace(state=state))

    def observe(self, af: Airframe, pos: Array, vel: Array) -> tuple[Array, Array, Airframe]:
        """(positions, velocities as the policy sees them, the airframe with its next noise key)."""
        s = self.stages
        if not s.noisy:
            return pos, vel, af
        key, k_pos, k_vel = jax.random.split(af.key, 3)
        pos = pos + s.position_noise * jax.random.normal(k_pos, pos.shape, pos.dtype)
        vel = vel + s.velocity_noise * jax.random.normal(k_vel, vel.shape, vel.dtype)
        return pos, vel, af.replace(key=key)


def fixed_model(cfg: AirframeConfig, drone: DroneConfig) -> AirframeModel:
    """Every world the airframe `cfg` describes."""
    stages = Stages(
        slots=cfg.latency,
        gain=cfg.gain != 1.0,
        shaping=cfg.damping > 0,
        physical=cfg.lag > 0,
        position_noise=cfg.position_noise,
        velocity_noise=cfg.velocity_noise,
    )

    def values(key: Array) -> dict[str, Array]:
        return {
            "mass": jnp.float32(1.0),
            "time_constant": jnp.float32(cfg.lag / drone.tau if cfg.lag > 0 else 1.0),
            "latency": jnp.int32(cfg.latency),
            "gain": jnp.float32(cfg.gain),
            "damping": jnp.float32(cfg.damping),
            "natural_frequency": jnp.float32(cfg.natural_frequency),
            "shaped": jnp.bool_(True),
        }

    return AirframeModel(stages, values, drone.physics_dt)


def randomised_model(cfg: RandomisationConfig, drone: DroneConfig) -> AirframeModel:
    """Worlds that draw their airframe from `cfg`'s ranges."""
    stages = Stages(
        slots=cfg.latency,
        gain=bool(cfg.gain),
        shaping=cfg.second_order > 0,
        physical=cfg.physical,
        position_noise=cfg.position_noise,
        velocity_noise=cfg.velocity_noise,
    )

    def uniform(key: Array, span: tuple[float, float]) -> Array:
        return jax.random.uniform(key, (), minval=span[0], maxval=span[1])

    def values(key: Array) -> dict[str, Array]:
        k = dict(zip(("mass", "tau", "latency", "gain", "damping", "frequency", "shaped"), jax.random.split(key, 7), strict=True))
        if cfg.lag:
            tau = uniform(k["tau"], cfg.lag) / drone.tau
        else:
            tau = uniform(k["tau"], (1.0 - cfg.time_constant, 1.0 + cfg.time_constant))
        return {
            "mass": uniform(k["mass"], (1.0 - cfg.mass, 1.0 + cfg.mass)),
            "time_constant": tau,
            "latency": jax.random.randint(k["latency"], (), cfg.min_latency, cfg.latency + 1),
            "gain": uniform(k["gain"], cfg.gain) if cfg.gain else jnp.float32(1.0),
            "damping": uniform(k["damping"], cfg.damping),
            "natural_frequency": uniform(k["frequency"], cfg.natural_frequency),
            "shaped": jax.random.uniform(k["shaped"], ()) < cfg.second_order,
        }

    return AirframeModel(stages, values, drone.physics_dt)


def model_for(randomise: RandomisationConfig, fixed: AirframeConfig, drone: DroneConfig, dynamics: str) -> AirframeModel | None:
    """The airframe model of an env built with these configs; None for the nominal airframe (nothing added)."""
    if randomise.enabled and not fixed.nominal:
        raise ValueError("an env takes a fixed airframe or domain randomisation, not both")
    if dynamics == "quadrotor" and (fixed.lag > 0 or randomise.lag):
        raise ValueError("the quadrotor's response is its rotors' and controller's: a lag is for the velocity mode")
    if randomise.enabled:
        return randomised_model(randomise, drone)
    return None if fixed.nominal else fixed_model(fixed, drone)
