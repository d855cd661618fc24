"""gait_planner_node over real DDS (loopback): trajectories arrive, are re-published before they
run out and stay continuous across a parameter change; start and stop; motion safety (issue 10
item 7): every invalid parameter refused with the old value kept, a stopped planner silent, the
first plan from a displaced pose within the velocity limits, a saturating gait clipped exactly
to the limits the driver has."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.dds


def _interp(msg, t: float) -> np.ndarray:
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
    t0 = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    q = np.array([p.positions for p in msg.points])
    return np.array([np.interp(t - t0, times, q[:, j]) for j in range(q.shape[1])])


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _times(msg) -> np.ndarray:
    ns = [p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec for p in msg.points]
    return np.array(ns, float) * 1e-9


class Harness:
    """The planner and a listener node (trajectories in, joint states out) on one executor."""

    def __init__(self, context, spin_in_background, **overrides) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from gait_planner.node import GaitPlannerNode

        self.planner = GaitPlannerNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
        )
        self.listener = Node("listener", context=context)
        self.received: list = []
        self.lock = threading.Lock()
        self.measured: np.ndarray | None = None  # published as /joint_states at 20 Hz
        self.listener.create_subscription(JointTrajectory, "/joint_trajectory", self._on_msg, 100)
        self._js_pub = self.listener.create_publisher(JointState, "/joint_states", 10)
        self.listener.create_timer(0.05, self._publish_joint_state)
        self._JointState = JointState
        self._Trigger = Trigger
        self.clients = {
            n: self.listener.create_client(Trigger, f"/gait_planner_node/{n}")
            for n in ("start", "stop")
        }
        # one thread, as the node runs (articulated_common.ros_node.run): on rclpy's
        # MultiThreadedExecutor the planner's 0.3 s timer went up to 1.2 s without firing
        # (1 run in 4), then fired twice
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.planner)
        self.executor.add_node(self.listener)
        self.stop_spinning = spin_in_background(self.executor)

    def _on_msg(self, msg) -> None:
        with self.lock:
            self.received.append(msg)

    def _publish_joint_state(self) -> None:
        if self.measured is None:
            return
        msg = self._JointState()
        msg.name = list(self.planner.joint_names)
        msg.position = [float(x) for x in self.measured]
        self._js_pub.publish(msg)

    def count(self) -> int:
        with self.lock:
            return len(self.received)

    def wait_for(self, n: int, timeout: float = 20.0) -> list:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.received) >= n:
                    return list(self.received)
            time.sleep(0.02)
        raise AssertionError(f"only {self.count()} trajectories arrived, {n} expected")

    def call(self, name: str, timeout: float = 10.0):
        client = self.clients[name]
        assert client.wait_for_service(timeout_sec=timeout)
        fut = client.call_async(self._Trigger.Request())
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert fut.done(), f"~/{name} did not answer"
        return fut.result()

    def wait_until_measured(self, timeout: float = 10.0) -> None:
        """Until the planner has a complete, fresh joint state."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.planner._lock:
                q, _ = self.planner.measured.pose(self.planner._now(), 0.5)
            if q is not None:
                return
            time.sleep(0.02)
        raise AssertionError("the planner never received a complete /joint_states")

    def close(self) -> None:
        self.stop_spinning()
        self.planner.destroy_node()
        self.listener.destroy_node()


@pytest.fixture
def harness(rclpy_context, spin_in_background):
    made = []

    def make(**overrides) -> Harness:
        h = Harness(rclpy_context, spin_in_background, **overrides)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def test_node_publishes_continuous_rolling_trajectories(harness) -> None:
    from rclpy.parameter import Parameter

    from articulated_description import actuated_joint_names

    h = harness(horizon_s=1.0, publish_period_s=0.3, dt_s=0.02)
    planner = h.planner
    assert h.count() == 0  # autostart waits for a measured pose
    h.measured = planner.gen.pose(planner._now())  # the robot stands in the gait's start shape
    msgs = h.wait_for(4)
    assert msgs[-1].joint_names == actuated_joint_names("quadruped")
    for a, b in itertools.pairwise(msgs):
        horizon_end = _stamp(a) + 1.0
        assert _stamp(b) < horizon_end, "re-published before the previous horizon ran out"
        assert np.allclose(_interp(a, _stamp(b)), b.points[0].positions, atol=0.02)
    n = len(h.wait_for(1))
    result = planner.set_parameters_atomically(
        [Parameter("use_gait_frequency", value=False), Parameter("frequency", value=1.0)]
    )
    assert result.successful, result.reason
    t_change = planner.gen._t_anchor  # the phase was re-anchored there
    msgs = h.wait_for(n + 3)
    before = [m for m in msgs if _stamp(m) <= t_change][-1]
    after = [m for m in msgs if _stamp(m) > t_change]
    # the plan in force at the change and the new frequency's plan agree at the change (the
    # phase is continuous), and what is published after it is the new plan
    assert np.allclose(_interp(before, t_change), planner.gen.pose(t_change), atol=0.02)
    # a stamp as float seconds near 1.8e9 s carries ~2e-7 s of rounding, ~1e-6 rad at this
    # frequency; the tolerance allows for that rounding and nothing more
    first = after[0]
    assert np.allclose(first.points[0].positions, planner.gen.pose(_stamp(first)), atol=1e-5)
    for a, b in itertools.pairwise(after):
        assert np.allclose(_interp(a, _stamp(b)), b.points[0].positions, atol=0.02)
    assert planner.gen.frequency_hz == pytest.approx(1.0)
    # stop: a single holding point; start: the rolling horizon again
    response = h.call("stop")
    assert response.success and not planner.gen.running
    time.sleep(0.4)
    with h.lock:
        assert len(h.received[-1].points) == 1
    response = h.call("start")
    assert response.success and planner.gen.running, response.message


@pytest.mark.slow
def test_stopped_planner_is_silent_and_starts_from_the_measured_pose(harness) -> None:
    """Stopped: nothing on /joint_trajectory for 5 s (so a user's own trajectory is never
    overridden); no start without a measured pose; the first plan from a displaced pose ramps
    from it with every consecutive pair of points within the velocity limits; a stop sends
    one hold and then nothing for 5 s."""
    from rclpy.parameter import Parameter

    h = harness(autostart=False)
    planner = h.planner
    lo, hi, vmax = planner.limits.lower, planner.limits.upper, planner.limits.velocity
    response = h.call("start")
    assert not response.success and "not started" in response.message
    assert "joint state" in response.message
    time.sleep(5.0)
    assert h.count() == 0, "a stopped planner published"
    # a pose far from the gait's start: every joint at one of its limits
    displaced = np.where(np.arange(len(lo)) % 2, lo, hi)
    h.measured = displaced
    h.wait_until_measured()
    response = h.call("start")
    assert response.success, response.message
    scale = planner.get_parameter("ramp_velocity_scale").value
    ramp_s = planner.gen.ramp_end - _stamp(h.wait_for(1)[0])
    assert ramp_s > 0.3  # a real ramp: the back joints travel up to 2.5 rad
    msgs = h.wait_for(math.ceil(ramp_s / 0.5) + 3)
    first = msgs[0]
    assert np.array_equal(first.points[0].positions, displaced)  # from where the robot is
    for msg in msgs:
        t = _times(msg)
        q = np.array([p.positions for p in msg.points])
        speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        assert np.all(speed <= vmax), "a consecutive pair of points exceeds a velocity limit"
        ramp = t[1:] + _stamp(msg) <= planner.gen.ramp_end
        # ramp portion: within ramp_velocity_scale of the limits (ns rounding of the times)
        assert np.all(speed[ramp] <= scale * vmax * (1 + 1e-6))
        assert np.all((q >= lo) & (q <= hi))
    # the phase of a running gait never jumps
    assert not planner.set_parameters([Parameter("phase", value=1.0)])[0].successful
    response = h.call("stop")
    assert response.success and response.message == "stopped"
    time.sleep(0.3)
    n = h.count()
    with h.lock:
        hold = h.received[-1]
        assert len(hold.points) == 1  # the one hold, far enough ahead to survive a late delivery
    assert _times(hold)[0] == pytest.approx(0.5)
    time.sleep(5.0)
    assert h.count() == n, "a stopped planner published after its hold"
    assert h.call("stop").message == "already stopped"
    assert h.count() == n
    # a phase set while stopped (even the value already set: the gait ran on since) puts the
    # gait there and moves the robot once, from the measured pose, within the ramp's limits
    h.measured = displaced
    time.sleep(0.3)
    assert planner.set_parameters([Parameter("phase", value=0.0)])[0].successful
    ramp = h.wait_for(n + 1)[n]
    assert float(planner.gen.phase(planner._now())) == 0.0
    t = _times(ramp)
    q = np.array([p.positions for p in ramp.points])
    assert len(ramp.points) > 2 and np.array_equal(q[0], displaced)
    assert _stamp(ramp) == 0.0  # runs when it arrives, whole (the robot is at rest)
    assert np.array_equal(q[-1], planner.gen.pose(0.0))
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= scale * vmax * (1 + 1e-6))
    time.sleep(1.0)
    assert h.count() == n + 1  # once


INVALID = [
    ("frequency", math.inf),
    ("frequency", math.nan),
    ("frequency", 0.0),
    ("frequency", -1.0),
    ("frequency", 1e6),
    ("frequency", 1.0),  # use_gait_frequency is true: refused, not silently ignored
    ("dt_s", 0.0),
    ("dt_s", -0.05),
    ("dt_s", math.nan),
    ("dt_s", 0.5),  # 4 points per cycle at 0.5 Hz
    ("horizon_s", 0.3),  # not longer than publish_period_s (0.5)
    ("horizon_s", math.inf),
    ("amplitude_scale", math.nan),
    ("amplitude_scale", -1.0),
    ("amplitude_scale", 3.0),
    ("transition_s", 0.0),
    ("transition_s", math.nan),
    ("direction", 0),
    ("direction", 2),
    ("phase", math.nan),
    ("phase", math.inf),
    ("phase", 1.0),  # while running
    ("gait", "moonwalk"),
    ("robot", "snake16"),  # read-only
    ("publish_period_s", 0.2),  # read-only
    ("ramp_velocity_scale", 0.0),
    ("joint_state_timeout_s", -1.0),
]


def test_every_invalid_parameter_is_refused_and_the_old_value_kept(harness) -> None:
    from rclpy.parameter import Parameter

    h = harness()
    planner = h.planner
    h.measured = planner.gen.pose(planner._now())
    h.wait_for(1)
    assert planner.gen.running
    for name, value in INVALID:
        old = planner.get_parameter(name).value
        result = planner.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, f"{name}={value!r} accepted"
        assert result.reason, f"{name}={value!r} refused without a reason"
        assert planner.get_parameter(name).value == old
    # atomic sets are refused as a whole: the speed bound (upper back at 5 Hz: 18.8 rad/s)
    result = planner.set_parameters_atomically(
        [Parameter("use_gait_frequency", value=False), Parameter("frequency", value=5.0)]
    )
    assert not result.successful and "velocity limit" in result.reason and "Hz" in result.reason
    assert planner.get_parameter("use_gait_frequency").value is True
    assert planner.gen.frequency_hz == pytest.approx(0.5)
    # ... and the node keeps planning, finite and within the limits
    n = h.count()
    msgs = h.wait_for(n + 3)
    for msg in msgs[n:]:
        q = np.array([p.positions for p in msg.points])
        assert np.all(np.isfinite(q)) and len(msg.points) == 41
        assert np.all((q >= planner.limits.lower) & (q <= planner.limits.upper))
    result = planner.set_parameters_atomically(
        [Parameter("use_gait_frequency", value=False), Parameter("frequency", value=1.2)]
    )
    assert result.successful, result.reason
    assert planner.gen.frequency_hz == pytest.approx(1.2)


SNAKE_BIG_WAVES = (
    "big_waves: {A_odd: 0.3, A_even: 1.8, psi_odd: 0.6, psi_even: 0.6,"
    " nu_odd: 3.14159, nu_even: 3.14159, eta: 1.5708}\n"
)


@pytest.mark.parametrize("robot", ["quadruped", "snake16"])
def test_saturating_gait_is_published_exactly_within_the_limits(
    harness, robot: str, tmp_path
) -> None:
    """Every published point lies in [lower, upper] of joint_limits(robot), no tolerance, and
    the saturated joints sit exactly on them; the gait keeps running (one cycle observed)."""
    from articulated_description import load_servo_map
    from dynamixel_driver.trajectory import parse_trajectory

    if robot == "quadruped":  # legs at 2 x 0.6 rad against +-pi/3 shoulders
        overrides = {"amplitude_scale": 2.0}
    else:  # lateral waves of 1.8 rad against +-pi/2
        path = tmp_path / "presets.yaml"
        path.write_text(SNAKE_BIG_WAVES)
        overrides = {"robot": "snake16", "gait": "big_waves", "gait_file": str(path)}
    h = harness(**overrides)
    planner = h.planner
    h.measured = planner.gen.pose(planner._now())
    msgs = h.wait_for(5)  # 2 s cycle, 2 s horizons every 0.5 s
    servo_map = load_servo_map(robot)
    lower = np.array([servo_map.by_joint(j).min_rad for j in planner.joint_names])
    upper = np.array([servo_map.by_joint(j).max_rad for j in planner.joint_names])
    on_limit = np.zeros(len(lower), bool)
    driver_limits = {e.joint: (e.min_rad, e.max_rad) for e in servo_map.servos}
    for msg in msgs:
        q = np.array([p.positions for p in msg.points])
        assert np.all(q >= lower) and np.all(q <= upper)
        on_limit |= np.any((q == lower) | (q == upper), axis=0)
        # the driver's own check, rejecting (not clamping) what lies outside its limits
        ns = [p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec for p in msg.points]
        parse_trajectory(
            list(msg.joint_names),
            ns,
            [list(p.positions) for p in msg.points],
            all_joints=list(driver_limits),
            limits=driver_limits,
            clamp=False,
        )
    saturating = {"quadruped": "fr_shoulder_joint", "snake16": "joint_02"}[robot]
    assert on_limit[planner.joint_names.index(saturating)]
    assert planner.gen.running


# -- the real ros2 command line (ros2cli, installed in the workspace's venv) ---------------------


def _ros2_env() -> tuple[str, dict]:
    """The ``ros2`` executable and an environment where it finds its own verbs."""
    import os
    import shutil
    import sys
    from pathlib import Path

    exe = shutil.which("ros2") or str(Path(sys.executable).parent / "ros2")
    if not Path(exe).exists():
        pytest.skip("the ros2 command line is not installed (../shared/tools/ros2-clients-install)")
    env = dict(os.environ)
    marker = Path(sys.prefix) / "share/ament_index/resource_index/packages/ros2cli"
    if marker.exists():  # ros2cli installed into the venv registers its packages there
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(
            p for p in (env.get("AMENT_PREFIX_PATH", ""), sys.prefix) if p
        )
    env["PYTHONUNBUFFERED"] = "1"
    return exe, env


@pytest.mark.slow
def test_help_exits_0_without_starting(ros_domain_id: int) -> None:
    import subprocess

    ros2, env = _ros2_env()
    out = subprocess.run(
        [ros2, "run", "gait_planner", "gait_planner_node", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert "Parameters" in out.stdout and "use_gait_frequency" in out.stdout
    assert "/joint_trajectory" in out.stdout and "~/start" in out.stdout
    assert "gait_planner_node]" not in out.stdout + out.stderr  # no node was made: no log
    # a start value the node would refuse later: no node, exit 1, the reason said
    out = subprocess.run(
        [ros2, "run", "gait_planner", "gait_planner_node", "--ros-args", "-p", "horizon_s:=0.3"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    assert "publish_period_s (0.5) must be shorter than horizon_s (0.3)" in out.stdout + out.stderr


@pytest.mark.slow
def test_ros2_param_cli_refuses_with_the_nodes_reason_and_dump_reloads(
    ros_domain_id: int, tmp_path
) -> None:
    """``ros2 param set`` prints the node's reason for a refused value; ``ros2 param dump``
    gives a file that ``--params-file`` accepts and that reproduces the configuration."""
    import os
    import signal
    import subprocess

    ros2, env = _ros2_env()
    node = "/gait_planner_node"
    # No daemon left behind. Each call discovers the graph afresh: --timeout makes it wait up
    # to 20 s for the node to appear (a fixed --spin-time of 2 s still missed it in CI on a
    # loaded 2-core machine: "Node not found"); a node that is up is found at once.
    cli = ["--no-daemon", "--timeout", "20"]

    def param(*args: str) -> str:
        out = subprocess.run(
            [ros2, "param", args[0], *cli, node, *args[1:]],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        return out.stdout + out.stderr

    def start(*ros_args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [ros2, "run", "gait_planner", "gait_planner_node", "--ros-args", *ros_args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,  # its own process group: ros2 run and the node it runs
        )
        deadline = time.monotonic() + 60
        while "Boolean value is" not in param("get", "autostart"):
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "the node did not come up"
        return proc

    def end(proc: subprocess.Popen) -> str:
        # Ctrl-C reaches the whole process group (ros2 run waits for the node it started)
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise
        assert proc.returncode == 0, out
        return out

    proc = start("-p", "autostart:=false")
    try:
        out = param("set", "dt_s", "0.0")
        assert "Setting parameter failed" in out and "dt_s" in out
        assert "Set parameter successful" in param("set", "use_gait_frequency", "false")
        out = param("set", "frequency", "5.0")  # the node's own reason: the speed bound
        assert "Setting parameter failed" in out and "velocity limit" in out, out
        assert "Double value is: 0.5" in param("get", "frequency")
        assert "Set parameter successful" in param("set", "frequency", "1.0")
        dump = tmp_path / "dump.yaml"
        dump.write_text(param("dump"))
        assert "frequency: 1.0" in dump.read_text()
    finally:
        end(proc)
    proc = start("--params-file", str(dump))
    try:
        assert "Double value is: 1.0" in param("get", "frequency")
        assert "Boolean value is: False" in param("get", "use_gait_frequency")
    finally:
        log = end(proc)
    assert "rosout" not in log  # no "Failed to publish log message to rosout"


# -- joint failures (issue 17 items 1, 2, 4) --------------------------------------------------
_FAILURES = "gait_planner_node: joint failures"


class DiagnosticsPeer:
    """A driver-like /diagnostics publisher and a reader of the planner's own status."""

    def __init__(self, h: Harness) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.h, self._Array = h, DiagnosticArray
        self.reports: list[dict] = []
        self.lock = threading.Lock()
        self.pub = h.listener.create_publisher(DiagnosticArray, "/diagnostics", 10)
        h.listener.create_subscription(DiagnosticArray, "/diagnostics", self._on_msg, 50)

    def _on_msg(self, msg) -> None:
        for st in msg.status:
            if st.name == _FAILURES:
                values = {kv.key: kv.value for kv in st.values}
                with self.lock:
                    self.reports.append(dict(values, _message=st.message, _level=st.level[0]))

    def driver_array(self, stale: str = "", malformed: bool = False):
        """What dynamixel_driver publishes: port, control, one status per servo."""
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        from articulated_description import load_servo_map

        msg = self._Array()
        port = DiagnosticStatus(name="dynamixel_driver: port /dev/ttyUSB0", level=b"\x00")
        msg.status.append(port)
        msg.status.append(DiagnosticStatus(name="dynamixel_driver: control", level=b"\x00"))
        for s in load_servo_map("quadruped").servos:
            level, is_stale = (3, "true") if s.joint == stale else (0, "false")
            st = DiagnosticStatus(
                name=f"dynamixel_driver: {s.joint}",
                hardware_id=f"/dev/ttyUSB0 id {s.id}",
                level=bytes([level]),
                message="stale: no reply for 3 cycles" if is_stale == "true" else "ok",
            )
            st.values = [
                KeyValue(key="id", value=str(s.id)),
                KeyValue(key="error_flags", value="none"),
                KeyValue(key="stale", value=is_stale),
            ]
            msg.status.append(st)
        if malformed:  # hostile: an unknown joint, a wrong id, a level out of range
            msg.status.append(DiagnosticStatus(name="dynamixel_driver: tail_joint", level=b"\x03"))
            bad_id = DiagnosticStatus(name="dynamixel_driver: fr_lift_joint", level=b"\x03")
            bad_id.values = [KeyValue(key="id", value="77"), KeyValue(key="stale", value="true")]
            msg.status.append(bad_id)
            msg.status.append(
                DiagnosticStatus(name="dynamixel_driver: hl_lift_joint", level=b"\x09")
            )
        return msg

    def wait_report(self, pred, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for r in reversed(self.reports):
                    if pred(r):
                        return r
            time.sleep(0.05)
        with self.lock:
            last = self.reports[-1] if self.reports else None
        raise AssertionError(f"no such planner report within {timeout} s; last: {last}")


@pytest.mark.slow
def test_stale_servo_redesigns_and_switches_continuously(harness) -> None:
    """A driver-like /diagnostics with upper_back_joint stale (after malformed statuses): the
    planner's /diagnostics reports the re-design with the offsets failure.redesign gives
    offline for the same failure; the published plans stay within velocity limit x dt across
    the switches and, after the cross-fade, follow the new offsets with the joint held."""
    import json

    from gait_planner.design import gait_offsets
    from gait_planner.failure import Failure, redesign
    from gait_planner.failure_events import held_gait_source
    from gait_planner.quadruped_gaits import QuadrupedGait, load_gait_file
    from gait_planner.rft_simulation import QuadrupedRFTSimulation
    from gait_planner.shape_space import TorusGrid, wrap
    from gait_planner.trajectory import load_gait_source

    h = harness(robot="quadruped", redesign_grid=16, redesign_samples=48)
    h.measured = load_gait_source("quadruped", "optimal").positions(np.array([0.0]))[0]
    h.wait_for(2)
    peer = DiagnosticsPeer(h)
    for _ in range(3):  # malformed and all well: nothing fails, the count goes up
        peer.pub.publish(peer.driver_array(malformed=True))
        time.sleep(0.1)
    r = peer.wait_report(lambda r: int(r["malformed_statuses"]) >= 3, 10.0)
    assert r["failed_joints"] == "" and r["state"] == "no failure"
    n_before = h.count()
    done = threading.Event()

    def driver() -> None:  # the driver publishes on, the servo stays stale
        while not done.is_set():
            peer.pub.publish(peer.driver_array(stale="upper_back_joint", malformed=True))
            time.sleep(0.2)

    threading.Thread(target=driver, daemon=True).start()
    try:
        # the production bound (20 s) is the node's default; this wait is for a loaded VM
        r = peer.wait_report(lambda r: r["state"].startswith("re-designed"), 90.0)
    finally:
        done.set()
    t_report = h.planner._now()
    assert r["state"] == "re-designed: new offsets", r
    assert r["failed_joints"] == "upper_back_joint" and r["kept_old_gait"] == "false"
    assert "upper_back_joint: stale" in r["detected"]
    assert int(r["malformed_statuses"]) > 3
    assert float(r["redesign_time_s"]) <= float(r["redesign_time_bound_s"]) == 20.0
    angle = json.loads(r["held_angles_rad"])[0]
    assert angle == pytest.approx(h.measured[h.planner.joint_names.index("upper_back_joint")])

    # offline, the same failure and settings: failure.redesign as design --fail calls it
    family, gaits = load_gait_file()
    gait = gaits["optimal"]
    sim = QuadrupedRFTSimulation()
    failure = Failure(("upper_back_joint",), "held", (angle,))
    offline = redesign(
        sim.model, family.subsystems(sim.robot), gait_offsets(gait), failure, TorusGrid(16), 48
    )
    new = np.array(json.loads(r["new_offsets_rad"]), dtype=float)
    np.testing.assert_allclose(new, offline.new_offsets, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        json.loads(r["old_offsets_rad"]), offline.old_offsets, rtol=0, atol=1e-12
    )
    assert float(r["predicted_after_redesign_m"]) == pytest.approx(
        float(offline.after_new[0]), abs=1e-12
    )
    psi = np.where(np.isnan(offline.new_offsets), offline.old_offsets, offline.new_offsets)
    new_gait = QuadrupedGait("optimal", float(wrap(-psi[1])), float(wrap(-psi[2])), family)
    assert float(r["predicted_after_redesign_m"]) > float(r["predicted_after_old_gait_m"])

    # plans after the switch's cross-fade (transition_s 1 s) and one horizon more
    time.sleep(1.0 + 2.5)
    msgs = h.wait_for(n_before + 4)[n_before - 1 :]
    vmax = h.planner.limits.velocity
    for a, b in itertools.pairwise(msgs):
        for m in (a, b):
            q, t = np.array([p.positions for p in m.points]), _times(m)
            step = np.abs(np.diff(q, axis=0))
            assert np.all(step <= vmax * np.diff(t)[:, None] * (1 + 1e-9) + 1e-12)
        # where the next plan begins, the previous one is at most one limited step away
        gap = np.abs(_interp(a, _stamp(b)) - np.array(b.points[0].positions))
        assert np.all(gap <= vmax * h.planner._param("dt_s") + 1e-9), gap
    with h.planner._lock:  # the switch made (not waiting for a fade), and when its fade ends
        assert h.planner._deferred is None
        fade_end = h.planner._fade_until
    assert fade_end > t_report - 1.0
    last = msgs[-1]
    t_abs = _stamp(last) + _times(last)
    late = t_abs >= fade_end
    assert late.sum() >= 10
    robot = sim.robot
    new_src = held_gait_source(new_gait, robot, failure)
    old_src = held_gait_source(gait, robot, failure)
    with h.planner._lock:
        theta = h.planner.gen.phase(t_abs[late])
    q = np.array([p.positions for p in last.points])[late]
    # atol: absolute times near 1.8e9 s are doubles 2.4e-7 s apart, and a joint moves at most
    # 6.2 rad/s: the phase read back is that far off; the gaits differ by more than 0.05 rad
    np.testing.assert_allclose(q, h.planner.limits.clip(new_src.positions(theta)), atol=1e-5)
    assert np.max(np.abs(q - h.planner.limits.clip(old_src.positions(theta)))) > 0.05
    k = h.planner.joint_names.index("upper_back_joint")
    assert np.all(q[:, k] == angle)


def test_snake_failure_is_reported_gait_kept_and_unknown_names_refused(harness) -> None:
    """No hierarchy for the snake: a declared failure is reported on /diagnostics and the gait
    kept; failed_joints with a name the robot does not have is refused with the reason (also
    through the real ros2 CLI)."""
    import subprocess

    from rclpy.parameter import Parameter

    h = harness(robot="snake16", gait="rolling", autostart=False)
    peer = DiagnosticsPeer(h)
    res = h.planner.set_parameters(
        [Parameter("failed_joints", value=["joint_05", "fr_lift_joint"])]
    )
    assert not res[0].successful and "unknown joints ['fr_lift_joint']" in res[0].reason
    assert h.planner.get_parameter("failed_joints").value == []
    gait_before = h.planner.gen.gait
    res = h.planner.set_parameters([Parameter("failed_joints", value=["joint_05"])])
    assert res[0].successful
    r = peer.wait_report(lambda r: r["failed_joints"] == "joint_05", 10.0)
    assert r["state"] == "reported, gait kept" and r["kept_old_gait"] == "true"
    assert r["hierarchy"].startswith("false") and "gait kept" in r["_message"]
    assert h.planner.gen.gait is gait_before
    ros2, env = _ros2_env()
    args = ["failed_joints", "[joint_05, tail]"]
    out = subprocess.run(
        [ros2, "param", "set", "--no-daemon", "--timeout", "20", "/gait_planner_node", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    text = out.stdout + out.stderr
    assert "Setting parameter failed" in text and "unknown joints ['tail']" in text, text
    assert h.planner.get_parameter("failed_joints").value == ["joint_05"]


def test_redesign_over_its_time_bound_keeps_the_old_gait(harness) -> None:
    """A re-design that returns after redesign_timeout_s is dropped: the old offsets stay (the
    failed joint held), the report says so; ~/clear_failures forgets the declared joint too
    (failed_joints becomes []) and the configured gait is back."""
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    h = harness(robot="quadruped", autostart=False, redesign_timeout_s=0.5)
    peer = DiagnosticsPeer(h)
    real = h.planner._redesigner.run

    def slow(gait, failure):
        out = real(gait, failure)
        time.sleep(1.0)  # past the 0.5 s bound however fast the re-design was
        return out

    h.planner._redesigner.run = slow
    res = h.planner.set_parameters([Parameter("failed_joints", value=["upper_back_joint"])])
    assert res[0].successful
    r = peer.wait_report(lambda r: "new_offsets_rad" in r, 60.0)
    assert r["state"].startswith("over the time bound ("), r
    assert r["kept_old_gait"] == "true" and float(r["redesign_time_s"]) > 0.5
    assert h.planner.gen.gait.name == "optimal (upper_back_joint held)"
    assert h.planner._current is h.planner._configured
    client = h.listener.create_client(Trigger, "/gait_planner_node/clear_failures")
    assert client.wait_for_service(timeout_sec=10)
    fut = client.call_async(Trigger.Request())
    deadline = time.monotonic() + 10
    while not fut.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert fut.result().message == "failures forgotten: upper_back_joint"
    assert h.planner.get_parameter("failed_joints").value == []
    r = peer.wait_report(lambda r: r["state"] == "no failure" and r["failed_joints"] == "", 10.0)
    assert h.planner.gen.gait.name == "optimal"
    # declared again, then [] set directly (typed: rclpy takes an untyped [] for bytes)
    empty = Parameter("failed_joints", Parameter.Type.STRING_ARRAY, [])
    assert h.planner.set_parameters([Parameter("failed_joints", value=["fl_lift_joint"])])[
        0
    ].successful
    assert h.planner.set_parameters([empty])[0].successful
    assert h.planner.get_parameter("failed_joints").value == []
