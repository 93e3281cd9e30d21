"""The formation-flying task over the physics: scenarios, the graph, metrics and the pure environment.

formations  start layouts, goal formations, goal files and goal assignment (NumPy, seeded)
scenarios   scenario samplers in JAX (the training distribution; fixed scenarios for flights)
metrics     collisions, separation, distances to goals, per-robot status, the paper's reward
graph       communication graphs and shift operators
airframe    the command path to the physics per world: latency, gain, a second-order stage, physics scales, sensor
            noise; fixed (flights, the robustness suite) or drawn per world (domain randomisation of training)
env         pure reset/step/observe over an EnvState pytree for one world
"""
