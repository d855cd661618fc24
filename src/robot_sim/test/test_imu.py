"""The twins' IMU (robot_sim.imu_model) against the physics: MuJoCo for the snake, the RFT
stepper for the quadruped. No DDS here (test_twin_imu_dds.py publishes it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gait_planner.quadruped_gaits import load_gait_file
from gait_planner.serpenoid import joint_angles, preset
from robot_sim.imu_model import AttitudeImu, ImuSpec, imu_covariances
from robot_sim.quadruped_twin import QuadrupedTwin
from robot_sim.snake_sim import SnakeSim
from robot_sim.twin import SnakeTwin, TwinConfig

SPEC = ImuSpec()


def _heading(quat_xyzw: np.ndarray) -> float:
    """Heading of a frame's x axis in the world plane (rad)."""
    x = Rotation.from_quat(quat_xyzw).apply([1.0, 0.0, 0.0])
    return math.atan2(x[1], x[0])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _run_snake(twin: SnakeTwin, gait_name: str, seconds: float):
    """Run a gait open loop on the twin's physics, stepping its IMU every tick: the true
    link_00 orientations and the IMU's (at the reset, then per tick), the IMU's gyro readings
    and MuJoCo's gyro sensor (per tick)."""
    gait = preset(gait_name)
    twin.reset(joint_angles(gait, 0.0))
    sim = twin.sim
    true, est = [sim.root_pose()[1]], [twin.imu.last.quat_xyzw]  # at the reset
    gyro, sensor = [], []
    for _ in range(round(seconds / sim.control_dt)):
        twin._step_physics(joint_angles(gait, sim.time + sim.control_dt))
        twin._step_imu()
        true.append(sim.root_pose()[1])
        est.append(twin.imu.last.quat_xyzw)
        gyro.append(twin.imu.last.gyro)
        sensor.append(sim.imu_sensors()[0])
    return np.array(true), np.array(est), np.array(gyro), np.array(sensor)


@pytest.fixture(scope="module")
def snake_twin(tmp_path_factory) -> SnakeTwin:
    path = tmp_path_factory.mktemp("imu") / "ttyDXL"
    return SnakeTwin(TwinConfig(port_link=str(path), imu_seed=3))


def test_mujoco_imu_sensors_are_link_00s_frame() -> None:
    """The ``framequat`` sensor is link_00's orientation and the ``gyro`` sensor its angular
    velocity in its own frame (MuJoCo's free joint: qvel[3:6], body frame)."""
    sim = SnakeSim()
    q = Rotation.from_euler("ZYX", [0.7, 0.2, -0.4]).as_quat()
    sim.reset(position=(0.1, 0.2, 0.3), quat_wxyz=np.roll(q, 1))
    root = sim.model.joint("root_free").dofadr[0]
    sim.data.qvel[root + 3 : root + 6] = [0.3, -0.2, 1.1]
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)
    gyro, quat = sim.imu_sensors()
    np.testing.assert_allclose(quat, sim.root_pose()[1], atol=1e-12)
    np.testing.assert_allclose(gyro, [0.3, -0.2, 1.1], atol=1e-12)


@pytest.mark.parametrize("gait", ["sidewinding", "rolling"])
def test_snake_imu_heading_drifts_within_the_noise_model(snake_twin, gait) -> None:
    """On MuJoCo's motion: the IMU's heading error grows no faster than its bias and angle
    random walk allow, its tilt stays bounded, and its gyro reads MuJoCo's sensor plus the
    bias (the mean difference is the drawn bias, to the noise's standard error)."""
    seconds = 8.0
    true, est, gyro, sensor = _run_snake(snake_twin, gait, seconds)
    imu = snake_twin.imu
    bias = imu.bias
    assert np.linalg.norm(bias) > 0.1 * SPEC.gyro_bias_rad_s  # drawn, not zero
    # the gyro: MuJoCo's sensor (what the message reports) plus bias and white noise
    dt = snake_twin.control_dt
    se = SPEC.gyro_sigma(dt) / math.sqrt(len(gyro))
    np.testing.assert_allclose((gyro - sensor).mean(axis=0), bias, atol=5 * se)
    noise = (gyro - sensor - bias).std(axis=0)
    np.testing.assert_allclose(noise, SPEC.gyro_sigma(dt), rtol=0.15)
    # heading: the link's x axis (rolling turns it about itself, not about the vertical)
    err = np.array([_wrap(_heading(e) - _heading(t)) for e, t in zip(est, true, strict=True)])
    err = err - err[0]  # since the reset (the twin carries the IMU's error across it)
    t = np.arange(len(err)) * dt
    bound = np.linalg.norm(bias) * t + 5 * SPEC.gyro_noise_density * np.sqrt(t) + math.radians(0.3)
    assert np.all(np.abs(err) <= bound), np.degrees(np.abs(err) - bound).max()
    # tilt: the filter holds the gravity direction seen in the IMU's frame to its bias
    # against the correction (|b| tau) plus the noise it averages (5 sigma)
    tau = SPEC.tilt_time_constant_s
    up_est = Rotation.from_quat(est).inv().apply([0.0, 0.0, 1.0])
    up_true = Rotation.from_quat(true).inv().apply([0.0, 0.0, 1.0])
    tilt = np.arccos(np.clip(np.sum(up_est * up_true, axis=1), -1.0, 1.0))
    noise_sd = SPEC.gyro_noise_density * math.sqrt(tau / 2) + SPEC.gravity_direction_sigma(
        dt
    ) * math.sqrt(dt / (2 * tau))
    assert tilt.max() < np.linalg.norm(bias) * tau + 5 * noise_sd, np.degrees(tilt.max())
    assert tilt.max() > 0.1 * np.linalg.norm(bias) * tau  # the bias does tilt it


def test_a_noise_free_imu_follows_mujoco_exactly(tmp_path) -> None:
    """Without noise or bias the filter is the truth (rolling: the fastest rotations),
    through a reset too (the twin carries the IMU to the new pose)."""
    twin = SnakeTwin(TwinConfig(port_link=str(tmp_path / "tty")))
    twin.imu = AttitudeImu(ImuSpec(0.0, 0.0, 0.0), np.random.default_rng(0), twin._imu_truth()[0])
    true, est, _, _ = _run_snake(twin, "rolling", 2.0)
    err = Rotation.from_quat(true).inv() * Rotation.from_quat(est)
    assert err.magnitude().max() < 1e-9


def test_quadruped_imu_reads_the_root_links_yaw_rate(tmp_path) -> None:
    """The quadruped's IMU on its root link (front_segment): a bias-only gyro's heading is
    off the RFT's root yaw by bias_z x time; level; the gyro reads the yaw rate."""
    twin = QuadrupedTwin(TwinConfig.for_robot("quadruped", port_link=str(tmp_path / "tty")))
    bias_only = ImuSpec(gyro_noise_density=0.0, accel_noise_density=0.0)
    twin.imu = AttitudeImu(bias_only, np.random.default_rng(1), twin._imu_truth()[0])
    _, gaits = load_gait_file()
    theta = np.linspace(0.0, 2 * np.pi, 49)
    waypoints = gaits["optimal"].joint_positions(twin.sim.robot, theta)
    twin.reset(waypoints[0])
    yaw0 = float(twin.stepper.root_pose(twin.q)[2])
    rates, yaws = [], []
    for q in waypoints[1:]:
        for _ in range(5):  # a few ticks per waypoint: the servos' speed limits the motion
            twin._step_physics(q)
            twin._step_imu()
            yaws.append(float(twin.stepper.root_pose(twin.q)[2]))
            rates.append(twin.imu.last.gyro.copy())
    n = len(yaws)
    t = n * twin.control_dt
    true_turn = float(np.unwrap([yaw0, *yaws])[-1] - yaw0)
    assert abs(np.ptp(np.unwrap(yaws))) > 0.05  # the root link turns
    est = twin.imu.last.quat_xyzw
    err = _wrap(_heading(est) - yaws[-1])
    # the x and y bias tilt the filter (held at |b_xy| tau by the correction), which
    # couples a little into the heading: to 1e-4 rad here, against a drift of 5e-3
    assert abs(err) > 10 * 1e-4
    assert err == pytest.approx(twin.imu.bias[2] * t, abs=1e-4)
    tilt_bound = np.linalg.norm(twin.imu.bias[:2]) * bias_only.tilt_time_constant_s
    assert 2 * np.linalg.norm(est[:2]) <= tilt_bound  # nearly level: a small roll and pitch
    # the gyro's z integrates to the turn (mean rates), its x and y read the bias
    rates = np.array(rates)
    assert float(rates[:, 2].sum() * twin.control_dt) == pytest.approx(
        true_turn + twin.imu.bias[2] * t, abs=1e-9
    )
    np.testing.assert_allclose(rates[:, :2], np.broadcast_to(twin.imu.bias[:2], (n, 2)))


def test_covariances_follow_the_model() -> None:
    """Yaw variance grows with (bias x time)^2 and the random walk; no acceleration."""
    o1, g, a = imu_covariances(SPEC, 0.005, 1.0)
    o10, _, _ = imu_covariances(SPEC, 0.005, 10.0)
    b, n = SPEC.gyro_bias_rad_s, SPEC.gyro_noise_density
    assert o10[8] == pytest.approx((10 * b) ** 2 + n * n * 10)
    assert o1[0] == o10[0] and o1[4] == o1[0] and o1[8] < o10[8]
    assert g[0] == pytest.approx(n * n / 0.005 + b * b) and g[1] == 0.0
    assert a[0] == -1.0


def test_the_imu_starts_at_the_first_reset_whatever_came_before(tmp_path) -> None:
    """Two twins of one seed whose start-ups (the nodes coming up) last 0.1 and 0.7 s before
    the first trial: from the first reset on their IMUs read the same, bit for bit; a second
    reset carries the IMU on (its error kept)."""
    runs = []
    for k, startup_s in enumerate((0.1, 0.7)):
        twin = SnakeTwin(TwinConfig(port_link=str(tmp_path / f"tty{k}"), imu_seed=5))
        for _ in range(round(startup_s / twin.sim.control_dt)):
            twin._step_physics(np.zeros(twin.n_joints))
            twin._step_imu()
        _, est, gyro, _ = _run_snake(twin, "sidewinding", 0.5)
        error_before = twin.imu.orientation_error_rad
        twin.reset(joint_angles(preset("sidewinding"), 0.0))
        assert twin.imu.orientation_error_rad == pytest.approx(error_before, abs=1e-12)
        runs.append((est, gyro))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
