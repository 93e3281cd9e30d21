"""One world's robots split over devices (`FlightRequest.shard_robots`, learn/parallel.py robot_mesh): a sparse flight
over 4 forced CPU devices flies as it does on one, its robots really spread over the 4."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from tests.conftest import ROOT, subprocess_env

pytestmark = pytest.mark.slow  # two compilations of a sparse flight in a process of its own

PROGRAM = textwrap.dedent(
    """
    import json
    import numpy as np
    from swarm_sim.apps.fly import FlightRequest, fly_scenarios, segment_program
    from swarm_sim.core.errors import UserError
    from swarm_sim.learn import parallel
    from swarm_sim.learn.controllers import load_controller
    from swarm_sim.core.phases import Phases
    from swarm_sim.config.scale import ScaleConfig
    from swarm_sim.task import scenarios
    from swarm_sim.task.env import SwarmEnv
    from swarm_sim.task.formations import build_scenario
    from swarm_sim.task.scenarios import fixed_scenario_fn

    robots = 64
    policy_of, params, swarm, _ = load_controller("learned", None, None, robots)
    scn = build_scenario(robots, "random", seed=1)
    scale = ScaleConfig(sparse_from=1, linear_from=1)  # the sparse path, as from 1,024 robots
    flown = {}
    for devices in (None, 4):
        request = FlightRequest(shard_robots=devices)
        (numbers,), traj = fly_scenarios(policy_of, params, [scn], swarm, 20, True, scale, request=request)
        flown[devices] = numbers, traj["pos"]
    mesh = parallel.robot_mesh(robots, 4)
    env = SwarmEnv(robots, fixed_scenario_fn(scn.starts, scn.goals), swarm, scale=scale)
    layouts = [scenarios.lift_layouts([p], 2, 1.0) for p in (scn.starts, scn.goals)]
    carry = segment_program(env, policy_of, False, Phases(), mesh).start(*layouts)
    try:
        parallel.robot_mesh(robots - 1, 4)
        refused = None
    except UserError as exc:
        refused = str(exc)
    print(json.dumps({
        "numbers": [flown[None][0], flown[4][0]],
        "max_gap_m": float(np.abs(flown[None][1] - flown[4][1]).max()),
        "devices": len(carry.state.pos.sharding.device_set),
        "refused": refused,
    }))
    """
)


def test_a_world_split_over_four_devices_flies_as_on_one():
    env = subprocess_env(XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", PROGRAM], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    one, four = out["numbers"]
    assert one == four  # every number of the flight: arrivals, collisions, separation, loads and capacities
    assert out["max_gap_m"] < 1e-5  # positions equal up to the order of the partitioned sums
    assert out["devices"] == 4  # the robots really were split
    assert "--robots 63" in out["refused"] and "4 devices" in out["refused"]
