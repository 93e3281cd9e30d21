"""The task, the graph, the policy, training and the swarm that gathers them: what a checkpoint records."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from swarm_sim.config.airframe import RandomisationConfig
from swarm_sim.config.drone import DYNAMICS, DroneConfig, QuadrotorConfig
from swarm_sim.config.obstacles import MAX_TRAINING_DENSITY, TRAINING_LAYOUTS, ObstacleConfig, SensingConfig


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
    settle_penalty: float = 0.0
    """Per-robot reward: subtracted x speed / v_max on every step a robot ends within epsilon of its goal, so resting
    on the goal pays more than circling it (what a lagging airframe tempts a policy into)."""
    goal_precision: float = 0.0
    """Per-robot reward: subtracted x distance / epsilon on every step a robot ends within epsilon of its goal, so
    resting on the goal itself pays more than resting beside it (where neighbours resting on goals 1 m away push)."""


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
    policies'), or 'inverse' 1/d - 1/sense_radius, where the nearest neighbour dominates the sum as it closes in."""
    closing_velocity: bool = False
    """Add a relative-velocity channel to the observation: sum over graph neighbours of w(d) (v_i - v_j) / v_max, with
    the position channel's weight w, so a robot sees how fast the nearest close in, not only where they are. The GCN
    sees neighbours' velocities otherwise only through S's unweighted differences."""

    def __post_init__(self):
        if self.proximity not in PROXIMITY:
            raise ValueError(f"unknown proximity weighting {self.proximity!r}: choose one of {', '.join(PROXIMITY)}")


PROXIMITY = ("linear", "inverse")
"""GraphConfig.proximity: a neighbour's observation weight 1 - d/R, or 1/d - 1/R."""
GRAPH_KINDS = ("knn", "radius")
"""GraphConfig.kind: the k nearest neighbours, or every robot within a radius."""
SHIFTS = ("laplacian", "adjacency", "random_walk")
"""GraphConfig.shift: the shift operator S (task/graph.py SHIFTS builds each)."""
REWARDS = ("team", "per_robot")
"""TrainConfig.reward (task/rewards.py)."""
TRAINING_SCENARIOS = ("training", "density")
"""TrainConfig.scenario (task/scenarios.py builds each; learn/agents/common.py scenario_fn picks one)."""
FORMATIONS = ("line", "arrowhead", "circle", "figure8", "grid", "swap", "random")
"""The goal formations a flight flies to by name (task/formations.py builds each; `fly` also takes a file)."""
STARTS = ("random", "line", "circle")
"""The start layouts of a flight (task/formations.py)."""


@dataclass(frozen=True)
class PolicyConfig:
    """Architecture of the GCN policy."""

    hops: int = 2
    """K: taps of every graph filter (S^0 .. S^(K-1))."""
    hidden: tuple[int, ...] = (32, 32)
    """Widths of the hidden graph-filter layers."""
    activation: str = "tanh"
    """Nonlinearity after each hidden graph filter: 'tanh' or 'relu'."""
    odd: bool = False
    """Make the actor's mean odd in its observation: (f(x) - f(-x)) / 2. Every feature is a vector (goal offset,
    velocity, neighbour offsets), so -x is the same situation point-reflected (in the plane: turned by 180 degrees),
    a symmetry of the planar task, and the action turns with it. The learned biases cancel: a robot at rest at its
    goal with no neighbour within sense_radius commands exactly 0 and stops on its goal instead of where a bias
    balances the goal pull. Costs a second pass of the filters."""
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
    worlds tighter, so crossings meet the crowds that long flights at 256+ robots meet in their middle."""
    curriculum: tuple[int, ...] = ()
    """Swarm sizes to train on in turn (each for an equal share of the updates, smallest first); empty: `robots`
    throughout. Algorithms whose networks serve any N only (gpg, vpg, gppo)."""
    randomise: RandomisationConfig = field(default_factory=RandomisationConfig)
    """Domain randomisation of the training worlds (none by default; evaluations never randomise)."""
    shield: bool = False
    """Train with the safety layer (task/shield.py, ShieldConfig's defaults) on every command, so the policy learns to
    fly with its filter; the checkpoint's policy then flies with it wherever it flies (`fly`, `eval`)."""
    obstacles: str = "none"
    """Training worlds fly empty ('none') or among a 'forest' drawn per episode from the world's key
    (task/obstacle_draws.py); touching a tree counts in the reward as a collision does."""
    obstacle_density: float = ObstacleConfig.density
    """obstacles='forest': the share of the area the trees cover (in expectation), when obstacle_curriculum is empty."""
    obstacle_curriculum: tuple[float, ...] = ()
    """obstacles='forest': forest densities to train on in turn (an equal share of the updates each, in the order
    given; gppo); the evaluations fly the last. Empty: obstacle_density throughout."""
    init_from: str = ""
    """A checkpoint of the same algorithm and network whose parameters the run starts from (a fine-tune: the optimiser,
    the schedules and the training key start afresh from these settings); '': parameters drawn from the seed."""

    def __post_init__(self):
        if self.obstacles not in TRAINING_LAYOUTS:
            raise ValueError(f"unknown training obstacles {self.obstacles!r}: choose one of {', '.join(TRAINING_LAYOUTS)}")
        if not all(0.0 <= d <= MAX_TRAINING_DENSITY for d in (self.obstacle_density, *self.obstacle_curriculum)):
            raise ValueError(f"training forest densities must be from 0 to {MAX_TRAINING_DENSITY:g}")

    @property
    def obstacle_densities(self) -> tuple[float, ...]:
        """The forest density of each stage of the run (one stage without a curriculum); () without obstacles."""
        if self.obstacles == "none":
            return ()
        return tuple(self.obstacle_curriculum) or (self.obstacle_density,)


MAX_COMMAND_HISTORY = 8
"""Most commands a robot may observe of its own (SwarmConfig.command_history)."""


@dataclass(frozen=True)
class SwarmConfig:
    """Everything that defines a swarm simulation."""

    drone: DroneConfig = field(default_factory=DroneConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    dynamics: str = "velocity"
    """The physics under the policy (DYNAMICS)."""
    quadrotor: QuadrotorConfig = field(default_factory=QuadrotorConfig)
    """The airframe and onboard controller of dynamics='quadrotor' (unused by 'velocity')."""
    command_history: int = 0
    """How many of its own last commanded velocities a robot observes (/ v_max, newest first): what a delayed or
    lagging airframe has yet to act on. 0: none."""
    sensing: SensingConfig = field(default_factory=SensingConfig)
    """What a robot observes of obstacles, appended to its observation (none by default)."""

    def __post_init__(self):
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {self.dynamics!r}: choose one of {', '.join(DYNAMICS)}")
        if not 0 <= self.command_history <= MAX_COMMAND_HISTORY:
            raise ValueError(f"command_history takes 0 to {MAX_COMMAND_HISTORY} commands, got {self.command_history}")

    @property
    def obs_dim(self) -> int:
        """Width of a robot's observation (task/env.py `observe`): goal offset, velocity and neighbour offsets, plus
        neighbours' relative velocities with graph.closing_velocity and the last command_history commands; `dim`
        numbers each; then the obstacle sensing's features (SensingConfig.width)."""
        own = ((4 if self.graph.closing_velocity else 3) + self.command_history) * self.drone.dim
        return own + self.sensing.width(self.drone.dim)

    def with_dynamics(self, dynamics: str | None) -> SwarmConfig:
        """This swarm flown with another physics mode (None keeps its own)."""
        return self if dynamics is None or dynamics == self.dynamics else dataclasses.replace(self, dynamics=dynamics)

    def at_test_time(self) -> SwarmConfig:
        """The swarm every evaluation and flight uses: the graph rebuilt every step, whatever training kept."""
        return dataclasses.replace(self, graph=dataclasses.replace(self.graph, dynamic=True))
