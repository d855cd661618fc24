"""The checks on joint states (``joint_input.JointInput``), without DDS: stamps against a
clock, joint limits, missing joints held for at most ``max_joint_age_s``, reset."""

from __future__ import annotations

import numpy as np
import pytest

from articulated_description.description import joint_limits
from virtual_chassis_odom.joint_input import (
    ERROR,
    OK,
    WARN,
    JointInput,
    SampleRejectedError,
)

NAMES = [f"joint_{k:02d}" for k in range(1, 17)]
S = 1_000_000_000  # ns per s
T0 = 1_800_000_000 * S  # a clock reading in 2027


def _input(**kw) -> JointInput:
    return JointInput(NAMES, joint_limits("snake16"), **kw)


def _q(value: float = 0.1) -> list[float]:
    return [value] * len(NAMES)


def _reason(gate: JointInput, *args) -> str:
    with pytest.raises(SampleRejectedError) as info:
        gate.accept(*args)
    return info.value.reason


def test_a_future_stamp_is_refused_and_later_messages_are_accepted() -> None:
    gate = _input()  # production setting: max_clock_skew_s 1 s
    gate.accept(NAMES, _q(), T0, T0)
    assert _reason(gate, NAMES, _q(), T0 + 10**6 * S, T0) == "future_stamp"
    assert gate.last_stamp_ns == T0  # the refused stamp became nothing
    for k in range(1, 5):  # the next messages, on time, are used
        gate.accept(NAMES, _q(), T0 + k * 25_000_000, T0 + k * 25_000_000)
    assert gate.accepted == 5 and gate.counts["future_stamp"] == 1
    # within the skew: a clock 0.9 s behind the sender is tolerated
    gate.accept(NAMES, _q(), T0 + 2 * S, T0 + 2 * S - 900_000_000)
    assert _reason(gate, NAMES, _q(), T0 + 4 * S, T0 + 2 * S) == "future_stamp"


def test_an_older_message_is_dropped_without_blocking_the_next() -> None:
    gate = _input()
    gate.accept(NAMES, _q(), T0, T0)
    assert _reason(gate, NAMES, _q(0.3), T0 - 5, T0) == "older_stamp"
    sample = gate.accept(NAMES, _q(0.2), T0 + 10_000_000, T0 + 10_000_000)
    assert sample.q[0] == 0.2 and gate.counts["older_stamp"] == 1
    # stamps far in the past are not refused by the clock (a bag replayed without /clock)
    old = _input()
    old.accept(NAMES, _q(), 5 * S, T0)
    old.accept(NAMES, _q(), 5 * S + 10_000_000, T0)


def test_values_outside_the_joint_limits_are_refused_like_nan() -> None:
    gate = _input()  # margin 0.1 rad; snake16 joints: [-pi/2, pi/2]
    gate.accept(NAMES, _q(), T0, T0)
    assert _reason(gate, NAMES, _q(1e300), T0 + 1, T0) == "out_of_limits"
    assert _reason(gate, NAMES, _q(float("nan")), T0 + 2, T0) == "non_finite"
    assert _reason(gate, NAMES, _q(float("-inf")), T0 + 3, T0) == "non_finite"
    one = _q()
    one[5] = -1e300
    with pytest.raises(SampleRejectedError, match="joint_06"):
        gate.accept(NAMES, one, T0 + 4, T0)
    edge = np.pi / 2 + 0.1
    gate.accept(NAMES, _q(edge), T0 + 5, T0)  # on the margin: accepted
    assert _reason(gate, NAMES, _q(edge + 1e-9), T0 + 6, T0) == "out_of_limits"
    gate.configure(limit_margin_rad=0.0)
    assert _reason(gate, NAMES, _q(np.pi / 2 + 1e-9), T0 + 7, T0) == "out_of_limits"
    # nothing refused moved the state: the last accepted sample is the edge one
    sample = gate.accept(NAMES[1:], _q()[1:], T0 + 8, T0)
    assert sample.q[0] == pytest.approx(edge)
    assert gate.counts["out_of_limits"] == 4 and gate.counts["non_finite"] == 2


def test_a_silent_servo_is_held_then_refused_then_back() -> None:
    """joint_05 missing for 0.5 s (held, WARN), then for 5 s (refused after 1 s, ERROR)."""
    gate = _input()  # production setting: max_joint_age_s 1 s
    period = 25_000_000  # 40 Hz
    without = [n for n in NAMES if n != "joint_05"]
    k = 0

    def send(names, value=0.1):
        nonlocal k
        k += 1
        stamp = T0 + k * period
        return gate.accept(names, [value] * len(names), stamp, stamp)

    send(NAMES, 0.25)
    assert gate.status()[0] == OK
    for _ in range(20):  # 0.5 s
        sample = send(without, 0.3)
        assert sample.q[4] == 0.25 and sample.q[0] == 0.3  # held, and the others are new
    assert sample.held == {"joint_05": pytest.approx(0.5)}
    level, message, values = gate.status()
    assert level == WARN and "joint_05" in message and ("held_joints", "joint_05") in values
    assert gate.degraded_s == pytest.approx(0.5)
    send(NAMES)
    assert gate.status()[0] == OK and gate.degraded_samples == 20
    accepted, refused = 0, 0
    for _ in range(200):  # 5 s
        try:
            send(without)
            accepted += 1
        except SampleRejectedError as exc:
            assert exc.reason == "stale_joint"
            refused += 1
    assert (accepted, refused) == (40, 160)  # ages 25 ms ... 1 s held, then refused
    level, message, values = gate.status()
    assert level == ERROR and "joint_05" in message and "max_joint_age_s" in message
    assert ("stale_joints", "joint_05") in values
    sample = send(NAMES, 0.4)  # the servo answers again
    assert sample.q[4] == 0.4 and not sample.held and gate.status()[0] == OK
    # the status also says when nothing arrives at all
    assert gate.status(now_ns=T0 + k * period + 2 * S)[0] == ERROR


def test_a_joint_never_received_cannot_be_held() -> None:
    gate = _input()
    assert _reason(gate, NAMES[1:], _q()[1:], T0, T0) == "missing_joint"
    assert gate.status()[0] == WARN
    assert _reason(gate, NAMES, _q()[:-1], T0, T0) == "malformed"


def test_reset_clears_a_poisoned_state() -> None:
    gate = _input(max_clock_skew_s=1e7)  # a skew wide enough to let a future stamp in
    gate.accept(NAMES, _q(), T0, T0)
    gate.accept(NAMES, _q(), T0 + 10**6 * S, T0)  # a far-future stamp gets in
    assert _reason(gate, NAMES, _q(), T0 + S, T0 + S) == "older_stamp"  # poisoned
    gate.reset()
    assert gate.last_stamp_ns is None and gate.degraded_s == 0
    sample = gate.accept(NAMES, _q(0.2), T0 + S, T0 + S)
    assert sample.q[0] == 0.2
    # held values were forgotten too: a missing joint now has nothing to hold
    fresh = _input()
    fresh.accept(NAMES, _q(), T0, T0)
    fresh.reset()
    assert _reason(fresh, NAMES[1:], _q()[1:], T0 + 1, T0) == "missing_joint"


def test_a_clock_that_goes_back_restarts_the_tracking() -> None:
    """A simulator (use_sim_time) restarted: the clock goes back behind the accepted data."""
    gate = _input()
    gate.accept(NAMES, _q(), 100 * S, 100 * S)
    sample = gate.accept(NAMES, _q(), 2 * S, 2 * S)
    assert sample.restarted and gate.clock_restarts == 1
    assert not gate.accept(NAMES, _q(), 3 * S, 3 * S).restarted


def test_configure_refuses_nonsense() -> None:
    gate = _input()
    with pytest.raises(Exception, match="max_clock_skew_s"):
        gate.configure(max_clock_skew_s=0.0)
    with pytest.raises(Exception, match="max_joint_age_s"):
        gate.configure(max_joint_age_s=float("nan"))
