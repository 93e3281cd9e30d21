"""Step response of the quadrotor's onboard velocity controller, nominal and at the edges of domain randomisation,
against the velocity mode's first-order response. Prints a Markdown table (the one in docs/quadrotor.md).

    python tools/measure/quadrotor_response.py [--physics-hz 50,500]

One drone hovering at rest is commanded a velocity step along x (0.5 m/s: one largest action; 1 m/s: v_max) and held
there for 3 s, at each physics rate asked for (the onboard loops run at it; swarm_sim/sim/step_response.py). Columns:
delay (time to 10%), time to 63% and 10-90% rise time, overshoot, largest tilt, largest altitude sag, RMS distance
from the velocity mode's response v(t) = step (1 - exp(-t / tau)) as a share of the step, and the velocity error
over the last second.
"""

from __future__ import annotations

import argparse

import numpy as np

from swarm_sim.config import DroneConfig
from swarm_sim.sim.step_response import step_response

DRONE = DroneConfig()
CASES = [  # (label, step m/s, mass scale, motor time-constant scale)
    ("nominal", 0.5, 1.0, 1.0),
    ("nominal", 1.0, 1.0, 1.0),
    ("mass x0.8", 1.0, 0.8, 1.0),
    ("mass x1.2", 1.0, 1.2, 1.0),
    ("motor lag x0.5", 1.0, 1.0, 0.5),
    ("motor lag x2", 1.0, 1.0, 2.0),
    ("mass x0.8, motor lag x2", 1.0, 0.8, 2.0),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physics-hz", default="50", help="comma-separated physics rates in Hz (default 50)")
    rates = [int(x) for x in parser.parse_args().physics_hz.split(",")]
    cols = [
        "case",
        "physics (Hz)",
        "step (m/s)",
        "delay to 10% (s)",
        "t63 (s)",
        "rise 10-90% (s)",
        "overshoot",
        "max tilt (deg)",
        "sag (cm)",
    ]
    cols += ["RMS vs velocity mode", "error, last 1 s"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    tau = DRONE.tau  # the first-order response: t63 = tau, 10-90% rise = tau ln 9
    delay = tau * np.log(1 / 0.9)
    print(f"| velocity mode (tau {tau} s) | any | any | {delay:.3f} | {tau:.3f} | {tau * np.log(9):.3f} | 0 | - | 0 | 0 | 0 |")
    for (label, step, mass, motor), hz in ((c, hz) for c in CASES for hz in rates):
        r = step_response(step, DRONE.at_rate(hz), mass=mass, motor=motor)
        print(
            f"| {label} | {hz} | {step} | {r['delay_s']:.3f} | {r['t63_s']:.2f} | {r['rise_s']:.2f} | "
            f"{100 * r['overshoot']:.1f}% | {r['tilt_deg']:.1f} | "
            f"{100 * r['sag_m']:.1f} | {r['rms_vs_velocity_mode']:.3f} | {100 * r['final_error']:.2f}% |"
        )


if __name__ == "__main__":
    main()
