"""OptiTrack NatNet bridge: rigid-body poses to ROS 2, ground-truth bags, a NatNet emulator.

Core modules (no rclpy): :mod:`~mocap_bridge.protocol` (framing, handshake),
:mod:`~mocap_bridge.frames` (frames of data), :mod:`~mocap_bridge.models` (model
definitions), :mod:`~mocap_bridge.conventions` (Y-up to Z-up), :mod:`~mocap_bridge.timing`
(capture stamps), :mod:`~mocap_bridge.poses` (pose checks, body selection),
:mod:`~mocap_bridge.client` (reception, sender checks), :mod:`~mocap_bridge.emulator`
(server emulator), :mod:`~mocap_bridge.recorder` (rosbag2 recording). ROS modules:
:mod:`~mocap_bridge.node`, :mod:`~mocap_bridge.ros_recording`.
"""

from .client import FrameEvent, NatNetReceiver, ReceiverConfig
from .conventions import position_from_natnet, quat_xyzw_from_natnet, rotation_zup_from_natnet
from .emulator import NatNetServerEmulator, RigidBodyState
from .errors import NatNetError
from .frames import MocapFrame, RigidBodySample, encode_frame, parse_frame
from .models import RigidBodyDescription
from .recorder import BagRecorder, recover_bag

__all__ = [
    "BagRecorder",
    "FrameEvent",
    "MocapFrame",
    "NatNetError",
    "NatNetReceiver",
    "NatNetServerEmulator",
    "ReceiverConfig",
    "RigidBodyDescription",
    "RigidBodySample",
    "RigidBodyState",
    "encode_frame",
    "parse_frame",
    "position_from_natnet",
    "quat_xyzw_from_natnet",
    "recover_bag",
    "rotation_zup_from_natnet",
]
