"""The quadruped's twin speaks the real protocols and moves as the RFT simulation says.

ROBOTIS' SDK drives the ten emulated servos over one pty (Protocol 1.0 for the two AX-12A,
Protocol 2.0 for the eight XL-320, GroupSyncWrite for each), the body moves exactly as
``QuadrupedRFTSimulation.simulate`` integrates the joint motion the physics saw, and the
NatNet stream carries the body pose. No assertion depends on timing: waits are polls with
generous bounds, and the SDK waits for replies as long as the workspace's ``patient_sdk``
fixture says.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from dynamixel_driver.units import rad_from_ticks, ticks_from_rad
from gait_planner.quadruped_gaits import load_gait_file
from mocap_bridge.conventions import position_from_natnet
from robot_sim.quadruped_twin import QuadrupedTwin
from robot_sim.twin import TwinConfig

pytestmark = pytest.mark.usefixtures("patient_sdk")  # answers, not speed

# Both models (ROBOTIS e-manual): Torque Enable 24, Goal Position 30 (2 bytes); Present
# Position 36 (AX-12A) and 37 (XL-320).
TORQUE_ENABLE, GOAL_POSITION = 24, 30
AX_PRESENT, XL_PRESENT = 36, 37
AX_IDS, XL_IDS = (1, 2), tuple(range(3, 11))


def _config(tmp_path, **changes) -> TwinConfig:
    settings = {
        "port_link": str(tmp_path / "ttyDXL"),
        "natnet_multicast": False,
        "natnet_command_port": 0,
        "natnet_data_port": 0,
    }
    return TwinConfig.for_robot("quadruped", **{**settings, **changes})


def _poll(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return bool(predicate())


def _entries(twin: QuadrupedTwin) -> dict[int, object]:
    return {e.id: e for e in twin.servo_map.servos}


def test_servo_speed_limits_the_motion(tmp_path) -> None:
    """One tick moves a joint at most the servo's speed times the tick (offline, no pty)."""
    twin = QuadrupedTwin(_config(tmp_path))
    entries = _entries(twin)
    for dxl_id in (1, 3, 5):
        s = twin.bus.servo(dxl_id)
        s.set("torque_enable", 1)
        s.goal_position_ticks = ticks_from_rad(0.5, entries[dxl_id])
    twin.bus.servo(5).set("moving_speed", 100)  # 100 x 0.111 rpm
    twin.tick()
    dt = twin.control_dt
    rpm = 2 * math.pi / 60
    q = dict(zip(twin.sim.joint_names, twin.q, strict=True))
    assert q["upper_back_joint"] == pytest.approx(59.0 * rpm * dt)  # AX-12A, no-load speed
    assert q["fr_shoulder_joint"] == pytest.approx(114.0 * rpm * dt)  # XL-320, no-load speed
    assert q["fl_shoulder_joint"] == pytest.approx(100 * 0.111 * rpm * dt)  # Moving Speed
    assert q["lower_back_joint"] == 0.0  # torque off: not driven
    assert twin.pose[0] != 0.0  # the shoulders swept with the feet down: the body moved


def test_sdk_drives_both_protocols_and_the_body_moves_as_the_rft_says(tmp_path) -> None:
    twin = QuadrupedTwin(_config(tmp_path), record=True)
    sim = twin.sim
    entries = _entries(twin)
    _, gaits = load_gait_file()
    gait = gaits["optimal"]
    theta = np.linspace(0.0, 2 * np.pi, 49)  # one cycle in 48 steps, each within a tick
    waypoints = gait.joint_positions(sim.robot, theta)
    ids = sorted(entries)
    index = {e.id: sim.joint_names.index(e.joint) for e in twin.servo_map.servos}
    commanded = []
    with twin:
        twin.reset(waypoints[0])
        port = PortHandler(twin.port_name)
        assert port.openPort() and port.setBaudRate(1_000_000)
        p1, p2 = PacketHandler(1.0), PacketHandler(2.0)
        try:
            for dxl_id in ids:
                packet = p1 if dxl_id in AX_IDS else p2
                result, error = packet.write1ByteTxRx(port, dxl_id, TORQUE_ENABLE, 1)
                assert (result, error) == (COMM_SUCCESS, 0), dxl_id
            for q in waypoints[1:]:
                ticks = {i: ticks_from_rad(float(q[index[i]]), entries[i]) for i in ids}
                w1 = GroupSyncWrite(port, p1, GOAL_POSITION, 2)
                w2 = GroupSyncWrite(port, p2, GOAL_POSITION, 2)
                for i in ids:
                    (w1 if i in AX_IDS else w2).addParam(i, [ticks[i] & 0xFF, ticks[i] >> 8])
                assert w1.txPacket() == COMM_SUCCESS and w2.txPacket() == COMM_SUCCESS
                goal = np.zeros(len(ids))
                for i in ids:
                    goal[index[i]] = rad_from_ticks(ticks[i], entries[i])
                commanded.append(goal)
                assert _poll(lambda g=goal: np.abs(twin.q - g).max() < 1e-9, 10.0), twin.error
            # What the driver would read back: the simulated joints, in ticks. A tick moves
            # the joints before it writes the servos' present positions: wait for those too.
            assert _poll(
                lambda: all(twin.bus.servo(i).present_position_ticks == ticks[i] for i in ids),
                10.0,
            ), twin.error
            reader = GroupSyncRead(port, p2, XL_PRESENT, 2)
            for i in XL_IDS:
                reader.addParam(i)
            assert reader.txRxPacket() == COMM_SUCCESS
            final = twin.q.copy()
            for i in ids:
                want = ticks_from_rad(float(final[index[i]]), entries[i])
                if i in AX_IDS:
                    got, result, error = p1.read2ByteTxRx(port, i, AX_PRESENT)
                    assert (result, error) == (COMM_SUCCESS, 0)
                else:
                    got = reader.getData(i, XL_PRESENT, 2)
                assert got == want, i
        finally:
            port.closePort()
    t, q, poses = twin.log.arrays()
    assert np.abs(q[-1] - commanded[-1]).max() < 1e-9
    # The twin's body pose is the RFT simulation of the joint motion it saw, tick by tick.
    replay = sim.simulate(t, q)
    assert np.abs(replay.poses - poses).max() < 1e-9
    # ... and, commanded step by step, the motion is the RFT simulation of the commanded path.
    path = sim.simulate(np.arange(len(commanded) + 1.0), np.vstack([q[0], commanded]))
    moved = poses[-1] - poses[0]
    assert moved[0] > 0.10  # about 16 cm a cycle forward for the optimal gait
    assert np.abs(path.poses[-1] - poses[-1])[:2].max() < 0.03 * moved[0]
    assert abs(path.poses[-1, 2] - poses[-1, 2]) < 0.02


def test_natnet_stream_carries_the_body_pose(tmp_path, natnet_frame) -> None:
    twin = QuadrupedTwin(_config(tmp_path))
    _, gaits = load_gait_file()
    q0 = gaits["snake"].joint_positions(twin.sim.robot, np.array([0.0]))[0]
    with twin:
        twin.reset(q0, x=0.5, y=-0.2, yaw=0.4)
        event = natnet_frame(twin)
    body = event.frame.rigid_bodies[0]
    assert event.names.get(body.id, "quadruped") == "quadruped"
    # The robot lies still (servos hold the shape): the streamed pose is the reset pose.
    assert np.allclose(position_from_natnet(body.position), [0.5, -0.2, 0.0], atol=1e-4)
    markers = np.array([position_from_natnet(m) for m in event.frame.labeled_marker_positions])
    assert markers.shape == (3, 3)  # front, middle, hind body block
    assert np.allclose(markers[1], [0.5, -0.2, 0.0], atol=1e-4)  # middle block = body frame
    heading = markers[0, :2] - markers[2, :2]  # hind to front block: about the body's x
    assert abs(math.atan2(heading[1], heading[0]) - 0.4) < 0.6


def test_one_gait_through_the_whole_stack_over_dds(
    tmp_path, ros_domain_id, quadruped_on_free_ports
) -> None:
    """Twin, driver, bridge and planner as processes: one cycle of the optimal gait."""
    from robot_sim.quadruped_trials import run_quadruped_trials

    config = quadruped_on_free_ports()
    result = run_quadruped_trials(
        None, tmp_path, lambda _m: None, gaits=("optimal",), cycles=1.0, twin_config=config
    )
    r = result["gaits"]["optimal"]
    assert r["messages"]["/joint_states"] > 0 and r["mocap_poses"] > 0
    assert r["cycles"] == pytest.approx(1.0, abs=0.1)
    # Measured through the bridge, against the gait file's offline RFT simulation (0.166 m);
    # loose: a loaded machine delays some goals, which changes the path a little.
    assert r["displacement_per_cycle_m"] == pytest.approx(
        r["design_displacement_per_cycle_m"], rel=0.25
    )
    assert (tmp_path / result["figure"]).is_file()
    assert (tmp_path / "quadruped_bags" / "optimal" / "metadata.yaml").is_file()


def test_a_trial_with_thin_feedback_is_named_starved() -> None:
    from robot_sim.quadruped_trials import starved_trial

    start, stop = 1_000_000_000, 5_000_000_000  # 4 s of gait
    at_50_hz = np.arange(start - 300_000_000, stop + 600_000_000, 20_000_000)
    assert starved_trial({"joint_ns": at_50_hz, "partial": 2}, start, stop) is None
    at_25_hz = at_50_hz[::2]
    assert "25 Hz" in starved_trial({"joint_ns": at_25_hz, "partial": 0}, start, stop)
    assert "partial" in starved_trial({"joint_ns": at_50_hz, "partial": 30}, start, stop)


def test_a_quadruped_bag_is_read_by_the_odometrys_reader_with_the_truth_on_its_stamps(
    tmp_path,
) -> None:
    """``read_quadruped_bag`` is ``virtual_chassis_odom.read_trial`` (no reader of its own):
    the mocap poses on their own stamps (120 Hz here against 50 Hz joint states), the yaw
    unwrapped, and a joint state the odometry refuses (a NaN) left out."""
    from articulated_description import actuated_joint_names
    from robot_sim.quadruped_trials import read_quadruped_bag
    from virtual_chassis_odom.bags import write_trial_bag

    names = actuated_joint_names("quadruped")
    joint_ns = np.arange(50) * 20_000_000
    q = np.tile(np.linspace(-0.2, 0.2, len(names)), (50, 1))
    q[10, 3] = np.nan
    pose_ns = np.arange(120) * 8_333_333
    yaw = np.linspace(0.0, 7.0, 120)  # more than a turn: unwrapped on reading
    truth = np.column_stack([np.linspace(0, 0.3, 120), np.zeros(120), yaw])
    bag = write_trial_bag(tmp_path / "trial", joint_ns, names, q, truth, true_stamps_ns=pose_ns,
                          pose_topic="/mocap/quadruped/pose")  # fmt: skip
    data = read_quadruped_bag(bag, names)
    assert np.array_equal(data["pose_ns"], pose_ns)
    np.testing.assert_allclose(data["poses"], truth, atol=1e-9)
    assert np.array_equal(data["joint_ns"], np.delete(joint_ns, 10))
    assert data["q"].shape == (49, len(names)) and np.isfinite(data["q"]).all()
