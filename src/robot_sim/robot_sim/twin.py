"""The digital twins: the simulated robots as the stack's nodes see the real ones.

:class:`Twin` is what every robot's twin shares: each simulated joint is bound to an
emulated servo of ``dynamixel_driver``'s bus emulator on a pseudo-terminal (the servo map's
ids, models and protocols), so the real driver node moves the simulated robot over the real
byte protocol and reads the simulated joint angles back; the robot's ground-truth pose is
streamed as a NatNet rigid body (with markers) through ``mocap_bridge``'s server emulator,
so the real bridge node receives it over UDP; a real-time loop (:class:`RealTimePacer`)
steps physics, servos and motion capture together, applies resets between two ticks and
keeps the reason if it stops. A robot's twin supplies only its physics (four hooks).

:class:`SnakeTwin` is the snake on hard ground (MuJoCo, :class:`SnakeSim`); the quadruped on
granular media is :class:`robot_sim.quadruped_twin.QuadrupedTwin`.

The snake's ground truth: the virtual chassis (Rollinson and Choset 2011) of the *true*
module positions in the world, i.e. the frame the odometry estimates, computed with the
odometry package's own chassis code. In a motion-capture lab the same truth comes from a
marker on every module; a single rigid body on one module would move with the gait's shape
changes.
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from articulated_description import ServoMap, load_servo_map
from dynamixel_driver.emulator import EmulatedServo, ServoBusEmulator
from dynamixel_driver.units import load_from_effort, speed_from_rad_s
from mocap_bridge.emulator import NatNetServerEmulator
from robot_sim.pacing import RealTimePacer
from robot_sim.snake_sim import SnakeSim
from virtual_chassis_odom.chassis import VirtualChassisTracker, planar_pose_from_frame

__all__ = ["GroundTruth", "ROBOTS", "SnakeTwin", "Twin", "TwinConfig"]

STALL_TORQUE_NM = 1.5  # AX-12A (e-manual); effort fraction = torque / stall torque
ROBOTS = ("snake16", "quadruped")  #: the robots that have a twin


@dataclass(frozen=True)
class TwinConfig:
    """How the twin meets the stack.

    ``robot``: ``snake16`` or ``quadruped`` (:meth:`for_robot` gives each one's defaults).
    ``port_link``: a stable device name (symlink to the current pty) for the driver's
    ``port`` parameter, like a udev rule's ``/dev/ttyDXL`` on a robot. ``natnet_*``: the
    NatNet emulator's settings (loopback only). ``marker_modules``: which parts carry a
    marker in the streamed frames: for the snake module indices (0 = module 1), for the
    quadruped the RFT contact elements (0, 1, 2 = front, middle, hind body block; 3..6 =
    fr, fl, hr, hl foot). The quadruped's twin streams on ports 1520/1521 by default (a
    snake twin on Motive's 1510/1511 elsewhere on the machine would otherwise mix its
    frames, and its server clock, into the same multicast stream).
    """

    robot: str = "snake16"
    port_link: str = "/tmp/robot_sim/ttyDXL_snake16"
    natnet_version: str = "4.1"
    natnet_rate_hz: float = 120.0
    natnet_multicast: bool = True
    natnet_multicast_group: str = "239.255.42.99"
    #: the NatNet emulator's interface (Motive's Local Interface)
    natnet_local_address: str = "127.0.0.1"
    natnet_command_port: int = 1510
    natnet_data_port: int = 1511
    body_name: str = "snake16"
    body_id: int = 1
    marker_modules: tuple[int, ...] = (0, 5, 10, 15)
    real_time_factor: float = 1.0

    @classmethod
    def for_robot(cls, robot: str, **changes: object) -> TwinConfig:
        """The defaults for ``robot`` (``snake16`` or ``quadruped``), with ``changes``."""
        if robot not in ROBOTS:
            raise ValueError(f"no twin for robot {robot!r}: {' or '.join(ROBOTS)}")
        base = cls()
        if robot == "quadruped":
            base = replace(
                base,
                robot="quadruped",
                port_link="/tmp/robot_sim/ttyDXL_quadruped",
                natnet_command_port=1520,
                natnet_data_port=1521,
                body_name="quadruped",
                body_id=2,
                marker_modules=(0, 1, 2),
            )
        return replace(base, **changes)


@dataclass(frozen=True)
class GroundTruth:
    """The true pose of the tracked frame at one instant (world frame, Z up)."""

    time_s: float
    position: np.ndarray  # (3,)
    quat_xyzw: np.ndarray  # (4,)
    planar: np.ndarray  # (3,) x, y, yaw


class Twin:
    """Physics, emulated servos and motion capture, stepped together in real time.

    The shared machinery of the robots' twins. A subclass builds its physics, calls
    ``super().__init__`` and then :meth:`_init_state`, and implements the hooks:

    - :attr:`time`, :attr:`control_dt`: simulated time and the tick length (s);
    - :meth:`_reset_physics` ``(q, x, y, yaw)``: put the robot at rest in that shape and pose;
    - :meth:`_step_physics` ``(goals)``: advance one control period, each joint driven toward
      its servo's goal (joints whose servo has no torque get their present angle);
    - :meth:`_joint_state` ``() -> (q, v, effort)``: joint angles, velocities and effort
      fractions (or ``None``: no load to report) for the servos' feedback;
    - :meth:`_true_pose` ``() -> (GroundTruth, markers)``: the ground truth and marker
      positions now.

    Parameters
    ----------
    config : TwinConfig
    servo_map : ServoMap
    joint_names : the physics' joint order (must be the servo map's).
    """

    label = "twin"  #: used in messages and the loop thread's name
    #: interpreter thread switch interval (s) a process running this twin should set
    #: (``sys.setswitchinterval``; ``None``: Python's default, 5 ms)
    switch_interval_s: float | None = None

    def __init__(self, config: TwinConfig, servo_map: ServoMap, joint_names: list[str]) -> None:
        self.config = config
        self.servo_map = servo_map
        if list(self.servo_map.joint_names) != list(joint_names):
            raise ValueError("the servo map and the simulator disagree on the joints")
        Path(self.config.port_link).parent.mkdir(parents=True, exist_ok=True)
        self.bus = ServoBusEmulator(self.servo_map, motion_model=False, link=self.config.port_link)
        self._servos: list[EmulatedServo] = [
            self.bus.servo_for_joint(j) for j in self.servo_map.joint_names
        ]
        self.natnet = NatNetServerEmulator(
            version=self.config.natnet_version,
            rate_hz=self.config.natnet_rate_hz,
            multicast=self.config.natnet_multicast,
            multicast_group=self.config.natnet_multicast_group,
            local_address=self.config.natnet_local_address,
            command_port=self.config.natnet_command_port,
            data_port=self.config.natnet_data_port,
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.truth: GroundTruth | None = None
        self._markers: list[tuple[float, float, float]] = []
        self.pacer = RealTimePacer(self.config.real_time_factor)
        self._natnet_started = False
        self._reset_request: tuple | None = None
        self.error: str | None = None  #: why the real-time loop stopped, if it did

    def _init_state(self) -> None:
        """Feedback and ground truth of the initial state (the subclass's __init__ calls it)."""
        self._write_feedback()
        self._update_truth()

    # ------------------------------------------------------------------ hooks
    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        raise NotImplementedError

    @property
    def control_dt(self) -> float:
        """One tick of the loop (s of simulated time)."""
        raise NotImplementedError

    @property
    def n_joints(self) -> int:
        return len(self._servos)

    def _reset_physics(self, q: np.ndarray, x: float, y: float, yaw: float) -> None:
        raise NotImplementedError

    def _step_physics(self, goals: np.ndarray) -> None:
        raise NotImplementedError

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        raise NotImplementedError

    def _true_pose(self) -> tuple[GroundTruth, list[tuple[float, float, float]]]:
        raise NotImplementedError

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> Twin:
        """Open the pty and the NatNet sockets and run the physics loop in a thread."""
        self.bus.start()
        self.natnet.start()
        self._natnet_started = True
        self._publish_truth()
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, name=self.label.replace(" ", "-"), daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._natnet_started:
            self.natnet.stop()
            self._natnet_started = False
        self.bus.stop()

    def __enter__(self) -> Twin:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def port_name(self) -> str:
        """The serial device to give the driver node."""
        return self.bus.port_name

    # ------------------------------------------------------------------ control
    def reset(
        self,
        joint_angles: np.ndarray | None = None,
        x: float = 0.0,
        y: float = 0.0,
        yaw: float = 0.0,
    ) -> None:
        """Put the robot down in a given shape and pose, servos holding that shape.

        The emulated servos' goals are set to the same shape, as if the driver had
        commanded it; the ground truth is re-initialised. While the real-time loop runs,
        the reset is carried out by the loop between two ticks (this call waits).
        """
        q = np.zeros(self.n_joints) if joint_angles is None else np.asarray(joint_angles)
        request = (q, float(x), float(y), float(yaw))
        if self._thread is None:
            self._apply_reset(*request)
            return
        done = threading.Event()
        self._reset_request = (request, done)
        if not done.wait(10.0):
            raise RuntimeError(f"the twin's loop did not take the reset: {self.error or 'stalled'}")

    def _apply_reset(self, q: np.ndarray, x: float, y: float, yaw: float) -> None:
        self._reset_physics(q, x, y, yaw)
        for servo, angle in zip(self._servos, self._joint_state()[0], strict=True):
            servo.joint_position_rad = float(angle)
            servo.goal_position_ticks = servo.present_position_ticks
        self._write_feedback()
        self._update_truth()
        self._publish_truth()

    # ------------------------------------------------------------------ one tick
    def servo_goals(self) -> np.ndarray:
        """The joints' targets now: each servo's goal, or its present angle without torque."""
        q = self._joint_state()[0]
        return np.array(
            [
                s.joint_goal_rad if s.torque_enabled and s.torque_limit > 0 else qi
                for s, qi in zip(self._servos, q, strict=True)
            ]
        )

    def tick(self) -> None:
        """One control period: servo goals in, physics, feedback and ground truth out."""
        self._step_physics(self.servo_goals())
        self._write_feedback()
        self._update_truth()
        self._publish_truth()

    def _write_feedback(self) -> None:
        q, v, effort = self._joint_state()
        for k, (servo, entry) in enumerate(zip(self._servos, self.servo_map.servos, strict=True)):
            servo.joint_position_rad = float(q[k])
            servo.set("present_speed", speed_from_rad_s(float(v[k]), entry))
            fraction = 0.0 if effort is None else float(np.clip(effort[k], -1.0, 1.0))
            servo.set("present_load", load_from_effort(fraction, entry))

    def _update_truth(self) -> None:
        self.truth, self._markers = self._true_pose()

    def _publish_truth(self) -> None:
        truth = self.truth
        if truth is None or not self._natnet_started:
            return
        self.natnet.set_rigid_body(
            self.config.body_name,
            self.config.body_id,
            tuple(truth.position),
            tuple(truth.quat_xyzw),
            markers=self._markers,
        )

    # ------------------------------------------------------------------ the loop
    def _run(self) -> None:
        """The real-time loop; the only thread that touches the simulation while it runs."""
        try:
            self.pacer.start(self.time)
            while not self._stop.is_set():
                pending, self._reset_request = self._reset_request, None
                if pending is not None:
                    request, done = pending
                    self._apply_reset(*request)
                    self.pacer.start(self.time)  # simulated time restarted at 0
                    done.set()
                self.tick()
                self.pacer.wait(self.time)
        except Exception as exc:  # keep the cause for whoever asks next, and say it now
            self.error = f"{type(exc).__name__}: {exc}"
            print(f"{self.label}: the physics loop stopped: {self.error}", file=sys.stderr)
            raise

    def run_for(self, seconds: float) -> None:
        """Step without pacing (offline, faster than real time) for ``seconds`` of sim time."""
        end = self.time + seconds
        while self.time < end - 1e-9:
            self.tick()


class SnakeTwin(Twin):
    """The snake on hard ground: MuJoCo physics, 16 emulated AX-12A, NatNet.

    Parameters
    ----------
    config : TwinConfig
    sim : SnakeSim, optional (a default snake on a lab floor otherwise)
    servo_map : ServoMap, optional (the description's for ``config.robot``)
    """

    label = "snake twin"

    def __init__(
        self,
        config: TwinConfig | None = None,
        sim: SnakeSim | None = None,
        servo_map: ServoMap | None = None,
    ) -> None:
        config = config or TwinConfig()
        self.sim = sim or SnakeSim()
        super().__init__(
            config, servo_map or load_servo_map(config.robot), list(self.sim.joint_names)
        )
        self._tracker = VirtualChassisTracker()
        self._init_state()

    @property
    def time(self) -> float:
        return self.sim.time

    @property
    def control_dt(self) -> float:
        return self.sim.control_dt

    def _reset_physics(self, q: np.ndarray, x: float, y: float, yaw: float) -> None:
        self.sim.reset(q, position=(x, y), yaw=yaw)
        self._tracker.reset()

    def _step_physics(self, goals: np.ndarray) -> None:
        self.sim.set_joint_targets(goals)
        self.sim.advance(self.sim.control_dt)

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        tau = self.sim.joint_efforts()
        return self.sim.joint_positions(), self.sim.joint_velocities(), tau / STALL_TORQUE_NM

    def _true_pose(self) -> tuple[GroundTruth, list[tuple[float, float, float]]]:
        positions, _ = self.sim.module_poses()
        origin, rotation = self._tracker.update(positions)
        truth = GroundTruth(
            time_s=self.sim.time,
            position=origin,
            quat_xyzw=Rotation.from_matrix(rotation).as_quat(),
            planar=planar_pose_from_frame(origin, rotation),
        )
        return truth, [tuple(positions[k]) for k in self.config.marker_modules]
