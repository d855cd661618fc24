"""Driver for Dynamixel servos on ROBOTIS dynamixel_sdk (Protocol 1.0 and 2.0 on one bus; each
model a data file: AX-12A, XL-320, X series), and a wire-level servo-bus emulator on a
pseudo-terminal.

Core modules (no rclpy): :mod:`~dynamixel_driver.control_table` (servo models as data),
:mod:`~dynamixel_driver.units`, :mod:`~dynamixel_driver.protocol` (packets),
:mod:`~dynamixel_driver.bus` (dynamixel_sdk access), :mod:`~dynamixel_driver.emulator`,
:mod:`~dynamixel_driver.trajectory`, :mod:`~dynamixel_driver.diagnostics`,
:mod:`~dynamixel_driver.latency` (the USB adapter's latency timer). The ROS node is
:mod:`dynamixel_driver.node` (imported on its own, so the core loads without rclpy).
"""

from dynamixel_driver.bus import (
    ArmResult,
    Comm,
    DynamixelBus,
    Feedback,
    Reply,
    ServoHealth,
    ServoStatus,
)
from dynamixel_driver.control_table import (
    AX_12A,
    MODELS,
    XL_320,
    Field,
    ModelMismatchError,
    ServoModel,
    model_by_name,
    model_by_number,
)
from dynamixel_driver.emulator import EmulatedServo, ServoBusEmulator
from dynamixel_driver.errors import DynamixelError
from dynamixel_driver.trajectory import Trajectory, TrajectoryFollower, parse_trajectory
from dynamixel_driver.units import (
    effort_from_load,
    load_from_effort,
    moving_speed_from_rad_s,
    rad_from_ticks,
    rad_s_from_speed,
    speed_from_rad_s,
    ticks_from_rad,
    ticks_from_rad_clamped,
    volts_from_raw,
)

__all__ = [
    "AX_12A",
    "MODELS",
    "XL_320",
    "ArmResult",
    "Comm",
    "DynamixelBus",
    "DynamixelError",
    "EmulatedServo",
    "Feedback",
    "Field",
    "ModelMismatchError",
    "Reply",
    "ServoBusEmulator",
    "ServoHealth",
    "ServoModel",
    "ServoStatus",
    "Trajectory",
    "TrajectoryFollower",
    "effort_from_load",
    "load_from_effort",
    "model_by_name",
    "model_by_number",
    "moving_speed_from_rad_s",
    "parse_trajectory",
    "rad_from_ticks",
    "rad_s_from_speed",
    "speed_from_rad_s",
    "ticks_from_rad",
    "ticks_from_rad_clamped",
    "volts_from_raw",
]
