"""Live self-grading: the drift per metre and heading error against a ground truth whose
offset from the odometry is known, in the core (no DDS) and through the node over DDS."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from virtual_chassis_odom import OdometryError, odometry_from_joint_trajectory, relative_pose
from virtual_chassis_odom.grading import DriftGrader
from virtual_chassis_odom.synthetic import sidewinding

N = 120
STAMPS = 5_000_000_000 + np.arange(N, dtype=np.int64) * 25_000_000
SCALE = 1.1  # the truth travels 10 % further than the odometry says ...
YAW_DRIFT = 0.05  # ... and turns 0.05 rad more over the run


def _world(poses: np.ndarray, angle: float = 0.7, shift=(2.0, -1.0)) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.column_stack(
        [
            shift[0] + c * poses[:, 0] - s * poses[:, 1],
            shift[1] + s * poses[:, 0] + c * poses[:, 1],
            poses[:, 2] + angle,
        ]
    )


def _case():
    """Odometry of a sidewinding cycle, and a truth = it with positions scaled by SCALE and a
    heading drifting by YAW_DRIFT, put in another world frame; the expected final grade."""
    q = sidewinding(np.linspace(0, 2 * np.pi, N))
    est = odometry_from_joint_trajectory(q)
    rel = est.copy()
    rel[:, :2] *= SCALE
    rel[:, 2] += YAW_DRIFT * np.linspace(0, 1, N)
    truth = _world(rel)
    distance = float(np.sum(np.hypot(*np.diff(rel[:, :2], axis=0).T)))
    error = float(np.hypot(*(rel[-1, :2] - est[-1, :2])))
    return q, est, truth, error / distance, -YAW_DRIFT, distance


def test_grader_reports_the_known_drift() -> None:
    _, est, truth, drift, heading, distance = _case()
    assert distance > 0.2  # a real run, not a few mm
    grader = DriftGrader(max_age_s=0.1)
    for k in range(N):
        grader.add_truth(int(STAMPS[k]), *truth[k])
    for k in range(N):
        g = grader.grade(int(STAMPS[k]), est[k])
    assert g.graded == N
    assert g.drift_per_m == pytest.approx(drift, rel=1e-9)
    assert g.heading_error_rad == pytest.approx(heading, abs=1e-12)
    assert g.distance_m == pytest.approx(distance, rel=1e-12)
    # the expected drift is what it says: 10 % of the odometry's end position over the path
    assert drift == pytest.approx(
        0.1 * np.hypot(*relative_pose(est[0], est[-1])[:2]) / distance, rel=1e-9
    )


def test_grader_interpolates_resets_and_refuses_bad_truth() -> None:
    grader = DriftGrader(max_age_s=0.1)
    grader.add_truth(0, 0.0, 0.0, 0.0)
    grader.add_truth(100_000_000, 1.0, 0.0, 0.0)
    np.testing.assert_allclose(grader.truth_at(25_000_000), [0.25, 0, 0])
    assert grader.truth_at(300_000_000) is None  # 0.2 s after the newest: too old
    with pytest.raises(OdometryError, match="not finite"):
        grader.add_truth(200_000_000, math.nan, 0.0, 0.0)
    with pytest.raises(OdometryError, match="did not advance"):
        grader.add_truth(100_000_000, 2.0, 0.0, 0.0)
    assert grader.refused == 2
    assert math.isnan(grader.grade(0, np.zeros(3)).drift_per_m)  # no distance yet
    g = grader.grade(100_000_000, np.array([0.9, 0.0, 0.0]))  # 0.1 m short after 1 m
    assert g.drift_per_m == pytest.approx(0.1) and g.distance_m == pytest.approx(1.0)
    grader.reset()  # the next pose is the new reference
    g = grader.grade(100_000_000, np.array([5.0, 5.0, 1.0]))
    assert g.graded == 1 and g.position_error_m == 0.0 and math.isnan(g.drift_per_m)
    assert grader.grade(10_000_000_000, np.zeros(3)) is None and grader.ungraded == 1
    # a heading that wraps: +pi - 0.01 then -pi + 0.01 is a turn of 0.02, not 2 pi
    grader = DriftGrader(max_age_s=0.1)
    grader.add_truth(0, 0.0, 0.0, math.pi - 0.01)
    grader.add_truth(10, 0.0, 0.0, -math.pi + 0.01)
    grader.grade(0, np.zeros(3))
    assert grader.grade(10, np.array([0.0, 0.0, 0.02])).heading_error_rad == pytest.approx(0.0)


@pytest.mark.dds
def test_node_grades_itself_against_a_truth_topic(rclpy_context) -> None:
    """The node with truth_topic: /diagnostics and ~/grading carry the known drift."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from virtual_chassis_odom.node import VirtualChassisOdomNode

    q, _est, truth, drift, heading, _ = _case()
    node = VirtualChassisOdomNode(
        "snake16",
        context=rclpy_context,
        parameter_overrides=[
            Parameter("truth_topic", value="/truth"),
            Parameter("diagnostics_period_s", value=0.1),
        ],
    )
    tester = Node("grading_tester", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(tester)
    grades: list[DiagnosticStatus] = []
    diags: list[DiagnosticArray] = []
    tester.create_subscription(DiagnosticStatus, "/virtual_chassis_odom/grading", grades.append, 10)
    tester.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    truth_pub = tester.create_publisher(
        PoseStamped, "/truth", QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    )
    js_pub = tester.create_publisher(JointState, "/joint_states", 200)

    def spin_until(pred, timeout=20.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not pred():
            executor.spin_once(timeout_sec=0.02)
        return pred()

    def stamp(ns: int) -> Time:
        return Time(sec=int(ns) // 1_000_000_000, nanosec=int(ns) % 1_000_000_000)

    try:
        assert spin_until(lambda: truth_pub.get_subscription_count() >= 1)
        assert spin_until(lambda: js_pub.get_subscription_count() >= 1)
        assert spin_until(lambda: any(g.level == DiagnosticStatus.STALE for g in grades))
        # all the truth first: every odometry pose then finds its truth at its own stamp
        for k in range(N):
            msg = PoseStamped()
            msg.header.stamp = stamp(STAMPS[k])
            msg.pose.position.x, msg.pose.position.y = float(truth[k, 0]), float(truth[k, 1])
            msg.pose.orientation.z = math.sin(truth[k, 2] / 2)
            msg.pose.orientation.w = math.cos(truth[k, 2] / 2)
            truth_pub.publish(msg)
            executor.spin_once(timeout_sec=0.001)
        assert spin_until(lambda: len(node.grader._stamps) == N), len(node.grader._stamps)
        names = list(node.odometry.joint_names)
        for k in range(N):
            js = JointState(name=names, position=[float(v) for v in q[k]])
            js.header.stamp = stamp(STAMPS[k])
            js_pub.publish(js)
            executor.spin_once(timeout_sec=0.001)
        assert spin_until(lambda: node.published == N), node.published
        grades.clear()
        diags.clear()

        def values(status) -> dict[str, str]:
            return {kv.key: kv.value for kv in status.values}

        assert spin_until(lambda: any(values(g).get("graded") == str(N) for g in grades))
        last = values(next(g for g in grades if values(g).get("graded") == str(N)))
        assert float(last["drift_per_m"]) == pytest.approx(drift, rel=1e-5)  # 6 digits sent
        assert float(last["heading_error_rad"]) == pytest.approx(heading, rel=1e-5)
        assert spin_until(lambda: len(diags) > 0)
        in_diag = [s for s in diags[-1].status if s.name.endswith(": grading")]
        assert in_diag and float(values(in_diag[0])["drift_per_m"]) == pytest.approx(drift, 1e-5)
        # the level: OK iff the grade is within what /odom's covariance claims
        c = node.covariance
        yaw_std = c.sigma_yaw_per_m * float(last["distance_m"]) + c.sigma_yaw_per_rad * (
            node.odometry.turned
        )
        within = drift <= c.sigma_translation_per_m and abs(heading) <= yaw_std
        assert in_diag[0].level == (DiagnosticStatus.OK if within else DiagnosticStatus.WARN)
        node.reset_state()
        assert node.grader.latest is None
    finally:
        executor.shutdown()
        tester.destroy_node()
        node.destroy_node()
