"""swarm-sim: MuJoCo/MJX drone swarms with graph convolutional policies trained by graph policy gradients.

Layout (each module owns one thing):
  config      every default, as frozen dataclasses
  mesh        the quadrotor mesh (trimesh)
  scene       MJCF generation for N drones
  sim         MJX stepping (per-drone blocks) and the MuJoCo C reference
  formations  start layouts, goal formations, goal assignment (NumPy, seeded)
  scenarios   scenario samplers in JAX (the training distribution)
  metrics     collisions, separation, distances, the paper's reward
  graph       communication graphs and shift operators
  env         pure reset/step over an EnvState pytree; rollouts
  policy      the GCN policy (Flax), its Gaussian head, go-to-goal
  train       GPG: one jitted update, a host loop for logs and checkpoints
  checkpoint  msgpack checkpoints
  fly         flying a formation and summarising it
  parallel    the world axis sharded over devices (jax.sharding)
  baselines   VPG, PPO and a reactive collision-avoiding controller, for comparison
  evaluate    the experiment matrix behind `swarm-sim eval`
  record      Rerun recordings
  bench       throughput benchmark
  cli         the swarm-sim command
"""

__version__ = "0.1.0"
