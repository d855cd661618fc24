"""The node over real DDS (loopback) against the emulator on a pty.

The driver node runs in-process on a SingleThreadedExecutor with a probe node that plays
the gait planner and ``ros2 topic echo``: it publishes /joint_trajectory, listens to
/joint_states, /diagnostics and /rosout, and calls the services. One test starts the
installed executable with the package's YAML and stops it with SIGTERM. Waits poll for a
condition with a generous deadline; nothing asserts how fast.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from articulated_description import load_servo_map
from dynamixel_driver import ServoBusEmulator, ticks_from_rad
from dynamixel_driver.node import DynamixelDriverNode

pytestmark = [pytest.mark.dds, pytest.mark.slow]
PKG = Path(__file__).resolve().parents[1]
QUAD = load_servo_map("quadruped")
STALE, ERROR, OK = bytes([3]), bytes([2]), bytes([0])
# The driver's packet timeout in these tests: long enough that the test machines' own stalls
# (tens of ms, ``python tools/host_stalls.py``) never read as a servo that did not answer.
PATIENT_TIMEOUT_MS = 250.0


def wait_for(condition: Callable[[], Any], timeout: float = 20.0, what: str = "") -> Any:
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or condition}")
        time.sleep(0.02)


def config_parameters(**overrides: Any) -> list[Parameter]:
    data = yaml.safe_load((PKG / "config" / "quadruped.yaml").read_text())
    params = {**data["dynamixel_driver"]["ros__parameters"], **overrides}
    return [Parameter(k, value=v) for k, v in params.items()]


class Harness:
    """The driver node and a probe node on one executor."""

    def __init__(
        self, context: Any, port: str, spin: Callable[[Any], Callable[[], None]], **overrides: Any
    ) -> None:
        self.driver = DynamixelDriverNode(
            context=context,
            parameter_overrides=config_parameters(
                port=port, packet_timeout_ms=PATIENT_TIMEOUT_MS, **overrides
            ),
        )
        self.probe = rclpy.create_node("probe", context=context)
        self.states: list[JointState] = []
        self.diagnostics: dict[str, Any] = {}
        self.logs: list[str] = []
        self.lock = threading.Lock()
        self.probe.create_subscription(JointState, "joint_states", self._on_state, 50)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.probe.create_subscription(Log, "/rosout", lambda m: self.logs.append(m.msg), 100)
        self.pub = self.probe.create_publisher(JointTrajectory, "joint_trajectory", 10)
        self.set_torque = self.probe.create_client(SetBool, "/dynamixel_driver/set_torque")
        self.reboot = self.probe.create_client(Trigger, "/dynamixel_driver/reboot")
        # one thread, as the node runs (articulated_common.ros_node.run): rclpy's
        # MultiThreadedExecutor left a timer unfired for up to a second now and then
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.driver)
        self.executor.add_node(self.probe)
        self.stop_spinning = spin(self.executor)
        wait_for(lambda: self.pub.get_subscription_count() > 0, what="driver subscription")
        wait_for(lambda: self.states, what="first /joint_states")

    def _on_state(self, msg: JointState) -> None:
        with self.lock:
            self.states.append(msg)
            del self.states[:-200]

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            for s in msg.status:
                self.diagnostics[s.name] = s

    def latest(self, joint: str) -> float | None:
        with self.lock:
            for msg in reversed(self.states):
                if joint in msg.name:
                    return msg.position[msg.name.index(joint)]
        return None

    def diag(self, joint: str) -> Any:
        with self.lock:
            return self.diagnostics.get(f"dynamixel_driver: {joint}")

    def send(
        self,
        joints: list[str],
        points: list[tuple[float, list[float]]],
        velocities: list[list[float]] | None = None,
    ) -> None:
        msg = JointTrajectory()
        msg.joint_names = joints
        for k, (t, q) in enumerate(points):
            p = JointTrajectoryPoint()
            p.positions = q
            if velocities is not None:
                p.velocities = velocities[k]
            p.time_from_start = Duration(sec=int(t), nanosec=int((t % 1) * 1e9))
            msg.points.append(p)
        self.pub.publish(msg)  # zero stamp: start now

    def call(self, client: Any, request: Any) -> Any:
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(request)
        return wait_for(lambda: future.result() if future.done() else None, what="service")

    def close(self) -> None:
        self.stop_spinning()
        self.driver.shutdown_servos()
        self.driver.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def emulator(tmp_path: Path):
    with ServoBusEmulator(QUAD, link=tmp_path / "ttyDXL") as bus:
        yield bus


@pytest.fixture
def harness(rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any):
    h = Harness(rclpy_context, emulator.port_name, spin_in_background)
    yield h
    h.close()


def test_trajectory_moves_p1_and_p2_servos_and_states_come_back(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """upper_back_joint is an AX-12A (1.0), the shoulders XL-320s (2.0), one mirrored."""
    joints = ["upper_back_joint", "fl_shoulder_joint", "fr_shoulder_joint"]
    final = [0.5, -0.5, 0.3]
    assert all(emulator.servo(i).torque_enabled for i in range(1, 11))
    harness.send(joints, [(0.4, [0.3, -0.4, 0.2]), (0.8, final)])
    targets = {
        QUAD.by_joint(j).id: ticks_from_rad(q, QUAD.by_joint(j))
        for j, q in zip(joints, final, strict=True)
    }
    assert targets[3] < 512 < targets[1]  # fr is mirrored (direction -1)
    wait_for(
        lambda: all(emulator.servo(i).goal_position_ticks == t for i, t in targets.items()),
        what="goals in the emulator's control tables",
    )
    for j, q in zip(joints, final, strict=True):
        wait_for(lambda j=j, q=q: abs((harness.latest(j) or 9.0) - q) < 0.006, what=f"{j} state")
    untouched = emulator.servo(QUAD.by_joint("hl_lift_joint").id)
    assert untouched.goal_position_ticks == ticks_from_rad(0.0, QUAD.by_joint("hl_lift_joint"))
    msg = harness.states[-1]
    assert len(msg.name) == 10 and len(msg.velocity) == 10 and len(msg.effort) == 10


def test_faults_are_reported_and_the_rest_keeps_going(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    # A servo that stops answering: stale in diagnostics, the others keep moving.
    emulator.servo(7).responsive = False  # hr_shoulder_joint
    wait_for(lambda: (d := harness.diag("hr_shoulder_joint")) and d.level == STALE, what="stale")
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])
    entry = QUAD.by_joint("fl_lift_joint")
    wait_for(lambda: emulator.servo(6).present_position_ticks == ticks_from_rad(0.8, entry))
    wait_for(lambda: abs((harness.latest("fl_lift_joint") or 9) - 0.8) < 0.006)
    with harness.lock:
        assert "hr_shoulder_joint" not in harness.states[-1].name
    assert harness.diag("fl_lift_joint").level not in (STALE, ERROR)
    emulator.servo(7).clear_faults()
    wait_for(lambda: harness.diag("hr_shoulder_joint").level != STALE, what="probe recovers it")

    # Corrupt checksum (AX-12A) and CRC (XL-320): counted.
    emulator.servo(2).corrupt_replies = True
    emulator.servo(9).corrupt_replies = True

    def corrupt(joint: str) -> int:
        d = harness.diag(joint)
        return int({kv.key: kv.value for kv in d.values}["corrupt"]) if d else 0

    wait_for(lambda: corrupt("lower_back_joint") > 0 and corrupt("hl_shoulder_joint") > 0)
    emulator.servo(2).clear_faults()
    emulator.servo(9).clear_faults()

    # Overload on both protocols: ERROR with the flag; reboot service recovers both.
    emulator.servo(1).inject("overload")
    emulator.servo(4).inject("overload")
    for j in ("upper_back_joint", "fr_lift_joint"):
        wait_for(
            lambda j=j: (d := harness.diag(j)) and d.level == ERROR and "overload" in d.message,
            what=f"{j} overload",
        )
    assert emulator.servo(1).torque_limit == 0 and emulator.servo(4).torque_limit == 0
    emulator.servo(1).clear_faults()
    emulator.servo(4).clear_faults()
    response = harness.call(harness.reboot, Trigger.Request())
    assert response.success, response.message
    assert "upper_back_joint" in response.message and "fr_lift_joint" in response.message
    assert emulator.servo(1).torque_limit == 1023 and emulator.servo(4).torque_limit == 1023
    assert emulator.servo(4).torque_enabled  # torque back on after the XL-320's REBOOT
    wait_for(lambda: harness.diag("fr_lift_joint").level == OK, what="recovered diagnostics")


def test_port_disappears_and_is_reopened(harness: Harness, emulator: ServoBusEmulator) -> None:
    emulator.disconnect()
    port = f"dynamixel_driver: port {emulator.port_name}"
    wait_for(lambda: (d := harness.diagnostics.get(port)) and d.level == ERROR, what="port error")
    emulator.reconnect()
    wait_for(lambda: (d := harness.diagnostics.get(port)) and d.level == OK, what="port back")
    harness.send(["lower_back_joint"], [(0.3, [-0.6])])
    entry = QUAD.by_joint("lower_back_joint")
    wait_for(lambda: emulator.servo(2).present_position_ticks == ticks_from_rad(-0.6, entry))
    wait_for(lambda: abs((harness.latest("lower_back_joint") or 9) + 0.6) < 0.006)
    wait_for(lambda: any("lost" in m for m in harness.logs), what="the log line")


@pytest.mark.parametrize(
    ("joints", "points", "log"),
    [
        (["no_such_joint"], [(0.5, [0.1])], "unknown joints"),
        (["upper_back_joint"], [(0.5, [float("nan")])], "non-finite"),
        (["upper_back_joint"], [(0.5, [float("inf")])], "non-finite"),
        (["upper_back_joint"], [(0.5, [0.1]), (0.5, [0.2])], "strictly increase"),
        (["fl_lift_joint"], [(0.5, [-0.3])], "leaves the joint limits"),
    ],
)
def test_bad_trajectories_are_rejected_without_motion(
    harness: Harness, emulator: ServoBusEmulator, joints: list, points: list, log: str
) -> None:
    before = [emulator.servo(i).goal_position_ticks for i in range(1, 11)]
    harness.send(joints, points)
    wait_for(lambda: any("trajectory rejected" in m and log in m for m in harness.logs), what=log)
    time.sleep(0.3)  # several control cycles
    assert [emulator.servo(i).goal_position_ticks for i in range(1, 11)] == before


def test_torque_service(harness: Harness, emulator: ServoBusEmulator) -> None:
    response = harness.call(harness.set_torque, SetBool.Request(data=False))
    assert response.success and not any(emulator.servo(i).torque_enabled for i in range(1, 11))
    emulator.motion_model = False
    emulator.servo(5).present_position_ticks = 700  # pushed by hand while limp
    response = harness.call(harness.set_torque, SetBool.Request(data=True))
    assert response.success and all(emulator.servo(i).torque_enabled for i in range(1, 11))
    time.sleep(0.3)
    assert emulator.servo(5).goal_position_ticks == 700  # holds where it is: no jump back


def test_shutdown_from_another_thread_while_the_loop_runs(
    rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any
) -> None:
    """shutdown_servos() from a thread other than the executor's, mid-cycle, is safe.

    rclpy's executors can still be finishing a callback after spin() returns, so a caller
    that turns torque off afterwards shares the port with a control cycle unless the node
    serialises bus access. Sharing it makes two readers steal each other's reply bytes (the
    port then looks lost) or write to a port the other just closed.
    """
    for attempt in range(5):
        h = Harness(rclpy_context, emulator.port_name, spin_in_background, control_rate_hz=1000.0)
        try:
            for dxl_id in range(1, 11):
                assert emulator.servo(dxl_id).torque_enabled, (attempt, dxl_id)
            time.sleep(0.05 * attempt)  # land somewhere else in the cycle each time
            h.driver.shutdown_servos()  # the spin thread is still running cycles
            assert not any(emulator.servo(i).torque_enabled for i in range(1, 11)), attempt
            time.sleep(0.1)  # cycles after shutdown leave the bus alone
            assert not any(emulator.servo(i).torque_enabled for i in range(1, 11)), attempt
            assert not any("lost" in m for m in h.logs), h.logs
        finally:
            h.stop_spinning()
            h.driver.destroy_node()
            h.probe.destroy_node()
        emulator.servo(1)  # the emulator is still there for the next attempt


def test_executable_with_yaml_and_sigterm_leaves_torque_off(
    ros_domain_id: int, emulator: ServoBusEmulator
) -> None:
    """ros2 run dynamixel_driver dynamixel_driver_node --ros-args --params-file ..."""
    root = PKG.parents[1]
    exe = (
        root / "install" / "dynamixel_driver" / "lib" / "dynamixel_driver" / "dynamixel_driver_node"
    )
    if not exe.is_file():
        pytest.fail(f"{exe} missing: colcon build the package first")
    proc = subprocess.Popen(
        [
            str(exe),
            "--ros-args",
            "--params-file",
            str(PKG / "config" / "quadruped.yaml"),
            "-p",
            f"port:={emulator.port_name}",
            "-p",
            f"packet_timeout_ms:={PATIENT_TIMEOUT_MS}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=os.environ.copy(),
    )
    try:
        wait_for(
            lambda: all(emulator.servo(i).torque_enabled for i in range(1, 11)),
            30,
            "torque on at start",
        )
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out.decode()
    assert not any(emulator.servo(i).torque_enabled for i in range(1, 11)), out.decode()


# ---------------------------------------------------------------- issue 10: motion safety
class Sampler:
    """Every servo's present and goal position, sampled from a thread at about 1 kHz."""

    def __init__(self, emulator: ServoBusEmulator) -> None:
        self.emulator = emulator
        self.samples: list[tuple[float, dict[int, int], dict[int, int]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            present = self.emulator.present_positions()
            goals = {i: self.emulator.servo(i).goal_position_ticks for i in present}
            self.samples.append((time.monotonic(), present, goals))
            time.sleep(0.0002)

    def __enter__(self) -> Sampler:
        for dxl_id in range(1, 11):
            self.emulator.servo(dxl_id).position_envelope(reset=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def rate_hz(self) -> float:
        t = [s[0] for s in self.samples]
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else 0.0

    def spread(self, dxl_id: int) -> int:
        """Largest minus smallest present position seen (samples and the envelope)."""
        seen = [s[1][dxl_id] for s in self.samples]
        lo, hi = self.emulator.servo(dxl_id).position_envelope()
        return int(max(max(seen), hi) - min(min(seen), lo))


def leave_stale_goals(emulator: ServoBusEmulator, offset: int = 150) -> None:
    """Torque off and a Goal Position far from the present one: what another program left."""
    for dxl_id in range(1, 11):
        s = emulator.servo(dxl_id)
        s.set("torque_enable", 0)
        present = s.present_position_ticks
        s.goal_position_ticks = present + offset if present < 512 else present - offset


def assert_no_lurch(sampler: Sampler, what: str) -> None:
    # No assertion on the sampling rate (about 0.4-1 kHz here, depending on the load): the
    # emulator's envelope is widened at every 2 ms motion step, so no lurch falls between.
    assert len(sampler.samples) > 50, len(sampler.samples)
    for dxl_id in range(1, 11):
        # the motion model holds its goal exactly; one tick of rounding is the noise here
        assert sampler.spread(dxl_id) <= 1, (what, dxl_id, sampler.spread(dxl_id))


def test_stale_goals_never_move_a_servo(
    rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any
) -> None:
    """Issue 10 item 1: at start, at ~/set_torque true, at port reopen and after a brown-out,
    a Goal Position left in RAM (or a joint that sagged while limp) moves no servo."""
    leave_stale_goals(emulator)
    with Sampler(emulator) as sampler:
        h = Harness(rclpy_context, emulator.port_name, spin_in_background)
        try:
            wait_for(lambda: all(emulator.servo(i).torque_enabled for i in range(1, 11)))
            time.sleep(0.3)
        finally:
            pass
    try:
        assert_no_lurch(sampler, "start")
        assert all(emulator.servo(i).get("moving_speed") > 0 for i in range(1, 11))

        assert h.call(h.set_torque, SetBool.Request(data=False)).success
        leave_stale_goals(emulator)
        with Sampler(emulator) as sampler:
            response = h.call(h.set_torque, SetBool.Request(data=True))
            assert response.success, response.message
            time.sleep(0.3)
        assert_no_lurch(sampler, "~/set_torque true")

        port = f"dynamixel_driver: port {emulator.port_name}"
        emulator.disconnect()
        wait_for(lambda: (d := h.diagnostics.get(port)) and d.level == ERROR, what="port lost")
        leave_stale_goals(emulator)
        with Sampler(emulator) as sampler:
            emulator.reconnect()
            wait_for(lambda: all(emulator.servo(i).torque_enabled for i in range(1, 11)))
            time.sleep(0.3)
        assert_no_lurch(sampler, "port reopened")

        # Brown-out: silent and limp for 0.5 s, the joints sag by hand meanwhile, then back
        # with RAM defaults (torque off). Torque on by itself would pull them back.
        emulator.brownout(0.5)
        time.sleep(0.1)
        sagged = {}
        for dxl_id in (1, 5):
            s = emulator.servo(dxl_id)
            sagged[dxl_id] = s.present_position_ticks + 40
            s.present_position_ticks = sagged[dxl_id]
        with Sampler(emulator) as sampler:
            wait_for(lambda: not emulator.browned_out, what="power back")
            wait_for(
                lambda: all(emulator.servo(i).torque_enabled for i in range(1, 11)),
                what="re-armed after the brown-out",
            )
            time.sleep(0.3)
        assert_no_lurch(sampler, "brown-out")
        for dxl_id, ticks in sagged.items():
            assert emulator.servo(dxl_id).present_position_ticks == ticks  # held where it sagged
        for joint in ("upper_back_joint", "fr_lift_joint"):
            wait_for(
                lambda joint=joint: (
                    (d := h.diag(joint))
                    and d.level == bytes([1])
                    and "re-armed after losing torque (1 times)" in d.message
                ),
                what=f"{joint} WARN re-armed",
            )
            assert {kv.key: kv.value for kv in h.diag(joint).values}["rearms"] == "1"
        wait_for(lambda: any("lost torque without being told" in m for m in h.logs), what="log")
        # and the robot is driven again ("gait resumes")
        h.send(["fl_lift_joint"], [(0.3, [0.8])])
        entry = QUAD.by_joint("fl_lift_joint")
        wait_for(lambda: emulator.servo(6).present_position_ticks == ticks_from_rad(0.8, entry))
    finally:
        h.close()


def test_a_1_ms_full_range_trajectory_moves_at_the_velocity_limit(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """Issue 10 item 3 on the wire: the follower's set-points (recorded as the node samples
    them) never move faster than the limit, and arrive exactly when distance / limit says;
    the emulated servos' goals never arrive earlier; Moving Speed holds the same limit."""
    from articulated_description.description import joint_limits
    from dynamixel_driver.control_table import model_by_name
    from dynamixel_driver.units import moving_speed_from_rad_s, rad_from_ticks

    node = harness.driver
    urdf = joint_limits("quadruped")
    joints = ["upper_back_joint", "fl_lift_joint"]  # an AX-12A (6.18 rad/s), an XL-320 (11.9)
    idx = [node.joints.index(j) for j in joints]
    vmax = {j: node._velocity_limits[j] for j in joints}
    assert vmax["upper_back_joint"] == pytest.approx(math.tau * 59 / 60)
    assert vmax["fl_lift_joint"] == pytest.approx(urdf["fl_lift_joint"].velocity)
    for entry in QUAD.servos:  # the second line of defence, in the servos' RAM
        expected = moving_speed_from_rad_s(
            node._velocity_limits[entry.joint], model_by_name(entry.model)
        )
        assert emulator.servo(entry.id).get("moving_speed") == expected
    lower = [urdf[j].lower for j in joints]
    upper = [urdf[j].upper for j in joints]
    harness.send(joints, [(0.001, lower)])
    wait_for(lambda: not node.follower.active and node.follower.setpoint[idx[0]] == lower[0])

    record: list[tuple[int, list[float]]] = []
    starts: list[int] = []
    sample, start = node.follower.sample, node.follower.start

    def recorded_sample(now_ns: int):
        q = sample(now_ns)
        record.append((now_ns, q[idx].tolist()))
        return q

    def recorded_start(trajectory, start_ns, now_ns, *args):
        starts.append(now_ns)
        return start(trajectory, start_ns, now_ns, *args)

    node.follower.sample, node.follower.start = recorded_sample, recorded_start
    with Sampler(emulator) as sampler:
        t_pub = time.monotonic()
        harness.send(joints, [(0.001, upper)])  # 3.14 and 1.57 rad in 1 ms
        wait_for(lambda: starts and not node.follower.active, what="arrival")
        wait_for(
            lambda: all(
                abs(
                    emulator.servo(QUAD.by_joint(j).id).present_position_ticks
                    - ticks_from_rad(u, QUAD.by_joint(j))
                )
                <= 1
                for j, u in zip(joints, upper, strict=True)
            ),
            what="servos at the upper limits",
        )
        seen = time.monotonic()  # and the sampler has a sample from after that (load)
        wait_for(lambda: sampler.samples[-1][0] > seen, what="a sample after arrival")
    t0 = starts[0]
    after = [(t, q) for t, q in record if t >= t0]
    for k, j in enumerate(joints):
        d = upper[k] - lower[k]
        for (ta, qa), (tb, qb) in itertools.pairwise(after):
            assert abs(qb[k] - qa[k]) <= vmax[j] * (tb - ta) * 1e-9 * (1 + 1e-9), (j, ta, tb)
        predicted = t0 + d / vmax[j] * 1e9
        arrived = next(t for t, q in after if q[k] == upper[k])
        before = max(t for t, q in after if t < arrived)
        assert before < predicted <= arrived, (j, before - t0, predicted - t0, arrived - t0)
        # at the limit, not slower: every step between set-points sampled before the arrival
        # (a stall of the node may leave none: then the arrival time above is the check)
        speeds = [
            abs(qb[k] - qa[k]) / ((tb - ta) * 1e-9)
            for (ta, qa), (tb, qb) in itertools.pairwise(after)
            if ta < tb < arrived
        ]
        assert speeds == pytest.approx([vmax[j]] * len(speeds), rel=1e-6), (j, speeds)
        # On the wire: the goal register reaches the last tick no earlier than allowed.
        entry = QUAD.by_joint(j)
        top = ticks_from_rad(upper[k], entry)
        first = next(t for t, _, goals in sampler.samples if goals[entry.id] == top)
        half_tick = abs(rad_from_ticks(top, entry) - rad_from_ticks(top - 1, entry)) / 2
        assert first - t_pub >= (d - half_tick) / vmax[j] - 1e-3, (j, first - t_pub)
        # and the servo itself, held to its Moving Speed, gets there no faster than that
        there = next(t for t, present, _ in sampler.samples if present[entry.id] == top)
        register = emulator.servo(entry.id).get("moving_speed")
        servo_speed = register * model_by_name(entry.model).rad_s_per_speed_unit
        # the register's unit (0.111 rpm) and its top (1023) leave it within 0.5 % below
        assert (
            0.995 * vmax[j]
            <= servo_speed
            <= vmax[j] + model_by_name(entry.model).rad_s_per_speed_unit / 2
        )
        assert there - t_pub >= (d - 2 * half_tick) / servo_speed - 1e-3, (j, there - t_pub)
    wait_for(lambda: sum("followed at the limit" in m for m in harness.logs) >= 2, what="logs")
    assert sum("followed at the limit" in m for m in harness.logs) == 2  # once per trajectory


def test_reboot_refuses_a_present_condition_and_leaves_healthy_servos_alone(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """Issue 10 item 4: ~/reboot with no alarm reboots nothing (no servo loses torque);
    with the condition still present it refuses with the reason; once it is gone it
    recovers the servo and re-arms it; on_servo_alarm hold refuses trajectories meanwhile."""
    response = harness.call(harness.reboot, Trigger.Request())
    assert response.success and "nothing rebooted" in response.message, response.message
    time.sleep(0.2)
    assert all(emulator.servo(i).torque_enabled for i in range(1, 11))
    assert not [p for p in list(emulator.rx_log) if p.protocol == 2.0 and p.instruction == 0x08]

    emulator.servo(1).inject("overheating")  # upper_back_joint, AX-12A: Torque Limit -> 0
    wait_for(lambda: any("alarm: overheating; on_servo_alarm hold" in m for m in harness.logs))
    control = "dynamixel_driver: control"
    wait_for(lambda: (d := harness.diagnostics.get(control)) and d.level == ERROR)
    harness.logs.clear()
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])
    wait_for(lambda: any("holding after an alarm on upper_back_joint" in m for m in harness.logs))

    response = harness.call(harness.reboot, Trigger.Request())
    assert not response.success
    temp = emulator.servo(1).temperature_c
    assert f"upper_back_joint: temperature {temp} C over its limit 70 C" in response.message
    assert emulator.servo(1).torque_limit == 0  # not restored

    emulator.servo(1).clear_faults()  # cooled down
    response = harness.call(harness.reboot, Trigger.Request())
    assert response.success, response.message
    assert "upper_back_joint" in response.message and "re-armed" in response.message
    assert emulator.servo(1).torque_limit == 1023 and emulator.servo(1).torque_enabled
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])  # accepted again
    entry = QUAD.by_joint("fl_lift_joint")
    wait_for(lambda: emulator.servo(6).present_position_ticks == ticks_from_rad(0.8, entry))

    reboot_all = harness.probe.create_client(Trigger, "/dynamixel_driver/reboot_all")
    response = harness.call(reboot_all, Trigger.Request())
    assert response.success, response.message
    assert all(emulator.servo(i).torque_enabled for i in range(1, 11))  # re-armed


def test_command_timeout_turns_torque_off(
    rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any
) -> None:
    """Issue 10 item 5 (0.5 s here, production default off): no trajectory for that long
    after the last one ended -> torque off; trajectories are refused until ~/set_torque."""
    h = Harness(
        rclpy_context,
        emulator.port_name,
        spin_in_background,
        command_timeout_s=2.0,
        command_timeout_action="torque_off",
    )
    try:
        h.send(["fl_lift_joint"], [(0.2, [0.5])])
        wait_for(lambda: h.driver.follower.active, what="following")
        wait_for(lambda: not h.driver.follower.active, what="ended")
        ended = time.monotonic()
        time.sleep(1.0)
        assert all(emulator.servo(i).torque_enabled for i in range(1, 11))  # not yet
        wait_for(lambda: not any(emulator.servo(i).torque_enabled for i in range(1, 11)))
        assert time.monotonic() - ended >= 2.0 - 0.05
        wait_for(lambda: any("no trajectory for 2 s after the last one ended" in m for m in h.logs))
        h.send(["fl_lift_joint"], [(0.2, [0.7])])
        wait_for(lambda: any("torque is off after command timeout" in m for m in h.logs))
        assert h.call(h.set_torque, SetBool.Request(data=True)).success
        assert all(emulator.servo(i).torque_enabled for i in range(1, 11))
    finally:
        h.close()


def test_parameters_are_validated_on_set(harness: Harness, emulator: ServoBusEmulator) -> None:
    """Issue 11 item 4 and issue 10: bad values refused with a reason, the old value kept;
    velocity_scale takes effect on the set-points and on the servos' Moving Speed."""
    node = harness.driver
    bad = [
        ("velocity_scale", 0.0),
        ("velocity_scale", math.nan),
        ("velocity_scale", 1.5),
        ("command_timeout_s", -1.0),
        ("command_timeout_s", 0.01),  # shorter than two control cycles (own check)
        ("on_servo_alarm", "explode"),
        ("robot", "snake16"),  # read-only
        ("control_rate_hz", 100.0),  # read-only
    ]
    for name, value in bad:
        before = node.get_parameter(name).value
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, (name, value)
        assert result.reason, (name, value)
        assert node.get_parameter(name).value == before or (
            isinstance(before, float) and math.isnan(before)
        )
    top = emulator.servo(1).get("moving_speed")
    assert node.set_parameters([Parameter("velocity_scale", value=0.5)])[0].successful
    wait_for(lambda: emulator.servo(1).get("moving_speed") == round(top / 2), what="halved")
    assert node.follower.vmax[node.joints.index("upper_back_joint")] == pytest.approx(
        math.tau * 59 / 60 / 2
    )
    d = node.describe_parameter("velocity_scale")
    assert d.floating_point_range[0].from_value == 0.01 and "fraction" in d.description

    # Velocities at the description's limit are still accepted (followed at half of it);
    # above it, refused with the reason.
    top = math.tau * 114 / 60  # XL-320
    harness.logs.clear()
    harness.send(["fl_lift_joint"], [(0.5, [1.0]), (1.0, [1.2])], [[top], [0.0]])
    wait_for(lambda: any("followed at the limit (late)" in m for m in harness.logs))
    harness.send(["fl_lift_joint"], [(0.5, [1.0])], [[top * 1.01]])
    wait_for(lambda: any("beyond its velocity limit 11.938 rad/s" in m for m in harness.logs))


def test_a_servo_that_cannot_be_armed_gets_no_goals(
    rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any
) -> None:
    """Issue 10 item 1: a servo whose present position cannot be read (its replies carry one
    data byte) is not armed, reported (ERROR diagnostics, a log), never sent a goal, and armed
    once it answers properly again."""
    entry = next(s for s in QUAD.servos if s.id == 5)
    other = QUAD.by_joint("fl_lift_joint")
    emulator.servo(5).short_replies = 1
    h = Harness(rclpy_context, emulator.port_name, spin_in_background)
    try:
        wait_for(lambda: any(f"{entry.joint} (id 5) not armed" in m for m in h.logs))
        assert not emulator.servo(5).torque_enabled
        wait_for(
            lambda: (d := h.diag(entry.joint)) and "not armed" in d.message and d.level >= ERROR,
            what="not-armed diagnostics",
        )
        goal = emulator.servo(5).goal_position_ticks
        h.send([entry.joint, other.joint], [(0.3, [0.4, 0.8])])
        wait_for(lambda: emulator.servo(other.id).goal_position_ticks == ticks_from_rad(0.8, other))
        time.sleep(0.3)
        assert emulator.servo(5).goal_position_ticks == goal  # never a goal
        writes = [p for p in list(emulator.rx_log) if p.instruction in (0x03, 0x83)]
        assert writes  # goals were written to the others in the meantime
        emulator.servo(5).clear_faults()
        wait_for(lambda: emulator.servo(5).torque_enabled, what="armed by the supervision")
        wait_for(lambda: "not armed" not in h.diag(entry.joint).message, what="diagnostics")
    finally:
        h.close()


def test_on_servo_alarm_torque_off(
    rclpy_context: Any, emulator: ServoBusEmulator, spin_in_background: Any
) -> None:
    h = Harness(rclpy_context, emulator.port_name, spin_in_background, on_servo_alarm="torque_off")
    try:
        emulator.servo(4).inject("overload")
        wait_for(lambda: not any(emulator.servo(i).torque_enabled for i in range(1, 11)))
        control = "dynamixel_driver: control"
        wait_for(
            lambda: (
                (d := h.diagnostics.get(control))
                and d.level == ERROR
                and "torque off after alarm on fr_lift_joint" in d.message
            )
        )
        h.send(["fl_lift_joint"], [(0.3, [0.8])])
        wait_for(lambda: any("torque is off after alarm on fr_lift_joint" in m for m in h.logs))
    finally:
        h.close()


def test_qos_overrides_are_accepted(rclpy_context: Any, emulator: ServoBusEmulator) -> None:
    """Issue 11 item 6: the standard qos_overrides parameters set a topic's QoS at start
    (the node is only built here: the port opens in its first control cycle)."""
    from rclpy.qos import ReliabilityPolicy

    overrides = {
        "qos_overrides./joint_states.publisher.reliability": "best_effort",
        "qos_overrides./joint_states.publisher.depth": 5,
        "qos_overrides./joint_trajectory.subscription.depth": 1,
    }
    node = DynamixelDriverNode(
        context=rclpy_context,
        parameter_overrides=config_parameters(port=emulator.port_name, **overrides),
    )
    try:
        qos = node._pub_states.qos_profile
        assert qos.reliability == ReliabilityPolicy.BEST_EFFORT and qos.depth == 5
        diag_qos = node._pub_diag.qos_profile
        assert diag_qos.reliability == ReliabilityPolicy.RELIABLE and diag_qos.depth == 10
        (sub,) = node.subscriptions
        assert sub.qos_profile.depth == 1
        assert not emulator.rx_log  # building the node touched no servo
    finally:
        node.destroy_node()


def test_bad_replies_at_torque_on_never_become_goals(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """The bug of issue 10: a reply with a valid checksum but no data or an error code was
    taken as the position right after ~/set_torque true and driven to. Now such a servo is
    not armed, keeps its goal register, and nothing moves; it is armed once it answers
    properly."""
    assert harness.call(harness.set_torque, SetBool.Request(data=False)).success
    emulator.servo(1).error_status = 0x08  # AX-12A: range error bit in every read reply
    emulator.servo(3).out_of_range_position = 0xFFFF  # XL-320
    emulator.servo(8).short_replies = 1  # XL-320: one data byte, CRC correct
    bad = (1, 3, 8)
    goals = {i: emulator.servo(i).goal_position_ticks for i in bad}
    with Sampler(emulator) as sampler:
        response = harness.call(harness.set_torque, SetBool.Request(data=True))
        time.sleep(0.5)
    assert not response.success
    for dxl_id in bad:
        joint = next(s.joint for s in QUAD.servos if s.id == dxl_id)
        assert joint in response.message, response.message
        assert not emulator.servo(dxl_id).torque_enabled
        assert emulator.servo(dxl_id).goal_position_ticks == goals[dxl_id]
    assert all(emulator.servo(i).torque_enabled for i in range(1, 11) if i not in bad)
    assert_no_lurch(sampler, "set_torque with bad replies")
    for dxl_id in bad:
        emulator.servo(dxl_id).clear_faults()
    wait_for(lambda: all(emulator.servo(i).torque_enabled for i in bad), what="armed later")


def test_command_timeout_hold_set_while_running(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """command_timeout_s set live (1 s here; the shipped configs keep it off): hold is a WARN,
    torque stays on, and the next trajectory is followed."""
    node = harness.driver
    assert node.set_parameters([Parameter("command_timeout_s", value=1.0)])[0].successful
    wait_for(
        lambda: any(
            "no trajectory for 1 s after the last one ended: holding" in m for m in harness.logs
        )
    )
    control = "dynamixel_driver: control"
    wait_for(lambda: (d := harness.diagnostics.get(control)) and d.level == bytes([1]))
    assert all(emulator.servo(i).torque_enabled for i in range(1, 11))
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])
    entry = QUAD.by_joint("fl_lift_joint")
    wait_for(lambda: emulator.servo(6).present_position_ticks == ticks_from_rad(0.8, entry))


def test_a_late_stop_still_stops(harness: Harness, emulator: ServoBusEmulator) -> None:
    """A trajectory that ended 0.5 s before it was sent (a loaded machine, a slow network) goes
    to its last point within the limits; one 10 s late is refused. late_trajectory_s is 3 s
    here, not the shipped 1 s: on this loaded VM delivery itself can take most of a second,
    which would make the 0.5 s case late by more than 1 s (test_trajectory.py keeps 1 s)."""
    assert harness.driver.set_parameters([Parameter("late_trajectory_s", value=3.0)])[0].successful
    entry = QUAD.by_joint("fl_lift_joint")

    def stamped(ago_s: float, q: float) -> JointTrajectory:
        msg = JointTrajectory()
        msg.joint_names = [entry.joint]
        stamp = harness.probe.get_clock().now().nanoseconds - round(ago_s * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        p = JointTrajectoryPoint()
        p.positions = [q]
        msg.points.append(p)
        return msg

    harness.pub.publish(stamped(10.0, 0.3))
    wait_for(lambda: any("more than 3 s (check header.stamp" in m for m in harness.logs))
    harness.pub.publish(stamped(0.5, 0.6))
    target = ticks_from_rad(0.6, entry)
    try:
        wait_for(lambda: emulator.servo(entry.id).present_position_ticks == target)
    except AssertionError:
        raise AssertionError(
            f"{emulator.servo(entry.id).present_position_ticks} != {target}: {harness.logs}"
        ) from None
    wait_for(lambda: any("going to its last point" in m for m in harness.logs), what="log")


def test_continue_ends_a_hold_after_an_alarm(harness: Harness, emulator: ServoBusEmulator) -> None:
    emulator.servo(4).inject("overload")  # fr_lift_joint
    wait_for(lambda: any("alarm: overload; on_servo_alarm hold" in m for m in harness.logs))
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])
    wait_for(lambda: any("holding after an alarm on fr_lift_joint" in m for m in harness.logs))
    node = harness.driver
    assert node.set_parameters([Parameter("on_servo_alarm", value="continue")])[0].successful
    harness.send(["fl_lift_joint"], [(0.3, [0.8])])
    entry = QUAD.by_joint("fl_lift_joint")
    wait_for(lambda: emulator.servo(6).present_position_ticks == ticks_from_rad(0.8, entry))
    assert emulator.servo(4).torque_limit == 0  # the alarmed servo itself stays shut down


def test_port_diagnostics_report_the_cycle_rate(
    harness: Harness, emulator: ServoBusEmulator
) -> None:
    """/diagnostics: the achieved cycle rate beside the bus limit and the latency timer (the
    emulator's pty has none: no USB serial adapter, so no warning)."""
    port = f"dynamixel_driver: port {emulator.port_name}"

    def values() -> dict[str, str]:
        d = harness.diagnostics.get(port)
        return {kv.key: kv.value for kv in d.values} if d is not None else {}

    wait_for(lambda: values().get("cycle_rate_hz", "unknown") != "unknown", what="cycle rate")
    v = values()
    assert 0.0 < float(v["cycle_rate_hz"]) <= float(v["bus_limit_hz"])
    assert v["latency_timer_ms"].startswith("none")
    assert harness.diagnostics[port].level == OK


def test_a_servo_of_another_model_is_refused_at_start(
    rclpy_context: Any, spin_in_background: Any, tmp_path: Path
) -> None:
    """The quadruped's servo 3 is an XL-320 in the servo map; here it is an XM430-W350 (also
    Protocol 2.0, so it answers): the port is refused, both models named, no torque on."""
    chain = [(s.id, "XM430-W350" if s.id == 3 else s.model, s.protocol) for s in QUAD.servos]
    with ServoBusEmulator(chain, link=tmp_path / "ttyDXL") as em:
        driver = DynamixelDriverNode(
            context=rclpy_context,
            parameter_overrides=config_parameters(
                port=em.port_name, packet_timeout_ms=PATIENT_TIMEOUT_MS
            ),
        )
        probe = rclpy.create_node("probe", context=rclpy_context)
        seen: dict[str, Any] = {}
        logs: list[str] = []
        probe.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: seen.update({s.name: s for s in m.status}),
            10,
        )
        probe.create_subscription(Log, "/rosout", lambda m: logs.append(m.msg), 100)
        executor = MultiThreadedExecutor(num_threads=2, context=rclpy_context)
        executor.add_node(driver)
        executor.add_node(probe)
        stop = spin_in_background(executor)
        try:
            port = f"dynamixel_driver: port {em.port_name}"
            d = wait_for(
                lambda: (
                    (s := seen.get(port)) is not None and "reports XM430-W350" in s.message and s
                ),
                what="port refused",
            )
            assert d.level == b"\x02"  # ERROR
            assert "the servo map says XL-320 (model number 350)" in d.message
            assert "model number 1020" in d.message
            wait_for(lambda: any("reports XM430-W350" in m for m in logs), what="logged")
            assert not any(em.servo(s.id).torque_enabled for s in QUAD.servos)
        finally:
            stop()
            driver.shutdown_servos()
            driver.destroy_node()
            probe.destroy_node()


@pytest.mark.parametrize("sim_time", [True, False])
def test_the_bus_schedules_its_status_reads_and_probes_on_the_node_clock(
    rclpy_context: Any, spin_in_background: Any, emulator: ServoBusEmulator, sim_time: bool
) -> None:
    """On simulated time the status round robin and the stale probing follow /clock (when a
    fault is found then depends on the simulation, not on the machine's speed); on the
    system clock they stay monotonic."""
    from rosgraph_msgs.msg import Clock

    driver = DynamixelDriverNode(
        context=rclpy_context,
        parameter_overrides=config_parameters(
            port=emulator.port_name, packet_timeout_ms=PATIENT_TIMEOUT_MS, use_sim_time=sim_time
        ),
    )
    probe = rclpy.create_node("probe", context=rclpy_context)
    clock = probe.create_publisher(Clock, "/clock", 10)
    executor = MultiThreadedExecutor(num_threads=2, context=rclpy_context)
    executor.add_node(driver)
    executor.add_node(probe)
    stop = spin_in_background(executor)
    try:
        assert driver.bus._clock is driver.schedule_clock
        if not sim_time:
            assert driver.schedule_clock is time.monotonic
            return

        def at(seconds: float) -> bool:
            msg = Clock()
            msg.clock.sec = int(seconds)
            clock.publish(msg)
            return driver.schedule_clock() == seconds

        wait_for(lambda: at(1234.0), what="the driver's clock at /clock")
    finally:
        stop()
        driver.shutdown_servos()
        driver.destroy_node()
        probe.destroy_node()
