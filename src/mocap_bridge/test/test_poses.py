"""Pose checks and body selection (no DDS): what is dropped, and why."""

from __future__ import annotations

import math

import pytest

from mocap_bridge.frames import RigidBodySample
from mocap_bridge.poses import BodySelection, PoseFilter, PoseLimits

NAN, INF = math.nan, math.inf


def _body(p: tuple[float, float, float], q: tuple[float, float, float, float] = (0, 0, 0, 1)):
    return RigidBodySample(1, p, q)


@pytest.mark.parametrize(
    ("position", "quat", "reason"),
    [
        ((NAN, 0.0, 0.0), (0, 0, 0, 1), "non_finite"),
        ((0.0, INF, 0.0), (0, 0, 0, 1), "non_finite"),
        ((0.0, 0.0, -INF), (0, 0, 0, 1), "non_finite"),
        ((0.0, 0.0, 0.0), (0, 0, NAN, 1), "non_finite"),
        ((0.0, 0.0, 0.0), (0, 0, 0, 0), "bad_quaternion"),
        ((0.0, 0.0, 0.0), (0, 0, 0, 1e30), "bad_quaternion"),
        ((0.0, 0.0, 0.0), (0, 0, 0, 1.5), "bad_quaternion"),
        ((1e30, 0.0, 0.0), (0, 0, 0, 1), "outside_volume"),
        ((21.0, 0.0, 0.0), (0, 0, 0, 1), "outside_volume"),
        # Motive Y up: Motive y = 11 m is ROS z = 11 m, above the default 10 m ceiling
        ((0.0, 11.0, 0.0), (0, 0, 0, 1), "outside_volume"),
    ],
)
def test_absurd_poses_are_dropped(position, quat, reason) -> None:
    f = PoseFilter()
    assert f.pose("robot", _body(position, quat), 1_000) is None
    assert f.dropped[reason] == 1 and sum(f.dropped.values()) == 1


def test_good_pose_converted_and_stamps_strictly_increase() -> None:
    f = PoseFilter(up_axis="y")
    p, q = f.pose("robot", _body((1.0, 2.0, 3.0)), 1_000)
    assert p == (1.0, -3.0, 2.0) and q == (0.0, 0.0, 0.0, 1.0)  # Motive Y up -> ROS Z up
    assert f.pose("robot", _body((1.0, 2.0, 3.0)), 1_000) is None  # same stamp
    assert f.pose("robot", _body((1.0, 2.0, 3.0)), 999) is None  # older
    assert f.dropped["stamp_not_increasing"] == 2
    assert f.pose("other", _body((0.0, 0.0, 0.0)), 999) is not None  # per body
    f.forget_stamps()
    assert f.pose("robot", _body((1.0, 2.0, 3.0)), 500) is not None


def test_volume_is_configurable_and_checked() -> None:
    f = PoseFilter(PoseLimits((-1.0, -1.0, 0.0), (1.0, 1.0, 2.0)), up_axis="z")
    assert f.pose("r", _body((0.5, 0.5, 1.0)), 1) is not None
    assert f.pose("r", _body((1.5, 0.5, 1.0)), 2) is None
    with pytest.raises(ValueError, match="below max"):
        PoseLimits((0.0, 0.0, 0.0), (1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="3 values"):
        PoseLimits((0.0, 0.0), (1.0, 1.0))


def test_selection_configured_and_bounded() -> None:
    only = BodySelection(["robot"], max_bodies=1)
    assert only.allow("robot") and not only.allow("Box") and only.not_configured == 1
    anyone = BodySelection([], max_bodies=2)
    assert [anyone.allow(n) for n in ("a", "b", "c", "a", "d")] == [True, True, False, True, False]
    assert anyone.over_limit == 2 and anyone.over_limit_names == ["c", "d"]
