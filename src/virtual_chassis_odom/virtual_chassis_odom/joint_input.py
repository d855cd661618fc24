"""Which joint-state samples the odometry accepts, shared by the node and the bag reader.

Everything on ``/joint_states`` comes off a network and is checked before it reaches the
model (no rclpy here; the node passes its clock's time, the bag reader the recorder's):

- **Stamps.** A stamp more than ``max_clock_skew_s`` ahead of the clock is refused, so one
  message stamped far in the future cannot become the "last stamp" that every later message
  is compared with. A stamp earlier than the last accepted one is refused (and counted); it
  changes nothing, so the next in-order message is used. Stamps in the past are not refused
  by the clock: they cannot block later messages, and a bag replayed without ``/clock``
  carries them. When the clock itself goes back behind the last accepted stamp (a simulator
  or a bag with ``/clock`` restarted), the tracking state is cleared and the caller restarts
  the model (:attr:`JointSample.restarted`).
- **Values.** A position that is NaN, infinite or outside the URDF's joint limits
  (``articulated_description`` ``joint_limits``) widened by ``limit_margin_rad`` refuses the
  whole message: a message with one impossible value is not trusted for the others.
- **Missing joints.** A joint absent from a message (a servo that stopped answering) keeps
  its last good value while that value is at most ``max_joint_age_s`` old (by stamps); the
  sample is accepted as *degraded* (:attr:`JointSample.held`) and the time spent degraded is
  accumulated (:attr:`JointInput.degraded_s`, the covariance grows with it). Older than that,
  the message is refused until the joint comes back. A joint that was never received cannot
  be held.

Every refusal raises :class:`SampleRejectedError` with a ``reason`` key (see
:data:`REASONS`) and is counted in :attr:`JointInput.counts`. :meth:`JointInput.status`
gives a diagnostics level and message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from virtual_chassis_odom.errors import OdometryError

__all__ = ["ERROR", "OK", "REASONS", "WARN", "JointInput", "JointSample", "SampleRejectedError"]

#: Diagnostics levels (``diagnostic_msgs/DiagnosticStatus``: OK 0, WARN 1, ERROR 2).
OK, WARN, ERROR = 0, 1, 2

#: Why a sample is refused, by key.
REASONS: dict[str, str] = {
    "malformed": "names and positions of different lengths",
    "future_stamp": "stamp more than max_clock_skew_s ahead of the clock",
    "older_stamp": "stamp earlier than the last accepted one",
    "non_finite": "NaN or infinite position",
    "out_of_limits": "position outside the joint limits (+ margin)",
    "missing_joint": "a joint missing that was never received",
    "stale_joint": "a joint missing for longer than max_joint_age_s",
}


class SampleRejectedError(OdometryError):
    """A refused joint-state sample; :attr:`reason` is a key of :data:`REASONS`."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class JointSample:
    """An accepted sample.

    ``q``: positions in the model's joint order; ``held``: joints missing from the message
    whose last good value is used, with that value's age (s); ``restarted``: the clock went
    back behind the last accepted stamp and the tracking state was cleared (restart the model).
    """

    q: np.ndarray
    held: dict[str, float] = field(default_factory=dict)
    restarted: bool = False


@dataclass
class _Layout:
    msg_index: np.ndarray  # message positions of the model joints present
    model_index: np.ndarray  # their model indices
    missing: np.ndarray  # model indices of the joints absent from the message
    complete: bool


class JointInput:
    """Maps named joint positions to the model's joint vector and checks them.

    Parameters
    ----------
    joint_names : sequence of str
        The model's joint order.
    limits : mapping of str to JointLimit, optional
        ``articulated_description.description.joint_limits(robot)``; without it positions
        are only checked for finiteness.
    max_clock_skew_s, max_joint_age_s, limit_margin_rad : float
        See the module docstring (node parameters of the same names).
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        limits: Mapping[str, object] | None = None,
        *,
        max_clock_skew_s: float = 1.0,
        max_joint_age_s: float = 1.0,
        limit_margin_rad: float = 0.1,
    ) -> None:
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        if limits is not None:
            absent = [j for j in self.joint_names if j not in limits]
            if absent:
                raise OdometryError(f"no joint limits for {absent}")
            self._lower0 = np.array([float(limits[j].lower) for j in self.joint_names])
            self._upper0 = np.array([float(limits[j].upper) for j in self.joint_names])
        else:
            self._lower0 = np.full(n, -np.inf)
            self._upper0 = np.full(n, np.inf)
        self.max_clock_skew_s = self.max_joint_age_s = self.limit_margin_rad = 0.0
        self.configure(
            max_clock_skew_s=max_clock_skew_s,
            max_joint_age_s=max_joint_age_s,
            limit_margin_rad=limit_margin_rad,
        )
        self._layouts: dict[tuple[str, ...], _Layout] = {}
        self.counts: dict[str, int] = dict.fromkeys(REASONS, 0)  #: refusals by reason
        self.accepted = 0  #: samples accepted (degraded ones included)
        self.degraded_samples = 0  #: accepted samples with held joints
        self.clock_restarts = 0  #: times the clock went back behind the accepted data
        self.last_rejection: SampleRejectedError | None = None
        self.last_outcome = "none"  #: "none", "ok", "held" or a key of REASONS
        self.last_received_ns: int | None = None  #: the clock's time of the last sample
        self._restart_pending = False
        self.reset()

    def configure(
        self,
        *,
        max_clock_skew_s: float | None = None,
        max_joint_age_s: float | None = None,
        limit_margin_rad: float | None = None,
    ) -> None:
        """Change the limits (each finite and >= 0; the clock skew > 0)."""
        for name, value in (
            ("max_clock_skew_s", max_clock_skew_s),
            ("max_joint_age_s", max_joint_age_s),
            ("limit_margin_rad", limit_margin_rad),
        ):
            if value is None:
                continue
            value = float(value)
            if not math.isfinite(value) or value < 0 or (name == "max_clock_skew_s" and not value):
                raise OdometryError(f"{name} must be finite and > 0, not {value}")
            setattr(self, name, value)
        self._skew_ns = round(self.max_clock_skew_s * 1e9)
        self._age_ns = round(self.max_joint_age_s * 1e9)
        self._lower = self._lower0 - self.limit_margin_rad
        self._upper = self._upper0 + self.limit_margin_rad

    def reset(self) -> None:
        """Forget every stamp and held value (the counters are kept)."""
        n = len(self.joint_names)
        self.last_stamp_ns: int | None = None
        self._q = np.zeros(n)
        self._seen_ns = np.zeros(n, dtype=np.int64)  # stamp of each joint's last good value
        self._have = np.zeros(n, dtype=bool)
        self.degraded_ns = 0
        self.held: dict[str, float] = {}
        self.stale: dict[str, float] = {}

    @property
    def degraded_s(self) -> float:
        """Stamp time spent with held joints since the last reset (s)."""
        return self.degraded_ns * 1e-9

    def ahead_of_clock(self, stamp_ns: int, now_ns: int) -> bool:
        """Whether a stamp is more than ``max_clock_skew_s`` ahead of the clock (the IMU's too)."""
        return stamp_ns > now_ns + self._skew_ns

    def _layout(self, names: Sequence[str]) -> _Layout:
        key = tuple(names)
        layout = self._layouts.get(key)
        if layout is None:
            lookup = {name: i for i, name in enumerate(key)}
            present = [j for j, n in enumerate(self.joint_names) if n in lookup]
            layout = _Layout(
                np.array([lookup[self.joint_names[j]] for j in present], dtype=np.intp),
                np.array(present, dtype=np.intp),
                np.array(
                    [j for j, n in enumerate(self.joint_names) if n not in lookup], dtype=np.intp
                ),
                len(present) == len(self.joint_names),
            )
            if len(self._layouts) > 64:  # a hostile sender varying the names: bounded memory
                self._layouts.clear()
            self._layouts[key] = layout
        return layout

    def _reject(self, reason: str, message: str) -> SampleRejectedError:
        self.counts[reason] += 1
        self.last_outcome = reason
        self.last_rejection = SampleRejectedError(reason, message)
        return self.last_rejection

    def accept(
        self,
        names: Sequence[str],
        positions: Sequence[float],
        stamp_ns: int,
        now_ns: int | None = None,
    ) -> JointSample:
        """The joint vector of a sample, or :class:`SampleRejectedError` saying why not.

        Parameters
        ----------
        names, positions : sequences of the same length
            The message's joint names and positions (other joints are ignored).
        stamp_ns : int
            The message's stamp (the time the data describes).
        now_ns : int, optional
            The receiving clock's time (the node's clock, ``use_sim_time`` honoured; a bag's
            recording time). ``None``: no clock check.
        """
        self.last_received_ns = now_ns
        if len(positions) != len(names):
            raise self._reject(
                "malformed",
                f"joint state has {len(names)} names but {len(positions)} positions; ignored",
            )
        stamp_ns = int(stamp_ns)
        if now_ns is not None:
            if self.last_stamp_ns is not None and self.last_stamp_ns > now_ns + self._skew_ns:
                self.reset()  # the clock went back behind the data: start again
                self.clock_restarts += 1
                self._restart_pending = True
            if stamp_ns > now_ns + self._skew_ns:
                raise self._reject(
                    "future_stamp",
                    f"joint state stamped {(stamp_ns - now_ns) * 1e-9:.6g} s ahead of the clock "
                    f"(max_clock_skew_s {self.max_clock_skew_s:g}); ignored",
                )
        if self.last_stamp_ns is not None and stamp_ns < self.last_stamp_ns:
            raise self._reject(
                "older_stamp",
                f"joint state older than the last accepted one ({stamp_ns} ns < "
                f"{self.last_stamp_ns} ns); ignored",
            )
        layout = self._layout(names)
        values = np.asarray(positions, dtype=float)[layout.msg_index]
        idx = layout.model_index
        inside = (values >= self._lower[idx]) & (values <= self._upper[idx])  # False for NaN
        if not inside.all():
            finite = np.isfinite(values)
            if not finite.all():
                bad = [self.joint_names[idx[i]] for i in np.flatnonzero(~finite)]
                raise self._reject(
                    "non_finite", f"joint state has NaN/inf positions for {bad}; ignored"
                )
            bad = {self.joint_names[idx[i]]: float(values[i]) for i in np.flatnonzero(~inside)[:4]}
            raise self._reject(
                "out_of_limits",
                f"joint state outside the joint limits (+ {self.limit_margin_rad:g} rad) "
                f"{bad}; ignored",
            )
        held: dict[str, float] = {}
        if not layout.complete:
            miss = layout.missing
            never = [self.joint_names[j] for j in miss[~self._have[miss]]]
            if never:
                raise self._reject(
                    "missing_joint",
                    f"joint state lacks joints {never} with no earlier value to hold; ignored",
                )
            ages = stamp_ns - self._seen_ns[miss]
            held = {self.joint_names[j]: a * 1e-9 for j, a in zip(miss, ages, strict=True)}
            if int(ages.max()) > self._age_ns:
                self.stale = {n: a for n, a in held.items() if a > self.max_joint_age_s}
                raise self._reject(
                    "stale_joint",
                    f"joints {sorted(self.stale)} missing for "
                    f"{max(self.stale.values()):.3g} s > max_joint_age_s "
                    f"{self.max_joint_age_s:g} s: no odometry until they return",
                )
            if self.last_stamp_ns is not None:
                self.degraded_ns += stamp_ns - self.last_stamp_ns
            self.degraded_samples += 1
        self._q[idx] = values
        self._seen_ns[idx] = stamp_ns
        self._have[idx] = True
        self.last_stamp_ns = stamp_ns
        self.held = held
        self.stale = {}
        self.accepted += 1
        self.last_outcome = "held" if held else "ok"
        restarted, self._restart_pending = self._restart_pending, False
        return JointSample(self._q.copy(), held, restarted)

    def status(self, now_ns: int | None = None) -> tuple[int, str, list[tuple[str, str]]]:
        """A diagnostics level, message and key-value pairs for the state of the input.

        OK: the last sample was complete. WARN: it was accepted with held joints (named),
        or refused for a reason other than a stale joint, or nothing has been received yet.
        ERROR: refused because a joint has been missing longer than ``max_joint_age_s`` (no
        odometry is published), or, given ``now_ns``, no sample for that long (at least 1 s).
        """
        values = [
            ("accepted", str(self.accepted)),
            ("degraded_samples", str(self.degraded_samples)),
            ("degraded_s", f"{self.degraded_s:.3f}"),
            ("clock_restarts", str(self.clock_restarts)),
        ] + [(f"rejected_{k}", str(v)) for k, v in self.counts.items()]
        if self.held:
            values.append(("held_joints", " ".join(sorted(self.held))))
        if self.stale:
            values.append(("stale_joints", " ".join(sorted(self.stale))))
        outcome = self.last_outcome
        if outcome == "none":
            return WARN, "no joint states received yet", values
        silent = (
            now_ns is not None
            and self.last_received_ns is not None
            and now_ns - self.last_received_ns > max(self._age_ns, 1_000_000_000)
        )
        if silent:
            gap = (now_ns - self.last_received_ns) * 1e-9
            return ERROR, f"no joint states for {gap:.3g} s: no odometry", values
        if outcome == "ok":
            return OK, "tracking", values
        if outcome == "held":
            joints = ", ".join(f"{n} ({a:.3g} s)" for n, a in sorted(self.held.items()))
            return (
                WARN,
                f"degraded: holding the last value of {joints} (max_joint_age_s "
                f"{self.max_joint_age_s:g} s); covariance grown",
                values,
            )
        message = str(self.last_rejection)
        if outcome == "stale_joint":
            return ERROR, f"stopped: {message}", values
        return WARN, f"last joint state refused: {message}", values

    def state_key(self) -> tuple:
        """Changes whenever :meth:`status`'s level or subject would (cheap, per sample)."""
        return (self.last_outcome, tuple(sorted(self.held)), tuple(sorted(self.stale)))
