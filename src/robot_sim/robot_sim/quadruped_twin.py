"""The digital twin of the quadruped on granular media (poppy seeds).

The physics is the gait planner's granular RFT simulation stepped in time
(:class:`gait_planner.rft_simulation.QuadrupedRFTSimulation`): quasi-static, so at every
instant the body velocity is the one for which the resistive forces of the body blocks and
the stance feet balance, given the joint angles and velocities. Over each control period
the joints move toward their servos' goals, each no faster than its servo can turn; the
stepper then integrates the body pose with the shape at the period's midpoint and the
shape velocity over the period (second order in the period, what
:meth:`QuadrupedRFTSimulation.simulate` does with a sampled joint trajectory, so the two
agree on the same joint motion).

The servos: the ten of the quadruped's servo map on one pseudo-terminal, two AX-12A
(Protocol 1.0, back) and eight XL-320 (Protocol 2.0, legs) on the same line, as on the
paper's robot. Their speed is the e-manual's no-load speed (AX-12A 59 rpm at 12 V, XL-320
114 rpm at 7.4 V) or the Moving Speed the host wrote, whichever is lower; a servo without
torque (or in alarm shutdown) holds its joint where it is. Present position and speed are
written back; Present Load stays 0 (the quasi-static RFT gives no joint torques here).

The IMU (:mod:`robot_sim.imu_model`, as the snake's) is on the URDF's root link
(``front_segment``), level, turning with the planar motion: its gyro reads the yaw rate.

Ground truth: the RFT body frame (centre of the middle segment, x forward), streamed as the
NatNet rigid body ``quadruped`` with markers on the three body blocks. The model is planar:
the frame lies on the surface of the seeds (z = 0) and rolls and pitches never.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from articulated_common import se2
from articulated_common.quaternions import xyzw_from_yaw
from articulated_description import ServoMap
from gait_planner.rft_simulation import QuadrupedRFTSimulation, RFTStepper
from robot_sim.errors import SimError
from robot_sim.twin import GroundTruth, Twin, TwinConfig, twin_servo_map

__all__ = ["JointLog", "QuadrupedTwin", "servo_speed_limit_rad_s"]


def servo_speed_limit_rad_s(servo) -> float:
    """How fast an emulated servo turns (rad/s): its speed limit item (Moving Speed, Profile
    Velocity) if set, else the no-load speed; by role and encoding, for any model."""
    m = servo.model
    f = m.item("speed_limit")
    units = abs(f.decode(servo.get(f.name)))
    rpm = m.no_load_rpm if units == 0 else min(units * m.rpm_per_speed_unit, m.no_load_rpm)
    return rpm * 2.0 * math.pi / 60.0


@dataclass
class JointLog:
    """The joint motion the physics saw: times (s) and joint angles at every tick boundary."""

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``t`` (T,), ``q`` (T, n), body ``poses`` (T, 3)."""
        return np.asarray(self.t), np.asarray(self.q), np.asarray(self.poses)


class QuadrupedTwin(Twin):
    """The quadruped on poppy seeds: RFT physics, 10 emulated servos, NatNet.

    Parameters
    ----------
    config : TwinConfig (default ``TwinConfig.for_robot("quadruped")``)
    sim : QuadrupedRFTSimulation, optional (granular, loosely packed poppy seeds)
    servo_map : ServoMap, optional (the description's for ``config.robot``)
    control_dt : tick of the loop (s); 0.02 s matches the driver's 50 Hz control rate.
        One RFT force balance per tick (its cost: ``bench_quadruped_twin.py``).
    record : keep a :class:`JointLog` of every tick (:attr:`log`), for checks.
    """

    label = "quadruped twin"
    # One RFT force balance is milliseconds of mostly Python (the kinematics, the Newton
    # steps) holding the interpreter lock; with Python's 5 ms switch interval the bus
    # emulator's thread would answer the driver late (its packet timeout is 4 ms) and servos
    # would drop out of the feedback. 0.1 ms lets the emulator in more often while the
    # physics computes (it reduces the misses, it does not remove them; see the README).
    switch_interval_s = 1e-4

    def __init__(
        self,
        config: TwinConfig | None = None,
        sim: QuadrupedRFTSimulation | None = None,
        servo_map: ServoMap | None = None,
        control_dt: float = 0.02,
        record: bool = False,
    ) -> None:
        config = config or TwinConfig.for_robot("quadruped")
        if not control_dt > 0.0:
            raise SimError(f"control_dt must be positive, not {control_dt}")
        self.sim = sim or QuadrupedRFTSimulation()
        super().__init__(config, servo_map or twin_servo_map(config), list(self.sim.joint_names))
        self._dt = float(control_dt)
        entries = {e.joint: e for e in self.servo_map.servos}
        self.joint_lower = np.array([entries[j].min_rad for j in self.sim.joint_names])
        self.joint_upper = np.array([entries[j].max_rad for j in self.sim.joint_names])
        self._time = 0.0
        self.q = np.zeros(self.n_joints)
        self.qdot = np.zeros(self.n_joints)
        self.stepper: RFTStepper = self.sim.stepper((0.0, 0.0, 0.0))
        self.rft_solves = 0  #: force balances solved (ticks in which a joint moved)
        self.log: JointLog | None = JointLog() if record else None
        self._log_now()
        self._init_state()

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return self._time

    @property
    def control_dt(self) -> float:
        return self._dt

    @property
    def pose(self) -> np.ndarray:
        """World pose (x, y, yaw) of the body frame (middle segment)."""
        return self.stepper.pose.copy()

    def speed_limits(self) -> np.ndarray:
        """Each joint's servo speed now (rad/s), joint order."""
        return np.array([servo_speed_limit_rad_s(s) for s in self._servos])

    def _log_now(self) -> None:
        if self.log is not None:
            self.log.t.append(self._time)
            self.log.q.append(self.q.copy())
            self.log.poses.append(self.stepper.pose.copy())

    # ------------------------------------------------------------------ hooks
    def _reset_physics(self, q: np.ndarray, x: float, y: float, yaw: float) -> None:
        q = np.asarray(q, float)
        if q.shape != (self.n_joints,):
            raise SimError(f"joint angles must have shape ({self.n_joints},), not {q.shape}")
        self.q = np.clip(q, self.joint_lower, self.joint_upper)
        self.qdot = np.zeros(self.n_joints)
        self.stepper = self.sim.stepper((x, y, yaw))
        self._time = 0.0
        if self.log is not None:
            self.log = JointLog()
        self._log_now()

    def _step_physics(self, goals: np.ndarray) -> None:
        dt = self._dt
        goals = np.clip(goals, self.joint_lower, self.joint_upper)
        reach = self.speed_limits() * dt
        q_new = self.q + np.clip(goals - self.q, -reach, reach)
        qdot = (q_new - self.q) / dt
        if np.any(qdot != 0.0):  # at rest the quasi-static body does not move (no solve)
            self.stepper.step(0.5 * (self.q + q_new), qdot, dt)
            self.rft_solves += 1
        self.q, self.qdot = q_new, qdot
        self._time += dt
        self._log_now()

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        return self.q, self.qdot, None

    def _imu_truth(self) -> tuple[np.ndarray, None]:
        """The URDF root link's (``front_segment``) orientation: its yaw in the plane (the
        body frame's yaw and the back joints' bend, ``RFTStepper.root_pose``), level; no
        rate sensor, so the IMU's gyro reads the yaw rate over each tick."""
        yaw = float(self.stepper.root_pose(self.q)[2])
        return np.array(xyzw_from_yaw(yaw)), None

    def _true_pose(self) -> tuple[GroundTruth, list[tuple[float, float, float]]]:
        x, y, yaw = self.stepper.pose
        truth = GroundTruth(
            time_s=self._time,
            position=np.array([x, y, 0.0]),
            quat_xyzw=np.array(xyzw_from_yaw(yaw)),
            planar=np.array([x, y, yaw]),
        )
        elements = self.sim.robot.element_poses(self.q)[0]  # (E, 3) in the body frame
        world = se2.compose(self.stepper.pose, elements[list(self.config.marker_modules)])
        return truth, [(float(p[0]), float(p[1]), 0.0) for p in world]
