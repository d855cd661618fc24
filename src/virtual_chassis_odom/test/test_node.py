"""The node over real DDS (loopback, a domain of its own): joint states in, odometry out,
values checked against the offline replay; rejected samples (NaN, 1e300 rad, a stamp 10^6 s
ahead, time going back) keep the pose; the reset service; and a bag recorded from the live
run gives the same numbers as one written offline (the bag reader refuses the same samples).
"""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from virtual_chassis_odom import odometry_from_joint_trajectory, write_trial_bag  # noqa: E402
from virtual_chassis_odom.cli import main as cli_main  # noqa: E402
from virtual_chassis_odom.node import VirtualChassisOdomNode  # noqa: E402
from virtual_chassis_odom.synthetic import sidewinding  # noqa: E402

pytestmark = pytest.mark.dds

N = 120
NAMES = [f"joint_{k:02d}" for k in range(1, 17)]
POSE_TOPIC = "/mocap/snake16/pose"


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _wait(predicate, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def test_node_over_dds(rclpy_context, tmp_path, spin_in_background) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    node = VirtualChassisOdomNode("snake16", context=rclpy_context)
    tester = Node("odom_tester", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(tester)
    stop_spinning = spin_in_background(executor)

    odoms: list[Odometry] = []
    recorded: list[tuple[str, int, bytes]] = []  # a recorder: raw CDR of every topic
    lock = threading.Lock()

    def record(topic: str):
        def cb(data: bytes) -> None:
            with lock:
                recorded.append((topic, time.time_ns(), data))

        return cb

    tester.create_subscription(Odometry, "/odom", odoms.append, 500)
    for topic, kind in (
        ("/joint_states", JointState),
        ("/odom", Odometry),
        (POSE_TOPIC, PoseStamped),
    ):
        tester.create_subscription(kind, topic, record(topic), 500, raw=True)
    js_pub = tester.create_publisher(JointState, "/joint_states", 500)
    pose_pub = tester.create_publisher(PoseStamped, POSE_TOPIC, 500)
    reset = tester.create_client(Trigger, "/virtual_chassis_odom/reset")
    try:
        assert _wait(lambda: js_pub.get_subscription_count() >= 2), "node did not subscribe"
        assert _wait(lambda: node.publisher.get_subscription_count() >= 2)
        assert _wait(lambda: pose_pub.get_subscription_count() >= 1)

        q = sidewinding(np.linspace(0, 2 * np.pi, N))
        stamps = 5_000_000_000 + np.arange(N, dtype=np.int64) * 10_000_000
        truth = odometry_from_joint_trajectory(q) * [1.2, 1.2, 1.0]
        order = list(reversed(NAMES))  # any name order: the node maps by name

        def send(row, ns: int, names=order) -> None:
            msg = JointState()
            msg.header.stamp = _stamp(int(ns))
            lookup = dict(zip(NAMES, row, strict=True))
            msg.name = list(names)
            msg.position = [float(lookup.get(n, 0.0)) for n in names]
            js_pub.publish(msg)

        bad = 0
        for k in range(N):
            send(q[k], stamps[k])
            pose = PoseStamped()
            pose.header.stamp = _stamp(int(stamps[k]))
            pose.header.frame_id = "mocap"
            pose.pose.position.x, pose.pose.position.y = float(truth[k, 0]), float(truth[k, 1])
            pose.pose.orientation.z = math.sin(truth[k, 2] / 2)
            pose.pose.orientation.w = math.cos(truth[k, 2] / 2)
            pose_pub.publish(pose)
            if k == 40:  # rejected: NaN, 1e300 rad, 10^6 s ahead of the clock, time going back
                send(np.full(16, np.nan), stamps[k] + 1)
                send(np.full(16, 1e300), stamps[k] + 2)
                send(q[k], time.time_ns() + 10**15)
                send(q[k] + 0.3, stamps[k] - 5)
                bad += 4
            time.sleep(0.003)
        assert _wait(lambda: len(odoms) >= N), f"got {len(odoms)} of {N} odometry messages"
        time.sleep(0.3)
        assert len(odoms) == N  # one per accepted joint state; rejected ones published nothing
        assert node.rejected == bad
        counts = {k: v for k, v in node.input.counts.items() if v}
        assert counts == {"non_finite": 1, "out_of_limits": 1, "future_stamp": 1, "older_stamp": 1}

        expected = odometry_from_joint_trajectory(q)
        got = np.array(
            [
                [
                    o.pose.pose.position.x,
                    o.pose.pose.position.y,
                    2 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w),
                ]
                for o in odoms
            ]
        )
        got[:, 2] = np.unwrap(got[:, 2])
        np.testing.assert_allclose(got, expected, atol=1e-9)
        assert np.linalg.norm(expected[-1, :2]) > 0.1
        last = odoms[-1]
        assert last.header.frame_id == "odom" and last.child_frame_id == "virtual_chassis"
        ns = last.header.stamp.sec * 1_000_000_000 + last.header.stamp.nanosec
        assert ns == stamps[-1]
        cov = np.array(last.pose.covariance).reshape(6, 6)
        assert cov[0, 0] > 0 and cov[5, 5] > 0 and cov[2, 2] == 1e6
        # twist: the last step's increment over its 10 ms
        inc = expected[-1] - expected[-2]
        c, s = math.cos(expected[-2, 2]), math.sin(expected[-2, 2])
        vx = (c * inc[0] + s * inc[1]) / 0.01
        assert last.twist.twist.linear.x == pytest.approx(vx, rel=1e-6, abs=1e-9)

        # reset: pose back to zero; the same shape again gives no motion
        future = reset.call_async(Trigger.Request())
        assert _wait(future.done, 10.0) and future.result().success
        send(q[-1], stamps[-1] + 10_000_000)
        assert _wait(lambda: len(odoms) >= N + 1)
        p = odoms[-1].pose.pose.position
        assert (p.x, p.y) == (0.0, 0.0)
    finally:
        stop_spinning()
        tester.destroy_node()
        node.destroy_node()

    # The recorded bag (only the trial part: up to the reset) and an offline-written bag
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {"/joint_states": JointState, "/odom": Odometry, POSE_TOPIC: PoseStamped}
    msgtypes = {t: f"{k.__module__.split('.')[0]}/msg/{k.__name__}" for t, k in types.items()}
    live = tmp_path / "sidewind_live"
    with Writer(live, version=9) as writer:
        conns = {t: writer.add_connection(t, msgtypes[t], typestore=store) for t in types}
        for topic, ns, data in recorded:
            writer.write(conns[topic], ns, data)
    offline = tmp_path / "sidewind_offline"
    write_trial_bag(offline, stamps, NAMES, q, truth)

    results = {}
    for name, path, extra in (
        ("live", live, []),
        ("live_recorded_odom", live, ["--use-recorded-odom"]),
        ("offline", offline, []),
    ):
        out = tmp_path / f"{name}.json"
        # the live bag's sample after the reset lies outside the truth's time span, so the
        # reader drops it: both bags hold the same trial
        rc = cli_main(["evaluate", str(path), "--json", str(out), "--no-plots", *extra])
        assert rc == 0
        results[name] = json.loads(out.read_text())
    base = results["offline"]["trials"][0]
    for name in ("live", "live_recorded_odom"):
        trial = results[name]["trials"][0]
        for key in ("eps_r", "eps_phi", "eps_theta", "total", "ape_rmse_m", "rpe_rmse_m"):
            assert trial[key] == pytest.approx(base[key], abs=1e-9), (name, key)
    assert results["live"]["rejected_joint_states"]["sidewind_live"] == bad
    assert results["live"]["recorded_vs_replay_max_abs"]["sidewind_live"] < 1e-9
    assert base["eps_r"] == pytest.approx(0.2 / 1.2, abs=1e-9)


def test_node_takes_its_heading_from_an_imu(rclpy_context, spin_in_background) -> None:
    """With ``imu_topic``, the yaw is the IMU's; a gap in the IMU falls back to eq. 15.

    The IMU orientations are chosen so that the chassis' world rotation is Rz(psi_k); each
    IMU sample is delivered before the joint state of the same stamp. IMU samples 50 to 59
    are withheld: joint states 55 to 59 have none within ``imu_max_age_s`` (50 ms).
    """
    from rclpy.parameter import Parameter
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import Imu

    from virtual_chassis_odom.model import VirtualChassisOdometry

    node = VirtualChassisOdomNode(
        "snake16",
        context=rclpy_context,
        parameter_overrides=[Parameter("imu_topic", value="/imu")],
    )
    tester = Node("imu_tester", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(tester)
    stop_spinning = spin_in_background(executor)
    odoms: list[Odometry] = []
    tester.create_subscription(Odometry, "/odom", odoms.append, 500)
    js_pub = tester.create_publisher(JointState, "/joint_states", 500)
    imu_pub = tester.create_publisher(Imu, "/imu", 500)
    t = np.linspace(0.0, 2 * np.pi, N)
    q = sidewinding(t)
    psi = 0.4 * np.sin(t) + 0.3 * t
    probe = VirtualChassisOdometry()
    gap = range(50, 60)
    try:
        assert _wait(
            lambda: js_pub.get_subscription_count() >= 1 and imu_pub.get_subscription_count() >= 1
        )
        assert _wait(lambda: node.publisher.get_subscription_count() >= 1)
        no_orientation = Imu()
        no_orientation.header.stamp = _stamp(1)
        no_orientation.orientation_covariance[0] = -1.0
        imu_pub.publish(no_orientation)
        assert _wait(lambda: node.imu.received == 1)
        for k in range(N):
            stamp = 1_000_000_000 + k * 10_000_000
            probe.update(q[k])
            if k not in gap:
                world_root = Rotation.from_euler("z", psi[k]).as_matrix() @ probe.chassis_rotation.T
                x, y, z, w = Rotation.from_matrix(world_root).as_quat()
                imu = Imu()
                imu.header.stamp = _stamp(stamp)
                imu.header.frame_id = "link_00"
                imu.orientation.x, imu.orientation.y = float(x), float(y)
                imu.orientation.z, imu.orientation.w = float(z), float(w)
                imu_pub.publish(imu)
                assert _wait(lambda n=node.imu.received: node.imu.received > n)
            msg = JointState()
            msg.header.stamp = _stamp(stamp)
            msg.name = NAMES
            msg.position = [float(v) for v in q[k]]
            js_pub.publish(msg)
            assert _wait(lambda k=k: len(odoms) > k), f"no odometry for joint state {k}"
    finally:
        stop_spinning()
        tester.destroy_node()
        node.destroy_node()
    yaw = np.unwrap(
        [2 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w) for o in odoms]
    )
    assert node.imu.refused == 1 and node.imu_fallbacks == 5
    np.testing.assert_allclose(yaw[:50], psi[:50] - psi[0], atol=1e-9)  # the IMU's heading
    after = slice(61, N)  # from the second joint state after the gap: the IMU's increments
    np.testing.assert_allclose(yaw[after] - yaw[61], psi[after] - psi[61], atol=1e-9)
