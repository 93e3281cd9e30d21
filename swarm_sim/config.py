"""Every default of swarm-sim, in one place: frozen, typed config dataclasses.

Physical defaults are Crazyflie-class (27 g, 92 mm motor-to-motor). Change a
default here and every command, test and recording follows.
"""

from __future__ import annotations

import dataclasses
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
    """Neighbours within this distance (m) contribute to the relative-position channel; its weight falls linearly to 0."""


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
    init_log_std: float = -1.5
    """Initial log standard deviation of the Gaussian head (per action axis): std 0.22 x dv_max = 0.11 m/s per step.
    Exploration is a random walk of the commanded velocity, so this sets how often exploring robots collide: too much
    noise learns to stand still, too little explores nothing (measurements: README, "Training at larger N")."""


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
    operator go stale as robots move, so training sees other inputs than flying (measurements: README)."""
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
    curriculum: tuple[int, ...] = ()
    """Swarm sizes to train on in turn (each for an equal share of the updates, smallest first); empty: `robots`
    throughout. Algorithms whose networks serve any N only (gpg, vpg, gppo)."""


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
    """Robots per step whose k nearest neighbours lie outside their cell block, searched in the 5^dim block around."""
    loners: int = 16
    """Robots per step whose k nearest neighbours lie outside even that block, searched by brute force over all N."""
    partners: int = 8
    """Robots each robot's ever-collided set holds (the sparse `ever_collided`)."""
    step_partners: int = 4
    """Colliding partners a robot's set takes in per step (a robot in more pairs at once is an overflow)."""
    radius_capacity: int = 32
    """Neighbours per robot a radius graph holds."""


@dataclass(frozen=True)
class SwarmConfig:
    """Everything that defines a swarm simulation."""

    drone: DroneConfig = field(default_factory=DroneConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)

    def at_test_time(self) -> SwarmConfig:
        """The swarm every evaluation and flight uses: the graph rebuilt every step, whatever training kept."""
        return dataclasses.replace(self, graph=dataclasses.replace(self.graph, dynamic=True))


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


_DATACLASSES = {
    c.__name__: c
    for c in (
        DroneConfig,
        TaskConfig,
        GraphConfig,
        PolicyConfig,
        TrainConfig,
        VPGConfig,
        PPOConfig,
        GPPOConfig,
        SwarmConfig,
        ScaleConfig,
    )
}
