"""The physics under the policy, chosen when an env is built: one object per mode with the same four functions.

  init(pos, vel) -> (data, onboard)                           per-drone MJX blocks and the onboard state
  advance(data, onboard, cmd, steps, physical) -> (data, onboard)   `steps` physics steps holding commands `cmd`
  positions(data), velocities(data) -> (robots, dim)          what the task sees (x, y in planar mode)

VelocityDynamics is the velocity-actuator body of physics.py (its onboard state is empty). QuadrotorDynamics is a
free rigid body on four rotor thrusts with the onboard controller of quadrotor.py running every physics step; its
body is always 3-D, but in planar mode the task still sees x and y only (the controller holds the altitude).

Both step one-drone blocks of the generated scene vmapped over robots (physics.py says why). `physical` (domain
randomisation) scales the block's mass and actuator time constant per world; None is the nominal model. What a mode
derives from its config (the block model on the device, the quadrotor's controller, the linear map) is a cached
property built with the object, never inside a traced step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from swarm_sim.config import DYNAMICS, DroneConfig, QuadrotorConfig, SwarmConfig
from swarm_sim.core.types import Array
from swarm_sim.sim import linear, physics, quadrotor
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim._mjx import step as mjx_step
from swarm_sim.sim.obstacles import Obstacles
from swarm_sim.sim.scene import compile_model


@struct.dataclass
class Physical:
    """Per-world scales of the nominal physics (domain randomisation)."""

    mass: Array  # () true mass and inertia / nominal
    time_constant: Array  # () true actuator time constant / nominal


def _scaled_mass(mx: mjx.Model, physical: Physical) -> dict[str, Any]:
    """Model fields of a block whose body is `physical.mass` times heavier (inertia with it: the same shape)."""
    return {
        "body_mass": mx.body_mass * physical.mass,
        "body_subtreemass": mx.body_subtreemass * physical.mass,
        "body_inertia": mx.body_inertia * physical.mass,
    }


@dataclass(frozen=True, eq=False)
class VelocityDynamics:
    """Slide joints and velocity actuators: the commanded velocity is tracked with time constant tau."""

    drone: DroneConfig
    name = "velocity"

    def __post_init__(self):
        _ = self.mx  # compiled and put on the device now

    @cached_property
    def mx(self) -> mjx.Model:
        """The one-drone block model."""
        return physics.drone_block_model(self.drone)[1]

    def init(self, pos: Array, vel: Array) -> tuple[mjx.Data, tuple]:
        return physics.init_blocks(self.mx, self.drone, pos, vel), ()

    def advance(self, data: mjx.Data, onboard: tuple, cmd: Array, steps: int, physical: Physical | None = None):
        mx = self.mx if physical is None else self.model_for(physical)
        return physics.step_blocks(mx, data, cmd, steps), onboard

    def positions(self, data: mjx.Data) -> Array:
        return physics.positions(data, self.drone)

    def velocities(self, data: mjx.Data) -> Array:
        return physics.velocities(data)

    def model_for(self, physical: Physical) -> mjx.Model:
        """The block with a heavier or lighter body and a slower or faster actuator. The actuator's gain kv is the
        onboard loop's and stays nominal, so the true time constant is tau x mass scale x time-constant scale;
        gravcomp keeps holding the true mass."""
        kv = 1.0 / physical.time_constant
        return self.mx.replace(
            **_scaled_mass(self.mx, physical),
            actuator_gainprm=self.mx.actuator_gainprm.at[:, 0].multiply(kv),
            actuator_biasprm=self.mx.actuator_biasprm.at[:, 2].multiply(kv),
        )


@dataclass(frozen=True, eq=False)
class QuadrotorDynamics:
    """A free rigid body on four lagged rotor thrusts, flown by the onboard velocity controller."""

    drone: DroneConfig
    quad: QuadrotorConfig = field(default_factory=QuadrotorConfig)
    obstacles: Obstacles | None = None
    """Static obstacles in every block (geoms of its world body, contacts on): the drones hit them."""
    name = "quadrotor"

    def __post_init__(self):
        _ = self.mx, self._control  # compiled and put on the device now

    @cached_property
    def mx(self) -> mjx.Model:
        """The one-drone block model, among the obstacles."""
        return quadrotor_block_model(self.drone, self.quad, self.obstacles)[1]

    @cached_property
    def _control(self):
        """The onboard controller: (qpos, qvel, cmd, onboard) -> (rotor thrusts, onboard)."""
        return quadrotor.controller_fn(self.drone, self.quad)

    def init(self, pos: Array, vel: Array) -> tuple[mjx.Data, quadrotor.Onboard]:
        """Level drones at `pos` (robots, dim; planar: at the flight altitude), moving at `vel`, rotors at hover."""
        robots = pos.shape[0]
        height = pos[:, 2:3] if pos.shape[1] == 3 else jnp.full((robots, 1), self.drone.altitude, pos.dtype)
        level = jnp.tile(jnp.array([1.0, 0.0, 0.0, 0.0], pos.dtype), (robots, 1))
        qpos = jnp.concatenate([pos[:, :2], height, level], axis=-1)
        qvel = jnp.zeros((robots, 6), pos.dtype).at[:, : vel.shape[1]].set(vel)
        base = mjx.make_data(self.mx)
        act = jnp.full((4,), quadrotor.hover_thrust(self.drone), pos.dtype)
        data = jax.vmap(lambda q, v: base.replace(qpos=q, qvel=v, act=act, ctrl=act))(qpos, qvel)
        return data, quadrotor.init_onboard(vel, data.act)

    def advance(self, data: mjx.Data, onboard: quadrotor.Onboard, cmd: Array, steps: int, physical: Physical | None = None):
        """`steps` physics steps, the onboard controller computing rotor thrusts before each."""
        mx = self.mx if physical is None else self.model_for(physical)

        def one(carry, _):
            d, ob = carry
            thrusts, ob = self._control(d.qpos, d.qvel, cmd, ob)
            return (jax.vmap(mjx_step, in_axes=(None, 0))(mx, d.replace(ctrl=thrusts)), ob), None

        return jax.lax.scan(one, (data, onboard), None, length=steps)[0]

    def positions(self, data: mjx.Data) -> Array:
        return data.qpos[:, : self.drone.dim]

    def velocities(self, data: mjx.Data) -> Array:
        return data.qvel[:, : self.drone.dim]

    def model_for(self, physical: Physical) -> mjx.Model:
        """The block with a heavier or lighter airframe and slower or faster motors (the controller keeps the nominal
        mass and gains)."""
        dynprm = self.mx.actuator_dynprm.at[:, 0].multiply(physical.time_constant)
        return self.mx.replace(**_scaled_mass(self.mx, physical), actuator_dynprm=dynprm)


@dataclass(frozen=True, eq=False)
class LinearDynamics:
    """The velocity mode's block as the linear map MuJoCo applies per control step (sim/linear.py): the same
    trajectories as VelocityDynamics (tested) at a fraction of the cost, for large swarms; no domain randomisation."""

    drone: DroneConfig
    name = "velocity"

    def __post_init__(self):
        _ = self.linear_map  # identified now

    @cached_property
    def _block(self) -> tuple[mujoco.MjModel, mjx.Model]:
        return physics.drone_block_model(self.drone)

    @cached_property
    def mx(self) -> mjx.Model:
        """The velocity mode's one-drone block model on the device (what the linear map was identified from)."""
        return self._block[1]

    @cached_property
    def linear_map(self) -> linear.LinearMap:
        """The block's exact linear map per control step (sim/linear.py)."""
        return linear.identify(self._block[0], self.drone)

    def init(self, pos: Array, vel: Array) -> tuple[linear.LinearData, tuple]:
        return linear.init(pos, vel, self.drone), ()

    def advance(self, data: linear.LinearData, onboard: tuple, cmd: Array, steps: int, physical: Physical | None = None):
        if physical is not None or steps != self.drone.substeps:
            raise ValueError("the linear engine is one nominal control step: randomised or other step counts need MJX")
        return linear.step(self.linear_map, data, cmd), onboard

    def positions(self, data: linear.LinearData) -> Array:
        return linear.positions(data, self.drone)

    def velocities(self, data: linear.LinearData) -> Array:
        return data.qvel


Dynamics = VelocityDynamics | QuadrotorDynamics | LinearDynamics


def quadrotor_block_model(
    drone: DroneConfig, quad: QuadrotorConfig, obstacles: Obstacles | None = None
) -> tuple[mujoco.MjModel, mjx.Model]:
    """The one-drone block of the quadrotor scene (the drone's home at the origin, among `obstacles`), in MuJoCo C
    and on the device."""
    m = compile_model(1, drone, home=np.zeros((1, 2)), dynamics="quadrotor", quad=quad, obstacles=obstacles)
    return m, mjx.put_model(m, device=jax.local_devices()[0])  # this process's device (physics.drone_block_model)


def dynamics_for(swarm: SwarmConfig, linear_engine: bool = False, obstacles: Obstacles | None = None) -> Dynamics:
    """The dynamics object of a swarm config's physics mode; `linear_engine`: the velocity mode as its exact linear
    map (large swarms; the quadrotor is not linear and keeps MJX). `obstacles` are physical in quadrotor mode only:
    velocity-mode bodies track their commanded velocity through them, and the metrics score it."""
    if swarm.dynamics == "velocity":
        return LinearDynamics(swarm.drone) if linear_engine else VelocityDynamics(swarm.drone)
    if swarm.dynamics == "quadrotor":
        return QuadrotorDynamics(swarm.drone, swarm.quadrotor, obstacles=obstacles)
    raise ValueError(f"unknown dynamics {swarm.dynamics!r}: choose one of {', '.join(DYNAMICS)}")
