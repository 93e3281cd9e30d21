"""Step response of the quadrotor's onboard velocity controller, nominal and at the edges of domain randomisation,
against the velocity mode's first-order response. Prints a Markdown table (the one in docs/quadrotor.md).

    python tools/quadrotor_response.py

One drone hovering at rest is commanded a velocity step along x (0.5 m/s: one largest action; 1 m/s: v_max) and held
there for 3 s. Columns: time to 63% and 10-90% rise time, overshoot, largest tilt, largest altitude sag, RMS distance
from the velocity mode's response v(t) = step (1 - exp(-t / tau)) as a share of the step, and the velocity error
over the last second.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.config import DroneConfig, QuadrotorConfig
from swarm_sim.sim import quadrotor
from swarm_sim.sim.dynamics import Physical, QuadrotorDynamics

DRONE, QUAD = DroneConfig(), QuadrotorConfig()
CASES = [  # (label, step m/s, mass scale, motor time-constant scale)
    ("nominal", 0.5, 1.0, 1.0),
    ("nominal", 1.0, 1.0, 1.0),
    ("mass x0.8", 1.0, 0.8, 1.0),
    ("mass x1.2", 1.0, 1.2, 1.0),
    ("motor lag x0.5", 1.0, 1.0, 0.5),
    ("motor lag x2", 1.0, 1.0, 2.0),
    ("mass x0.8, motor lag x2", 1.0, 0.8, 2.0),
]
SECONDS = 3.0


def response(step: float, mass: float, motor: float) -> dict:
    dyn = QuadrotorDynamics(DRONE, QUAD)
    data, onboard = dyn.init(jnp.zeros((1, 2)), jnp.zeros((1, 2)))
    cmd = jnp.array([[step, 0.0]])
    physical = Physical(mass=jnp.float32(mass), time_constant=jnp.float32(motor))
    steps = int(round(SECONDS / DRONE.physics_dt))

    @jax.jit
    def run(data, onboard):
        def body(carry, _):
            d, o = dyn.advance(*carry, cmd, 1, physical)
            return (d, o), (d.qvel[0, 0], d.qpos[0, 2], quadrotor.tilt_deg(d.qpos[:, 3:7])[0])

        return jax.lax.scan(body, (data, onboard), None, length=steps)[1]

    v, z, tilt = (np.asarray(a, np.float64) for a in run(data, onboard))
    t = DRONE.physics_dt * (1 + np.arange(steps))
    first_order = 1 - np.exp(-t / DRONE.tau)
    share = v / step
    return {
        "t63_s": t[np.argmax(share >= 0.632)],
        "rise_s": t[np.argmax(share >= 0.9)] - t[np.argmax(share >= 0.1)],
        "overshoot": share.max() - 1,
        "tilt_deg": tilt.max(),
        "sag_m": max(0.0, float(DRONE.altitude - z.min())),
        "rms_vs_velocity_mode": float(np.sqrt(np.mean((share - first_order) ** 2))),
        "final_error": float(np.abs(share[t > SECONDS - 1] - 1).max()),
    }


def main() -> None:
    cols = ["case", "step (m/s)", "t63 (s)", "rise 10-90% (s)", "overshoot", "max tilt (deg)", "sag (cm)"]
    cols += ["RMS vs velocity mode", "error, last 1 s"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    tau = DRONE.tau  # the first-order response: t63 = tau, 10-90% rise = tau ln 9
    print(f"| velocity mode (tau {tau} s) | any | {tau:.3f} | {tau * np.log(9):.3f} | 0 | - | 0 | 0 | 0 |")
    for label, step, mass, motor in CASES:
        r = response(step, mass, motor)
        print(
            f"| {label} | {step} | {r['t63_s']:.2f} | {r['rise_s']:.2f} | {100 * r['overshoot']:.1f}% | {r['tilt_deg']:.1f} | "
            f"{100 * r['sag_m']:.1f} | {r['rms_vs_velocity_mode']:.3f} | {100 * r['final_error']:.2f}% |"
        )


if __name__ == "__main__":
    main()
