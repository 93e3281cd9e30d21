"""The quadrotor's onboard controller (pure JAX): a commanded velocity in, four rotor thrusts out, every physics step.

The cascade, for every drone at once (arrays with a leading robots axis; written with elementwise formulas rather
than per-drone 3x3 matrix products, which XLA runs slowly on the CPU):

  1. velocity   a first-order reference model of the command (time constant `reference_tau`, the velocity mode's
                tau) gives a reference velocity and its acceleration, fed forward; the feedback compares the
                velocity with the reference lagged by `feedback_lag` (about the inner loops' response time: what the
                airframe can have reached), so feedforward and feedback don't add up to an overshoot. Desired
                acceleration = feedforward + velocity_gain x (lagged reference - velocity), horizontally capped at
                g tan(max_tilt).
                Vertically a PI loop on the vertical velocity, whose reference in planar mode comes from the
                altitude error: the drone holds its altitude while the policy flies it in the plane.
  2. thrust     the thrust vector m (a + g z): its direction is the desired body z axis, its projection on the
                current body z axis the collective thrust (m is the nominal mass: the controller knows no better).
  3. attitude   desired attitude = that z axis with zero yaw; the attitude error e_R = vee(R_d^T R - R^T R_d) / 2
                (Lee, Leok and McClamroch 2010) gives body-rate commands -k e_R.
  4. rates      torque = inertia x rate_gain x (rate command - rate) - lag_feedback x torque the rotors are producing
                (by the controller's own model of the motor lag, nominal time constant) + omega x (inertia omega).
                Feeding back the lagging actuator state is a lead on the loop: at 50 Hz it allows about twice the
                rate gain for the same stability margin, up to twice the nominal motor lag (docs/quadrotor.md).
  5. mixer      the inverse of the rotor geometry turns (thrust, torques) into four rotor thrusts, clipped to the
                motor range; MuJoCo's actuators then lag them by the true motor time constant.

State kept between steps (`Onboard`): the reference and lagged reference velocities, the vertical integrator and the
modelled rotor thrusts.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_sim.config import DroneConfig, QuadrotorConfig
from swarm_sim.core.types import Array
from swarm_sim.sim.scene import rotor_layout

GRAVITY = 9.81  # m/s^2, MuJoCo's default gravity in the generated scenes
INTEGRATOR_LIMIT = 2.0  # m/s: bound of the vertical integrator (anti-windup), 1.4 g of acceleration at the default gain


@struct.dataclass
class Onboard:
    """The controller's memory, per drone."""

    reference: Array  # (robots, dim) reference velocity: the command through the first-order reference model
    integral: Array  # (robots,) integral of the vertical velocity error, m
    rotors: Array  # (robots, 4) rotor thrusts (N) by the controller's model of the motor lag
    expected: Array  # (robots, dim) the velocity the airframe should have now: the reference lagged by the inner loops


def wrench_matrix(drone: DroneConfig, quad: QuadrotorConfig) -> np.ndarray:
    """(4, 4) matrix from the four rotor thrusts to (collective thrust, roll, pitch, yaw torque) in the body frame."""
    hubs, spin = rotor_layout(drone.arm_length)
    # rotor k at (x, y) pushing f along body z: torque (y f, -x f, spin c f)
    return np.stack([np.ones(4), hubs[:, 1], -hubs[:, 0], spin * quad.torque_per_thrust])


def hover_thrust(drone: DroneConfig) -> float:
    """Thrust of each rotor (N) that holds the nominal mass."""
    return drone.mass * GRAVITY / 4


def init_onboard(vel: Array, rotors: Array) -> Onboard:
    """Controller state for drones flying at velocities `vel` (robots, dim) on rotor thrusts `rotors` (robots, 4)."""
    return Onboard(reference=vel, integral=jnp.zeros(vel.shape[:1], vel.dtype), rotors=rotors, expected=vel)


def body_axes(quat: Array) -> tuple[Array, Array, Array]:
    """Columns of the rotation matrix (body x, y, z axes in the world), each (robots, 3), of quaternions (w, x, y, z)."""
    w, x, y, z = (quat[:, i] for i in range(4))
    b1 = jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=-1)
    b2 = jnp.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=-1)
    b3 = jnp.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return b1, b2, b3


def tilt_deg(quat: Array) -> Array:
    """Angle (deg) between each body z axis and the vertical."""
    return jnp.degrees(jnp.arccos(jnp.clip(body_axes(quat)[2][:, 2], -1.0, 1.0)))


def _dot(a: Array, b: Array) -> Array:
    return jnp.sum(a * b, axis=-1)


def _cross(a: Array, b: Array) -> Array:
    return jnp.stack(
        [a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2], a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]],
        axis=-1,
    )


def controller_fn(drone: DroneConfig, quad: QuadrotorConfig) -> Callable[[Array, Array, Array, Onboard], tuple[Array, Onboard]]:
    """(qpos (R, 7), qvel (R, 6), commanded velocity (R, dim), Onboard) -> (rotor thrusts (R, 4), next Onboard).

    qpos/qvel are a free joint's: world position and quaternion, world linear velocity and body angular velocity.
    """
    dt = drone.physics_dt
    tau_ref = drone.tau if quad.reference_tau is None else quad.reference_tau
    follow = 1.0 - math.exp(-dt / tau_ref) if tau_ref > 0 else 1.0  # exact step of the first-order reference model
    motor_follow = 1.0 - math.exp(-dt / quad.motor_tau)  # MuJoCo's filterexact step of the nominal motor lag
    lag_follow = 1.0 - math.exp(-dt / quad.feedback_lag) if quad.feedback_lag > 0 else 1.0
    gains = jnp.array([quad.velocity_gain, quad.velocity_gain, quad.vertical_gain])
    a_max = GRAVITY * math.tan(math.radians(quad.max_tilt_deg))
    inertia = jnp.asarray(quad.inertia, jnp.float32)
    rate_gains = jnp.array([quad.attitude_gain, quad.attitude_gain, quad.yaw_gain])
    wrench = wrench_matrix(drone, quad)
    mix, torque_of_rotors = jnp.asarray(np.linalg.inv(wrench).T, jnp.float32), jnp.asarray(wrench[1:].T, jnp.float32)

    def control(qpos: Array, qvel: Array, cmd: Array, onboard: Onboard) -> tuple[Array, Onboard]:
        feedforward = (cmd - onboard.reference) / tau_ref if tau_ref > 0 else jnp.zeros_like(cmd)
        reference = onboard.reference if tau_ref > 0 else cmd
        tracked = onboard.expected if quad.feedback_lag > 0 else reference
        v_ref, a_ff = _vertical_reference(drone, quad, qpos, tracked, feedforward)
        error = v_ref - qvel[:, :3]
        integral = jnp.clip(onboard.integral + error[:, 2] * dt, -INTEGRATOR_LIMIT, INTEGRATOR_LIMIT)
        accel = a_ff + gains * error + jnp.zeros_like(error).at[:, 2].set(quad.vertical_integral_gain * integral)
        accel = _limit_acceleration(accel, a_max)
        force = drone.mass * (accel + jnp.array([0.0, 0.0, GRAVITY]))
        axes = body_axes(qpos[:, 3:7])
        thrust = jnp.clip(_dot(force, axes[2]), 0.0, 4 * quad.rotor_thrust_max)
        rate_cmd = -rate_gains * _attitude_error(force, axes)
        omega = qvel[:, 3:6]
        lagging = onboard.rotors @ torque_of_rotors  # the torque the rotors produce now, by the motor model
        torque = inertia * quad.rate_gain * (rate_cmd - omega) - quad.lag_feedback * lagging + _cross(omega, inertia * omega)
        rotors = jnp.clip(jnp.concatenate([thrust[:, None], torque], axis=-1) @ mix, 0.0, quad.rotor_thrust_max)
        nxt = Onboard(
            reference=reference + follow * (cmd - reference),
            integral=integral,
            rotors=onboard.rotors + motor_follow * (rotors - onboard.rotors),
            expected=onboard.expected + lag_follow * (reference - onboard.expected),
        )
        return rotors, nxt

    return control


def _vertical_reference(drone: DroneConfig, quad: QuadrotorConfig, qpos: Array, reference: Array, feedforward: Array):
    """(velocity reference (R, 3), feedforward acceleration (R, 3)): planar mode holds the altitude with a P loop."""
    if not drone.planar:
        return reference, feedforward
    vz = jnp.clip(quad.altitude_gain * (drone.altitude - qpos[:, 2]), -drone.v_max, drone.v_max)
    zeros = jnp.zeros_like(vz)[:, None]
    return jnp.concatenate([reference, vz[:, None]], axis=-1), jnp.concatenate([feedforward, zeros], axis=-1)


def _limit_acceleration(accel: Array, a_max: float) -> Array:
    """Horizontal acceleration scaled down to at most a_max (the tilt limit); vertical within +-g/2 (never free fall)."""
    horizontal = accel[:, :2]
    norm = jnp.sqrt(jnp.sum(horizontal * horizontal, axis=-1, keepdims=True))
    horizontal = horizontal * jnp.minimum(1.0, a_max / jnp.maximum(norm, 1e-9))
    vertical = jnp.clip(accel[:, 2:], -GRAVITY / 2, GRAVITY / 2)
    return jnp.concatenate([horizontal, vertical], axis=-1)


def _attitude_error(force: Array, axes: tuple[Array, Array, Array]) -> Array:
    """e_R (R, 3) in the body frame, between the current axes and the desired attitude: body z along `force`, yaw 0."""
    d3 = force / jnp.sqrt(jnp.sum(force * force, axis=-1, keepdims=True))
    # d2 = (d3 x world x) / |.|, d1 = d2 x d3: the desired frame with its x axis in the world's x-z plane
    n = jnp.sqrt(d3[:, 1] ** 2 + d3[:, 2] ** 2)
    d2 = jnp.stack([jnp.zeros_like(n), d3[:, 2] / n, -d3[:, 1] / n], axis=-1)
    d1 = jnp.stack([n, -d3[:, 1] * d3[:, 0] / n, -d3[:, 2] * d3[:, 0] / n], axis=-1)
    b1, b2, b3 = axes
    return 0.5 * jnp.stack([_dot(d3, b2) - _dot(d2, b3), _dot(d1, b3) - _dot(d3, b1), _dot(d2, b1) - _dot(d1, b2)], axis=-1)
