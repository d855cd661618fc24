"""The digital twins: the simulated robots as the stack's nodes see the real ones.

:class:`Twin` is what every robot's twin shares: each simulated joint is bound to an
emulated servo of ``dynamixel_driver``'s bus emulator on a pseudo-terminal (the servo map's
ids, models and protocols), so the real driver node moves the simulated robot over the real
byte protocol and reads the simulated joint angles back; the robot's ground-truth pose is
streamed as a NatNet rigid body (with markers) through ``mocap_bridge``'s server emulator,
so the real bridge node receives it over UDP; a real-time loop (:class:`RealTimePacer`)
steps physics, servos and motion capture together, applies resets between two ticks and
keeps the reason if it stops. A robot's twin supplies only its physics (four hooks, and a
fifth for its IMU: the root link's true orientation and rate, to which
:mod:`robot_sim.imu_model` adds a MEMS IMU's noise, bias and attitude filter; the twin's
process publishes the readings as ``sensor_msgs/Imu``, :mod:`robot_sim.ros_imu`).

:class:`SnakeTwin` is the snake on hard ground (MuJoCo, :class:`SnakeSim`); the quadruped on
granular media is :class:`robot_sim.quadruped_twin.QuadrupedTwin`.

The snake's ground truth: the virtual chassis (Rollinson and Choset 2011) of the *true*
module positions in the world, i.e. the frame the odometry estimates, computed with the
odometry package's own chassis code. In a motion-capture lab the same truth comes from a
marker on every module; a single rigid body on one module would move with the gait's shape
changes.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np
import yaml

from articulated_description import ServoMap, load_robot_info, load_servo_map, load_urdf
from dynamixel_driver.emulator import ALARMS, EmulatedServo, ServoBusEmulator
from dynamixel_driver.units import load_from_effort, speed_from_rad_s
from mocap_bridge.emulator import NatNetServerEmulator
from robot_sim.imu_model import AttitudeImu, ImuReading, ImuSpec
from robot_sim.pacing import RealTimePacer
from robot_sim.priority import LOCKSTEP_NICENESS
from robot_sim.snake_sim import SnakeSim
from virtual_chassis_odom.chassis import VirtualChassisTracker, planar_pose_from_frame

__all__ = ["GroundTruth", "SnakeTwin", "Twin", "TwinConfig"]

STALL_TORQUE_NM = 1.5  # AX-12A (e-manual); effort fraction = torque / stall torque


@dataclass(frozen=True)
class TwinConfig:
    """How the twin meets the stack.

    ``robot``: a registered robot (:meth:`for_robot` gives its defaults from its profile;
    the class defaults are the snake's). ``port_link``: a stable device name (symlink to the
    current pty) for the driver's ``port`` parameter, like a udev rule's ``/dev/ttyDXL`` on a
    robot. ``natnet_*``: the NatNet emulator's settings (loopback only). ``body_*`` and
    ``marker_modules``: the profile's ``mocap`` (which parts carry a marker in the streamed
    frames: for a MuJoCo snake module indices, 0 = module 1; for a planar RFT twin its
    contact elements, e.g. the quadruped's 0, 1, 2 = front, middle, hind body block).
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
    #: ``lockstep``: simulated time, advanced a control period at a time once the driver has
    #: read every servo's feedback for the current one (the twin publishes it as ``/clock``);
    #: ``wall``: free-running, paced to the wall clock (the nodes keep the system clock).
    clock: str = "lockstep"
    #: simulated s per wall s at most (``inf``: as fast as the stack allows; lockstep only)
    real_time_factor: float = float("inf")
    #: the driver's control period (s): one lockstep step (:meth:`for_robot` takes it from
    #: the driver's ``config/<robot>_sim.yaml``; 0.025 s is the snake's 40 Hz)
    control_period_s: float = 0.025
    #: a step waits at most this long (wall s) for the driver's reads, then goes on (counted)
    lockstep_grace_s: float = 0.5
    #: the twin's process niceness in :mod:`robot_sim.twin_process` (``None``: inherited);
    #: see :mod:`robot_sim.priority` for why and what it needs
    niceness: int | None = LOCKSTEP_NICENESS
    #: a servo map file to emulate instead of the robot's (a variant on other servos, e.g.
    #: dynamixel_driver's ``quadruped_xm430_servo_map.yaml``); "" = the description's map
    servo_map_file: str = ""
    #: seed of the IMU's bias and noise (:mod:`robot_sim.imu_model`); the IMU's readings
    #: are published (lockstep only) by :mod:`robot_sim.twin_process` on ``imu_topic``
    imu_seed: int = 0
    imu_topic: str = "/imu/data"

    @classmethod
    def for_robot(cls, robot: str, **changes: object) -> TwinConfig:
        """The defaults for ``robot`` from its profile (the description's registry: mocap
        body, NatNet ports, marker parts), with ``changes``; the lockstep period is the
        driver's control period on the twin (its ``config/<robot>_sim.yaml``) unless
        ``changes`` give it."""
        mocap = load_robot_info(robot).mocap  # DescriptionError: not a registered robot
        base = replace(
            cls(),
            robot=robot,
            port_link=f"/tmp/robot_sim/ttyDXL_{robot}",
            natnet_command_port=mocap.command_port,
            natnet_data_port=mocap.data_port,
            body_name=mocap.rigid_body,
            body_id=mocap.rigid_body_id,
            marker_modules=mocap.marker_parts,
        )
        if "control_period_s" not in changes:  # a robot with no driver file here gives it
            base = replace(base, control_period_s=driver_control_period_s(robot))
        return replace(base, **changes)


def twin_servo_map(config: TwinConfig) -> ServoMap:
    """The servo map the twin emulates: ``config.servo_map_file`` or the robot's."""
    if config.servo_map_file:
        from dynamixel_driver.servo_maps import servo_map_from_file

        return servo_map_from_file(config.servo_map_file)
    return load_servo_map(config.robot)


def driver_control_period_s(robot: str) -> float:
    """1 / ``control_rate_hz`` of the driver's parameter file on the twin of ``robot``."""
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory("dynamixel_driver")) / "config" / f"{robot}_sim.yaml"
    params = yaml.safe_load(path.read_text())["dynamixel_driver"]["ros__parameters"]
    return 1.0 / float(params["control_rate_hz"])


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
    #: (``sys.setswitchinterval``; ``None``: Python's default, 5 ms). In lockstep the physics
    #: of a step runs while the bus emulator answers the driver's reads: 0.1 ms lets the
    #: emulator's thread in often.
    switch_interval_s: float | None = 1e-4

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
        if self.config.clock not in ("lockstep", "wall"):
            raise ValueError(f"clock must be 'lockstep' or 'wall', not {self.config.clock!r}")
        self.lockstep = self.config.clock == "lockstep"
        #: The clock the stack sees (ns): simulated time in lockstep (never reset, unlike
        #: :attr:`time`), else unused. :attr:`on_clock` is called with it at every step.
        self.clock_ns = 0
        self.on_clock: Callable[[int], None] | None = None
        self.natnet = NatNetServerEmulator(
            version=self.config.natnet_version,
            rate_hz=self.config.natnet_rate_hz,
            multicast=self.config.natnet_multicast,
            multicast_group=self.config.natnet_multicast_group,
            local_address=self.config.natnet_local_address,
            command_port=self.config.natnet_command_port,
            data_port=self.config.natnet_data_port,
            clock_ns=(lambda: self.clock_ns) if self.lockstep else None,
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.truth: GroundTruth | None = None
        self._markers: list[tuple[float, float, float]] = []
        rate = self.config.real_time_factor
        self.pacer = RealTimePacer(rate if self.lockstep or math.isfinite(rate) else 1.0)
        self._natnet_started = False
        self._reset_request: tuple | None = None
        self.error: str | None = None  #: why the real-time loop stopped, if it did
        self._cycle = BusCycleWatch(self._servos)
        self._hold_ns: int | None = None  # lockstep: do not step past this clock (hold_at)
        self._held = threading.Condition()
        self._holding = False
        #: the IMU on the root link (REP 145: its frame is the link's), stepped with every
        #: physics tick; its reading of each lockstep instant goes to :attr:`on_imu` with the
        #: clock (ns) as soon as the physics reaches it (:meth:`_send_imu`)
        self.imu_frame = load_urdf(config.robot).get_root()
        self.imu: AttitudeImu | None = None
        self.on_imu: Callable[[int, ImuReading], None] | None = None
        self.steps = 0  #: lockstep steps taken
        self.grace_steps = 0  #: of which taken without the driver's reads (after the grace)
        #: wall s of the steps: from /clock to the cycle's goals, the physics, and waiting for
        #: the rest of the cycle's reads after the physics (the hold excluded)
        self.lockstep_wall_s = dict.fromkeys(("until_goals", "physics", "reads_after_physics"), 0.0)
        self._next_frame_ns = 0
        if self.lockstep:
            self.bus.on_access = self._cycle.on_access
            self.bus.return_delays = False  # simulated time stands still while they pass

    def _init_state(self) -> None:
        """Feedback and ground truth of the initial state (the subclass's __init__ calls it)."""
        self._write_feedback()
        self._update_truth()
        self._imu_started = False  # at the first reset (_apply_reset)
        if self._imu_truth() is not None:
            self._switch_imu_on(self.imu_spec)

    def _switch_imu_on(self, spec: ImuSpec) -> None:
        """A new IMU of ``spec`` (bias and noise from ``config.imu_seed``, its filter at the
        truth)."""
        rng = np.random.default_rng(self.config.imu_seed)
        self.imu = AttitudeImu(spec, rng, self._imu_truth()[0])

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

    #: the IMU's errors (:mod:`robot_sim.imu_model`: a BMI088-class MEMS IMU)
    imu_spec = ImuSpec()

    def _imu_truth(self) -> tuple[np.ndarray, np.ndarray | None] | None:
        """The root link's true world orientation (x, y, z, w) and, if the physics measures
        it, its angular velocity in its own frame (rad/s; ``None``: the IMU takes the mean
        over the tick); ``None``: the twin has no IMU."""
        return None

    def _step_imu(self) -> None:
        if self.imu is not None:
            quat, rate = self._imu_truth()
            self.imu.step(quat, self.control_dt, rate)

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

    def fault(self, joint: str, kind: str) -> None:
        """Make the servo of ``joint`` fail as the emulator can (its fault injection):
        ``unresponsive`` (it answers nothing and takes no goal: the joint holds its last
        one), an alarm (``overload``, ``overheating``, ``input_voltage``: reported in its
        status, with the e-manual's alarm shutdown where its Shutdown item asks for it), or
        ``clear`` (every fault ended, as :meth:`EmulatedServo.clear_faults`). For failure
        trials (a servo failing mid-walk)."""
        servo = self.bus.servo_for_joint(joint)  # DynamixelError: no such joint
        if kind == "unresponsive":
            servo.responsive = False
        elif kind == "clear":
            servo.clear_faults()
        elif kind in ALARMS:
            servo.inject(kind)
        else:
            raise ValueError(
                f"unknown fault {kind!r}: unresponsive, clear or one of {', '.join(ALARMS)}"
            )

    def _apply_reset(self, q: np.ndarray, x: float, y: float, yaw: float) -> None:
        self._reset_physics(q, x, y, yaw)
        if self.imu is not None and not self._imu_started:
            # the robot put down for the first trial: the IMU starts here, not at the twin's
            # start, whose time before this reset is as long as the nodes take to come up
            # (so would each run's IMU error be, seed or not)
            self._switch_imu_on(self.imu.spec)
            self._imu_started = True
        elif self.imu is not None:  # carried there, its filter running on (its error kept)
            self.imu.carry(self._imu_truth()[0])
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
        self._step_imu()
        self._write_feedback()
        self._update_truth()
        self._publish_truth()

    def _lockstep_physics(self, ticks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The physics of one lockstep step: ``ticks`` ticks toward the goals the driver wrote
        for this period (they change only at its writes, once a cycle), the ground truth
        streamed at its simulated instants (a NatNet frame in the first tick at or after each
        frame time of the rate). Returns the joint state at the end, for the feedback."""
        goals = self.servo_goals()
        tick_ns = round(self.control_dt * 1e9)
        frame_ns = round(1e9 / self.config.natnet_rate_hz)
        truth_now = False
        for _ in range(ticks):
            self._step_physics(goals)
            self._step_imu()
            self.clock_ns += tick_ns
            truth_now = self.clock_ns >= self._next_frame_ns and self._natnet_started
            if truth_now:
                self._update_truth()
                self._publish_truth()
                self.natnet.stream_frame()
                self._next_frame_ns = max(self._next_frame_ns + frame_ns, self.clock_ns)
        if not truth_now:  # the step's end (for `truth`), unless its last tick just did it
            self._update_truth()
            self._publish_truth()
        q, v, effort = self._joint_state()
        return q.copy(), v.copy(), None if effort is None else effort.copy()

    def _write_feedback(self, state=None) -> None:
        q, v, effort = self._joint_state() if state is None else state
        for k, (servo, entry) in enumerate(zip(self._servos, self.servo_map.servos, strict=True)):
            servo.joint_position_rad = float(q[k])
            servo.set("present_velocity", speed_from_rad_s(float(v[k]), entry))  # by role
            fraction = 0.0 if effort is None else float(np.clip(effort[k], -1.0, 1.0))
            servo.set("effort", load_from_effort(fraction, entry))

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
    def _take_reset(self) -> bool:
        pending, self._reset_request = self._reset_request, None
        if pending is None:
            return False
        request, done = pending
        self._apply_reset(*request)
        done.set()
        return True

    def _run(self) -> None:
        """The loop; the only thread that touches the simulation while it runs."""
        try:
            if self.lockstep:
                self._run_lockstep()
                return
            self.pacer.start(self.time)
            while not self._stop.is_set():
                if self._take_reset():
                    self.pacer.start(self.time)  # simulated time restarted at 0
                self.tick()
                self.pacer.wait(self.time)
        except Exception as exc:  # keep the cause for whoever asks next, and say it now
            self.error = f"{type(exc).__name__}: {exc}"
            print(f"{self.label}: the physics loop stopped: {self.error}", file=sys.stderr)
            raise

    def _run_lockstep(self) -> None:
        """Lockstep with the driver, one control period ``T`` a step (timeline in the README):

        at clock ``t_k = k T`` the twin publishes ``/clock = t_k`` and waits until the host
        has read every responsive servo's Present Position (the driver's cycle ``k``: goals
        sampled at ``t_k`` written first, then the feedback of ``t_k`` read), or for
        ``lockstep_grace_s`` (counted in :attr:`grace_steps`); then the physics advances
        from ``t_k`` to ``t_k+1`` with the goals of cycle ``k``, its NatNet frames are sent
        on the way, and the next step begins.
        """
        period_ns = round(self.config.control_period_s * 1e9)
        tick_ns = round(self.control_dt * 1e9)
        if period_ns % tick_ns:
            raise ValueError(
                f"the control period {period_ns} ns is not a whole number of the physics "
                f"ticks ({tick_ns} ns)"
            )
        self.pacer.start(self.clock_ns * 1e-9)
        self._send_imu()
        while not self._stop.is_set():
            self._take_reset()
            # (lists, not generators: mark() holds its lock, the servos' state needs the bus's)
            live = [s for s in self._servos if s.responsive and s.powered]
            self._cycle.mark([s.id for s in live], [s.id for s in live if s.torque_enabled])
            if self.on_clock is not None:
                self.on_clock(self.clock_ns)
            self._hold()
            t0 = time.monotonic()
            until = t0 + self.config.lockstep_grace_s
            # the physics may start once this cycle's goals are in (the reads that follow
            # see the registers of t_k, written at the end of the previous step), or after
            # the reads if the cycle wrote none ...
            cycle = self._cycle
            cycle.wait(cycle.goals, until, self._stop)
            if self._stop.is_set():
                break
            t1 = time.monotonic()
            state = self._lockstep_physics(period_ns // tick_ns)
            self._send_imu()  # the sample of t_k+1, as soon as the physics is there
            t2 = time.monotonic()
            # ... and the feedback of t_k+1 is written once they are done
            if not cycle.wait(cycle.reads, until, self._stop):
                self.grace_steps += 1
            self._write_feedback(state)  # the registers of t_k+1, for the next cycle
            self.steps += 1
            w = self.lockstep_wall_s  # where the wall time of a step goes
            w["until_goals"] += t1 - t0
            w["physics"] += t2 - t1
            w["reads_after_physics"] += time.monotonic() - t2
            self.pacer.wait(self.clock_ns * 1e-9)

    def _send_imu(self) -> None:
        """The IMU's reading of the clock's instant to :attr:`on_imu`.

        Sent as soon as the physics has reached the instant ``t_k+1``, before the step waits
        for the driver's reads of ``t_k`` and publishes ``/clock = t_k+1``: a node may see
        it up to one control period before its clock reaches its stamp (the odometry takes
        stamps up to ``max_clock_skew_s``, 1 s, ahead). Every IMU sample is then out a step
        before the joint state of its instant, which the odometry matches with it by stamp.
        (A node that lags behind, with both waiting, may still take the joint state first:
        rclpy's executor takes ready subscriptions in the order they were made.)
        """
        if self.on_imu is not None and self.imu is not None:
            self.on_imu(self.clock_ns, self.imu.last)

    def _hold(self) -> None:
        """While the clock just published is at or past the hold (:meth:`hold_at`): stand
        still, the nodes' time with it, serving resets (the driver's cycle of this instant
        runs meanwhile; the physics waits)."""
        with self._held:
            while (
                self._hold_ns is not None
                and self.clock_ns >= self._hold_ns
                and not self._stop.is_set()
            ):
                self._holding = True
                self._held.notify_all()
                self._held.wait(0.02)
                self._take_reset()
            self._holding = False

    def hold_at(self, clock_s: float | None) -> None:
        """Lockstep: step on until the clock reaches ``clock_s`` (the first period boundary
        at or after it), publish it, and stand still there until the next call (``None``:
        run on). Whoever drives trials holds the twin to act at exact simulated instants."""
        if not self.lockstep:
            raise RuntimeError("hold_at needs the lockstep clock")
        with self._held:
            self._hold_ns = None if clock_s is None else round(clock_s * 1e9)
            self._holding = False  # until the loop stands at the new hold
            self._held.notify_all()

    def run_until(self, clock_s: float, timeout_s: float = 60.0) -> float:
        """:meth:`hold_at` ``clock_s``, then wait (at most ``timeout_s`` of wall time) until
        the twin stands there; the clock (s)."""
        self.hold_at(clock_s)
        with self._held:
            self._held.wait_for(lambda: self._holding or self._stop.is_set(), timeout_s)
        return self.clock_ns * 1e-9

    def run_for(self, seconds: float) -> None:
        """Step without pacing (offline, faster than real time) for ``seconds`` of sim time."""
        end = self.time + seconds
        while self.time < end - 1e-9:
            self.tick()


class BusCycleWatch:
    """The host's bus cycle as the emulated servos see it, since :meth:`mark`: whether it
    has written the Goal Position of every servo with torque on (:attr:`goals`) and read
    the Present Position of every expected one (:attr:`reads`). Fed by the bus emulator's
    ``on_access``, on the emulator's thread.

    The host writes a cycle's goals first, then reads (the README's timeline), so a read
    before this cycle's goals belongs to the previous cycle: e.g. its status read (a block
    that covers Present Position), sent after the twin had moved on. Counted, it could let
    the step end before the last servo's feedback read of this cycle, which would then see
    the next instant's registers. Such reads count only for a cycle that writes no goals
    (every expected servo read before any goal)."""

    def __init__(self, servos: list[EmulatedServo]) -> None:
        def span(s: EmulatedServo, role: str) -> tuple[int, int]:
            f = s.model.item(role)  # by role: the model's own address and size
            return f.address, f.address + f.size

        self._present = {s.id: span(s, "present_position") for s in servos}
        self._goal = {s.id: span(s, "goal_position") for s in servos}
        self._lock = threading.Lock()
        self._to_read: set[int] = set()
        self._to_write: set[int] = set()
        self._read_before_goals: set[int] = set()
        self.reads = threading.Event()  #: every expected servo read
        self.goals = threading.Event()  #: every goal written, or every servo read

    def mark(self, expected: Iterable[int], torque_on: Iterable[int]) -> None:
        """Wait for reads of ``expected`` and goal writes to ``torque_on`` (ids; taken with
        this watch's lock held, so never lazily from the servos, whose lock the emulator's
        thread holds when it calls :meth:`on_access`)."""
        with self._lock:
            self._to_read, self._to_write = set(expected), set(torque_on)
            self._read_before_goals = set(expected)
            self.reads.clear()
            self.goals.clear()
            self._update()

    def _update(self) -> None:
        if not self._to_read:
            self.reads.set()
            self.goals.set()  # a cycle that wrote no goals: they will not come now
        if not self._to_write:
            self.goals.set()

    def on_access(self, reads: list[tuple[int, int, int]], writes: list[tuple[int, int, int]]):
        with self._lock:
            self._take(writes, self._goal, self._to_write)
            self._update()
            if self.goals.is_set():
                self._take(reads, self._present, self._to_read)
            else:  # the previous cycle's, unless this cycle reads all before any goal
                self._take(reads, self._present, self._read_before_goals)
                if not self._read_before_goals:
                    self._to_read.clear()
            self._update()

    @staticmethod
    def _take(accesses, spans: dict[int, tuple[int, int]], waiting: set[int]) -> None:
        for dxl_id, address, length in accesses:
            span = spans.get(dxl_id)
            if span and address <= span[0] and address + length >= span[1]:
                waiting.discard(dxl_id)

    @staticmethod
    def wait(event: threading.Event, until: float, stop: threading.Event) -> bool:
        """Until ``event`` (True), the monotonic time ``until`` or ``stop``."""
        while not event.wait(min(0.05, max(until - time.monotonic(), 0.0))):
            if stop.is_set() or time.monotonic() >= until:
                return False
        return True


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
        # 2.5 ms physics steps, servo set-points re-aimed every 5 ms: the lockstep period (the
        # driver's 25 ms) is a whole number of both. Per gait cycle the four presets move as
        # with SnakeSim's defaults (2 ms, 10 ms) within 0.2 cm and 0.01 rad (gait_runner's
        # cycle_motion over 4 cycles), at 2.5x fewer physics steps than 1 ms.
        self.sim = sim or SnakeSim(timestep=0.0025, control_dt=0.005)
        super().__init__(config, servo_map or twin_servo_map(config), list(self.sim.joint_names))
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

    def _imu_truth(self) -> tuple[np.ndarray, np.ndarray | None]:
        """``link_00``'s orientation now (the state, as the ground truth) and MuJoCo's
        ``gyro`` sensor (of the start of the last physics step: a 2.5 ms lag, about a MEMS
        gyro's filter delay)."""
        gyro, _ = self.sim.imu_sensors()
        return self.sim.root_pose()[1], gyro

    def _true_pose(self) -> tuple[GroundTruth, list[tuple[float, float, float]]]:
        positions, _ = self.sim.module_poses()
        origin, rotation = self._tracker.update(positions)
        wxyz = np.empty(4)
        mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rotation, float).ravel())
        truth = GroundTruth(
            time_s=self.sim.time,
            position=origin,
            quat_xyzw=wxyz[[1, 2, 3, 0]],
            planar=planar_pose_from_frame(origin, rotation),
        )
        return truth, [tuple(positions[k]) for k in self.config.marker_modules]
