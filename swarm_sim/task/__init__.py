"""The formation-flying task over the physics: scenarios, the graph, metrics and the pure environment.

formations  start layouts, goal formations, goal files and goal assignment (NumPy, seeded)
scenarios   scenario samplers in JAX (the training distribution; fixed scenarios for flights)
metrics     collisions, separation, distances to goals, per-robot status, the paper's reward
graph       communication graphs and shift operators
randomise   domain randomisation of a training env's worlds (physics scales, command latency, observation noise)
env         pure reset/step/observe over an EnvState pytree for one world
"""
