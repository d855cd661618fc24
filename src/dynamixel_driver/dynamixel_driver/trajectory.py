"""Following a joint trajectory in time, within each joint's limits (no ROS).

A trajectory is a set of joints and points ``(time_from_start, positions[, velocities])``.
It starts at its stamp (a zero stamp meaning "now"). Between points the *reference* is
interpolated linearly, or, where the points carry velocities, by cubic Hermite polynomials
(position and velocity continuous at every point). A new trajectory replaces what is left of
the old one without a jump: it starts from the set-point the old one had reached when the new
one arrived (joints it does not name keep their set-point). Points already in the past when
it arrives are dropped; one that ended before it arrived, by less than a given lateness,
means "go to its last point" (a stop that came late is still a stop).

The *set-point* (what becomes a Goal Position) follows the reference through a rate limiter:
it never moves faster than the joint's velocity limit and, when an acceleration limit is
given, never changes its speed faster than that (braking in time: the speed toward the
reference is kept below what still stops on it, about ``sqrt(2 a |error|)``, plus the
reference's own speed). A reference
that asks for more than the limits is therefore followed late, not fast; :meth:`start` says
so once per trajectory (:attr:`TrajectoryFollower.last_start_notes`).

Bad input raises :class:`~dynamixel_driver.errors.DynamixelError` and changes nothing:
unknown or repeated joint names, points of the wrong size, NaN or infinite values, times
that do not increase, velocities given for some points only or above the joint's velocity
limit, and (unless clamping is asked for) positions outside the joint limits. The limits
accepted are exactly those given (the URDF's, :func:`articulated_description.description.
joint_limits`): a point at exactly ``upper`` is inside. Clamped positions are reported in
:attr:`Trajectory.clamped`; nothing outside the limits is ever returned by
:meth:`TrajectoryFollower.sample`.

Times are integer nanoseconds on the node's clock (ROS time, or simulated time).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamixel_driver.control_table import model_by_name
from dynamixel_driver.errors import DynamixelError

__all__ = [
    "Trajectory",
    "TrajectoryFollower",
    "joint_velocity_limits",
    "parse_trajectory",
]

_NS = 1e-9
#: A new trajectory whose path at its arrival is the followed one's to within this (rad;
#: 1/4000 of an AX-12A tick, 1/1500 of an X-series tick) continues it (TrajectoryFollower.start)
CONTINUE_TOL_RAD = 1e-6


def joint_velocity_limits(
    servos: Iterable[Any], urdf_velocity: Mapping[str, float], scale: float = 1.0
) -> dict[str, float]:
    """Each joint's velocity limit (rad/s): the lower of the URDF's ``<limit velocity>`` and
    the servo model's no-load speed (e-manual specifications: AX-12A 59 rpm at 12 V, XL-320
    114 rpm at 7.4 V), times ``scale`` in (0, 1].

    ``servos``: servo map entries (``.joint``, ``.model``); ``urdf_velocity``: joint -> rad/s.
    """
    if not 0.0 < scale <= 1.0:
        raise DynamixelError(f"velocity scale must be in (0, 1], not {scale}")
    out = {}
    for s in servos:
        model_top = model_by_name(s.model).no_load_rpm * 2.0 * math.pi / 60.0
        out[s.joint] = min(float(urdf_velocity[s.joint]), model_top) * scale
    return out


@dataclass(frozen=True)
class Trajectory:
    """A validated trajectory.

    Attributes
    ----------
    joints : tuple of str
        Joint names, in the order of the position columns.
    indices : ndarray, shape (J,)
        Index of each joint among the follower's joints.
    times_ns : ndarray, shape (K,)
        Time from start of each point, strictly increasing, >= 0.
    positions : ndarray, shape (K, J)
        Positions (rad), inside the joint limits.
    velocities : ndarray, shape (K, J), or None
        Velocities (rad/s) at the points, inside the velocity limits; None when the
        trajectory gave none (then it is interpolated linearly).
    clamped : tuple of str
        One message per clamped value (empty unless clamping was asked for).
    """

    joints: tuple[str, ...]
    indices: np.ndarray
    times_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    clamped: tuple[str, ...] = ()


def parse_trajectory(
    joint_names: Sequence[str],
    times_from_start_ns: Sequence[int],
    positions: Sequence[Sequence[float]],
    *,
    all_joints: Sequence[str],
    limits: Mapping[str, tuple[float, float]],
    velocities: Sequence[Sequence[float]] | None = None,
    velocity_limits: Mapping[str, float] | None = None,
    clamp: bool = False,
) -> Trajectory:
    """Check a trajectory and return it as arrays; DynamixelError says what is wrong.

    Parameters
    ----------
    joint_names : sequence of str, length J
    times_from_start_ns : sequence of int, length K
    positions : sequence of K sequences of J floats (rad)
    all_joints : sequence of str
        The joints this driver drives.
    limits : mapping joint -> (min_rad, max_rad)
        Inclusive: a position equal to a limit is accepted.
    velocities : sequence of K sequences of J floats (rad/s), or None / all empty
        As in ``trajectory_msgs/JointTrajectoryPoint``: every point has them, or none.
    velocity_limits : mapping joint -> rad/s
        Given velocities above these are refused (needed when velocities are given).
    clamp : bool
        Clamp positions outside the limits (and report them) instead of rejecting.
    """
    names = list(joint_names)
    if not names:
        raise DynamixelError("trajectory names no joints")
    unknown = [n for n in names if n not in all_joints]
    if unknown:
        raise DynamixelError(
            f"trajectory names unknown joints {unknown}; this driver drives {list(all_joints)}"
        )
    if len(set(names)) != len(names):
        raise DynamixelError(f"trajectory names a joint twice: {names}")
    if len(positions) == 0:
        raise DynamixelError("trajectory has no points")
    if len(times_from_start_ns) != len(positions):
        raise DynamixelError("trajectory has a different number of times and points")
    for k, p in enumerate(positions):
        if len(p) != len(names):
            raise DynamixelError(
                f"trajectory point {k} has {len(p)} positions for {len(names)} joints"
            )
    q = np.asarray(positions, dtype=float).reshape(len(positions), len(names))
    t = np.asarray(times_from_start_ns, dtype=np.int64)
    if not np.all(np.isfinite(q)):
        k, j = np.argwhere(~np.isfinite(q))[0]
        raise DynamixelError(f"trajectory point {k} has a non-finite position for {names[j]}")
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise DynamixelError(
            f"trajectory times must start at >= 0 and strictly increase; got {t.tolist()} ns"
        )
    v = _parse_velocities(names, len(positions), velocities, velocity_limits)
    lo = np.array([limits[n][0] for n in names])
    hi = np.array([limits[n][1] for n in names])
    outside = (q < lo) | (q > hi)
    clamped: list[str] = []
    if np.any(outside):
        for k, j in np.argwhere(outside):
            clamped.append(
                f"point {k}: {names[j]} = {float(q[k, j])!r} rad outside "
                f"[{float(lo[j])!r}, {float(hi[j])!r}]"
            )
        if not clamp:
            raise DynamixelError("trajectory leaves the joint limits: " + "; ".join(clamped))
        q = np.clip(q, lo, hi)
    index = {n: i for i, n in enumerate(all_joints)}
    return Trajectory(
        joints=tuple(names),
        indices=np.array([index[n] for n in names], dtype=int),
        times_ns=t,
        positions=q,
        velocities=v,
        clamped=tuple(clamped),
    )


def _parse_velocities(
    names: list[str],
    n_points: int,
    velocities: Sequence[Sequence[float]] | None,
    velocity_limits: Mapping[str, float] | None,
) -> np.ndarray | None:
    if velocities is None or all(len(p) == 0 for p in velocities):
        return None
    if len(velocities) != n_points or any(len(p) != len(names) for p in velocities):
        raise DynamixelError(
            f"trajectory velocities must be given for every point and joint ({n_points} x "
            f"{len(names)}) or for none"
        )
    v = np.asarray(velocities, dtype=float).reshape(n_points, len(names))
    if not np.all(np.isfinite(v)):
        k, j = np.argwhere(~np.isfinite(v))[0]
        raise DynamixelError(f"trajectory point {k} has a non-finite velocity for {names[j]}")
    if velocity_limits is None:
        raise DynamixelError("trajectory velocities need the joints' velocity limits")
    vmax = np.array([velocity_limits[n] for n in names])
    over = np.abs(v) > vmax
    if np.any(over):
        k, j = np.argwhere(over)[0]
        raise DynamixelError(
            f"trajectory point {k} asks {names[j]} for {v[k, j]:.3f} rad/s, beyond its "
            f"velocity limit {vmax[j]:.3f} rad/s"
        )
    return v


def _hermite_max_speed(q0, q1, v0, v1, h):  # arrays of one segment, h in s
    """Largest |dq/dt| of the cubic Hermite segment (its derivative is a quadratic in s)."""
    # dq/dt = a s^2 + b s + c with s in [0, 1]
    a = (6 * (q0 - q1)) / h + 3 * (v0 + v1)
    b = (6 * (q1 - q0)) / h - 4 * v0 - 2 * v1
    c = v0
    best = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(a != 0, -b / (2 * a), -1.0)
    inside = (s > 0) & (s < 1)
    vertex = np.abs(a * s * s + b * s + c)
    return np.where(inside, np.maximum(best, vertex), best)


def _braking_speed(distance: np.ndarray, a: float, dt: float) -> np.ndarray:
    """The fastest speed from which steps of ``dt``, slowing by ``a dt`` each, stop exactly
    after ``distance``: ``n`` whole steps of the triangle ``a dt^2 n (n + 1) / 2`` that fits,
    the rest shared among its ``n + 1`` steps (so the last step is slower than ``a dt``)."""
    adt2 = a * dt * dt
    n = np.floor((np.sqrt(1.0 + 8.0 * distance / adt2) - 1.0) / 2.0)
    rest = np.maximum(distance - adt2 * n * (n + 1) / 2.0, 0.0)
    return n * a * dt + rest / ((n + 1) * dt)


def _path_at(
    t: np.ndarray, q: np.ndarray, v: np.ndarray | None, now_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """Position and speed at ``now_ns`` of the path through knots ``t`` (ns), ``q`` (K, N)
    and, if given, speeds ``v`` (cubic Hermite; else linear); the last point after its end."""
    if now_ns >= t[-1]:
        return q[-1].copy(), np.zeros(q.shape[1])
    k = int(np.searchsorted(t, now_ns, side="right")) - 1
    k = min(max(k, 0), len(t) - 2)
    h = float(t[k + 1] - t[k]) * _NS
    s = min(max(float(now_ns - t[k]) * _NS / h, 0.0), 1.0)
    q0, q1 = q[k], q[k + 1]
    if v is None:
        return q0 + s * (q1 - q0), (q1 - q0) / h
    v0, v1 = v[k], v[k + 1]
    # Cubic Hermite basis (value and derivative).
    s2, s3 = s * s, s * s * s
    pos = (
        (2 * s3 - 3 * s2 + 1) * q0
        + (s3 - 2 * s2 + s) * h * v0
        + (-2 * s3 + 3 * s2) * q1
        + (s3 - s2) * h * v1
    )
    vel = (
        (6 * s2 - 6 * s) * q0 / h
        + (3 * s2 - 4 * s + 1) * v0
        + (-6 * s2 + 6 * s) * q1 / h
        + (3 * s2 - 2 * s) * v1
    )
    return pos, vel


class TrajectoryFollower:
    """Set-points of all joints over time, within position, velocity and acceleration limits.

    Parameters
    ----------
    joints : sequence of str, length N
    limits : mapping joint -> (min_rad, max_rad)
    velocity_limits : mapping joint -> rad/s (> 0)
        No set-point moves faster (e.g. :func:`joint_velocity_limits`).
    acceleration_limit : float
        rad/s^2 for every joint; 0 means none (the speed may change at once).

    The set-point of a joint is NaN until :meth:`set_current` gives it one (from the servo's
    position read when it is armed): a NaN set-point is never turned into a goal.
    """

    def __init__(
        self,
        joints: Sequence[str],
        limits: Mapping[str, tuple[float, float]],
        velocity_limits: Mapping[str, float],
        acceleration_limit: float = 0.0,
    ) -> None:
        self.joints = tuple(joints)
        self.lo = np.array([limits[j][0] for j in self.joints])
        self.hi = np.array([limits[j][1] for j in self.joints])
        self.vmax = np.ones(len(self.joints))
        self.amax = 0.0
        self.set_limits(velocity_limits, acceleration_limit)
        self.setpoint = np.full(len(self.joints), np.nan)
        self.velocity = np.zeros(len(self.joints))
        self.last_start_notes: tuple[str, ...] = ()  # joints asked to go faster than allowed
        self.last_start_late = ""  # how late the last trajectory came, when it had ended
        self.ended_ns: int | None = None  # when the last trajectory was reached
        self._last_ns: int | None = None
        self._indices: np.ndarray | None = None
        self._knots_t: np.ndarray | None = None
        self._knots_q: np.ndarray | None = None
        self._knots_v: np.ndarray | None = None

    def set_limits(self, velocity_limits: Mapping[str, float], acceleration_limit: float) -> None:
        """Change the velocity (rad/s per joint) and acceleration (rad/s^2) limits."""
        vmax = np.array([float(velocity_limits[j]) for j in self.joints])
        if not np.all(np.isfinite(vmax) & (vmax > 0)):
            raise DynamixelError(f"velocity limits must be finite and > 0: {vmax.tolist()}")
        if not (math.isfinite(acceleration_limit) and acceleration_limit >= 0):
            raise DynamixelError(f"acceleration limit must be >= 0, not {acceleration_limit}")
        self.vmax = vmax
        self.amax = float(acceleration_limit)

    @property
    def active(self) -> bool:
        return self._indices is not None

    def set_current(self, positions: Mapping[int, float]) -> None:
        """Set-points from measured positions (joint index -> rad), e.g. when a servo is
        armed; its speed is zero; cancels the trajectory if it drives one of those joints."""
        for i, q in positions.items():
            self.setpoint[i] = min(max(q, self.lo[i]), self.hi[i])
            self.velocity[i] = 0.0
        if self._indices is not None and set(positions) & set(self._indices.tolist()):
            self.stop()

    def forget(self, indices: Iterable[int]) -> None:
        """No set-point for these joints (their servos are not armed): NaN, no goals."""
        for i in indices:
            self.setpoint[i] = np.nan
            self.velocity[i] = 0.0

    def stop(self) -> None:
        """Hold: the reference stays where the set-points are (they brake to it if moving)."""
        self._indices = self._knots_t = self._knots_q = self._knots_v = None

    def start(self, trajectory: Trajectory, start_ns: int, now_ns: int, late_ns: int = 0) -> None:
        """Follow ``trajectory`` from ``start_ns``, replacing the rest of the current one.

        A trajectory that ended before it arrived, by at most ``late_ns``, means "go to its
        last point" (within the limits, from now): a stop or hold that came late is still a
        stop. Later than that it is refused (DynamixelError), as a sign of wrong stamps or
        clocks. :attr:`last_start_notes` then says which joints the trajectory asks to move
        faster than their limits (they will arrive late) and :attr:`last_start_late` whether
        it came late: the one log line of such a trajectory.
        """
        absolute = start_ns + trajectory.times_ns
        k = self._continues(trajectory, absolute, now_ns)
        if k is not None:
            # A plan that continues the followed path (a planner re-sending its gait on one
            # time grid) is followed on its own knots, from the segment that holds now: the
            # set-points then do not depend on when the message arrived (the splice below
            # starts at the arrival instant from the current set-points), so that two runs of
            # one simulation whose messages arrive at different instants command the same.
            idx = trajectory.indices
            v = None if trajectory.velocities is None else trajectory.velocities[k:]
            self._knots_t, self._knots_q, self._knots_v = absolute[k:], trajectory.positions[k:], v
            self.ended_ns = None
            self.last_start_late = ""
            self.last_start_notes = self._speed_notes(
                trajectory.joints, idx, self._knots_t, self._knots_q, v
            )
            return
        # A zero stamp means "now" (start_ns == now_ns): then a point at time 0 is a command
        # to go there at once (as fast as the limits allow), not a point in the past.
        future = absolute >= now_ns if start_ns == now_ns else absolute > now_ns
        self.last_start_late = ""
        if not np.any(future):
            late = now_ns - int(absolute[-1])
            if late > late_ns:
                raise DynamixelError(
                    f"trajectory ended {late / 1e9:.3f} s before it arrived, more than "
                    f"{late_ns / 1e9:g} s (check header.stamp and the clocks)"
                )
            future = np.zeros(len(absolute), dtype=bool)
            future[-1] = True
            absolute = absolute.copy()
            absolute[-1] = now_ns  # its last point, now
            self.last_start_late = (
                f"it ended {late / 1e9:.3f} s before it arrived: going to its last point"
            )
        current = self.sample(now_ns)[trajectory.indices]
        idx = trajectory.indices
        t = np.concatenate([[now_ns], absolute[future]]).astype(np.int64)
        q = np.vstack([current, trajectory.positions[future]])
        v = None
        if trajectory.velocities is not None:
            v = np.vstack([self.velocity[idx], trajectory.velocities[future]])
        self._indices, self._knots_t, self._knots_q, self._knots_v = idx, t, q, v
        self.ended_ns = None
        self.last_start_notes = self._speed_notes(trajectory.joints, idx, t, q, v)

    def _speed_notes(self, names, idx, t, q, v) -> tuple[str, ...]:
        h = np.diff(t).astype(float) * _NS  # (K,)
        dq = np.diff(q, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            if v is None:
                speed = np.abs(dq) / np.where(h > 0, h, np.nan)[:, None]
                speed = np.where(h[:, None] > 0, speed, np.where(dq != 0, np.inf, 0.0))
            else:
                hh = np.where(h > 0, h, np.nan)[:, None]
                speed = _hermite_max_speed(q[:-1], q[1:], v[:-1], v[1:], hh)
                speed = np.where(np.isnan(speed), np.where(dq != 0, np.inf, 0.0), speed)
        speed = np.nan_to_num(speed, nan=0.0)  # joints with no set-point yet
        peak = speed.max(axis=0)
        notes = []
        for j, name in enumerate(names):
            vmax = self.vmax[idx[j]]
            if peak[j] > vmax * (1 + 1e-9):
                asked = "a jump" if math.isinf(peak[j]) else f"{peak[j]:.3f} rad/s"
                notes.append(f"{name} asks {asked}, limited to {vmax:.3f} rad/s")
        return tuple(notes)

    def _reference(self, now_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """Reference position and speed of the followed joints at ``now_ns``."""
        assert self._knots_t is not None and self._knots_q is not None
        return _path_at(self._knots_t, self._knots_q, self._knots_v, now_ns)

    def _continues(self, trajectory: Trajectory, absolute: np.ndarray, now_ns: int) -> int | None:
        """Index of the segment of ``trajectory`` that holds ``now_ns`` when it continues the
        followed path: the same joints, it covers now, and its path at now is the current
        reference's (within :data:`CONTINUE_TOL_RAD`). Else None."""
        if self._indices is None or not np.array_equal(self._indices, trajectory.indices):
            return None
        if (self._knots_v is None) != (trajectory.velocities is None):
            return None
        if not absolute[0] <= now_ns < absolute[-1]:
            return None
        k = int(np.searchsorted(absolute, now_ns, side="right")) - 1
        mine, _ = self._reference(now_ns)
        theirs, _ = _path_at(absolute, trajectory.positions, trajectory.velocities, now_ns)
        return k if np.max(np.abs(mine - theirs)) <= CONTINUE_TOL_RAD else None

    def sample(self, now_ns: int) -> np.ndarray:
        """Set-points of all joints at ``now_ns`` (rad, shape (N,)); NaN where unknown.

        Call it once per control cycle: the set-point moves toward the reference by at most
        ``velocity limit x elapsed time`` since the previous call.
        """
        dt = 0.0 if self._last_ns is None else max(now_ns - self._last_ns, 0) * _NS
        self._last_ns = now_ns if self._last_ns is None else max(self._last_ns, now_ns)
        ref = self.setpoint.copy()
        ref_v = np.zeros(len(self.joints))
        if self._indices is not None:
            r, rv = self._reference(now_ns)
            ref[self._indices] = np.clip(r, self.lo[self._indices], self.hi[self._indices])
            ref_v[self._indices] = rv
        if dt > 0:
            self._step(ref, ref_v, dt)
        if self._indices is not None:
            assert self._knots_t is not None
            i = self._indices
            arrived = np.isnan(self.setpoint[i]) | (self.setpoint[i] == ref[i])
            if now_ns >= self._knots_t[-1] and np.all(arrived):
                self.stop()
                self.ended_ns = now_ns
        return self.setpoint.copy()

    def _step(self, ref: np.ndarray, ref_v: np.ndarray, dt: float) -> None:
        x, v0 = self.setpoint, self.velocity
        error = np.nan_to_num(ref - x)
        want = error / dt  # reach the reference in this step
        cap = self.vmax
        if self.amax > 0:
            cap = np.minimum(cap, _braking_speed(np.abs(error), self.amax, dt) + np.abs(ref_v))
            want = np.clip(want, -cap, cap)
            want = np.clip(want, v0 - self.amax * dt, v0 + self.amax * dt)
        v = np.clip(want, -self.vmax, self.vmax)
        # Land exactly on the reference when that keeps within the limits (no residue).
        land = error / dt
        ok = np.abs(land) <= self.vmax
        if self.amax > 0:
            # ...and from the speed it lands with, the reference's speed is one step away
            adt = self.amax * dt * (1 + 1e-12)
            ok &= (np.abs(land - v0) <= adt) & (np.abs(land - ref_v) <= adt)
        new = np.where(ok, ref, x + v * dt)
        new = np.clip(new, self.lo, self.hi)
        known = ~np.isnan(x)
        self.velocity = np.where(known, (new - np.nan_to_num(x)) / dt, 0.0)
        self.setpoint = np.where(known, new, np.nan)
