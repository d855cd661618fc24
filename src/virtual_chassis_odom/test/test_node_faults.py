"""The node under bad input, over real DDS (loopback, a domain of its own): a silent servo
for 0.5 s and for 5 s, a stamp 10^6 s in the future, ~/reset of a poisoned state; the
/odom messages are counted against the /joint_states messages sent, and /diagnostics read.

All with the production settings (max_joint_age_s 1 s, max_clock_skew_s 1 s) except where
a test widens the clock skew to let a poisoned stamp in on purpose. The joint states are
sent in lock-step (each one processed before the next) and their stamps advance by 25 ms
(40 Hz, the driver's rate): the ages the node judges are stamp differences, so the test
checks answers, not speed, and does not take 5 s of wall time for a 5 s silence.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from virtual_chassis_odom.node import VirtualChassisOdomNode, main  # noqa: E402
from virtual_chassis_odom.synthetic import sidewinding  # noqa: E402

pytestmark = pytest.mark.dds

NAMES = [f"joint_{k:02d}" for k in range(1, 17)]
PERIOD_NS = 25_000_000
OK, WARN, ERROR = (bytes([v]) for v in (0, 1, 2))


def _wait(predicate, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


class Harness:
    """The node, a tester publishing /joint_states, and what comes back."""

    def __init__(self, context, spin_in_background, overrides=()) -> None:
        self.node = VirtualChassisOdomNode(
            "snake16", context=context, parameter_overrides=list(overrides)
        )
        self.tester = Node("fault_tester", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(self.node)
        executor.add_node(self.tester)
        self.stop = spin_in_background(executor)
        self.odoms: list[Odometry] = []
        self.statuses: list[DiagnosticStatus] = []
        self.lock = threading.Lock()
        self.tester.create_subscription(Odometry, "/odom", self._odom, 1000)
        self.tester.create_subscription(DiagnosticArray, "/diagnostics", self._diag, 1000)
        self.pub = self.tester.create_publisher(JointState, "/joint_states", 1000)
        self.reset = self.tester.create_client(Trigger, "/virtual_chassis_odom/reset")
        self.sent = 0
        self.q = sidewinding(np.linspace(0, 4 * np.pi, 400))
        assert _wait(lambda: self.pub.get_subscription_count() >= 1), "node did not subscribe"
        assert _wait(lambda: self.node.publisher.get_subscription_count() >= 1)
        assert _wait(lambda: self.node.diagnostics.get_subscription_count() >= 1)

    def _odom(self, msg: Odometry) -> None:
        with self.lock:
            self.odoms.append(msg)

    def _diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            self.statuses += [s for s in msg.status if "virtual_chassis_odom" in s.name]

    def processed(self) -> int:
        return self.node.input.accepted + sum(self.node.input.counts.values())

    def send(self, stamp_ns: int, names=NAMES, value: float | None = None) -> None:
        """One joint state; returns once the node has taken or refused it."""
        row = self.q[self.sent % len(self.q)]
        lookup = dict(zip(NAMES, row, strict=True))
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        msg.name = list(names)
        msg.position = [float(lookup[n] if value is None else value) for n in names]
        before = self.processed()
        self.pub.publish(msg)
        self.sent += 1
        assert _wait(lambda: self.processed() > before), "the node did not see a joint state"

    def odom_count(self, expected: int) -> int:
        """The number of /odom messages received, once ``expected`` arrived (or 20 s)."""
        _wait(lambda: len(self.odoms) >= expected)
        time.sleep(0.2)  # anything more would come now
        with self.lock:
            return len(self.odoms)

    def last_status(self, level: bytes | None = None) -> DiagnosticStatus:
        def found():
            with self.lock:
                return self.statuses and (level is None or self.statuses[-1].level == level)

        assert _wait(found, 10.0), [(s.level, s.message) for s in self.statuses[-3:]]
        with self.lock:
            return self.statuses[-1]

    def close(self) -> None:
        self.stop()
        self.tester.destroy_node()
        self.node.destroy_node()


def _cov(msg: Odometry) -> tuple[float, float]:
    return msg.pose.covariance[0], msg.twist.covariance[0]


def test_a_silent_servo_degrades_then_stops_then_resumes(rclpy_context, spin_in_background) -> None:
    h = Harness(rclpy_context, spin_in_background)
    without = [n for n in NAMES if n != "joint_05"]
    stamp = time.time_ns() - 30 * 1_000_000_000  # stamps in the past are fine
    try:

        def run(n: int, names=NAMES) -> None:
            nonlocal stamp
            for _ in range(n):
                stamp += PERIOD_NS
                h.send(stamp, names)

        run(20)
        assert h.odom_count(20) == 20
        assert h.last_status(OK).message == "tracking"
        before = _cov(h.odoms[-1])

        run(20, without)  # silent for 0.5 s: odometry at the full rate, degraded
        assert h.odom_count(40) == 40
        status = h.last_status(WARN)
        assert "joint_05" in status.message and "degraded" in status.message
        assert {v.key: v.value for v in status.values}["held_joints"] == "joint_05"
        during = _cov(h.odoms[-1])
        assert during[0] > before[0]  # the pose covariance grew
        assert during[1] >= (0.1 * 1.0) ** 2  # twist std >= sigma_degraded_m_per_s

        run(10)  # back
        assert h.odom_count(50) == 50
        assert h.last_status(OK).message == "tracking"

        run(200, without)  # silent for 5 s: 1 s held (40 messages), then no odometry
        assert h.odom_count(90) == 90
        assert h.node.input.counts["stale_joint"] == 160
        status = h.last_status(ERROR)
        assert "joint_05" in status.message and "max_joint_age_s" in status.message
        assert {v.key: v.value for v in status.values}["stale_joints"] == "joint_05"

        run(20)  # the servo answers again: odometry resumes at once
        assert h.odom_count(110) == 110
        assert h.last_status(OK).message == "tracking"
        assert h.sent == 270
    finally:
        h.close()


def test_a_future_stamp_is_refused_and_later_messages_are_accepted(
    rclpy_context, spin_in_background
) -> None:
    h = Harness(rclpy_context, spin_in_background)
    try:
        h.send(time.time_ns())
        h.send(time.time_ns() + 10**15)  # 10^6 s ahead of the node's clock
        status = h.last_status(WARN)
        assert "ahead of the clock" in status.message
        for _ in range(10):
            h.send(time.time_ns())
        assert h.odom_count(11) == 11  # every message but the future one
        assert h.node.input.counts["future_stamp"] == 1
        assert h.last_status(OK).message == "tracking"
    finally:
        h.close()


def test_one_joint_at_1e300_rad_is_refused(rclpy_context, spin_in_background) -> None:
    h = Harness(rclpy_context, spin_in_background)
    try:
        now = time.time_ns()
        h.send(now)
        h.send(now + PERIOD_NS, value=1e300)
        h.send(now + 2 * PERIOD_NS)
        assert h.odom_count(2) == 2
        assert h.node.input.counts["out_of_limits"] == 1
        p = h.odoms[-1].pose.pose.position
        assert abs(p.x) < 1.0 and abs(p.y) < 1.0  # no jump
    finally:
        h.close()


def test_reset_clears_a_poisoned_state(rclpy_context, spin_in_background) -> None:
    """With the clock check widened, a future stamp gets in and blocks every later message
    (older than it); ~/reset clears it."""
    h = Harness(rclpy_context, spin_in_background)
    try:
        result = h.node.set_parameters([Parameter("max_clock_skew_s", value=1e7)])
        assert result[0].successful
        h.send(time.time_ns())
        h.send(time.time_ns() + 10**15)  # accepted: poison
        for _ in range(5):
            h.send(time.time_ns())
        assert h.odom_count(2) == 2 and h.node.input.counts["older_stamp"] == 5
        future = h.reset.call_async(Trigger.Request())
        assert _wait(future.done, 10.0) and future.result().success
        for _ in range(5):
            h.send(time.time_ns())
        assert h.odom_count(7) == 7
        p = h.odoms[2].pose.pose.position
        assert (p.x, p.y) == (0.0, 0.0)  # the first message after the reset: a new origin
    finally:
        h.close()


def test_parameters_are_checked_on_set(rclpy_context) -> None:
    node = VirtualChassisOdomNode("snake16", context=rclpy_context)
    try:
        for name, value in (
            ("max_joint_age_s", -1.0),
            ("max_clock_skew_s", 0.0),
            ("tau", float("nan")),
            ("joint_limit_margin_rad", 100.0),
        ):
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful, name
        assert node.set_parameters([Parameter("max_joint_age_s", value=0.5)])[0].successful
        assert node.input.max_joint_age_s == 0.5
        assert not node.set_parameters([Parameter("imu_topic", value="/imu")])[0].successful
        described = node.describe_parameter("max_joint_age_s")
        assert "max_joint_age_s" not in described.description and described.description
        assert described.floating_point_range[0].to_value == 60.0
    finally:
        node.destroy_node()


def test_help_lists_the_parameters_without_dds(capsys) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("max_clock_skew_s", "max_joint_age_s", "joint_limit_margin_rad", "imu_topic"):
        assert name in out
    assert "/diagnostics" in out and "~/reset" in out


def test_the_quadruped_configuration_starts_and_checks_its_own_limits(rclpy_context) -> None:
    """Data, not code: the quadruped's joints and URDF limits come from its description."""
    from articulated_description.description import joint_limits

    node = VirtualChassisOdomNode("quadruped", context=rclpy_context)
    try:
        limits = joint_limits("quadruped")
        names = list(node.odometry.joint_names)
        assert set(names) <= set(limits)
        q = [0.5 * (limits[n].lower + limits[n].upper) for n in names]
        assert node.input.accept(names, q, 1_000, None).q.shape == (len(names),)
        low = [limits[n].lower - 0.2 for n in names]
        with pytest.raises(Exception, match="joint limits"):
            node.input.accept(names, low, 2_000, None)
    finally:
        node.destroy_node()


def test_stamps_are_judged_against_the_node_clock_with_use_sim_time(
    rclpy_context, spin_in_background
) -> None:
    """With use_sim_time the clock is /clock: a stamp 5 s ahead of it is refused although it
    lies decades before the wall clock, and one on it is accepted."""
    from rosgraph_msgs.msg import Clock

    h = Harness(
        rclpy_context, spin_in_background, overrides=[Parameter("use_sim_time", value=True)]
    )
    try:
        clock = h.tester.create_publisher(Clock, "/clock", 10)
        sim = Clock()
        sim.clock.sec = 100
        assert _wait(lambda: clock.get_subscription_count() >= 1)
        clock.publish(sim)
        assert _wait(lambda: h.node.get_clock().now().nanoseconds == 100 * 1_000_000_000)
        h.send(100 * 1_000_000_000)
        h.send(105 * 1_000_000_000)  # 5 s ahead of the simulated clock
        h.send(100 * 1_000_000_000 + PERIOD_NS)  # 25 ms ahead: within max_clock_skew_s
        assert h.odom_count(2) == 2
        assert h.node.input.counts["future_stamp"] == 1
    finally:
        h.close()
