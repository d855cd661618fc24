"""Trials from rosbag2 files (read and written with ``rosbags``; version 9 for Jazzy).

A trial bag holds ``sensor_msgs/JointState`` on ``/joint_states`` and the ground truth as
``geometry_msgs/PoseStamped`` (default ``/mocap/snake16/pose``); a bag recorded from a
running node may also hold its ``nav_msgs/Odometry`` on ``/odom``. Header stamps are used
(the time the data describes). Joint samples go through the same checks as the node's
(:class:`~virtual_chassis_odom.joint_input.JointInput`, with the recording time as the
clock); the truth is interpolated to the joint stamps (yaw unwrapped), and joint samples
outside the truth's time span are dropped. Every dropped sample is counted by reason.

The joint states and the truth may be stamped on two computers' clocks (the robot's and the
motion-capture PC's, ``docs/two_machines.md``). Each message in a bag has two times, its
stamp (the sender's clock) and its receive time (the recorder's clock); their difference is
the transport delay (>= 0) plus the offset between the two clocks. The smallest difference
per topic over the trial estimates the offset (the one-way form of NTP's offset, RFC 5905
section 8, biased by the shortest delay: under a millisecond on a LAN), and the difference
of the two topics' estimates is how far the robot's clock is ahead of the truth's. A
message stamped far ahead (a hostile or broken stamp, which the joint checks drop as
``future_stamp``) would move a plain minimum, so the estimate is the ``_LAG_RANK``-th
smallest difference: up to ``_LAG_RANK - 1`` such messages per topic do not move it. (Not a
median or a quantile: delays vary by hundreds of milliseconds on a loaded machine, the
shortest ones are the ones that carry the offset.) A bag
whose clocks disagree by more than ``max_clock_offset_s`` is refused, since pairing the
joints with the truth at the wrong instants gives wrong errors without any other sign;
``align_clocks`` moves the robot's stamps (joint states, odometry, IMU) onto the truth's
clock by the estimate instead.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from articulated_common.bags import raw_messages, typestore, write_raw_bag
from articulated_common.quaternions import xyzw_from_yaw, yaw_from_xyzw
from articulated_common.stamps import split_ns, to_ns
from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.joint_input import JointInput, SampleRejectedError
from virtual_chassis_odom.tuning import Trial

__all__ = [
    "AUTO",
    "DEFAULT_JOINT_TOPIC",
    "DEFAULT_MAX_CLOCK_OFFSET_S",
    "DEFAULT_ODOM_TOPIC",
    "DEFAULT_POSE_TOPIC",
    "BagTrial",
    "gait_from_name",
    "joint_input_from_config",
    "raw_messages",
    "read_trial",
    "write_raw_bag",
    "write_trial_bag",
]

DEFAULT_JOINT_TOPIC = "/joint_states"
DEFAULT_POSE_TOPIC = "/mocap/snake16/pose"
DEFAULT_ODOM_TOPIC = "/odom"
#: Largest offset between the robot's clock and the truth's that :func:`read_trial` accepts
#: (s). Synchronised computers (chrony, PTP) agree to a millisecond; unsynchronised ones
#: differ by seconds. On simulated time the recorder follows ``/clock`` one control period
#: behind the twin (25 ms in the demo's bags), which this must allow. 50 ms of offset is
#: 5 mm of truth at sidewinding's 10 cm/s.
DEFAULT_MAX_CLOCK_OFFSET_S = 0.050
_GAITS = {
    "rolling": "rolling",
    "roll": "rolling",
    "sidewind": "sidewind",
    "sidewinding": "sidewind",
    "slither": "slither",
    "slithering": "slither",
    "turn": "turn_in_place",
}


def gait_from_name(name: str) -> str:
    """A gait label from a bag name: ``sidewind_03`` -> ``sidewind``; else the name itself."""
    for token in re.split(r"[^a-z]+", name.lower()):
        if token in _GAITS:
            return _GAITS[token]
    return name


@dataclass(frozen=True)
class BagTrial:
    """A trial read from a bag, with the odometry the bag recorded (if any) at its stamps.

    ``rejected``: joint states the input checks refused; ``dropped``: every joint state not
    in the trial, by reason (the keys of :data:`~virtual_chassis_odom.joint_input.REASONS`
    and ``outside_truth``, outside the ground truth's time span); ``held``: samples used
    with held joints; ``read``: joint states in the bag; ``imu_topic``: the IMU topic read
    (``""``: none); ``clock_offset_ns``: how far the joint states' clock is ahead of the
    truth's, as estimated from the bag (module docstring), before any alignment;
    ``clock_shift_ns``: what was added to the robot's stamps (``align_clocks``; else 0);
    ``truth_ns``, ``truth_poses``: the ground truth as recorded, on its own stamps (P,) and
    (P, 3: x, y, yaw unwrapped), in stamp order (``trial.true_poses`` is it at the joint
    states' stamps).
    """

    trial: Trial
    recorded_odom: np.ndarray | None
    rejected: int
    dropped: dict[str, int] = field(default_factory=dict)
    held: int = 0
    read: int = 0
    imu_topic: str = ""
    clock_offset_ns: int = 0
    clock_shift_ns: int = 0
    truth_ns: np.ndarray | None = None
    truth_poses: np.ndarray | None = None


def _stamp(header) -> int:
    return to_ns(header.stamp)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + "..."


_TYPES = {
    "joint": "sensor_msgs/msg/JointState",
    "pose": "geometry_msgs/msg/PoseStamped",
    "odom": "nav_msgs/msg/Odometry",
    "imu": "sensor_msgs/msg/Imu",
}
#: ``read_trial(imu_topic=AUTO)``: the bag's one ``sensor_msgs/Imu`` topic, if it has one.
AUTO = "auto"


def read_trial(
    path: str | Path,
    joint_names: Sequence[str],
    *,
    gait: str | None = None,
    joint_topic: str = DEFAULT_JOINT_TOPIC,
    pose_topic: str = DEFAULT_POSE_TOPIC,
    odom_topic: str = DEFAULT_ODOM_TOPIC,
    joint_input: JointInput | None = None,
    imu_topic: str = "",
    imu_max_age_s: float = 0.05,
    max_clock_offset_s: float | None = DEFAULT_MAX_CLOCK_OFFSET_S,
    align_clocks: bool = False,
) -> BagTrial:
    """Read one trial from a rosbag2 directory.

    Parameters
    ----------
    path : path
        The bag directory.
    joint_names : sequence of str
        The model's joint order.
    gait : str, optional
        Gait label (default: :func:`gait_from_name` of the bag's name).
    joint_topic, pose_topic, odom_topic : str
        Topic names; ``odom_topic`` is optional in the bag.
    joint_input : JointInput, optional
        The checks joint states go through (the node's, with the robot's joint limits:
        :func:`joint_input_from_config`); default: the node's defaults without limits. The
        bag's recording time is the clock the stamps are checked against.
    imu_topic : str
        ``sensor_msgs/Imu`` topic whose orientations give ``trial.imu_rotations``; ``""``
        none, :data:`AUTO` the bag's only Imu topic (none if it has zero or several). Matched
        to the joint states as the node does (an
        :class:`~virtual_chassis_odom.imu.ImuOrientationBuffer` fed in recording order,
        ``imu_max_age_s``; IMU stamps ahead of the recording clock refused): a joint sample
        with no IMU orientation near it gets a NaN rotation, and the replay uses eq. 15
        around it, as the node does.
    max_clock_offset_s : float or None
        Refuse the bag when the robot's clock and the truth's disagree by more than this
        (module docstring); ``None``: no check.
    align_clocks : bool
        Move the robot's stamps onto the truth's clock by the estimated offset first (for
        bags recorded without time synchronisation).

    Returns
    -------
    BagTrial

    Raises
    ------
    OdometryError
        ``cannot read BAG: <reason>`` for anything that makes the bag unusable: a missing
        or corrupt file, unreadable metadata, a message that does not decode, a topic missing
        or of the wrong type, NaN / infinite or missing ground truth, clocks further apart
        than ``max_clock_offset_s``.
    """
    path = Path(path)
    try:
        return _read_trial(
            path,
            joint_names,
            gait,
            joint_topic,
            pose_topic,
            odom_topic,
            joint_input,
            imu_topic,
            imu_max_age_s,
            max_clock_offset_s,
            align_clocks,
        )
    except OdometryError as exc:
        raise OdometryError(f"cannot read {path}: {_one_line(exc)}") from exc
    except Exception as exc:  # rosbags, sqlite3, yaml, zstd, CDR decoding: all mean "unusable"
        raise OdometryError(f"cannot read {path}: {type(exc).__name__}: {_one_line(exc)}") from exc


#: Which smallest ``receive - stamp`` of a topic estimates its clock (module docstring).
_LAG_RANK = 3


def _clock_offset_ns(events: list[tuple[str, object, int]]) -> int:
    """How far the joint states' clock is ahead of the truth's (ns; module docstring): the
    truth's ``_LAG_RANK``-th smallest ``receive - stamp`` minus the joint states'. 0 without
    both (a topic with fewer messages than that uses its largest)."""
    lags: dict[str, list[int]] = {"joint": [], "pose": []}
    for kind, msg, log_ns in events:
        if kind in lags:
            lags[kind].append(log_ns - _stamp(msg.header))
    if not all(lags.values()):
        return 0
    low = {k: sorted(v)[:_LAG_RANK][-1] for k, v in lags.items()}
    return low["pose"] - low["joint"]


def _check_clocks(offset_ns: int, shift_ns: int, max_offset_s: float | None) -> None:
    left_s = (offset_ns + shift_ns) * 1e-9
    if max_offset_s is None or abs(left_s) <= max_offset_s:
        return
    way = "ahead of" if left_s > 0 else "behind"
    raise OdometryError(
        f"the joint states are stamped on a clock {abs(left_s):.3f} s {way} the ground "
        f"truth's (limit {max_offset_s:g} s): synchronise the two computers' clocks (chrony "
        "or PTP, docs/two_machines.md) and record again, or use --align-clocks"
    )


def _read_trial(
    path,
    joint_names,
    gait,
    joint_topic,
    pose_topic,
    odom_topic,
    joint_input,
    imu_topic,
    imu_age,
    max_clock_offset_s,
    align_clocks,
):
    from rosbags.rosbag2 import Reader

    from virtual_chassis_odom.imu import ImuOrientationBuffer

    store = typestore()
    gate = JointInput(joint_names) if joint_input is None else joint_input
    stamps, qs, held, read = [], [], 0, 0
    pose_t, pose_xyq = [], []
    odom = {}
    if not path.exists():
        raise OdometryError("no such bag directory")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:
        raise OdometryError(
            f"cannot open it (metadata.yaml and database files): {type(exc).__name__}: "
            f"{_one_line(exc)}"
        ) from exc
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        if imu_topic == AUTO:
            found = [t for t, m in topics.items() if m == _TYPES["imu"]]
            imu_topic = found[0] if len(found) == 1 else ""
        kinds = {joint_topic: "joint", pose_topic: "pose", odom_topic: "odom"}
        imu_buffer = None
        if imu_topic:
            if imu_topic not in topics:
                raise OdometryError(f"no {imu_topic} topic (the bag has {sorted(topics)})")
            kinds[imu_topic] = "imu"
            imu_buffer = ImuOrientationBuffer(imu_age)
        imu_rows = []
        for need in (joint_topic, pose_topic):
            if need not in topics:
                raise OdometryError(
                    f"no {need} topic (the bag has {sorted(topics)}); set the topic "
                    "name with --joint-topic / --pose-topic"
                )
        for topic, kind in kinds.items():
            if topic in topics and topics[topic] != _TYPES[kind]:
                raise OdometryError(f"{topic} is {topics[topic]}, not {_TYPES[kind]}")
        wanted = [c for c in reader.connections if c.topic in kinds]
        events = []  # in recording order: the clocks are estimated before any is used
        for conn, log_ns, raw in reader.messages(connections=wanted):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception as exc:
                raise OdometryError(
                    f"a {conn.topic} message recorded at {log_ns} ns does not decode "
                    f"({type(exc).__name__}: {_one_line(exc)})"
                ) from exc
            events.append((kinds[conn.topic], msg, int(log_ns)))
    finally:
        reader.close()
    offset_ns = _clock_offset_ns(events)
    shift = -offset_ns if align_clocks else 0  # onto the truth's clock: the robot's topics
    _check_clocks(offset_ns, shift, max_clock_offset_s)
    for kind, msg, log_ns in events:
        if kind == "joint":
            read += 1
            stamp = _stamp(msg.header) + shift
            try:
                sample = gate.accept(list(msg.name), msg.position, stamp, log_ns)
            except SampleRejectedError:
                continue
            qs.append(sample.q)
            held += bool(sample.held)
            stamps.append(stamp)
            if imu_buffer is not None:
                rot = imu_buffer.rotation_for(stamp)
                imu_rows.append(np.full((3, 3), np.nan) if rot is None else rot)
        elif kind == "imu":
            o, stamp = msg.orientation, _stamp(msg.header) + shift
            if not gate.ahead_of_clock(stamp, log_ns):
                # a bad sample is ignored, as the node ignores it (imu_buffer.refused)
                with contextlib.suppress(OdometryError):
                    imu_buffer.add(
                        stamp, (o.x, o.y, o.z, o.w), float(msg.orientation_covariance[0])
                    )
        elif kind == "pose":
            p, o = msg.pose.position, msg.pose.orientation
            pose_t.append(_stamp(msg.header))
            pose_xyq.append((p.x, p.y, o.x, o.y, o.z, o.w))
        else:
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            odom[_stamp(msg.header) + shift] = (
                p.x,
                p.y,
                float(yaw_from_xyzw(o.x, o.y, o.z, o.w)),
            )
    dropped = {k: v for k, v in gate.counts.items() if v}
    rejected = sum(gate.counts.values())
    if not pose_t:
        raise OdometryError(f"no ground truth: {pose_topic} holds no message")
    pv = np.asarray(pose_xyq, float)
    bad = ~np.isfinite(pv).all(axis=1)
    if bad.any():
        raise OdometryError(
            f"ground truth on {pose_topic} has {int(bad.sum())} NaN/infinite poses of {len(pv)}"
        )
    if len(stamps) < 2:
        raise OdometryError(
            f"needs >= 2 valid joint states, has {len(stamps)} of {read} "
            f"(refused: {dropped or 'none'})"
        )
    stamps_a = np.asarray(stamps, np.int64)
    q = np.asarray(qs)
    order = np.argsort(np.asarray(pose_t, np.int64), kind="stable")
    pt = np.asarray(pose_t, np.int64)[order]
    pv = pv[order]
    yaw = np.unwrap(yaw_from_xyzw(pv[:, 2], pv[:, 3], pv[:, 4], pv[:, 5]))
    keep = stamps_a == pt[0] if len(pt) == 1 else (stamps_a >= pt[0]) & (stamps_a <= pt[-1])
    if keep.sum() < 2:
        raise OdometryError("the joint states and the true poses do not overlap in time")
    if not keep.all():
        dropped["outside_truth"] = int((~keep).sum())
    stamps_a, q = stamps_a[keep], q[keep]
    imu_rot = np.asarray(imu_rows, float)[keep] if imu_buffer is not None else None
    rel_t = (stamps_a - pt[0]).astype(float)
    rel_pt = (pt - pt[0]).astype(float)
    truth = np.column_stack(
        [
            np.interp(rel_t, rel_pt, pv[:, 0]),
            np.interp(rel_t, rel_pt, pv[:, 1]),
            np.interp(rel_t, rel_pt, yaw),
        ]
    )
    recorded = None
    if odom:
        missing = [s for s in stamps_a.tolist() if s not in odom]
        if not missing:
            rec = np.array([odom[s] for s in stamps_a.tolist()])
            rec[:, 2] = np.unwrap(rec[:, 2])
            recorded = rec
    name = path.name
    trial = Trial(name, gait or gait_from_name(name), stamps_a, q, truth, imu_rot)
    return BagTrial(
        trial,
        recorded,
        rejected,
        dropped,
        held,
        read,
        imu_topic,
        offset_ns,
        shift,
        truth_ns=pt,
        truth_poses=np.column_stack([pv[:, 0], pv[:, 1], yaw]),
    )


def joint_input_from_config(config: dict[str, object], joint_names: Sequence[str]) -> JointInput:
    """The node's input checks from a parameter dict (robot's joint limits, max ages)."""
    from articulated_description.description import joint_limits

    return JointInput(
        joint_names,
        joint_limits(str(config["robot"])),
        max_clock_skew_s=float(config["max_clock_skew_s"]),
        max_joint_age_s=float(config["max_joint_age_s"]),
        limit_margin_rad=float(config["joint_limit_margin_rad"]),
    )


def write_trial_bag(
    path: str | Path,
    stamps_ns: Sequence[int],
    joint_names: Sequence[str],
    joint_positions: np.ndarray,
    true_poses: np.ndarray | None = None,
    *,
    true_stamps_ns: Sequence[int] | None = None,
    joint_topic: str = DEFAULT_JOINT_TOPIC,
    pose_topic: str = DEFAULT_POSE_TOPIC,
    frame_id: str = "mocap",
    imu_quats_xyzw: np.ndarray | None = None,
    imu_stamps_ns: Sequence[int] | None = None,
    imu_topic: str = "/imu",
    imu_frame_id: str = "link_00",
    robot_clock_ahead_ns: int = 0,
) -> Path:
    """Write a trial bag offline (rosbag2, version 9, sqlite3).

    Parameters
    ----------
    path : path
        New bag directory (must not exist).
    stamps_ns : sequence of int, length T
    joint_names : sequence of str, length J
    joint_positions : ndarray, shape (T, J)
    true_poses : ndarray, shape (K, 3), optional
        Planar true poses (x, y, yaw), written as PoseStamped (z = 0).
    true_stamps_ns : sequence of int, length K, optional
        Their stamps (default: ``stamps_ns``).
    imu_quats_xyzw : ndarray, shape (N, 4), optional
        Root-link orientations, written as ``sensor_msgs/Imu`` on ``imu_topic`` (frame
        ``imu_frame_id``; no angular velocity or acceleration: covariances [-1, 0 ...]).
    imu_stamps_ns : sequence of int, length N, optional
        Their stamps (default: ``stamps_ns``).
    robot_clock_ahead_ns : int
        The joint states and IMU messages are stamped this much later than they are
        recorded, as by a robot computer whose clock is ahead of the recorder's (the truth
        is stamped on the recorder's).

    Returns
    -------
    Path
    """
    from rosbags.rosbag2 import Writer

    store = typestore()
    types = store.types
    time_t = types["builtin_interfaces/msg/Time"]
    header_t = types["std_msgs/msg/Header"]
    js_t = types["sensor_msgs/msg/JointState"]
    ps_t = types["geometry_msgs/msg/PoseStamped"]
    pose_t = types["geometry_msgs/msg/Pose"]
    point_t = types["geometry_msgs/msg/Point"]
    quat_t = types["geometry_msgs/msg/Quaternion"]

    def header(ns: int, frame: str):
        return header_t(
            stamp=time_t(*split_ns(ns)),
            frame_id=frame,
        )

    path = Path(path)
    q = np.asarray(joint_positions, float)
    events = []
    for ns, row in zip(stamps_ns, q, strict=True):
        msg = js_t(
            header=header(int(ns) + robot_clock_ahead_ns, ""),
            name=list(joint_names),
            position=row.astype(np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        events.append((int(ns), 0, msg))
    if true_poses is not None:
        tstamps = stamps_ns if true_stamps_ns is None else true_stamps_ns
        for ns, (x, y, yaw) in zip(tstamps, np.asarray(true_poses, float), strict=True):
            pose = pose_t(
                position=point_t(x=float(x), y=float(y), z=0.0),
                orientation=quat_t(*xyzw_from_yaw(float(yaw))),
            )
            events.append((int(ns), 1, ps_t(header=header(int(ns), frame_id), pose=pose)))
    imu_t = types["sensor_msgs/msg/Imu"]
    if imu_quats_xyzw is not None:
        vec_t = types["geometry_msgs/msg/Vector3"]
        unknown = np.zeros(9)
        unknown[0] = -1.0  # sensor_msgs/Imu: "no estimate" of that quantity
        istamps = stamps_ns if imu_stamps_ns is None else imu_stamps_ns
        for ns, qv in zip(istamps, np.asarray(imu_quats_xyzw, float), strict=True):
            msg = imu_t(
                header=header(int(ns) + robot_clock_ahead_ns, imu_frame_id),
                orientation=quat_t(x=qv[0], y=qv[1], z=qv[2], w=qv[3]),
                orientation_covariance=np.zeros(9),
                angular_velocity=vec_t(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=unknown.copy(),
                linear_acceleration=vec_t(x=0.0, y=0.0, z=0.0),
                linear_acceleration_covariance=unknown.copy(),
            )
            events.append((int(ns), 2, msg))
    events.sort(key=lambda e: (e[0], -e[1]))  # at equal times: IMU, truth, then joints
    with Writer(path, version=9) as writer:
        conns = [
            writer.add_connection(joint_topic, js_t.__msgtype__, typestore=store),
            writer.add_connection(pose_topic, ps_t.__msgtype__, typestore=store),
        ]
        if imu_quats_xyzw is not None:
            conns.append(writer.add_connection(imu_topic, imu_t.__msgtype__, typestore=store))
        for ns, kind, msg in events:
            writer.write(conns[kind], ns, store.serialize_cdr(msg, msg.__msgtype__))
    return path
