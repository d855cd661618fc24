"""The node as its own process, recording; stopped by SIGKILL midway, and by SIGTERM.

Bound stated in the README: a kill loses at most the messages of the last flush period
(``record_flush_period_s``, 0.25 s here, so about 30 frames at 120 Hz); a SIGTERM/SIGINT loses
nothing that reached the node.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from mocap_bridge.emulator import NatNetServerEmulator

pytestmark = [pytest.mark.dds, pytest.mark.slow]

PKG = Path(__file__).resolve().parents[1]
TS = get_typestore(Stores.ROS2_JAZZY)


def _start_node(em: NatNetServerEmulator, bag: Path) -> subprocess.Popen[bytes]:
    env = dict(os.environ, PYTHONPATH=f"{PKG}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    cmd = [
        sys.executable,
        "-m",
        "mocap_bridge.node",
        "--ros-args",
        "-p", "multicast:=false",
        "-p", f"command_port:={em.command_port}",
        "-p", f"record_path:={bag}",
        "-p", "record_topics:=['/odom']",
        "-p", "record_flush_period_s:=0.25",
    ]  # fmt: skip
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _committed(bag: Path) -> tuple[int, int]:
    """(poses, odometry messages) committed so far."""
    try:
        with Reader(bag) as reader:
            topics = [c.topic for c, _, _ in reader.messages()]
    except Exception:  # not created yet
        return 0, 0
    return topics.count("/mocap/robot/pose"), topics.count("/odom")


def _run(rclpy_context: object, tmp_path: Path, sig: int) -> tuple[list, list, int, int, str]:
    bag = tmp_path / "trial"
    em = NatNetServerEmulator("4.1", 120.0, multicast=False, command_port=0)
    em.set_rigid_body("robot", 1, (0.0, 0.0, 0.1), (0, 0, 0, 1))
    probe = Node("odom_source", context=rclpy_context)
    odom_pub = probe.create_publisher(Odometry, "/odom", 10)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(probe)
    with em:
        proc = _start_node(em, bag)
        try:
            end = time.monotonic() + 30.0
            k = 0
            while time.monotonic() < end:
                poses, odoms = _committed(bag)
                if poses >= 150 and odoms >= 1:
                    break
                msg = Odometry()
                msg.child_frame_id = f"odom_{k}"
                odom_pub.publish(msg)
                k += 1
                ex.spin_once(timeout_sec=0.05)
            proc.send_signal(sig)
            proc.wait(timeout=20)
            stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            ex.shutdown()
            probe.destroy_node()
    with Reader(bag) as reader:  # opens as left: no repair step
        msgs = [(c.topic, t, TS.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages()]
        count = reader.message_count
    return msgs, [m for m in msgs if m[0] == "/odom"], count, proc.returncode, stderr


def test_sigkill_midway_leaves_a_bag_that_opens(rclpy_context: object, tmp_path: Path) -> None:
    msgs, odom, _, _, _ = _run(rclpy_context, tmp_path, signal.SIGKILL)
    poses = [m for topic, _, m in msgs if topic == "/mocap/robot/pose"]
    assert len(poses) >= 150
    stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in poses]
    assert stamps == sorted(stamps)
    assert all(p.header.frame_id == "mocap" for p in poses)
    assert odom, "the extra topic is recorded with the poses"


def test_sigterm_finishes_the_bag(rclpy_context: object, tmp_path: Path) -> None:
    msgs, odom, count, code, stderr = _run(rclpy_context, tmp_path, signal.SIGTERM)
    assert code == 0, stderr  # a clean stop (articulated_common.ros_node.run, shutdown())
    assert "Traceback" not in stderr and "context is invalid" not in stderr, stderr
    assert "recording to" in stderr and "stopped" in stderr  # logged while logging works
    assert count == len(msgs)  # metadata written at close matches the database
    assert len([m for m in msgs if m[0] == "/mocap/robot/pose"]) >= 150
    assert odom
