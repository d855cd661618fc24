"""The experimenter over DDS for the quadruped: one gait from rest, recorded to a bag.

The quadruped's stack has no odometry; otherwise it is the snake's routine
(:class:`robot_sim.ros_trials.TrialRunner`): stop the planner, give it the gait at phase 0
(it then holds the gait's first shape and the driver brings the servos there), put the
robot back at the start in that shape (the twin's reset), record, start the planner, stop
it after the wanted number of cycles, record the robot at rest, close the bag. The gait's
start and stop come from the planner's own stamps (see :mod:`robot_sim.ros_trials`), hence
the cycles it really ran.

:meth:`QuadrupedTrialRunner.run_failure` is the failure trial's routine (issue 17 item 5;
the scoring is :mod:`robot_sim.failure_trial`): the gait from rest, a servo made to fail
mid-walk (the twin's fault injection), the planner's detection and re-design, the gait on
until a set instant. It records what the stack published (mocap poses, the planner's
trajectories and ``/diagnostics`` reports) and leaves every number to the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

from articulated_common.stamps import to_ns
from robot_sim.errors import SimError
from robot_sim.ros_trials import RecordedGait, TrialRunner

__all__ = ["FAILURE_STATUS", "FailureRecord", "QuadrupedTrialRunner", "quadruped_topics"]

#: The planner's status on ``/diagnostics`` about failed joints (gait_planner.node)
FAILURE_STATUS = "gait_planner_node: joint failures"
#: The planner's states while it has not decided yet (gait_planner.node, ``_failures_changed``)
UNDECIDED = ("", "no failure", "queued", "re-designing")


def quadruped_topics(body: str = "quadruped") -> dict[str, str]:
    """What a quadruped trial's bag holds: joint states, the mocap pose, the trajectories."""
    return {
        "/joint_states": "sensor_msgs/msg/JointState",
        f"/mocap/{body}/pose": "geometry_msgs/msg/PoseStamped",
        "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    }


@dataclass
class FailureRecord:
    """What :meth:`QuadrupedTrialRunner.run_failure` received, on the ROS clock (ns).

    ``poses``: (stamp, x, y, qx, qy, qz, qw) of each mocap pose; ``plans``: (stamp, point
    times since the stamp (ns), positions (K, n)) of each multi-point trajectory; ``reports``:
    (stamp, key-values with ``_message``) of each planner failure status; ``start_ns``,
    ``stop_ns``: the gait's start and stop (the planner's stamps); ``fault_ns``: when the twin
    made the servo fail; ``noticed_ns``: when the runner saw the planner's first report of it
    (the twin was then held until the planner had decided).
    """

    start_ns: int
    stop_ns: int
    fault_ns: int
    noticed_ns: int
    poses: list[tuple[float, ...]] = field(default_factory=list)
    plans: list[tuple[int, np.ndarray, np.ndarray]] = field(default_factory=list)
    reports: list[tuple[int, dict[str, str]]] = field(default_factory=list)


class QuadrupedTrialRunner(TrialRunner):
    """:class:`TrialRunner` without odometry, recording the planner's trajectories too."""

    def __init__(
        self, joint_names, body: str = "quadruped", domain_id: int | None = None, twin=None
    ):
        """``twin``: the lockstep twin, as for :class:`TrialRunner`."""
        super().__init__(
            joint_names,
            odometry=None,
            topics=quadruped_topics(body),
            domain_id=domain_id,
            twin=twin,
        )
        self._pose_topic = f"/mocap/{body}/pose"
        self._capture: FailureRecord | None = None
        # subscribed now, not when a trial starts (DDS discovery: see ros_trials)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)

    def _on_message(self, topic: str, data: bytes) -> None:
        super()._on_message(topic, data)
        if self._capture is not None and topic == self._pose_topic:
            msg = deserialize_message(data, PoseStamped)
            p, o = msg.pose.position, msg.pose.orientation
            self._capture.poses.append((to_ns(msg.header.stamp), p.x, p.y, o.x, o.y, o.z, o.w))

    def _on_plan(self, msg: JointTrajectory) -> None:
        super()._on_plan(msg)
        if self._capture is None or len(msg.points) < 2:
            return
        if list(msg.joint_names) != self.joint_names:
            return
        times = np.array([to_ns(p.time_from_start) for p in msg.points], np.int64)
        q = np.array([list(p.positions) for p in msg.points], float)
        self._capture.plans.append((to_ns(msg.header.stamp), times, q))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self._capture is None:
            return
        for status in msg.status:
            if status.name == FAILURE_STATUS:
                values = {v.key: v.value for v in status.values}
                values["_message"] = status.message
                self._capture.reports.append((to_ns(msg.header.stamp), values))

    def _state(self) -> str:
        reports = self._capture.reports if self._capture is not None else []
        return reports[-1][1].get("state", "") if reports else ""

    def run_failure(
        self,
        twin,
        gait: str,
        q0,
        joint: str,
        kind: str,
        fault_after_s: float,
        run_s: float,
        planner_overrides: dict[str, object] | None = None,
        settle_s: float = 0.8,
        rest_s: float = 0.3,
        after_s: float = 0.3,
        decide_timeout_s: float = 120.0,
    ) -> FailureRecord:
        """Walk ``gait`` from rest; ``fault_after_s`` after the start make the servo of
        ``joint`` fail (``twin.fault(joint, kind)``); stop ``run_s`` after the start.

        The planner is told nothing: it detects the failure from the driver's
        ``/diagnostics``. Once its report names the joint, the twin is held (no simulated
        time passes) until the planner has decided (re-designed, kept the old gait, failed):
        the wall time of the re-design does not become simulated time, whatever the
        machine's speed. ``planner_overrides``: planner parameters set with the gait (before
        the start). Raises :class:`SimError` if the planner does not report the joint within
        ``run_s`` or does not decide within ``decide_timeout_s`` (wall).
        """
        if not 0.0 < fault_after_s < run_s:
            raise ValueError(f"the fault ({fault_after_s} s) must come inside the run ({run_s} s)")
        self.trigger("stop")
        self.set_planner(gait=gait, direction=1, phase=0.0, **(planner_overrides or {}))
        self.spin_for(settle_s)  # the driver brings the servos to the gait's first shape
        twin.reset(q0, 0.0, 0.0, 0.0)  # the experimenter puts the robot back at the start
        self.spin_for(0.3)
        record = FailureRecord(0, 0, 0, 0)
        self._capture = record
        try:
            self.spin_for(rest_s)
            # on to a whole second of the clock: the driver's /diagnostics come at whole
            # multiples of their period (1 s), so the failure is reported at the same instant
            # of the trial in every run, however long the stack took to start
            self.spin_for(math.ceil(self._now_s() - 1e-6) - self._now_s())
            mark = len(self._plans)
            self.trigger("start")
            start_ns = self._first_plan(mark, True, "the planner's first gait trajectory")
            self.spin_for(max(start_ns * 1e-9 + fault_after_s - self._now_s(), 0.0))
            record.fault_ns = self._clock.now().nanoseconds  # the twin is held here
            twin.fault(joint, kind)
            end_s = start_ns * 1e-9 + run_s
            reports = record.reports
            while not any(joint in r.get("failed_joints", "").split(",") for _, r in reports):
                if self._now_s() >= end_s:
                    raise SimError(f"the planner did not report {joint} failed within the run")
                self.spin_for(min(0.25, end_s - self._now_s()))
            record.noticed_ns = self._clock.now().nanoseconds
            self.spin_until(lambda: self._state() not in UNDECIDED, decide_timeout_s, "a decision")
            self.spin_for(max(end_s - self._now_s(), 0.0))
            mark = len(self._plans)
            self.trigger("stop")
            stop_ns = self._first_plan(mark, False, "the planner's holding point")
            self.spin_for(after_s)
        finally:
            self._capture = None
        record.start_ns, record.stop_ns = start_ns, stop_ns
        return record

    def _now_s(self) -> float:
        return self._clock.now().nanoseconds * 1e-9

    def run_gait(
        self,
        twin,
        gait: str,
        q0,
        bag: Path,
        run_s: float,
        settle_s: float = 0.8,
        rest_s: float = 0.3,
        after_s: float = 0.6,
    ) -> RecordedGait:
        """Run ``gait`` from rest at phase 0 for ``run_s`` seconds and record it to ``bag``.

        ``twin``: a :class:`~robot_sim.twin_process.TwinProcess` (or anything with
        ``reset(q, x, y, yaw)``); ``q0``: the gait's shape at phase 0 (the planner's hold).
        """
        self.trigger("stop")
        self.set_planner(gait=gait, direction=1, phase=0.0)
        self.spin_for(settle_s)  # the driver brings the servos to the gait's first shape
        twin.reset(q0, 0.0, 0.0, 0.0)  # the experimenter puts the robot back at the start
        self.spin_for(0.3)
        return self.record_gait(bag, run_s, lead_s=rest_s, after_s=after_s)
