"""Parameter specs: types, finiteness, ranges and the --help text (no rclpy)."""

from __future__ import annotations

import math

import pytest

from articulated_common.parameters import Param, ParamError, check_value, usage_text


def test_type_is_inferred_and_an_empty_list_needs_one() -> None:
    assert Param("a", 1.0, "x").type == "double"
    assert Param("b", [1, 2], "x").type == "integer_array"
    with pytest.raises(ParamError, match="give type="):
        Param("c", [], "x")
    assert Param("c", [], "x", type="string_array").type == "string_array"


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan, 0.0, -1.0, 1e6, "1", True])
def test_doubles_are_finite_and_in_range(bad) -> None:
    p = Param("frequency", 0.5, "gait frequency", range=(0.01, 5.0))
    with pytest.raises(ParamError, match="frequency"):
        check_value(p, bad)
    assert check_value(p, 2) == 2.0 and isinstance(check_value(p, 2), float)


def test_choices_and_arrays() -> None:
    p = Param("on_alarm", "hold", "policy", choices=("continue", "hold", "torque_off"))
    with pytest.raises(ParamError, match="one of"):
        check_value(p, "explode")
    q = Param("gains", [1.0, 2.0], "gains", range=(0.0, 10.0))
    with pytest.raises(ParamError):
        check_value(q, [1.0, math.nan])
    with pytest.raises(ParamError):
        check_value(q, 1.0)


def test_a_default_outside_its_own_range_is_a_bug() -> None:
    with pytest.raises(ParamError):
        Param("x", 20.0, "x", range=(0.0, 10.0))


def test_usage_lists_every_parameter_topic_and_service() -> None:
    text = usage_text(
        "thing_node",
        "Does a thing.",
        [Param("rate_hz", 50.0, "cycle rate", range=(1.0, 100.0), read_only=True)],
        topics=[("/out (pub)", "std_msgs/msg/String", "the thing")],
        services=[("~/reset", "std_srvs/srv/Trigger", "start over")],
    )
    for word in ("thing_node", "rate_hz", "in [1.0, 100.0]", "read-only", "/out", "~/reset"):
        assert word in text
