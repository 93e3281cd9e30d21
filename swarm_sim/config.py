"""Every default of swarm-sim, in one place: frozen, typed config dataclasses.

Physical defaults are Crazyflie-class (27 g, 92 mm motor-to-motor); the rigid-body quadrotor's airframe numbers
(QuadrotorConfig) are the Crazyflie 2.x's, with their sources. Change a default here and every command, test and
recording follows.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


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


@dataclass(frozen=True)
class RandomisationConfig:
    """Domain randomisation of a training env (off by default; evaluations and flights never randomise).

    Drawn per world at every reset, from the world's reset key: the true mass (the onboard controller keeps the
    nominal one) and the actuator time constant, a command latency, and noise on what the policy observes.
    """

    mass: float = 0.0
    """Relative half-range: the mass (and inertia) is nominal x U(1 - mass, 1 + mass). Below 1."""
    time_constant: float = 0.0
    """Relative half-range of the actuator time constant: tau of the velocity mode, motor_tau of the quadrotor.
    Below 1."""
    latency: int = 0
    """Largest command latency in control steps (0-2): a world applies the command issued L steps earlier, L drawn
    uniformly from 0..latency."""
    position_noise: float = 0.0
    """Standard deviation (m) of Gaussian noise on every position the policy observes (fresh every step)."""
    velocity_noise: float = 0.0
    """Standard deviation (m/s) of Gaussian noise on every velocity the policy observes."""

    def __post_init__(self):
        if not (0.0 <= self.mass < 1.0 and 0.0 <= self.time_constant < 1.0):
            raise ValueError(f"randomised mass and time constant take half-ranges in [0, 1): {self.mass}, {self.time_constant}")
        if self.latency not in (0, 1, 2):
            raise ValueError(f"command latency must be 0, 1 or 2 control steps, got {self.latency}")
        if not all(math.isfinite(v) and v >= 0.0 for v in (self.position_noise, self.velocity_noise)):
            raise ValueError("observation noise must be a finite non-negative number")

    @property
    def physical(self) -> bool:
        """Are the physics randomised (mass or time constant)?"""
        return self.mass > 0 or self.time_constant > 0

    @property
    def enabled(self) -> bool:
        return self.physical or self.latency > 0 or self.position_noise > 0 or self.velocity_noise > 0


@dataclass(frozen=True)
class TaskConfig:
    """The formation-flying task: reward, collision and success thresholds."""

    delta: float = 0.3
    """Two robots closer than this (m, centre to centre) are in collision."""
    epsilon: float = 0.2
    """A robot within this distance (m) of its goal is at its goal."""
    beta: float = 100.0
    """Reward on a step with any collision is -beta; keep it above N x the largest goal distance in training."""
    goal_clip: float = 2.0
    """Goal offsets longer than this (m) are scaled down to it in the observation, so far goals look like training goals."""
    collision_penalty: float = 5.0
    """Per-robot reward (task/rewards.py): subtracted on every step a robot is closer than delta to another; five
    steps of full-speed progress, so no shortcut through a neighbour pays."""
    goal_bonus: float = 0.2
    """Per-robot reward: added on every step a robot ends within epsilon of its goal, so staying there pays."""


@dataclass(frozen=True)
class GraphConfig:
    """How the communication graph and its shift operator are built."""

    kind: str = "knn"
    """'knn' (k nearest neighbours, symmetrised) or 'radius' (all robots within `radius`)."""
    k: int = 2
    """Neighbours per robot for kind='knn' (capped at N - 1)."""
    radius: float = 3.0
    """Connection radius in m for kind='radius'."""
    shift: str = "laplacian"
    """Shift operator: 'laplacian' (I - D^-1/2 A D^-1/2, the paper's), 'adjacency' or 'random_walk' (D^-1 A)."""
    dynamic: bool = True
    """Rebuild the graph every step (True) or keep the graph of the first step (False, the paper's training choice)."""
    sense_radius: float = 1.5
    """Neighbours within this distance (m) contribute to the relative-position channel (weighted by `proximity`)."""
    proximity: str = "linear"
    """Weight of a neighbour at distance d in that channel (PROXIMITY): 'linear' 1 - d / sense_radius (the shipped
    policies'), or 'inverse' 1/d - 1/sense_radius, where the nearest neighbour dominates the sum as it closes in.
    Checkpoints written before this field existed used 'linear' and load so."""
    closing_velocity: bool = False
    """Add a relative-velocity channel to the observation: sum over graph neighbours of w(d) (v_i - v_j) / v_max, with
    the position channel's weight w, so a robot sees how fast the nearest close in, not only where they are. The GCN
    sees neighbours' velocities otherwise only through S's unweighted differences. Checkpoints written before this
    field existed had no such channel and load so."""

    def __post_init__(self):
        if self.proximity not in PROXIMITY:
            raise ValueError(f"unknown proximity weighting {self.proximity!r}: choose one of {', '.join(PROXIMITY)}")


PROXIMITY = ("linear", "inverse")


@dataclass(frozen=True)
class PolicyConfig:
    """Architecture of the GCN policy."""

    hops: int = 2
    """K: taps of every graph filter (S^0 .. S^(K-1))."""
    hidden: tuple[int, ...] = (32, 32)
    """Widths of the hidden graph-filter layers."""
    activation: str = "tanh"
    """Nonlinearity after each hidden graph filter: 'tanh' or 'relu'. Checkpoints written before this field existed
    used tanh and load as tanh."""
    odd: bool = False
    """Make the actor's mean odd in its observation: (f(x) - f(-x)) / 2. Every feature is a vector (goal offset,
    velocity, neighbour offsets), so -x is the same situation point-reflected (in the plane: turned by 180 degrees),
    a symmetry of the planar task, and the action turns with it. The learned biases cancel: a robot at rest at its
    goal with no neighbour within sense_radius commands exactly 0 and stops on its goal instead of where a bias
    balances the goal pull. Costs a second pass of the filters. Checkpoints written before this field existed load as False."""
    init_log_std: float = -1.5
    """Initial log standard deviation of the Gaussian head (per action axis): std 0.22 x dv_max = 0.11 m/s per step.
    Exploration is a random walk of the commanded velocity, so this sets how often exploring robots collide: too much
    noise learns to stand still, too little explores nothing (measurements: docs/results.md, "Training at larger N")."""


@dataclass(frozen=True)
class TrainConfig:
    """GPG training settings."""

    robots: int = 3
    """Robots per training world."""
    worlds: int = 256
    """Parallel MJX worlds per update."""
    updates: int = 400
    """Policy updates."""
    horizon: int = 100
    """Control steps per training episode."""
    lr: float = 3e-3
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount for reward-to-go."""
    seed: int = 0
    """Seed of every random draw in training."""
    eval_every: int = 25
    """Updates between evaluations (mean action, fresh seeded scenarios)."""
    eval_episodes: int = 100
    """Episodes in each evaluation."""
    static_graph: bool = False
    """Keep each world's first graph through the episode while training (True, the paper's choice) or rebuild it every
    step (False), as every evaluation and flight does. With a static graph the neighbour channel and the shift
    operator go stale as robots move, so training sees other inputs than flying (measurements: docs/results.md)."""
    swap_fraction: float = 0.5
    """Share of training worlds that are antipodal swaps (the rest fly to a permuted line of goals)."""
    collision_margin: float = 0.2
    """While training, robots closer than delta + margin count as colliding (reward -beta), so the policy keeps a buffer;
    evaluations and every reported metric use delta itself."""
    reward: str = "team"
    """Training reward (task/rewards.py): 'team', the paper's centralised reward, or 'per_robot', each robot's own
    progress, collision penalty and goal bonus."""
    scenario: str = "training"
    """Training scenarios (task/scenarios.py): 'training' (swaps and lines of goals, the paper-style set) or 'density'
    (jittered-grid starts and goals at 4 m^2 per robot with crossing paths, plus swaps: the density flights fly at)."""
    area_per_robot: float = 4.0
    """Scenario 'density' only: m^2 per robot of its grid layouts (the density flights fly at 4). Less packs the training
    worlds tighter, so crossings meet the crowds that long flights at 256+ robots meet in their middle. Checkpoints
    written before this field existed trained at 4 and load so."""
    curriculum: tuple[int, ...] = ()
    """Swarm sizes to train on in turn (each for an equal share of the updates, smallest first); empty: `robots`
    throughout. Algorithms whose networks serve any N only (gpg, vpg, gppo)."""
    randomise: RandomisationConfig = field(default_factory=RandomisationConfig)
    """Domain randomisation of the training worlds (none by default; evaluations never randomise). Checkpoints written
    before this field existed trained without it and load so."""


@dataclass(frozen=True)
class SwarmConfig:
    """Everything that defines a swarm simulation."""

    drone: DroneConfig = field(default_factory=DroneConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    dynamics: str = "velocity"
    """The physics under the policy (DYNAMICS). Checkpoints written before this field existed flew 'velocity' and load so."""
    quadrotor: QuadrotorConfig = field(default_factory=QuadrotorConfig)
    """The airframe and onboard controller of dynamics='quadrotor' (unused by 'velocity')."""

    def __post_init__(self):
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {self.dynamics!r}: choose one of {', '.join(DYNAMICS)}")

    @property
    def obs_dim(self) -> int:
        """Width of a robot's observation (task/env.py `observe`): goal offset, velocity and neighbour offsets, plus
        neighbours' relative velocities with graph.closing_velocity; `dim` numbers each."""
        return (4 if self.graph.closing_velocity else 3) * self.drone.dim

    def with_dynamics(self, dynamics: str | None) -> SwarmConfig:
        """This swarm flown with another physics mode (None keeps its own)."""
        return self if dynamics is None or dynamics == self.dynamics else dataclasses.replace(self, dynamics=dynamics)

    def at_test_time(self) -> SwarmConfig:
        """The swarm every evaluation and flight uses: the graph rebuilt every step, whatever training kept."""
        return dataclasses.replace(self, graph=dataclasses.replace(self.graph, dynamic=True))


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


def to_dict(cfg) -> dict:
    """A JSON-ready dict of a config dataclass (tuples become lists)."""
    return dataclasses.asdict(cfg)


def from_dict(cls, data: dict):
    """Rebuild a (possibly nested) config dataclass from `to_dict` output; unknown keys, or a value of the wrong type
    (a string for a number, a number for a list, null for a section), are a ValueError."""
    if not isinstance(data, dict):
        raise ValueError(f"{cls.__name__} should be a map of fields, not {type(data).__name__}")
    kwargs = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key not in fields:
            raise ValueError(f"unknown field {key!r} for {cls.__name__}")
        ftype = fields[key].type
        ftype = ftype if isinstance(ftype, str) else getattr(ftype, "__name__", str(ftype))
        sub = _DATACLASSES.get(ftype)
        kwargs[key] = from_dict(sub, value) if sub is not None else _typed(f"{cls.__name__}.{key}", ftype, value)
    return cls(**kwargs)


def _typed(name: str, ftype: str, value):
    """`value` if it has the field's type (an int is a float too; tuples arrive as lists), else a ValueError."""
    import math

    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    checks = {
        "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "float": number,
        "bool": lambda v: isinstance(v, bool),
        "str": lambda v: isinstance(v, str),
        "tuple[int, ...]": lambda v: (
            isinstance(v, (list, tuple)) and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
        ),
    }
    if ftype in checks and not checks[ftype](value):
        raise ValueError(f"{name} should be {ftype}, not {value!r}"[:200])
    return tuple(value) if isinstance(value, list) else value


# the sections nested in other configs (the algorithms' own, in agent_config.py, are never nested)
_DATACLASSES = {
    c.__name__: c
    for c in (DroneConfig, TaskConfig, GraphConfig, PolicyConfig, TrainConfig, SwarmConfig, QuadrotorConfig, RandomisationConfig)
}
