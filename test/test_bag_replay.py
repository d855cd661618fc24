"""Bag replay: a recorded trial's joint states, replayed into the odometry node over DDS,
give the same odometry as the offline ``evaluate`` tool.

The fixture (``test/fixtures/sidewinding_replay``, one sidewinding cycle recorded through
the whole simulated stack) is regenerated with::

    make build && source .venv/bin/activate && source install/setup.bash
    python -m robot_sim.demo --record-fixture test/fixtures/sidewinding_replay
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from virtual_chassis_odom.bags import raw_messages, write_raw_bag

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "test" / "fixtures" / "sidewinding_replay"
INSTALL = ROOT / "install" / "virtual_chassis_odom"
NODE = INSTALL / "lib" / "virtual_chassis_odom" / "virtual_chassis_odom_node"
EVALUATE = INSTALL / "lib" / "virtual_chassis_odom" / "evaluate"
PARAMS = INSTALL / "share" / "virtual_chassis_odom" / "config" / "snake16.yaml"
POSE_TOPIC = "/mocap/snake16/pose"


@pytest.mark.dds
def test_replayed_bag_gives_the_offline_odometry(rclpy_context, tmp_path: Path) -> None:
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    joint_states = raw_messages(FIXTURE, "/joint_states")
    assert len(joint_states) > 50, "the fixture should hold a whole gait cycle"
    node_proc = subprocess.Popen(
        [str(NODE), "--ros-args", "--params-file", str(PARAMS)],
        env=dict(os.environ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    node = Node("bag_replayer", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    received: list[tuple[int, bytes]] = []
    pub = node.create_publisher(JointState, "/joint_states", 100)
    node.create_subscription(
        Odometry,
        "/odom",
        lambda msg: received.append((node.get_clock().now().nanoseconds, serialize_message(msg))),
        100,
    )
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 or node.count_publishers("/odom") == 0:
            assert time.monotonic() < deadline, "the odometry node did not come up"
            executor.spin_once(timeout_sec=0.05)
        for _, raw in joint_states:  # the recorded bytes, as they came off the wire
            pub.publish(raw)
            executor.spin_once(timeout_sec=0.005)
        deadline = time.monotonic() + 10.0
        while len(received) < len(joint_states) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node_proc.terminate()
        node_proc.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
    assert len(received) == len(joint_states), "one odometry message per joint state"

    replayed = tmp_path / "sidewinding_replayed"
    write_raw_bag(
        replayed,
        {
            "/joint_states": ("sensor_msgs/msg/JointState", joint_states),
            POSE_TOPIC: ("geometry_msgs/msg/PoseStamped", raw_messages(FIXTURE, POSE_TOPIC)),
            "/odom": ("nav_msgs/msg/Odometry", received),
        },
    )
    results = {}
    for mode in ("replay", "recorded"):
        out = tmp_path / f"{mode}.json"
        cmd = [str(EVALUATE), str(replayed), "--json", str(out), "--no-plots", "--no-evo"]
        cmd += ["--use-recorded-odom"] if mode == "recorded" else []
        subprocess.run(cmd, check=True, capture_output=True)
        results[mode] = json.loads(out.read_text())
    # The node's odometry, read back from the bag, against evaluate's own offline replay.
    assert results["replay"]["recorded_vs_replay_max_abs"]["sidewinding_replayed"] < 1e-6
    rec, rep = results["recorded"]["trials"][0], results["replay"]["trials"][0]
    for key in ("eps_r", "eps_phi", "eps_theta"):
        assert rec[key] == pytest.approx(rep[key], abs=1e-6)
    assert np.isfinite(rep["eps_r"])
