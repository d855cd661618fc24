"""ROS 2 node: ``/joint_trajectory`` in, ``/joint_states`` and ``/diagnostics`` out.

Parameters (:data:`PARAMS`), topics and services are listed in the package README and by
``dynamixel_driver_node --help``. The node holds no maths: validation, interpolation and
the velocity limits are :mod:`dynamixel_driver.trajectory`, bus access, arming and status
reads :mod:`dynamixel_driver.bus`, units :mod:`dynamixel_driver.units`, diagnostic levels
:mod:`dynamixel_driver.diagnostics`. What the node adds is policy: when servos are armed,
what an alarm, a brown-out or a silent commander leads to, and what shutdown does.
"""

from __future__ import annotations

import functools
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from articulated_common.parameters import Param, check_value
from articulated_common.ros_node import QOS_OVERRIDES, declare, run, validate
from articulated_common.stamps import to_ns
from articulated_description import load_servo_map
from articulated_description.description import joint_limits
from dynamixel_driver.bus import ALARM_FLAGS, DynamixelBus, ServoStatus
from dynamixel_driver.control_table import model_by_name
from dynamixel_driver.diagnostics import ERROR, OK, WARN, bus_diagnostic, servo_diagnostic
from dynamixel_driver.errors import DynamixelError
from dynamixel_driver.servo_maps import servo_map_from_file
from dynamixel_driver.trajectory import (
    TrajectoryFollower,
    joint_velocity_limits,
    parse_trajectory,
)
from dynamixel_driver.units import (
    goal_current_from_fraction,
    moving_speed_from_rad_s,
    profile_acceleration_from_rad_s2,
    rad_from_ticks,
    ticks_from_rad_clamped,
)

__all__ = ["PARAMS", "DynamixelDriverNode", "main"]

NODE_NAME = "dynamixel_driver"

PARAMS = (
    Param(
        "robot",
        "quadruped",
        "robot of articulated_description: its servo map (config/<robot>_servo_map.yaml) "
        "and its URDF's joint position and velocity limits",
        read_only=True,
    ),
    Param(
        "servo_map_file",
        "",
        "a servo map file to drive instead of the robot's (a variant on other servos, e.g. "
        "quadruped_xm430_servo_map.yaml: a path, or a file of this package's config/); "
        "'' = articulated_description's config/<robot>_servo_map.yaml",
        read_only=True,
    ),
    Param(
        "servo_map_port",
        "",
        "which port of the servo map this node drives ('' = the first)",
        read_only=True,
    ),
    Param(
        "port",
        "",
        "serial device ('' = the servo map's, e.g. /dev/ttyUSB0); an emulator's pty or link",
        read_only=True,
    ),
    Param("baud_rate", 0, "bits/s (0 = the servo map's)", range=(0, 4_500_000), read_only=True),
    Param(
        "control_rate_hz",
        50.0,
        "control cycles/s: sync write of the goals, then the read of all feedback",
        range=(1.0, 1000.0),
        read_only=True,
    ),
    Param(
        "torque_on_start",
        True,
        "arm the servos (goal = present position, verified, then torque on) when the port "
        "opens and when it reopens",
        read_only=True,
    ),
    Param(
        "torque_off_on_shutdown",
        True,
        "torque off, confirmed per servo, on SIGINT, SIGTERM or an error in the node",
    ),
    Param(
        "packet_timeout_ms",
        4.0,
        "per transaction, beyond transfer time and the servos' return delays",
        range=(0.5, 1000.0),
        read_only=True,
    ),
    Param(
        "stale_after",
        3,
        "failed cycles in a row before a servo is stale",
        range=(1, 1000),
        read_only=True,
    ),
    Param(
        "probe_interval_s",
        1.0,
        "how often a stale servo is asked again (s)",
        range=(0.01, 60.0),
        read_only=True,
    ),
    Param(
        "reopen_interval_s",
        0.5,
        "how often a lost port is reopened (s)",
        range=(0.01, 60.0),
        read_only=True,
    ),
    Param("diagnostics_rate_hz", 1.0, "/diagnostics rate", range=(0.1, 100.0), read_only=True),
    Param(
        "reject_out_of_limits",
        True,
        "reject trajectories outside the URDF joint limits; false: clamp them and log an error",
    ),
    Param(
        "late_trajectory_s",
        1.0,
        "a trajectory that ended at most this long before it arrived means 'go to its last "
        "point' within the velocity limits (a late stop is still a stop); later ones are "
        "rejected (0: every late one)",
        range=(0.0, 10.0),
    ),
    Param(
        "velocity_scale",
        1.0,
        "fraction of each joint's velocity limit (the lower of the URDF's and the servo "
        "model's no-load speed) that set-points and the servos' Moving Speed may use",
        range=(0.01, 1.0),
    ),
    Param(
        "acceleration_limit_rad_s2",
        0.0,
        "largest change of a set-point's speed, rad/s^2 (0 = none); also the servos' "
        "Profile Acceleration where the model has one (X series, MX with Protocol 2.0)",
        range=(0.0, 10000.0),
    ),
    Param(
        "status_interval_s",
        0.1,
        "one servo's status (torque enable, alarms, temperature, voltage) is read this often, "
        "round robin: brown-outs and alarms are found within servos x this",
        range=(0.005, 10.0),
        read_only=True,
    ),
    Param(
        "watchdog_ms",
        500.0,
        "Bus Watchdog written at arming to the servos that have one (X series, MX with "
        "Protocol 2.0), 20 ms units rounded up: such a servo stops by itself when no packet "
        "reaches it for this long (the driver died); 0 = off",
        range=(0.0, 2540.0),
        read_only=True,
    ),
    Param(
        "current_based_position_joints",
        "",
        "joints, comma-separated, whose servos run in current-based position mode (Operating "
        "Mode 5, written with torque off at arming; models with Goal Current: XM, XH, MX with "
        "Protocol 2.0): compliant, they hold their goal with at most goal_current_fraction of "
        "their torque ('' = none; a string, as an empty list in a params file has no type)",
        read_only=True,
    ),
    Param(
        "goal_current_fraction",
        0.5,
        "Goal Current of the current_based_position_joints, a fraction of the servo's "
        "full-scale current (its Current Limit's initial value)",
        range=(0.01, 1.0),
        read_only=True,
    ),
    Param(
        "on_servo_alarm",
        "hold",
        "what an alarm (overload, overheating, input voltage) of one servo does to the rest: "
        "continue (keep following), hold (stop where the set-points are, refuse trajectories "
        "until ~/reboot), torque_off (all servos limp)",
        choices=("continue", "hold", "torque_off"),
    ),
    Param(
        "command_timeout_s",
        0.0,
        "when no trajectory arrived for this long after the last one ended (or since "
        "arming): command_timeout_action (0 = off)",
        range=(0.0, 3600.0),
    ),
    Param(
        "command_timeout_action",
        "hold",
        "hold (keep the set-points, WARN) or torque_off (all servos limp until ~/set_torque)",
        choices=("hold", "torque_off"),
    ),
)

TOPICS = (
    ("joint_trajectory (sub)", "trajectory_msgs/msg/JointTrajectory", "goals, rate-limited"),
    ("joint_states (pub)", "sensor_msgs/msg/JointState", "validated feedback, every cycle"),
    ("/diagnostics (pub)", "diagnostic_msgs/msg/DiagnosticArray", "port, control, each servo"),
)
SERVICES = (
    ("~/set_torque", "std_srvs/srv/SetBool", "true: arm every servo; false: torque off"),
    ("~/reboot", "std_srvs/srv/Trigger", "recover the servos with an alarm, then re-arm"),
    ("~/reboot_all", "std_srvs/srv/Trigger", "reboot every servo whose condition is gone"),
)

# How long a re-arm after a lost torque (brown-out) keeps a servo at WARN.
_REARM_WARN_S = 30.0

_F = TypeVar("_F", bound=Callable[..., Any])


def _holding_the_bus(method: _F) -> _F:
    """Run ``method`` with the node's bus lock held: one transaction on the port at a time.

    The node's callbacks share one mutually exclusive callback group, but rclpy executors can
    still be running a callback after ``spin()`` returns, and ``shutdown`` may be called from
    outside the executor. Two callers on one half-duplex port steal each other's reply bytes
    (the port then looks lost) or write to a port the other has just closed.
    """

    @functools.wraps(method)
    def locked(self: DynamixelDriverNode, *args: Any, **kwargs: Any) -> Any:
        with self._bus_lock:
            return method(self, *args, **kwargs)

    return locked  # type: ignore[return-value]


class DynamixelDriverNode(Node):
    """Drives the servos of one port of a robot's servo map."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._p = declare(self, PARAMS)
        p = self._p
        servo_map = (
            servo_map_from_file(p["servo_map_file"])
            if p["servo_map_file"]
            else load_servo_map(p["robot"])
        )
        if servo_map.robot != p["robot"]:
            raise DynamixelError(
                f"servo map file {p['servo_map_file']} is of {servo_map.robot}, not {p['robot']}"
            )
        port_key = p["servo_map_port"] or next(iter(servo_map.ports))
        if port_key not in servo_map.ports:
            raise DynamixelError(f"servo map {servo_map.robot} has no port {port_key!r}")
        port = servo_map.ports[port_key]
        self.entries = [s for s in servo_map.servos if s.port == port_key]
        self.joints = [s.joint for s in self.entries]
        # The URDF's limits, exactly (ServoEntry.min_rad/max_rad are filled from them).
        self._limits = {s.joint: (s.min_rad, s.max_rad) for s in self.entries}
        self._urdf_velocity = {
            j: lim.velocity for j, lim in joint_limits(servo_map.robot).items() if j in self.joints
        }
        self._index = {s.id: i for i, s in enumerate(self.entries)}
        self._entry = {s.id: s for s in self.entries}
        #: The clock of the bus's own schedule (one servo's status every status_interval_s,
        #: a stale servo probed every probe_interval_s): on simulated time the node's ROS
        #: clock, so that when an alarm or a servo's return is found depends on the
        #: simulation, not on the machine's speed; else monotonic (the system clock can jump).
        #: Serial timeouts and the port's re-open interval stay on wall time.
        self.schedule_clock: Callable[[], float] = (
            self._ros_seconds if self.get_parameter("use_sim_time").value else time.monotonic
        )
        self.bus = DynamixelBus(
            p["port"] or port.device,
            int(p["baud_rate"] or port.baud_rate),
            self.entries,
            packet_timeout_ms=p["packet_timeout_ms"],
            stale_after=p["stale_after"],
            probe_interval_s=p["probe_interval_s"],
            watchdog_ms=p["watchdog_ms"],
            clock=self.schedule_clock,
        )
        # Trajectory velocities are checked against the description's limits; velocity_scale
        # tightens what the set-points do (a plan at the description's limit is followed late,
        # not refused).
        self._description_velocity = joint_velocity_limits(self.entries, self._urdf_velocity)
        self._velocity_limits = joint_velocity_limits(
            self.entries, self._urdf_velocity, p["velocity_scale"]
        )
        self.follower = TrajectoryFollower(
            self.joints, self._limits, self._velocity_limits, p["acceleration_limit_rad_s2"]
        )
        self._limits_changed = False
        self._goal_currents = self._compliant_currents(p)
        self._torque_wanted = bool(p["torque_on_start"])
        self._armed: set[int] = set()
        self._not_armed: dict[int, str] = {}  # id -> why (only while torque is wanted)
        self._rearms: dict[int, int] = {i: 0 for i in self._entry}
        self._last_rearm: dict[int, float] = {}
        self._alarmed: dict[int, tuple[str, ...]] = {}
        self._hold_reason = ""  # set by an alarm under on_servo_alarm: hold
        self._off_reason = ""  # why torque is off when nobody asked for it
        self._status: dict[int, ServoStatus] = {}
        self._status_order = deque(self._entry)
        self._status_first: deque[int] = deque()  # servos back after silence: read first
        self._absent: set[int] = set()
        self._next_status = 0.0
        self._command_ref_ns = 0  # arming, or a trajectory's arrival or end
        self._timed_out = False
        self._reopen_interval = p["reopen_interval_s"]
        self._next_open = 0.0
        self._port_logged = False
        self._last_replies: dict[int, int] = {}
        self._last_diag = time.monotonic()
        # /diagnostics from the first control cycle at or after each whole multiple of its
        # period on the node's clock, not from a timer of its own, whose phase would come from
        # the node's start: on simulated time a fault is then reported at the same instant of
        # a trial in every run
        self._diag_period_ns = round(1e9 / p["diagnostics_rate_hz"])
        self._next_diag_ns = 0
        self._bus_lock = threading.Lock()
        self._shut_down = False  # set by shutdown(): the bus is closed for good
        self.add_on_set_parameters_callback(self._on_parameters)

        qos = {"qos_overriding_options": QOS_OVERRIDES}
        self._pub_states = self.create_publisher(JointState, "joint_states", 10, **qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10, **qos)
        self.create_subscription(
            JointTrajectory, "joint_trajectory", self._on_trajectory, 10, **qos
        )
        self.create_service(SetBool, "~/set_torque", self._on_set_torque)
        self.create_service(Trigger, "~/reboot", self._on_reboot)
        self.create_service(Trigger, "~/reboot_all", self._on_reboot_all)
        self.create_timer(1.0 / p["control_rate_hz"], self._cycle)
        # The port opens in the first control cycle, not here: a signal that arrives while
        # the node is being built then never leaves servos armed without a node to stop them.
        self.get_logger().info(
            f"driving {len(self.entries)} servos of {servo_map.robot} on {self.bus.device} "
            f"at {self.bus.baud_rate} bps, {p['control_rate_hz']:g} Hz; velocity limits (rad/s) "
            + ", ".join(f"{j} {v:.2f}" for j, v in self._velocity_limits.items())
        )

    # ---------------------------------------------------------------- parameters
    def _on_parameters(self, params: list[Any]) -> SetParametersResult:
        result = validate(PARAMS, params)
        if not result.successful:
            return result
        specs = {spec.name: spec for spec in PARAMS}
        new = dict(self._p)
        for prm in params:
            if prm.name in specs:
                value = list(prm.value) if isinstance(prm.value, tuple) else prm.value
                new[prm.name] = check_value(specs[prm.name], value)
        t = new["command_timeout_s"]
        if 0.0 < t < 2.0 / self._p["control_rate_hz"]:
            return SetParametersResult(
                successful=False,
                reason=f"command_timeout_s {t} is shorter than two control cycles "
                f"({2.0 / self._p['control_rate_hz']:g} s); 0 turns it off",
            )
        if new["velocity_scale"] != self._p["velocity_scale"] or (
            new["acceleration_limit_rad_s2"] != self._p["acceleration_limit_rad_s2"]
        ):
            self._limits_changed = True  # applied by the next control cycle, on the bus too
        if new["command_timeout_s"] != self._p["command_timeout_s"]:
            self._timed_out = False
        if new["on_servo_alarm"] == "continue":
            self._hold_reason = ""  # the user chose to go on despite the alarm
        self._p = new
        return SetParametersResult(successful=True)

    def _apply_limits(self) -> None:  # bus lock held
        self._limits_changed = False
        self._velocity_limits = joint_velocity_limits(
            self.entries, self._urdf_velocity, self._p["velocity_scale"]
        )
        self.follower.set_limits(self._velocity_limits, self._p["acceleration_limit_rad_s2"])
        speeds = self._moving_speeds()
        accelerations = self._profile_accelerations()
        for dxl_id in sorted(self._armed):
            model = self.bus.health[dxl_id].model
            if dxl_id in accelerations:
                reply = self.bus.write_role(dxl_id, "profile_acceleration", accelerations[dxl_id])
                if not reply.ok:
                    self.get_logger().warning(
                        f"{self._entry[dxl_id].joint}: profile acceleration not written "
                        f"({reply.reason})"
                    )
            if model.has_role("speed_limit"):  # Moving Speed, Profile Velocity
                item = model.item("speed_limit").name
                reply = self.bus.write_role(dxl_id, "speed_limit", speeds[dxl_id])
                if not reply.ok:
                    self.get_logger().warning(
                        f"{self._entry[dxl_id].joint}: {item} not written ({reply.reason})"
                    )
        self.get_logger().info(
            f"velocity_scale {self._p['velocity_scale']:g}, acceleration limit "
            f"{self._p['acceleration_limit_rad_s2']:g} rad/s^2 in force"
        )

    def _compliant_currents(self, p: dict[str, Any]) -> dict[int, int]:
        """Goal Current of each servo in current_based_position_joints; DynamixelError for a
        joint this port does not drive or whose model has no Goal Current."""
        by_joint = {s.joint: s for s in self.entries}
        out = {}
        for joint in [j.strip() for j in p["current_based_position_joints"].split(",")]:
            if not joint:
                continue
            entry = by_joint.get(joint)
            if entry is None:
                raise DynamixelError(
                    f"current_based_position_joints: {joint!r} is not a joint of this port "
                    f"({', '.join(by_joint)})"
                )
            out[entry.id] = goal_current_from_fraction(
                p["goal_current_fraction"], model_by_name(entry.model)
            )  # DynamixelError where the model has no Goal Current, with its name
        return out

    def _profile_accelerations(self) -> dict[int, int]:
        """Each servo's Profile Acceleration for acceleration_limit_rad_s2 (0: none), where
        its model has one with a unit (X series, MX with Protocol 2.0)."""
        out = {}
        for s in self.entries:
            raw = profile_acceleration_from_rad_s2(
                self._p["acceleration_limit_rad_s2"], model_by_name(s.model)
            )
            if raw is not None:
                out[s.id] = raw
        return out

    def _moving_speeds(self) -> dict[int, int]:
        """Each servo's Moving Speed register value for its joint's velocity limit."""
        return {
            s.id: moving_speed_from_rad_s(self._velocity_limits[s.joint], model_by_name(s.model))
            for s in self.entries
        }

    def _ros_seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ---------------------------------------------------------------- port and arming
    def _try_open(self) -> None:  # from _cycle, with the bus lock held
        now = time.monotonic()
        if now < self._next_open:
            return
        self._next_open = now + self._reopen_interval
        try:
            self.bus.open()
        except DynamixelError as exc:
            if not self._port_logged:
                self.get_logger().error(f"{exc}; retrying every {self._reopen_interval:g} s")
                self._port_logged = True
            return
        if self._port_logged:
            self.get_logger().info(f"port {self.bus.device} is back")
        self._port_logged = False
        if self.bus.latency_warning:
            self.get_logger().warning(self.bus.latency_warning)
        if self._torque_wanted:
            self._arm(self._entry, "port open")

    def _rearm(self, dxl_id: int, now: float, what: str, reason: str) -> None:
        """An armed servo that left its armed state (``what`` happened): counted, said, armed
        again (``reason`` for :meth:`_arm`)."""
        self._rearms[dxl_id] += 1
        self._last_rearm[dxl_id] = now
        self.get_logger().warning(
            f"{self._entry[dxl_id].joint} (id {dxl_id}) {what}; "
            f"re-arming (time {self._rearms[dxl_id]})"
        )
        self._armed.discard(dxl_id)
        self._arm([dxl_id], reason)

    def _arm(self, ids: Iterable[int], why: str) -> list[str]:
        """Arm ``ids`` (bus.arm: goal = present, verified, then torque on); the joints that
        were not armed, with the reason. Armed servos' set-points start at the goal armed."""
        results = self.bus.arm(
            list(ids),
            moving_speed=self._moving_speeds(),
            profile_acceleration=self._profile_accelerations(),
            goal_current=self._goal_currents,
        )
        failed = []
        for dxl_id, r in results.items():
            i, entry = self._index[dxl_id], self._entry[dxl_id]
            if r.ok and r.position_ticks is not None:
                self._armed.add(dxl_id)
                self._not_armed.pop(dxl_id, None)
                self.follower.set_current({i: rad_from_ticks(r.position_ticks, entry)})
            else:
                self._armed.discard(dxl_id)
                self.follower.forget([i])
                failed.append(f"{entry.joint}: {r.reason}")
                if self._not_armed.get(dxl_id) != r.reason:  # once per reason, not per retry
                    self.get_logger().error(
                        f"{entry.joint} (id {dxl_id}) not armed ({why}): {r.reason}; "
                        "it gets no goals"
                    )
                self._not_armed[dxl_id] = r.reason
        if self._armed and why != "retry":  # a fresh start for the command timeout
            self._command_ref_ns = self.get_clock().now().nanoseconds
        return failed

    def _torque_off(self, ids: Iterable[int] | None = None) -> dict[str, str]:
        """Torque off on ``ids`` (default all), read back, up to 3 tries a servo; joint -> why,
        for each not confirmed."""
        ids = list(self._entry) if ids is None else list(ids)
        failed: dict[str, str] = {}
        for dxl_id in ids:
            self._armed.discard(dxl_id)
            self.follower.forget([self._index[dxl_id]])
            whys: list[str] = []
            for pause in (0.0, 0.05, 0.2):  # a lost reply must not leave a servo on
                # Let the line go quiet before a retry: after a signal cut a transaction
                # short, or a late reply, the rest of its bytes may still be arriving (each
                # WRITE clears the input buffer before it is sent).
                time.sleep(pause)
                reply = self.bus.set_torque(False, [dxl_id])[dxl_id]
                if not reply.ok:
                    whys.append(f"write: {reply.reason}")
                    continue
                back = self.bus.read_role(dxl_id, "torque_enable")
                if back.ok and back.value == 0:
                    whys = []
                    break
                whys.append(f"read back: {back.reason}" if not back.ok else f"reads {back.value}")
            if whys:
                failed[self._entry[dxl_id].joint] = ", ".join(whys)
        self.follower.stop()
        return failed

    # ---------------------------------------------------------------- control cycle
    @_holding_the_bus
    def _cycle(self) -> None:
        if self._shut_down:
            return
        self._diagnostics_when_due()
        if not self.bus.is_open:
            self._try_open()
            return
        now = self.get_clock().now().nanoseconds
        try:
            if self._limits_changed:
                self._apply_limits()
            if self._torque_wanted and self._armed:
                q = self.follower.sample(now)
                goals = {
                    dxl_id: ticks_from_rad_clamped(q[self._index[dxl_id]], self._entry[dxl_id])
                    for dxl_id in self._armed
                    if not math.isnan(q[self._index[dxl_id]])
                }
                if goals:
                    self.bus.write_goals(goals)
            feedback = self.bus.read_feedback()
            self._supervise(feedback)
        except DynamixelError as exc:
            self.get_logger().error(str(exc))
            self._armed.clear()  # nothing is known of the servos until the port is back
            self._port_logged = True
            self._next_open = time.monotonic() + self._reopen_interval
            return
        self._check_command_timeout(now)
        fresh = [feedback[s.id] for s in self.entries if s.id in feedback]
        fresh = [fb for fb in fresh if fb.valid]  # old values are not published as new
        if not fresh:
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = [fb.joint for fb in fresh]
        msg.position = [fb.position_rad for fb in fresh]
        msg.velocity = [fb.velocity_rad_s for fb in fresh]
        msg.effort = [fb.effort for fb in fresh]
        self._pub_states.publish(msg)

    # ---------------------------------------------------------------- supervision
    def _supervise(self, feedback: dict[int, Any]) -> None:  # bus lock held
        """Alarms from this cycle's replies; one servo's status read when due (round robin,
        servos just back from silence first): lost torque is re-armed, alarms handled."""
        for dxl_id, fb in feedback.items():
            alarms = tuple(sorted(set(fb.flags) & ALARM_FLAGS))
            if alarms and dxl_id not in self._alarmed:
                self._on_alarm(dxl_id, alarms)
        for dxl_id in self._entry:
            valid = dxl_id in feedback and feedback[dxl_id].valid
            if not valid:
                self._absent.add(dxl_id)
            elif dxl_id in self._absent:
                self._absent.discard(dxl_id)
                self._status_first.append(dxl_id)
        now = self.schedule_clock()
        if now < self._next_status:
            return
        self._next_status = now + self._p["status_interval_s"]
        if self._status_first:
            dxl_id = self._status_first.popleft()
        else:
            dxl_id = self._status_order[0]
            self._status_order.rotate(-1)
        status = self.bus.read_status([dxl_id])[dxl_id]
        self._status[dxl_id] = status
        if status.reason:
            return  # unreadable now; the feedback's health says why
        alarms = set(status.alarms)
        if status.torque_limit == 0:  # an AX-12A's alarm shutdown, latched
            alarms |= self.bus.health[dxl_id].alarms_seen or {"alarm shutdown"}
        if alarms and dxl_id not in self._alarmed:
            self._on_alarm(dxl_id, tuple(sorted(alarms)))
        if not self._torque_wanted or dxl_id in self._alarmed:
            return
        if dxl_id in self._armed and status.torque_enabled is False:
            self._rearm(
                dxl_id, now, "lost torque without being told (power dip: RAM reset?)", "torque lost"
            )
        elif dxl_id in self._armed and status.watchdog_tripped:
            # no packet reached it for watchdog_ms (a stalled host): it stopped and refuses
            # goals; arm() clears the watchdog and holds where it stopped
            self._rearm(
                dxl_id,
                now,
                f"stopped by its bus watchdog (no packet for {self._p['watchdog_ms']:g} ms)",
                "bus watchdog",
            )
        elif dxl_id not in self._armed:
            self._arm([dxl_id], "retry")

    def _on_alarm(self, dxl_id: int, alarms: tuple[str, ...]) -> None:  # bus lock held
        self._alarmed[dxl_id] = alarms
        joint = self._entry[dxl_id].joint
        policy = self._p["on_servo_alarm"]
        what = {
            "continue": "the others continue",
            "hold": "all joints hold; trajectories refused until ~/reboot",
            "torque_off": "torque off on every servo",
        }[policy]
        self.get_logger().error(
            f"{joint} (id {dxl_id}) alarm: {', '.join(alarms)}; on_servo_alarm {policy}: {what}"
        )
        if policy == "hold":
            self.follower.stop()
            self._hold_reason = f"alarm on {joint} ({', '.join(alarms)})"
        elif policy == "torque_off":
            self._torque_wanted = False
            self._off_reason = f"alarm on {joint} ({', '.join(alarms)})"
            failed = self._torque_off()
            if failed:
                self.get_logger().error(f"torque off not confirmed by {failed}")

    def _check_command_timeout(self, now_ns: int) -> None:  # bus lock held
        timeout = self._p["command_timeout_s"]
        if timeout <= 0 or self._timed_out or not self._torque_wanted or self.follower.active:
            return
        since = max(self._command_ref_ns, self.follower.ended_ns or 0)
        if not since or (now_ns - since) * 1e-9 < timeout:
            return
        self._timed_out = True
        action = self._p["command_timeout_action"]
        self.get_logger().warning(
            f"no trajectory for {timeout:g} s after the last one ended: "
            + ("holding" if action == "hold" else "torque off (call ~/set_torque true)")
        )
        if action == "torque_off":
            self._torque_wanted = False
            self._off_reason = f"command timeout ({timeout:g} s)"
            failed = self._torque_off()
            if failed:
                self.get_logger().error(f"torque off not confirmed by {failed}")

    # ---------------------------------------------------------------- trajectory in
    def _on_trajectory(self, msg: JointTrajectory) -> None:
        now = self.get_clock().now().nanoseconds
        stamp = to_ns(msg.header.stamp)
        try:
            if self._shut_down:
                raise DynamixelError("the driver is shutting down")
            if not self._torque_wanted:
                why = f" after {self._off_reason}" if self._off_reason else ""
                raise DynamixelError(f"torque is off{why}: call ~/set_torque true first")
            if self._hold_reason:
                raise DynamixelError(
                    f"holding after an {self._hold_reason}: call ~/reboot once the condition "
                    "is gone"
                )
            trajectory = parse_trajectory(
                list(msg.joint_names),
                [to_ns(p.time_from_start) for p in msg.points],
                [list(p.positions) for p in msg.points],
                all_joints=self.joints,
                limits=self._limits,
                velocities=[list(p.velocities) for p in msg.points],
                velocity_limits=self._description_velocity,
                clamp=not self._p["reject_out_of_limits"],
            )
            if trajectory.clamped:
                self.get_logger().error(
                    "trajectory clamped to the joint limits: " + "; ".join(trajectory.clamped)
                )
            with self._bus_lock:  # the follower is shared with the control cycle
                armed = {self._index[i] for i in self._armed}
                if not armed & set(trajectory.indices.tolist()):
                    raise DynamixelError(
                        f"none of {list(trajectory.joints)} is armed (yet): see /diagnostics"
                    )
                late_ns = round(self._p["late_trajectory_s"] * 1e9)
                self.follower.start(trajectory, stamp if stamp else now, now, late_ns)
                self._command_ref_ns = now
                self._timed_out = False
                notes, late = self.follower.last_start_notes, self.follower.last_start_late
        except DynamixelError as exc:
            self.get_logger().error(f"trajectory rejected, no motion: {exc}")
            return
        if late:
            self.get_logger().warning(f"trajectory arrived late: {late}, within the limits")
        if notes:  # once per trajectory, not per cycle
            self.get_logger().warning(
                "trajectory faster than the velocity limits, followed at the limit (late): "
                + "; ".join(notes)
            )

    # ---------------------------------------------------------------- services
    @_holding_the_bus
    def _on_set_torque(
        self, request: SetBool.Request, response: SetBool.Response
    ) -> SetBool.Response:
        if self._shut_down:
            response.success, response.message = False, "the driver is shutting down"
            return response
        try:
            if request.data:
                self._torque_wanted = True
                self._off_reason = self._hold_reason = ""
                self._alarmed.clear()
                self._timed_out = False
                failed = self._arm(self._entry, "~/set_torque")
                response.success = not failed
                response.message = f"armed {len(self._armed)} of {len(self._entry)} servos" + (
                    f"; not armed: {'; '.join(failed)}" if failed else ""
                )
            else:
                self._torque_wanted = False
                self._off_reason = ""
                off_failed = self._torque_off()
                response.success = not off_failed
                response.message = "torque off" + (
                    f"; not confirmed by {off_failed}" if off_failed else ""
                )
        except DynamixelError as exc:
            response.success, response.message = False, str(exc)
        return response

    def _alarmed_ids(self) -> list[int]:
        out = []
        for dxl_id, h in self.bus.health.items():
            status = self._status.get(dxl_id)
            if (
                dxl_id in self._alarmed
                or set(h.flags) & ALARM_FLAGS
                or h.alarms_seen
                or h.hardware_error
                or (status is not None and (status.alarms or status.torque_limit == 0))
            ):
                out.append(dxl_id)
        return out

    @_holding_the_bus
    def _on_reboot(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        return self._reboot(self._alarmed_ids(), response, everyone=False)

    @_holding_the_bus
    def _on_reboot_all(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        return self._reboot(list(self._entry), response, everyone=True)

    def _reboot(
        self, targets: list[int], response: Trigger.Response, everyone: bool
    ) -> Trigger.Response:  # bus lock held
        if self._shut_down:
            response.success, response.message = False, "the driver is shutting down"
            return response
        if not self.bus.is_open:
            response.success, response.message = False, f"port {self.bus.device} is not open"
            return response
        if not targets:
            response.success = True
            response.message = "no servo has an alarm: nothing rebooted (~/reboot_all reboots all)"
            return response
        done: list[int] = []
        refused: list[str] = []
        failed: list[str] = []
        try:
            statuses = self.bus.read_status(targets)
            for dxl_id in targets:
                joint = self._entry[dxl_id].joint
                present = statuses[dxl_id].condition_present
                if present:
                    refused.append(f"{joint}: {'; '.join(present)}")
                    continue
                reply = self.bus.reboot(dxl_id)
                if reply.ok:
                    done.append(dxl_id)
                    self._alarmed.pop(dxl_id, None)
                    self._armed.discard(dxl_id)  # a REBOOT leaves torque off
                    self.follower.forget([self._index[dxl_id]])
                else:
                    failed.append(f"{joint}: {reply.reason or reply.comm.value}")
            not_armed = self._arm(done, "after reboot") if done and self._torque_wanted else []
        except DynamixelError as exc:
            response.success, response.message = False, str(exc)
            return response
        if not self._alarmed:
            self._hold_reason = ""
        names = [self._entry[i].joint for i in done]
        parts = [f"rebooted {names}" + (" and re-armed" if self._torque_wanted else "")]
        if refused:
            parts.append("refused (condition still present): " + "; ".join(refused))
        if failed:
            parts.append("failed: " + "; ".join(failed))
        if not_armed:
            parts.append("not re-armed: " + "; ".join(not_armed))
        response.success = not (refused or failed or not_armed)
        response.message = "; ".join(parts)
        line = ("reboot_all: " if everyone else "reboot: ") + response.message
        if response.success:  # rclpy: one severity per call site
            self.get_logger().info(line)
        else:
            self.get_logger().error(line)
        return response

    # ---------------------------------------------------------------- diagnostics
    def _diagnostics_when_due(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        period = self._diag_period_ns
        if now_ns >= self._next_diag_ns or now_ns < self._next_diag_ns - period:  # or went back
            self._next_diag_ns = (now_ns // period + 1) * period
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        dt = max(now - self._last_diag, 1e-3)
        self._last_diag = now
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        port = DiagnosticStatus()
        port.name = f"dynamixel_driver: port {self.bus.device}"
        port.hardware_id = self.bus.device
        d = bus_diagnostic(self.bus)
        port.level = d.level.to_bytes(1, "little")
        port.message = d.message
        port.values = [KeyValue(key=k, value=v) for k, v in d.values]
        msg.status.append(port)
        msg.status.append(self._control_status())
        scheduled = self.schedule_clock()  # the clock _rearm recorded its instants on
        for dxl_id, h in self.bus.health.items():
            rate = (h.replies - self._last_replies.get(dxl_id, h.replies)) / dt
            self._last_replies[dxl_id] = h.replies
            d = servo_diagnostic(h, rate)
            level, message = d.level, d.message
            notes = []
            if self._torque_wanted and self.bus.is_open and dxl_id in self._not_armed:
                level = max(level, ERROR)
                notes.append(f"not armed: {self._not_armed[dxl_id]}; no goals")
            if scheduled - self._last_rearm.get(dxl_id, -math.inf) < _REARM_WARN_S:
                level = max(level, WARN)
                notes.append(f"re-armed after losing torque ({self._rearms[dxl_id]} times)")
            if notes:
                message = "; ".join([*notes, message]) if message != "ok" else "; ".join(notes)
            status = DiagnosticStatus()
            status.name = f"dynamixel_driver: {h.entry.joint}"
            status.hardware_id = f"{self.bus.device} id {dxl_id}"
            status.level = level.to_bytes(1, "little")
            status.message = message
            extra = [
                ("armed", str(dxl_id in self._armed).lower()),
                ("rearms", str(self._rearms[dxl_id])),
                ("velocity_limit_rad_s", f"{self._velocity_limits[h.entry.joint]:.3f}"),
            ]
            status.values = [KeyValue(key=k, value=v) for k, v in (*d.values, *extra)]
            msg.status.append(status)
        self._pub_diag.publish(msg)

    def _control_status(self) -> DiagnosticStatus:
        s = DiagnosticStatus()
        s.name = "dynamixel_driver: control"
        s.hardware_id = self.bus.device
        if self._hold_reason:
            level, message = ERROR, f"holding after an {self._hold_reason}: call ~/reboot"
        elif not self._torque_wanted and self._off_reason:
            level, message = ERROR, f"torque off after {self._off_reason}: ~/set_torque true"
        elif not self._torque_wanted:
            level, message = OK, "torque off (as asked)"
        elif self._timed_out:
            level, message = WARN, f"holding: no trajectory for {self._p['command_timeout_s']:g} s"
        elif self.follower.active:
            level, message = OK, "following a trajectory"
        else:
            level, message = OK, "holding"
        s.level = level.to_bytes(1, "little")
        s.message = message
        s.values = [
            KeyValue(key="armed", value=f"{len(self._armed)}/{len(self._entry)}"),
            KeyValue(key="on_servo_alarm", value=self._p["on_servo_alarm"]),
            KeyValue(key="alarmed", value=",".join(self._entry[i].joint for i in self._alarmed)),
            KeyValue(key="command_timeout_s", value=f"{self._p['command_timeout_s']:g}"),
        ]
        return s

    # ---------------------------------------------------------------- shutdown
    @_holding_the_bus
    def shutdown(self) -> None:
        """Torque off on every servo, confirmed by reading Torque Enable back (unless
        ``torque_off_on_shutdown`` is false); close the port. Logs the outcome per servo.

        Called by :func:`articulated_common.ros_node.run` on SIGINT, SIGTERM and an exception
        in a callback, while logging still works. Safe from any thread, also while the
        executor still runs a cycle: it waits for that cycle, and later cycles and service
        calls leave the bus alone.
        """
        if self._shut_down:
            return
        self._shut_down = True
        log = self.get_logger()
        if not self._p["torque_off_on_shutdown"]:
            log.warning("torque_off_on_shutdown is false: servos keep torque and their goals")
            self.bus.close()
            return
        if not self.bus.is_open:
            log.error(f"torque off not possible: port {self.bus.device} is not open")
            return
        try:
            failed = self._torque_off()
        except DynamixelError as exc:
            log.error(f"torque off not confirmed by any servo: {exc}")
        else:
            if failed:
                log.error(
                    "torque off not confirmed by "
                    + "; ".join(f"{j} ({why})" for j, why in failed.items())
                )
            else:
                log.info(f"torque off confirmed by all {len(self._entry)} servos")
        self.bus.close()

    shutdown_servos = shutdown  # the name of earlier versions


def main(args: list[str] | None = None) -> None:
    """``ros2 run dynamixel_driver dynamixel_driver_node --ros-args --params-file ...``"""
    sys.exit(
        run(
            DynamixelDriverNode,
            args,
            executable="dynamixel_driver_node",
            summary="Drives the Dynamixel servos (any model with a data file) of one port of a "
            "servo map: trajectories in (rate-limited to the joints' velocity limits), joint "
            "states and diagnostics out; servos armed without a jump, supervised, torque off "
            "on shutdown.",
            params=PARAMS,
            topics=TOPICS,
            services=SERVICES,
        )
    )


if __name__ == "__main__":
    main()
