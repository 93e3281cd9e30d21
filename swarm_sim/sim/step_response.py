"""The quadrotor's response to a commanded velocity step: one drone hovering at rest, commanded `step` m/s along x
and held there, flown by its onboard controller at the physics rate of `drone` (the onboard loops run every physics
step). tools/measure/quadrotor_response.py prints the table of docs/quadrotor.md from it; the tests compare physics rates."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.config import DroneConfig, QuadrotorConfig
from swarm_sim.sim import quadrotor
from swarm_sim.sim.dynamics import Physical, QuadrotorDynamics


def step_response(
    step: float,
    drone: DroneConfig = DroneConfig(),
    quad: QuadrotorConfig = QuadrotorConfig(),
    mass: float = 1.0,
    motor: float = 1.0,
    seconds: float = 3.0,
) -> dict[str, float]:
    """Numbers of one step (`mass`, `motor`: scales of the true mass and rotor time constant, which the controller
    does not know): seconds to 10% (delay), to 63% and from 10% to 90% of the step; overshoot, error over the last
    second and RMS distance from the velocity mode's 1 - exp(-t / tau) as shares of the step; largest tilt (deg);
    largest altitude sag (m)."""
    dyn = QuadrotorDynamics(drone, quad)
    data, onboard = dyn.init(jnp.zeros((1, 2)), jnp.zeros((1, 2)))
    cmd = jnp.array([[step, 0.0]])
    physical = Physical(mass=jnp.float32(mass), time_constant=jnp.float32(motor))
    steps = int(round(seconds / drone.physics_dt))

    @jax.jit
    def run(data, onboard):
        def body(carry, _):
            d, o = dyn.advance(*carry, cmd, 1, physical)
            return (d, o), (d.qvel[0, 0], d.qpos[0, 2], quadrotor.tilt_deg(d.qpos[:, 3:7])[0])

        return jax.lax.scan(body, (data, onboard), None, length=steps)[1]

    v, z, tilt = (np.asarray(a, np.float64) for a in run(data, onboard))
    t = drone.physics_dt * (1 + np.arange(steps))
    share = v / step
    reached = {f: float(t[np.argmax(share >= f)]) for f in (0.1, 0.632, 0.9)}
    return {
        "delay_s": reached[0.1],
        "t63_s": reached[0.632],
        "rise_s": reached[0.9] - reached[0.1],
        "overshoot": float(share.max() - 1),
        "final_error": float(np.abs(share[t > seconds - 1] - 1).max()),
        "rms_vs_velocity_mode": float(np.sqrt(np.mean((share - (1 - np.exp(-t / drone.tau))) ** 2))),
        "tilt_deg": float(tilt.max()),
        "sag_m": max(0.0, float(drone.altitude - z.min())),
    }
