"""Descriptors, declaration of empty lists, validation and --help through rclpy."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rclpy")

from rclpy.node import Node
from rclpy.parameter import Parameter

from articulated_common.parameters import Param
from articulated_common.ros_node import declare, run, validate

SPECS = (
    Param("rate_hz", 50.0, "cycle rate", range=(1.0, 100.0)),
    Param("count", 3, "how many", range=(0, 10)),
    Param("names", [], "joint names", type="string_array"),
    Param("port", "/dev/ttyUSB0", "serial device", read_only=True),
)


@pytest.mark.dds
def test_declared_with_descriptors_and_service_side_ranges(rclpy_context) -> None:
    node = Node("spec_test", context=rclpy_context)
    try:
        values = declare(node, SPECS)
        assert values == {"rate_hz": 50.0, "count": 3, "names": [], "port": "/dev/ttyUSB0"}
        assert node.get_parameter("names").type_ == Parameter.Type.STRING_ARRAY
        d = node.describe_parameter("rate_hz")
        assert d.description == "cycle rate"
        assert d.floating_point_range[0].to_value == 100.0
        assert node.describe_parameter("port").read_only
        # rclpy itself refuses out-of-range and read-only sets
        for prm in (Parameter("rate_hz", value=500.0), Parameter("port", value="/dev/x")):
            assert not node.set_parameters([prm])[0].successful
        node.add_on_set_parameters_callback(lambda ps: validate(SPECS, ps))
        result = node.set_parameters([Parameter("rate_hz", value=math.inf)])[0]
        assert not result.successful
        assert node.get_parameter("rate_hz").value == 50.0
        assert node.set_parameters([Parameter("rate_hz", value=20.0)])[0].successful
    finally:
        node.destroy_node()


def test_help_exits_zero_without_starting(capsys) -> None:
    def never():
        raise AssertionError("the node must not be built for --help")

    code = run(never, ["--help"], executable="x_node", summary="X.", params=SPECS)
    assert code == 0
    assert "rate_hz" in capsys.readouterr().out
