"""Small pieces shared by every package of the stack.

``parameters``: node parameters as typed specs (rclpy-free). ``ros_node``: declaring them
with descriptors, QoS overrides, ``--help`` and a clean main loop (rclpy).
"""

from articulated_common.parameters import Param, ParamError, check_value, defaults, usage_text

__all__ = ["Param", "ParamError", "check_value", "defaults", "usage_text"]
