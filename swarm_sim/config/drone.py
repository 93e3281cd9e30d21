"""The vehicle: a drone's physical parameters and the simulation clock (both physics modes), the physics modes, and
the rigid-body quadrotor's airframe and onboard controller."""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class DroneConfig:
    """Physical parameters of one quadrotor and of the simulation clock."""

    mass: float = 0.027
    """Body mass in kg (Crazyflie 2.1 with battery)."""
    arm_length: float = 0.046
    """Centre-to-rotor distance in m (92 mm motor-to-motor diagonal)."""
    collision_radius: float = 0.08
    """Radius in m of the sphere used as the drone's collision shape."""
    tau: float = 0.135
    """Time constant in s of the velocity actuator: kv = mass / tau."""
    v_max: float = 1.0
    """Commanded velocities are clipped to [-v_max, v_max] m/s per axis (the paper's AirSim setting)."""
    dv_max: float = 0.5
    """Largest change of commanded velocity per control step, m/s; actions in [-1, 1] are scaled by it."""
    physics_dt: float = 0.02
    """MuJoCo timestep in s (Euler integrator)."""
    substeps: int = 5
    """Physics steps per control step: the control period is physics_dt * substeps (0.1 s, 10 Hz)."""
    altitude: float = 1.0
    """Flight altitude in m; planar mode keeps every drone at this height."""
    planar: bool = True
    """Planar mode (the paper's setting): x and y are actuated, the height is fixed. False: x, y and z."""

    @property
    def kv(self) -> float:
        return self.mass / self.tau

    @property
    def control_dt(self) -> float:
        return self.physics_dt * self.substeps

    @property
    def dim(self) -> int:
        """Number of actuated translational axes (2 planar, 3 in 3-D)."""
        return 2 if self.planar else 3

    @property
    def physics_hz(self) -> float:
        return 1.0 / self.physics_dt

    def at_rate(self, physics_hz: float) -> DroneConfig:
        """The same drone and control period with physics (and the quadrotor's onboard loops, which run every physics
        step) at `physics_hz`; it must be a whole multiple of the control rate."""
        substeps = round(physics_hz * self.control_dt)
        if substeps < 1 or abs(substeps / self.control_dt - physics_hz) > 1e-6 * physics_hz:
            rate = 1.0 / self.control_dt
            raise ValueError(f"a physics rate of {physics_hz:g} Hz is not a whole multiple of the {rate:g} Hz control rate")
        return replace(self, physics_dt=self.control_dt / substeps, substeps=substeps)


DYNAMICS = ("velocity", "quadrotor")
"""The physics under the policy: 'velocity' (a body on slide joints whose velocity an actuator tracks with time
constant tau) or 'quadrotor' (a free rigid body lifted by four rotors, flown by an onboard velocity controller)."""


@dataclass(frozen=True)
class QuadrotorConfig:
    """The rigid-body quadrotor of `--dynamics quadrotor` and its onboard controller (DroneConfig gives the mass,
    arm length, clock, altitude and velocity limits of both modes).

    Airframe sources: mass 27 g (Bitcraze's Crazyflie 2.1 specification, with battery); inertia from Förster,
    "System Identification of the Crazyflie 2.0 Nano Quadrocopter", BSc thesis, ETH Zurich 2015 (the values
    gym-pybullet-drones' cf2x.urdf rounds to 1.4e-5, 1.4e-5, 2.17e-5); arm length, thrust curve and torque-to-thrust
    ratio from the Crazyflie firmware (bitcraze/crazyflie-firmware, power_distribution_quadrotor.c: armLength 0.046,
    thrust = 0.091492681 pwm^2 + 0.067673604 pwm per rotor, thrustToTorque 0.005964552, after Förster). The motor
    time constant is an assumption (see `motor_tau`).

    The controller runs every physics step (DroneConfig.physics_dt: 50 Hz by default, 5x the policy's rate): a
    cascade velocity -> thrust vector (tilt and collective thrust) -> attitude error -> body rates -> torques ->
    four rotor thrusts (the inverse of the rotor geometry). Its gains were tuned for 50 Hz with motor lags up to
    2 x motor_tau; docs/quadrotor.md has the step response and tilt they give.
    """

    inertia: tuple[float, float, float] = (1.395e-5, 1.436e-5, 2.173e-5)
    """Principal moments of inertia (kg m^2) about body x, y, z (Förster 2015)."""
    rotor_thrust_max: float = 0.159
    """Largest thrust of one rotor (N): the firmware's thrust curve at full PWM, 0.0915 + 0.0677. Four give
    2.4 x the weight of 27 g."""
    torque_per_thrust: float = 0.005964552
    """Yaw (drag) torque of a rotor per newton of its thrust (m), alternating in sign around the frame (firmware)."""
    motor_tau: float = 0.03
    """Time constant (s) of each rotor's first-order thrust lag (MuJoCo `filterexact` actuator dynamics). Assumed: no
    identified value for the Crazyflie 2.1 was at hand; RLtools' multirotor randomisation (Eschmann et al., "Learning
    to Fly in Seconds", 2024) spans 0.03-0.10 s. The controller stays stable to 2 x this value (tested)."""
    velocity_gain: float = 3.0
    """Horizontal velocity loop (1/s): desired acceleration = velocity_gain x (lagged reference - velocity), plus the
    feedforward of the reference model (`reference_tau`, `feedback_lag`)."""
    reference_tau: float | None = None
    """The onboard controller tracks a first-order reference model of the command with this time constant (s), and
    feeds its acceleration forward: the airframe then follows the velocity mode's response as closely as tilt and
    thrust limits allow. None: the velocity mode's DroneConfig.tau (0.135 s); 0 tracks the raw command without
    feedforward."""
    feedback_lag: float = 0.08
    """The velocity feedback compares with the reference lagged by this time constant (s), about the inner loops'
    response time, so feedforward and feedback don't add up to an overshoot. 0 compares with the reference itself."""
    max_tilt_deg: float = 30.0
    """Largest commanded tilt (deg): horizontal acceleration is capped at g tan(max_tilt)."""
    vertical_gain: float = 5.0
    """Vertical velocity loop (1/s)."""
    vertical_integral_gain: float = 4.0
    """Integral gain (1/s^2) of the vertical velocity loop: holds altitude when the true mass differs from the
    controller's (domain randomisation)."""
    altitude_gain: float = 3.0
    """Planar mode: vertical velocity reference = altitude_gain x altitude error (1/s), clipped to v_max."""
    attitude_gain: float = 8.0
    """Attitude loop (1/s): commanded roll/pitch rate = -attitude_gain x attitude error."""
    yaw_gain: float = 3.0
    """Yaw loop (1/s): commanded yaw rate = -yaw_gain x yaw error (the commanded yaw is 0)."""
    rate_gain: float = 24.0
    """Body-rate loop (1/s): torque = inertia x rate_gain x rate error - lag_feedback x modelled rotor torque."""
    lag_feedback: float = 0.75
    """Share of the torque the rotors are producing (by the controller's model of their lag) subtracted from the
    torque command: a lead that lets the 50 Hz rate loop run twice as fast with the same margin. 0 turns it off."""
