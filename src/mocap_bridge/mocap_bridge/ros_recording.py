"""Recording rclpy messages into a :class:`~mocap_bridge.recorder.BagRecorder`.

The only recorder code that touches rclpy: it resolves ``pkg/msg/Type`` names to message
classes and subscribes with ``raw=True`` so messages reach the bag as the CDR bytes that came
off the wire, without a deserialize/serialize round trip.

Example (simulator or demo)::

    recorder = BagRecorder("trial_01")
    recorder.open()
    subs = record_topics(node, recorder, {"/joint_states": "sensor_msgs/msg/JointState",
                                          "/odom": "nav_msgs/msg/Odometry"})
    ...
    record_message(recorder, "/mocap/robot/pose", pose_msg, node.get_clock().now().nanoseconds)
    recorder.close()
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rclpy.subscription import Subscription

from .errors import NatNetError
from .recorder import BagRecorder

__all__ = ["WELL_KNOWN_TYPES", "message_class", "record_message", "record_topics"]

#: Types assumed for record topics given without one.
WELL_KNOWN_TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``."""
    try:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise NatNetError(
            f"message type {msgtype!r} cannot be imported: give 'pkg/msg/Type' of an "
            "installed message package"
        ) from exc


def record_message(recorder: BagRecorder, topic: str, msg: Any, timestamp_ns: int) -> None:
    """Serialize an rclpy message and queue it (its type is declared on first use)."""
    if topic not in recorder.topics:
        cls = type(msg)
        pkg = cls.__module__.split(".")[0]
        recorder.add_topic(topic, f"{pkg}/msg/{cls.__name__}")
    recorder.write(topic, serialize_message(msg), timestamp_ns)


def record_topics(
    node: Node,
    recorder: BagRecorder,
    topics: Mapping[str, str],
    qos: QoSProfile | int = 50,
    **subscription_options: Any,
) -> list[Subscription]:
    """Subscribe ``node`` to each topic (raw) and record every message at its receive time.

    ``subscription_options`` go to ``create_subscription`` (e.g. ``qos_overriding_options``).
    """
    subs = []
    clock = node.get_clock()
    for name, msgtype in topics.items():
        recorder.add_topic(name, msgtype)

        def callback(data: bytes, topic: str = name) -> None:
            recorder.write(topic, data, clock.now().nanoseconds)

        subs.append(
            node.create_subscription(
                message_class(msgtype), name, callback, qos, raw=True, **subscription_options
            )
        )
    return subs
