"""The rigid-body quadrotor mode: its scene in MuJoCo C against the MJX blocks, hover, the onboard controller's step
response, yaw and tilt under the velocity limits, robustness to the randomised physics."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from swarm_sim.config import DroneConfig, QuadrotorConfig
from swarm_sim.sim import physics, quadrotor
from swarm_sim.sim.dynamics import Physical, QuadrotorDynamics
from swarm_sim.sim.scene import compile_model
from swarm_sim.sim.step_response import step_response

DRONE, QUAD = DroneConfig(), QuadrotorConfig()
DYN = QuadrotorDynamics(DRONE, QUAD)
TRAJ_TOL = 1e-4  # m: MJX blocks (float32) vs MuJoCo C on the full scene (float64), controller in the loop, 200 steps
STEP_T63_MAX = 0.35  # s to 63% of a velocity step (the velocity mode's tau is 0.135 s; the quadrotor must tilt first)
STEP_RISE_MAX = 0.5  # s from 10% to 90%
STEP_OVERSHOOT_MAX = 0.10  # of the step
TILT_LIMIT_DEG = QUAD.max_tilt_deg + 5.0  # commanded tilt is capped at max_tilt; the attitude loop may overshoot a little
YAW_LIMIT_DEG = 5.0  # the commanded yaw is 0; hard tilts (weak yaw authority, rotors at their limits) disturb it briefly
HOVER_DRIFT_MAX = 5e-3  # m in 60 s of hover  # the commanded yaw is 0 and no policy commands yaw


def fly(cmds: np.ndarray, pos0: np.ndarray, physical: Physical | None = None):
    """(qpos, qvel) per physics step (T * substeps, N, .) of drones from pos0 under per-control-step commands (T, N, 2)."""
    data, onboard = DYN.init(jnp.asarray(pos0, jnp.float32), jnp.zeros((len(pos0), 2)))
    qpos, qvel = _run(data, onboard, jnp.asarray(cmds, jnp.float32), physical)
    return np.asarray(qpos), np.asarray(qvel)


@jax.jit
def _run(data, onboard, cmds, physical):
    def control_step(carry, cmd):
        def physics_step(c, _):
            d, o = DYN.advance(*c, cmd, 1, physical)
            return (d, o), (d.qpos, d.qvel)

        return jax.lax.scan(physics_step, carry, None, length=DRONE.substeps)

    _, (qpos, qvel) = jax.lax.scan(control_step, (data, onboard), cmds)
    return qpos.reshape(-1, *qpos.shape[2:]), qvel.reshape(-1, *qvel.shape[2:])


def tilt(qpos: np.ndarray) -> np.ndarray:
    return np.asarray(quadrotor.tilt_deg(jnp.asarray(qpos.reshape(-1, 7)[:, 3:7]))).reshape(qpos.shape[:-1])


def yaw_deg(qpos: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(qpos[..., 3:7], -1, 0)
    return np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def random_walk_commands(rng: np.random.Generator, steps: int, robots: int) -> np.ndarray:
    """Commands a policy could give: every control step a change of at most dv_max per axis, clipped to v_max."""
    changes = rng.uniform(-DRONE.dv_max, DRONE.dv_max, (steps, robots, 2))
    changes[rng.uniform(size=(steps, robots)) < 0.5] = 0.0  # hold half the time, so the drones reach their commands
    return np.clip(np.cumsum(changes, axis=0), -DRONE.v_max, DRONE.v_max)


def test_scene_is_a_free_rigid_body_on_four_rotors_under_gravity():
    m = compile_model(2, DRONE, dynamics="quadrotor", quad=QUAD)
    assert (m.nq, m.nv, m.nu, m.na) == (14, 12, 8, 8)
    assert m.opt.gravity[2] == pytest.approx(-9.81) and not np.any(m.body_gravcomp)
    assert np.all(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    np.testing.assert_allclose(m.body_mass[1:], DRONE.mass)
    np.testing.assert_allclose(m.body_inertia[1], QUAD.inertia, rtol=1e-5)
    assert np.all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_SITE)
    assert np.all(m.actuator_dyntype == mujoco.mjtDyn.mjDYN_FILTEREXACT)
    np.testing.assert_allclose(m.actuator_dynprm[:, 0], QUAD.motor_tau)
    np.testing.assert_allclose(m.actuator_ctrlrange, [[0.0, QUAD.rotor_thrust_max]] * 8)
    # gear: thrust along the body z axis and a yaw torque alternating in sign around the frame
    np.testing.assert_allclose(m.actuator_gear[:4, :5], [[0, 0, 1, 0, 0]] * 4)
    np.testing.assert_allclose(m.actuator_gear[:4, 5], QUAD.torque_per_thrust * np.array([1, -1, 1, -1]), rtol=1e-6)
    assert 4 * QUAD.rotor_thrust_max > 2 * DRONE.mass * 9.81  # thrust-to-weight above 2


def test_mixer_inverts_the_rotor_geometry():
    wrench = quadrotor.wrench_matrix(DRONE, QUAD)
    hover = np.linalg.solve(wrench, [DRONE.mass * 9.81, 0, 0, 0])
    np.testing.assert_allclose(hover, quadrotor.hover_thrust(DRONE), rtol=1e-6)
    # MuJoCo agrees on the wrench: rotor k alone at 0.1 N, the body's generalized force in the free joint's frame
    m = compile_model(1, DRONE, dynamics="quadrotor", quad=QUAD)
    d = mujoco.MjData(m)
    for k in range(4):
        d.act[:] = 0.0
        d.act[k] = 0.1
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qfrc_actuator[[2, 3, 4, 5]], 0.1 * wrench[:, k], atol=1e-9)


def test_mjx_blocks_match_mujoco_c_on_full_scene_with_the_controller_in_the_loop():
    n, steps = 3, 200
    rng = np.random.default_rng(0)
    home = rng.uniform(-3, 3, (n, 2))
    cmds = np.repeat(rng.uniform(-1, 1, (steps // 20, n, 2)), 20, axis=0).astype(np.float32)
    m = compile_model(n, DRONE, home, "quadrotor", QUAD)
    hover = quadrotor.hover_thrust(DRONE)
    state = quadrotor.init_onboard(jnp.zeros((n, 2)), jnp.full((n, 4), hover))
    control = jax.jit(quadrotor.controller_fn(DRONE, QUAD))
    ref = physics.mujoco_c_closed_loop(m, np.full(m.na, hover), cmds, DRONE.substeps, control, state)
    ref = ref.reshape(steps, n, 7)
    qpos, _ = fly(cmds, home)
    ours = qpos[DRONE.substeps - 1 :: DRONE.substeps]
    assert np.max(np.abs(ours[..., :3] - ref[..., :3])) < TRAJ_TOL
    assert np.max(np.abs(ours[..., 3:] - ref[..., 3:])) < TRAJ_TOL  # attitude (quaternion components)
    assert np.max(np.abs(ref[-1, :, :2] - home)) > 2.0  # the drones really flew


def test_hover_60s_without_drift():
    """Zero command for a minute. The controller holds velocity, not position, so float32 rounding in the rotor thrusts
    walks the position by a few tenths of a millimetre; the altitude loop holds z exactly."""
    steps = int(round(60.0 / DRONE.control_dt))
    pos0 = np.array([[0.0, 0.0], [2.0, -1.0]])
    qpos, qvel = fly(np.zeros((steps, 2, 2)), pos0)
    assert np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))
    assert np.max(np.abs(qpos[..., :2] - pos0)) < HOVER_DRIFT_MAX
    assert np.max(np.abs(qvel[..., :3])) < 1e-3
    assert np.max(np.abs(qpos[..., 2] - DRONE.altitude)) < 1e-4
    assert np.max(tilt(qpos)) < 0.01


def test_altitude_held_when_the_true_mass_differs():
    """The vertical integrator finds the thrust of a 20% heavier or lighter airframe: the sag is recovered."""
    steps = int(round(20.0 / DRONE.control_dt))
    for scale in (0.8, 1.2):
        physical = Physical(mass=jnp.float32(scale), time_constant=jnp.float32(1.0))
        qpos, _ = fly(np.zeros((steps, 1, 2)), np.zeros((1, 2)), physical)
        z = qpos[..., 0, 2] - DRONE.altitude
        assert np.max(np.abs(z)) < 0.3
        assert np.max(np.abs(z[-50:])) < 0.005  # the last second


@pytest.mark.parametrize("step", [DRONE.dv_max, DRONE.v_max])
def test_velocity_step_response(step):
    """A commanded velocity step along x (one largest action, and the largest command): rise, overshoot, settling."""
    qpos, qvel = fly(np.tile([[[step, 0.0]]], (30, 1, 1)), np.zeros((1, 2)))
    v = qvel[:, 0, 0] / step
    t = DRONE.physics_dt * (1 + np.arange(len(v)))
    t10, t63, t90 = (t[np.argmax(v >= f)] for f in (0.1, 0.632, 0.9))
    assert t63 < STEP_T63_MAX and t90 - t10 < STEP_RISE_MAX
    assert v.max() - 1 < STEP_OVERSHOOT_MAX
    assert np.max(np.abs(v[t >= 1.5] - 1)) < 0.02  # settled within 2% after 1.5 s
    assert np.max(np.abs(qvel[:, 0, 1])) < 1e-3 * step  # no cross-coupling into y
    assert np.max(np.abs(qpos[:, 0, 2] - DRONE.altitude)) < 0.05  # tilting to accelerate sags a little, held


def test_stable_with_twice_the_motor_lag_and_a_lighter_airframe():
    """The controller keeps the nominal motor model and mass; randomisation up to 2x the lag and 0.8x the mass."""
    physical = Physical(mass=jnp.float32(0.8), time_constant=jnp.float32(2.0))
    qpos, qvel = fly(np.tile([[[DRONE.v_max, 0.0]]], (40, 1, 1)), np.zeros((1, 2)), physical)
    v = qvel[:, 0, 0] / DRONE.v_max
    t = DRONE.physics_dt * (1 + np.arange(len(v)))
    assert v.max() - 1 < 2 * STEP_OVERSHOOT_MAX
    assert np.max(np.abs(v[t >= 3.0] - 1)) < 0.02
    assert np.max(tilt(qpos)) < TILT_LIMIT_DEG


def test_tilt_and_yaw_bounded_under_policy_like_commands():
    """Random commands within the policy's limits (dv_max per step, v_max per axis) for 30 s: the tilt stays within the
    limit, the yaw near zero (nothing commands it), and the velocity follows the command."""
    steps, robots = 300, 8
    cmds = random_walk_commands(np.random.default_rng(1), steps, robots)
    qpos, qvel = fly(cmds, np.zeros((robots, 2)))
    assert np.all(np.isfinite(qpos))
    assert np.max(tilt(qpos)) < TILT_LIMIT_DEG
    assert np.max(tilt(qpos)) > 10.0  # the commands really made the drones tilt
    assert np.max(np.abs(yaw_deg(qpos))) < YAW_LIMIT_DEG
    assert np.max(np.abs(qpos[..., 2] - DRONE.altitude)) < 0.1
    held = qvel[DRONE.substeps - 1 :: DRONE.substeps, :, :2]
    assert np.mean(np.abs(held - cmds)) < 0.15  # tracking, on average over the run, within 0.15 m/s


def test_shipped_quadrotor_policy_flies_its_own_quadrotor_and_lands_a_few_robots():
    """policies/gppo_quadrotor_8robots (trained on this airframe, its checkpoint records the quadrotor) flies the
    rigid body when no dynamics is asked for, and lands a 4-robot arrowhead from a line 2 m off within 5 s without a
    collision. Its quality at size (every robot of 11-, 64- and 256-robot formations at its goal, as close as
    go-to-goal, where the velocity-trained policies orbit theirs) is a benchmark: tools/measure/sim_to_sim.py,
    the transfer table of docs/quadrotor.md."""
    from pathlib import Path

    from swarm_sim.apps.fly import FlightRequest, build_scenario, fly

    policy = Path(__file__).resolve().parents[2] / "policies" / "gppo_quadrotor_8robots.msgpack"
    scenario = build_scenario(4, "arrowhead", "line", 0, distance=2.0)
    assert np.min(np.linalg.norm(scenario.goals - scenario.starts, axis=1)) > 0.5  # every robot has somewhere to go
    summary, _ = fly(scenario, FlightRequest(policy=policy, duration=5.0))
    assert summary["dynamics"] == "quadrotor"
    assert summary["robots_at_goal"] == 4 and summary["collisions"] == 0, summary


RATE_TOLERANCES = {"delay_s": 0.03, "t63_s": 0.03, "rise_s": 0.04, "overshoot": 0.03, "tilt_deg": 3.0, "sag_m": 0.01}
"""How far the 50 Hz mode's step response may be from the 500 Hz one (a Crazyflie's rate-loop rate): one 50 Hz physics
step (0.02 s) of delay and the tilt a faster attitude loop trims (docs/quadrotor.md has both tables)."""


@pytest.mark.slow
def test_50_hz_step_response_matches_500_hz():
    fast = step_response(DRONE.v_max, DRONE.at_rate(500))
    slow = step_response(DRONE.v_max, DRONE)
    for key, tolerance in RATE_TOLERANCES.items():
        assert abs(fast[key] - slow[key]) <= tolerance, (key, fast[key], slow[key])
    assert fast["final_error"] < 0.01 and slow["final_error"] < 0.01
    assert fast["overshoot"] > 0.01  # the same overshooting airframe at both rates, not two flat lines
