"""Physics: MJX blocks against MuJoCo C on the full scene, hover, velocity tracking, random scenes."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from swarm_sim.config import DroneConfig
from swarm_sim.sim import physics as sim
from swarm_sim.sim.scene import compile_model, scene_xml

TRAJ_TOL = 1e-4  # m: MJX (float32) vs MuJoCo C (float64) over 200 control steps


@functools.cache
def _blocks_program(drone: DroneConfig):
    """(the one-drone MJX model, jit(data, cmds (T, N, dim)) -> (data after, positions (T, N, dim))) of a drone
    config: calls of equal shapes run one traced and compiled program."""
    _, mx = sim.drone_block_model(drone)

    @jax.jit
    def run(data, cmds):
        def body(d, c):
            d = sim.step_blocks(mx, d, c, drone.substeps)
            return d, sim.positions(d, drone)

        return jax.lax.scan(body, data, cmds)

    return mx, run


def _mjx_blocks_trajectory(drone: DroneConfig, pos0: np.ndarray, cmds: np.ndarray, chunk: int | None = None) -> np.ndarray:
    """Positions (T, N, dim) of the blocks engine for commands cmds (T, N, dim), `chunk` steps a call (default all)."""
    mx, run = _blocks_program(drone)
    data = sim.init_blocks(mx, drone, jnp.asarray(pos0, jnp.float32), jnp.zeros(pos0.shape, jnp.float32))
    chunk, out = chunk or len(cmds), []
    for lo in range(0, len(cmds), chunk):
        data, pos = run(data, jnp.asarray(cmds[lo : lo + chunk], jnp.float32))
        out.append(np.asarray(pos))
    return np.concatenate(out)


@pytest.mark.parametrize("planar", [True, False])
def test_mjx_blocks_match_mujoco_c_on_full_scene(planar):
    drone = DroneConfig(planar=planar)
    n, steps = 3, 200
    rng = np.random.default_rng(0)
    home = rng.uniform(-3, 3, (n, 2))
    m = compile_model(n, drone, home)
    # piecewise-constant commands, some beyond v_max: both engines must clip at ctrlrange
    cmds = np.repeat(rng.uniform(-1.5, 1.5, (steps // 20, n, drone.dim)), 20, axis=0)
    ref = sim.mujoco_c_trajectory(m, np.zeros(m.nq), cmds.reshape(steps, -1), drone.substeps).reshape(steps, n, drone.dim)
    origin = np.array([0.0, 0.0, drone.altitude])[: drone.dim]
    home3 = np.concatenate([home, np.zeros((n, 1))], axis=1)[:, : drone.dim]
    ref = ref + home3 + origin
    ours = _mjx_blocks_trajectory(drone, home3 + origin, np.clip(cmds, -drone.v_max, drone.v_max))
    assert np.max(np.abs(ours - ref)) < TRAJ_TOL
    assert np.max(np.abs(ref[-1] - ref[0])) > 1.0  # the drones really moved


def test_hover_without_drift_60s():
    """Three drones hold still for 60 s in MJX (200 control steps a call: the 3-D full-scene comparison's program) and
    in MuJoCo C."""
    drone = DroneConfig(planar=False)
    steps = int(round(60.0 / drone.control_dt))
    pos0 = np.array([[0.0, 0.0, drone.altitude], [2.0, 0.0, drone.altitude], [4.0, 0.0, drone.altitude]])
    traj = _mjx_blocks_trajectory(drone, pos0, np.zeros((steps, 3, 3)), chunk=200)
    assert traj.shape == (steps, 3, 3) and np.max(np.abs(traj - pos0)) < 1e-5
    m = compile_model(3, drone, pos0[:, :2])
    ref = sim.mujoco_c_trajectory(m, np.zeros(m.nq), np.zeros((steps, m.nu)), drone.substeps)
    assert np.max(np.abs(ref)) < 1e-9


def test_gravity_is_on_and_gravcomp_holds_it():
    drone = DroneConfig(planar=False)
    m = compile_model(1, drone)
    assert m.opt.gravity[2] == pytest.approx(-9.81)
    assert m.body_gravcomp[1] == 1.0


def test_velocity_tracking_time_constant_and_clipping():
    drone = DroneConfig()
    _, mx = sim.drone_block_model(drone)
    data = sim.init_blocks(mx, drone, jnp.zeros((2, 2)), jnp.zeros((2, 2)))
    cmd = jnp.array([[1.0, 0.0], [5.0, -5.0]])  # second drone asks for more than v_max
    # steps of one physics step each, to read the response at tau
    n_tau = int(round(drone.tau / drone.physics_dt))
    step = jax.jit(lambda d: sim.step_blocks(mx, d, cmd, n_tau))
    data = step(data)
    v_tau = np.asarray(sim.velocities(data))
    t = n_tau * drone.physics_dt
    expected = 1 - (1 - drone.physics_dt / drone.tau) ** n_tau  # Euler discretisation of dv/dt = (cmd - v) / tau
    assert v_tau[0, 0] == pytest.approx(expected, rel=1e-3)
    assert 1 - np.exp(-t / drone.tau) == pytest.approx(expected, abs=0.05)
    for _ in range(10):
        data = step(data)
    v_end = np.asarray(sim.velocities(data))
    assert v_end[0, 0] == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(v_end[1], [drone.v_max, -drone.v_max], atol=1e-3)  # actuator ctrlrange clips


def test_random_scenes_compile_and_step_without_nan():
    """Four random scenes (robot count, planar or 3-D, homes) built and stepped in MuJoCo C, and random positions of
    each stepped in MJX: the scenes of one kind in one program (the blocks step independently, vmapped over robots,
    so a scene's robots are rows of the batch)."""
    positions = {True: [], False: []}  # planar -> each scene's (n, dim) MJX start positions
    for seed in range(4):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(1, 40))
        drone = DroneConfig(planar=bool(rng.integers(2)))
        m = compile_model(n, drone, rng.uniform(-20, 20, (n, 2)))
        assert m.nu == n * drone.dim and m.nq == n * drone.dim, seed
        d = mujoco.MjData(m)
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        for _ in range(20):
            mujoco.mj_step(m, d)
        assert np.all(np.isfinite(d.qpos)), seed
        positions[drone.planar].append(rng.uniform(-50, 50, (n, drone.dim)))
    assert all(positions.values())  # both kinds among the scenes
    for planar, scenes in positions.items():
        drone = DroneConfig(planar=planar)
        _, mx = sim.drone_block_model(drone)
        pos = jnp.asarray(np.concatenate(scenes), jnp.float32)
        data = jax.jit(functools.partial(sim.step_blocks, mx, substeps=20))(
            sim.init_blocks(mx, drone, pos, jnp.zeros_like(pos)), jnp.full(pos.shape, 0.5)
        )
        assert np.all(np.isfinite(np.asarray(data.qpos))), planar


def test_scene_has_mesh_collision_shape_and_velocity_actuators():
    xml = scene_xml(4)
    assert xml.count('type="mesh"') == 4 and xml.count('type="sphere"') == 4
    assert xml.count("<velocity ") == 8
    m = compile_model(4)
    assert m.nmesh == 1 and m.mesh_vertnum[0] > 100
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
