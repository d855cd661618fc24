"""From a streamed rigid body to a pose worth publishing: selection, frame change, sanity checks.

What the node publishes (and records) for a rigid body of a frame is decided here, without
rclpy:

* :class:`BodySelection`: only the configured rigid bodies (parameter ``rigid_bodies``) get a
  topic; with none configured, the first ``max_rigid_bodies`` names seen do, and every further
  name is dropped and counted (the node warns once). No unbounded publisher creation.
* :class:`PoseFilter`: Motive's frame to REP 103 Z-up (:mod:`mocap_bridge.conventions`), then
  dropped and counted, never published:

  - ``non_finite``: a NaN or inf in the position or the quaternion;
  - ``bad_quaternion``: a quaternion whose norm is off 1 by more than ``quat_norm_tolerance``
    (Motive streams unit quaternions in float32: a norm of 0 or 1e30 is not a rotation);
  - ``outside_volume``: a position (Z-up, metres) outside the tracking volume box;
  - ``stamp_not_increasing``: a capture stamp not after the last one published for that body
    (stamps are strictly increasing per body; see :mod:`mocap_bridge.timing` for the bound).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from .conventions import rotation_zup_from_natnet
from .frames import RigidBodySample

__all__ = ["BodySelection", "PoseFilter", "PoseLimits"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PoseLimits:
    """What a plausible pose is: inside the tracking volume (Z-up, metres), unit quaternion."""

    volume_min: Vec3 = (-20.0, -20.0, -2.0)
    volume_max: Vec3 = (20.0, 20.0, 10.0)
    quat_norm_tolerance: float = 0.01

    def __post_init__(self) -> None:
        lo, hi = tuple(self.volume_min), tuple(self.volume_max)
        if len(lo) != 3 or len(hi) != 3:
            raise ValueError("tracking volume corners need 3 values each (x, y, z), metres")
        if not all(math.isfinite(v) for v in lo + hi) or not all(
            a < b for a, b in zip(lo, hi, strict=True)
        ):
            raise ValueError(
                f"tracking volume min {list(lo)} must be below max {list(hi)} on every axis, finite"
            )
        if not 0.0 < self.quat_norm_tolerance < 1.0:
            raise ValueError("quat_norm_tolerance must be in (0, 1)")


class PoseFilter:
    """Converts and checks rigid-body samples; counts what it drops, by reason.

    Parameters
    ----------
    limits : PoseLimits
    up_axis : {"y", "z"}
        Motive's streaming up axis.
    """

    REASONS = ("non_finite", "bad_quaternion", "outside_volume", "stamp_not_increasing")

    def __init__(self, limits: PoseLimits | None = None, up_axis: str = "y") -> None:
        self.limits = limits or PoseLimits()
        self.rotation = rotation_zup_from_natnet(up_axis)
        self.dropped: dict[str, int] = dict.fromkeys(self.REASONS, 0)
        self._last_stamp: dict[str, int] = {}

    def set_up_axis(self, up_axis: str) -> None:
        """Change Motive's up axis (NatNetError if not y or z)."""
        self.rotation = rotation_zup_from_natnet(up_axis)

    def forget_stamps(self) -> None:
        """Forget the last stamps (after a reconnect, or the ROS clock jumped back)."""
        self._last_stamp.clear()

    def pose(
        self, name: str, body: RigidBodySample, stamp_ns: int
    ) -> tuple[Vec3, tuple[float, float, float, float]] | None:
        """Z-up position and unit quaternion (x y z w) of ``body``, or None if dropped."""
        p_m = body.position
        q_m = body.orientation
        if not all(math.isfinite(v) for v in p_m) or not all(math.isfinite(v) for v in q_m):
            self.dropped["non_finite"] += 1
            return None
        norm = math.sqrt(sum(v * v for v in q_m))
        if abs(norm - 1.0) > self.limits.quat_norm_tolerance:
            self.dropped["bad_quaternion"] += 1
            return None
        R = self.rotation
        p = R @ np.asarray(p_m, dtype=float)
        v = R @ np.asarray(q_m[:3], dtype=float)
        lo, hi = self.limits.volume_min, self.limits.volume_max
        if not (lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1] and lo[2] <= p[2] <= hi[2]):
            self.dropped["outside_volume"] += 1
            return None
        last = self._last_stamp.get(name)
        if last is not None and stamp_ns <= last:
            self.dropped["stamp_not_increasing"] += 1
            return None
        self._last_stamp[name] = stamp_ns
        return (
            (float(p[0]), float(p[1]), float(p[2])),
            (float(v[0] / norm), float(v[1] / norm), float(v[2] / norm), float(q_m[3] / norm)),
        )


class BodySelection:
    """Which rigid-body names get a topic.

    Parameters
    ----------
    configured : iterable of str
        The bodies to publish (parameter ``rigid_bodies``); empty: any, up to ``max_bodies``.
    max_bodies : int
        With none configured, at most this many distinct names are published.
    """

    def __init__(self, configured: Iterable[str] = (), max_bodies: int = 32) -> None:
        self.configured = frozenset(configured)
        self.max_bodies = int(max_bodies)
        self._admitted: set[str] = set()
        self.not_configured = 0
        self.over_limit = 0
        self.over_limit_names: list[str] = []

    def reconfigure(self, configured: Sequence[str]) -> None:
        """New ``rigid_bodies``; names admitted before stay admitted (their topics exist)."""
        self.configured = frozenset(configured)

    def allow(self, name: str) -> bool:
        """True if ``name`` is published. Counts the refusals; :attr:`over_limit_names` keeps
        the first few names refused for the limit (for the warning)."""
        if self.configured:
            if name in self.configured:
                return True
            self.not_configured += 1
            return False
        if name in self._admitted:
            return True
        if len(self._admitted) < self.max_bodies:
            self._admitted.add(name)
            return True
        self.over_limit += 1
        if len(self.over_limit_names) < 8 and name not in self.over_limit_names:
            self.over_limit_names.append(name)
        return False
