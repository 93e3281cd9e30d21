"""Physics: the quadrotor mesh, MJCF scenes of N drones, and MJX stepping with the MuJoCo C reference.

The bottom layer: it knows drones and MuJoCo, nothing about goals, graphs or learning.
  mesh     the quadrotor mesh (trimesh), written to assets/
  scene      MJCF generation for N drones: velocity actuators (gravcomp, planar or 3-D) or rigid-body quadrotors
             on four rotor actuators
  physics    per-drone MJX blocks, the whole-scene MJX model (benchmark) and the MuJoCo C references
  quadrotor  the quadrotor's onboard controller (pure JAX): commanded velocity -> rotor thrusts
  dynamics   the physics mode an env is built with: VelocityDynamics or QuadrotorDynamics, one interface
"""
