"""Bad input and bad luck, end to end: emulator -> node -> DDS subscriber (and the bag).

Over loopback, with the NatNet emulator as Motive and a second, hostile sender socket:
forged frames, model definitions and server info; timestamp attacks; NaN/inf/absurd poses;
the 64 KB pathological packet; a full disk while recording. Each test checks what was
published and what was recorded, and that /diagnostics says so.
"""

from __future__ import annotations

import dataclasses
import errno
import itertools
import math
import os
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mocap_bridge import recorder as recorder_module
from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.frames import RigidBodySample, encode_frame, parse_frame_packet
from mocap_bridge.node import MocapBridgeNode

pytestmark = pytest.mark.dds

TS = get_typestore(Stores.ROS2_JAZZY)
GENUINE = (1.5, -0.5, 0.12)
#: Stated in the README ("The bound"): steady-state error (the smallest transit in the 2 s
#: window + drift: < 1 ms on an idle machine, a few ms on this loaded 2-core VM, where every
#: packet can be late for a while) plus clock_step_threshold_s (5 ms) for a frame lying within
#: it. 5 ms are allowed for the first term; the attacks below are 0.5 s to 2^62 ticks.
STAMP_BOUND_NS = 10_000_000


def _stamp(msg: PoseStamped) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Rig:
    """Emulator + node + a probe subscribing to the poses and /diagnostics."""

    def __init__(
        self,
        context: Any,
        em: NatNetServerEmulator,
        params: dict[str, Any],
        bodies: tuple[str, ...] = ("robot",),
    ) -> None:
        self.em = em
        overrides = {
            "multicast": em.multicast,
            "multicast_group": em.multicast_group,
            "command_port": em.command_port,
            "data_port": em.data_port,
            "diagnostics_period_s": 0.2,
            **params,
        }
        self.node = MocapBridgeNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
        )
        self.probe = Node("probe", context=context)
        self.poses: dict[str, list[PoseStamped]] = {b: [] for b in bodies}
        for b in bodies:
            self.probe.create_subscription(
                PoseStamped, f"/mocap/{b}/pose", self.poses[b].append, 200
            )
        self.diags: list[DiagnosticArray] = []
        self.probe.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        self.ex = SingleThreadedExecutor(context=context)
        self.ex.add_node(self.node)
        self.ex.add_node(self.probe)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)

    def spin_until(self, done: Callable[[], bool], limit_s: float = 20.0) -> bool:
        end = time.monotonic() + limit_s
        while not done() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)
        return done()

    def status(self, name: str) -> DiagnosticStatus | None:
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name == name:
                    return st
        return None

    def values(self, name: str = "mocap_bridge: NatNet") -> dict[str, str]:
        st = self.status(name)
        return {} if st is None else {kv.key: kv.value for kv in st.values}

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


def _emulator(port: int, group: str, multicast: bool, rate: float = 120.0) -> NatNetServerEmulator:
    em = NatNetServerEmulator(
        "4.1", rate, multicast=multicast, command_port=0, data_port=port, multicast_group=group
    )
    em.set_rigid_body("robot", 1, GENUINE, (0, 0, 0, 1))
    return em


def _bag_poses(bag: Path, topic: str = "/mocap/robot/pose") -> list[Any]:
    with Reader(bag) as reader:
        return [
            TS.deserialize_cdr(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == topic
        ]


def _assert_genuine(msgs: list[Any]) -> None:
    for m in msgs:
        p = m.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], GENUINE, atol=1e-6)


# -- forged packets from another socket ------------------------------------------------------
@pytest.mark.parametrize("multicast", [True, False], ids=["multicast-pinned", "unicast"])
def test_hostile_sender_changes_nothing(
    rclpy_context: Any, free_udp_port: int, multicast_group: str, tmp_path: Path, multicast: bool
) -> None:
    """Forged frames (a pose at 9, 9, 9 and a new body), model definitions (renaming the body)
    and server info (NatNet 3.0, a 1 Hz clock) from a socket on this host and from another
    address: nothing published or recorded changes, genuine frames keep flowing, and the
    rejections are counted per sender in /diagnostics.

    Unicast: the default check (server address and command port). Multicast: the data channel
    checks only the address by default, so a program on the server's own host could forge
    frames; pinned with ``allowed_senders: ["<address>:<port>"]`` it cannot.
    """
    em = _emulator(free_udp_port, multicast_group, multicast)
    forged41 = NatNetServerEmulator("4.1")  # same clock base as the genuine one: only the
    forged41.set_rigid_body("robot", 1, (9.0, 9.0, 9.0), (0, 0, 0, 1))  # sender gives it away
    forged41.set_rigid_body("evil", 2, (9.0, 9.0, 9.0), (0, 0, 0, 1))
    forged_info = NatNetServerEmulator("3.0", clock_frequency_hz=1).server_info().encode()
    renamed = NatNetServerEmulator("4.1")
    renamed.set_rigid_body("evil", 1, (0, 0, 0), (0, 0, 0, 1))
    bag = tmp_path / "trial"
    hostile = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    hostile.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
    hostile.bind(("127.0.0.1", 0))
    elsewhere = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # "another host" on loopback
    elsewhere.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
    elsewhere.bind(("127.0.0.2", 0))
    hostile_key = f"127.0.0.1:{hostile.getsockname()[1]}"
    group = (multicast_group, free_udp_port)
    with em, hostile, elsewhere:
        params: dict[str, Any] = {"record_path": str(bag)}
        if multicast:
            params["allowed_senders"] = [f"127.0.0.1:{em._mcast.getsockname()[1]}"]
        rig = Rig(rclpy_context, em, params, bodies=("robot", "evil"))
        try:
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= 30)
            cmd = rig.node.receiver._cmd.getsockname()
            node = rig.node
            published, sent = node.frames_published, em.frames_sent
            rig.spin(1.0)  # control: the share published without an attack, on this machine now
            control = (node.frames_published - published) / max(1, em.frames_sent - sent)
            published, sent = node.frames_published, em.frames_sent
            for _ in range(20):
                for sock in (hostile, elsewhere):
                    sock.sendto(forged41.frame_packet(), cmd)
                    sock.sendto(renamed.model_packet(), cmd)
                    sock.sendto(forged_info, cmd)
                    if multicast:
                        sock.sendto(forged41.frame_packet(), group)
                        sock.sendto(forged_info, group)
                rig.spin(0.05)
            during = (node.frames_published - published) / max(1, em.frames_sent - sent)
            rx = rig.node.receiver
            expected = 20 * 2 * (5 if multicast else 3)  # every forged packet sent
            # the receiver may be behind on a loaded machine: wait for it, then a diagnostics
            assert rig.spin_until(
                lambda: rx.stats.rejected_packets + rx.stats.unexpected_on_data >= expected
            )
            rig.spin(0.5)
            values = rig.values()
        finally:
            rig.close()
    assert during >= 0.5 * control, ("genuine frames kept flowing", during, control)
    assert rig.poses["evil"] == []
    _assert_genuine(rig.poses["robot"])
    _assert_genuine(_bag_poses(bag))
    rx = rig.node.receiver
    assert rx.server_info.natnet_version[:2] == (4, 1) and rx._names == {1: "robot"}
    assert rx.stats.model_definitions >= 1 and rx.stats.malformed == 0
    if multicast:  # the server's address on the data channel, not a frame: dropped
        assert rx.stats.unexpected_on_data == 20
        assert rx.stats.rejected_packets == 20 * (3 + 1 + 3 + 2)
    else:
        assert rx.stats.rejected_packets == 20 * 6
    assert int(values["rejected_packets"]) > 0
    assert hostile_key in values["rejected_senders"] and "127.0.0.2:" in values["rejected_senders"]


# -- timestamps --------------------------------------------------------------------------------
def test_timestamp_attacks_stay_within_the_bound(
    rclpy_context: Any, free_udp_port: int, multicast_group: str, tmp_path: Path
) -> None:
    """One transmit stamp of 2^62 ticks, one frame +1 s, one -1 s, a server clock 500 ppm slow
    (the estimate lags most that way) and a permanent +0.5 s step: every published and every
    recorded stamp within STAMP_BOUND_NS of the emulator's true mid-exposure time."""
    em = _emulator(free_udp_port, multicast_group, False, rate=30.0)
    em.clock_drift_ppm = -500.0
    bag = tmp_path / "trial"
    with em:
        rig = Rig(rclpy_context, em, {"record_path": str(bag)})
        try:
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= 30)
            em.inject_timestamp_fault(transmit_ticks=2**62)
            rig.spin(0.3)
            em.inject_timestamp_fault(add_s=1.0)
            rig.spin(0.3)
            em.inject_timestamp_fault(add_s=-1.0)
            rig.spin(2.0)
            n = len(rig.poses["robot"])
            em.inject_timestamp_fault(add_s=0.5, frames=10**6)  # Motive's clock steps for good
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= n + 30)
            rig.spin(0.3)
            values = rig.values()
        finally:
            rig.close()
        captures = np.array(sorted(em._capture_log.values()))

    def errors(stamps: list[int]) -> np.ndarray:
        s = np.asarray(stamps)
        i = np.clip(np.searchsorted(captures, s), 1, len(captures) - 1)
        return np.minimum(np.abs(s - captures[i - 1]), np.abs(captures[i] - s))

    published = [_stamp(m) for m in rig.poses["robot"]]
    recorded = [_stamp(m) for m in _bag_poses(bag)]
    assert len(published) >= 60 and len(recorded) >= 60
    for stamps in (published, recorded):
        err = errors(stamps)
        assert err.max() < STAMP_BOUND_NS, err.max()
        assert np.median(err) < 2_000_000
        assert all(b > a for a, b in itertools.pairwise(stamps))  # monotonic
    rx = rig.node.receiver
    assert rx.clock.rejected["latency"] >= 1  # 2^62 transmit
    assert rx.clock.rejected["early"] >= 1 + 9  # +1 s, then the step's first frames
    assert rx.stats.clock_steps == 1
    assert rig.node.poses.dropped["stamp_not_increasing"] >= 1  # the frame 1 s into the past
    assert int(values["bad_timestamps"]) >= 11 and values["clock_steps"] == "1"


# -- absurd poses --------------------------------------------------------------------------------
BAD_POSES = [
    ((math.nan, 0.0, 0.0), (0, 0, 0, 1)),
    ((0.0, math.inf, 0.0), (0, 0, 0, 1)),
    ((0.0, 0.0, -math.inf), (0, 0, 0, 1)),
    ((1e30, 0.0, 0.0), (0, 0, 0, 1)),
    ((0.0, 0.0, 25.0), (0, 0, 0, 1)),  # Motive Z = 25 m: ROS y = -25 m, outside
    ((0.0, 0.1, 0.0), (0, 0, 0, 0)),
    ((0.0, 0.1, 0.0), (0, 0, 0, 1e30)),
    ((0.0, 0.1, 0.0), (math.nan, 0, 0, 1)),
]


def test_absurd_poses_never_published_nor_recorded(
    rclpy_context: Any, free_udp_port: int, multicast_group: str, tmp_path: Path
) -> None:
    em = _emulator(free_udp_port, multicast_group, False, rate=60.0)
    bag = tmp_path / "trial"
    with em:
        rig = Rig(rclpy_context, em, {"record_path": str(bag)})
        try:
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= 30)
            for _ in range(3):
                for p, q in BAD_POSES:
                    frame = parse_frame_packet(em.frame_packet(), (4, 1))
                    body = RigidBodySample(1, p, q)
                    em.send_raw(encode_frame(dataclasses.replace(frame, rigid_bodies=(body,))))
                    rig.spin(0.02)
            rig.spin(0.5)
            values = rig.values()
        finally:
            rig.close()
    _assert_genuine(rig.poses["robot"])
    _assert_genuine(_bag_poses(bag))
    d = rig.node.poses.dropped
    assert d["non_finite"] == 3 * 4 and d["outside_volume"] == 3 * 2 and d["bad_quaternion"] == 6
    assert values["dropped_non_finite"] == "12" and values["dropped_outside_volume"] == "6"


# -- the pathological packet -----------------------------------------------------------------
def test_frames_keep_flowing_under_pathological_packets(
    rclpy_context: Any, free_udp_port: int, multicast_group: str
) -> None:
    """Ten 64 KB packets per second from the server's address, alternately the 13,000 empty
    marker sets (refused at their count: NatNet allows 1000) and the largest legal marker-set
    section (1000 sets with 59-byte names, parsed): the share of streamed frames published
    meanwhile stays at least half of what it is in the 3 s before, measured side by side in
    the same run (the machine's load slows both alike; the old parser, 274 ms per packet, left
    about a tenth)."""
    em = _emulator(free_udp_port, multicast_group, True)
    with em:
        rig = Rig(rclpy_context, em, {})
        node = rig.node
        try:
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= 30)
            genuine = parse_frame_packet(em.frame_packet(), (4, 1))
            empty = np.zeros((0, 3))

            def packet(names: list[str]) -> bytes:
                sets = tuple((name, empty) for name in names)
                return encode_frame(dataclasses.replace(genuine, rigid_bodies=(), marker_sets=sets))

            refused, legal = packet([""] * 13_000), packet(["m" * 59] * 1000)
            assert len(refused) > 64_000 and len(legal) > 64_000

            def share(flood: bool) -> float:
                published, sent = node.frames_published, em.frames_sent
                for i in range(30):  # 3 s
                    if flood:
                        em.send_raw(refused if i % 2 else legal)
                    rig.spin(0.1)
                return (node.frames_published - published) / max(1, em.frames_sent - sent)

            control = share(False)
            malformed, frames = node.receiver.stats.malformed, node.receiver.stats.frames
            flooded = share(True)
            malformed = node.receiver.stats.malformed - malformed
        finally:
            rig.close()
    print(f"share of frames published: {control:.2f} before, {flooded:.2f} under the flood")
    assert malformed == 15 and "exceeds NatNet's limit" in node.receiver.stats.errors[0]
    assert node.receiver.stats.frames - frames >= 15  # the legal ones were parsed
    assert flooded >= 0.5 * control, (flooded, control)


# -- a full disk while recording -------------------------------------------------------------
def _odom_publisher(rig: Rig) -> Callable[[], None]:
    pub = rig.probe.create_publisher(Odometry, "/odom", 10)

    def publish() -> None:
        msg = Odometry()
        msg.child_frame_id = "base_link"
        pub.publish(msg)

    return publish


def _recording(rig: Rig) -> DiagnosticStatus | None:
    return rig.status("mocap_bridge: recording")


def test_disk_full_stops_recording_not_the_bridge(
    rclpy_context: Any,
    free_udp_port: int,
    multicast_group: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """ENOSPC injected into the bag writer: recording stops with ERROR in /diagnostics, the bag
    opens as of its last commit, poses keep flowing, and a new record_path records again."""
    em = _emulator(free_udp_port, multicast_group, False)
    bag, bag2 = tmp_path / "trial", tmp_path / "trial_2"
    with em:
        rig = Rig(
            rclpy_context,
            em,
            {"record_path": str(bag), "record_topics": ["/odom"], "record_flush_period_s": 0.1},
        )
        odom = _odom_publisher(rig)
        try:
            assert rig.spin_until(lambda: rig.node.recorder.messages_committed >= 100)
            original = recorder_module.Writer.write

            def full(self: Any, *args: Any, **kwargs: Any) -> None:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            monkeypatch.setattr(recorder_module.Writer, "write", full)
            end = time.monotonic() + 10
            while time.monotonic() < end and not (
                (st := _recording(rig)) is not None and st.level == DiagnosticStatus.ERROR
            ):
                odom()
                rig.spin(0.05)
            st = _recording(rig)
            assert st is not None and st.level == DiagnosticStatus.ERROR, st
            assert "No space left on device" in st.message and "record_path" in st.message
            n = len(rig.poses["robot"])
            for _ in range(10):
                odom()  # the failed bag's subscription is gone: nothing raises
                rig.spin(0.05)
            assert rig.spin_until(lambda: len(rig.poses["robot"]) >= n + 60)
            # record again, without restarting the bridge
            monkeypatch.setattr(recorder_module.Writer, "write", original)
            result = rig.node.set_parameters([Parameter("record_path", value=str(bag2))])[0]
            assert result.successful, result.reason
            refused = rig.node.set_parameters([Parameter("record_path", value=str(bag))])[0]
            assert not refused.successful and "exists" in refused.reason
            assert rig.spin_until(lambda: rig.node.recorder.messages_committed >= 50)
            rig.spin(0.5)
            st = _recording(rig)
            assert st is not None and st.level == DiagnosticStatus.OK and str(bag2) in st.message
        finally:
            rig.close()
    first = _bag_poses(bag)
    assert len(first) >= 90  # what was committed before the disk filled
    stamps = [_stamp(m) for m in first]
    assert stamps == sorted(stamps)
    assert len(_bag_poses(bag2)) >= 40


def _is_root() -> bool:
    return os.geteuid() == 0


@pytest.mark.skipif(not _is_root(), reason="mounting a size-limited tmpfs needs root")
def test_real_full_tmpfs(
    rclpy_context: Any, free_udp_port: int, multicast_group: str, tmp_path: Path
) -> None:
    """The same on a real 256 KB tmpfs that fills up (mounted for the test, then removed).

    (64 KB fills before the first commit of poses: SQLite's schema, journal and the metadata
    take most of it.)"""
    mnt = tmp_path / "small"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
        timeout=10,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount tmpfs: {done.stderr.strip()}")
    em = _emulator(free_udp_port, multicast_group, False)
    bag = mnt / "trial"
    try:
        with em:
            rig = Rig(
                rclpy_context,
                em,
                {"record_path": str(bag), "record_topics": ["/odom"], "record_flush_period_s": 0.1},
            )
            odom = _odom_publisher(rig)
            try:
                end = time.monotonic() + 20
                while time.monotonic() < end and not (
                    (st := _recording(rig)) is not None and st.level == DiagnosticStatus.ERROR
                ):
                    odom()
                    rig.spin(0.01)
                st = _recording(rig)
                assert st is not None and st.level == DiagnosticStatus.ERROR, st
                n = len(rig.poses["robot"])
                assert rig.spin_until(lambda: len(rig.poses["robot"]) >= n + 60)
            finally:
                rig.close()
        poses = _bag_poses(bag)  # opens with rosbags, as of the last commit
        assert len(poses) > 0
        _assert_genuine(poses)
        with Reader(bag) as reader:  # the metadata's count is the database's
            assert reader.message_count == sum(1 for _ in reader.messages())
    finally:
        subprocess.run(["umount", "-l", str(mnt)], timeout=10, check=False)


# -- bodies and parameters -------------------------------------------------------------------
def test_bodies_bounded_and_parameters(
    rclpy_context: Any, free_udp_port: int, multicast_group: str, tmp_path: Path
) -> None:
    em = _emulator(free_udp_port, multicast_group, False)
    for i in range(2, 6):
        em.set_rigid_body(f"b{i}", i, (0.1 * i, 0, 0), (0, 0, 0, 1))
    with em:
        rig = Rig(rclpy_context, em, {"max_rigid_bodies": 3}, bodies=("robot", "b2", "b5"))
        try:
            assert rig.spin_until(lambda: rig.node.selection.over_limit > 20)
            node = rig.node
            assert len(node._pubs) == 3  # no publisher beyond the limit
            p = node.get_parameter("rigid_bodies")
            assert p.type_ == Parameter.Type.STRING_ARRAY and list(p.value) == []
            assert list(node.get_parameter("allowed_senders").value) == []
            ok = node.set_parameters([Parameter("rigid_bodies", value=["b5"])])[0]
            assert ok.successful
            assert "b5" in node._pubs  # its topic exists at once
            n = len(rig.poses["b5"])
            assert rig.spin_until(lambda: len(rig.poses["b5"]) > n + 10)
            bad = node.set_parameters([Parameter("tracking_volume_max", value=[1.0, 1.0, -5.0])])[0]
            assert not bad.successful and "below max" in bad.reason
            ro = node.set_parameters([Parameter("command_port", value=1)])[0]
            assert not ro.successful
            rng = node.set_parameters([Parameter("record_flush_period_s", value=100.0)])[0]
            assert not rng.successful
            rig.spin(0.3)
            warn = rig.status("mocap_bridge: NatNet")
        finally:
            rig.close()
    assert warn is not None and "dropped_over_limit" in {kv.key for kv in warn.values}
