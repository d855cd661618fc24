"""Capture stamps: mid-exposure on the local clock, robust to single bad packets and steps."""

from __future__ import annotations

import numpy as np

from mocap_bridge.timing import CaptureClock, ClockConfig, ns_from_ticks

F = 10_000_000  # ticks/s, like Windows' QueryPerformanceCounter
PERIOD_NS = 8_333_300  # 120 Hz (a whole number of ticks: exact comparisons)
START = 61  # frames until 0.5 s of arrivals: the first stamped frame
OFFSET = 5_000_000_000
LAT_TICKS = 40_000  # 4 ms system latency
TRANSIT = 100_000  # 0.1 ms smallest transit


def _frame(k: int, transit: int = TRANSIT, clock_error_ns: int = 0) -> tuple[int, int, int, int]:
    """(arrival_ns, mid_ticks, transmit_ticks, true_capture_ns) of frame k."""
    mid_true = 1_000_000_000 + k * PERIOD_NS
    mid_ticks = (mid_true + clock_error_ns) * F // 1_000_000_000
    transmit = mid_ticks + LAT_TICKS
    true_transmit_ns = mid_true + LAT_TICKS * 100
    arrival = true_transmit_ns + OFFSET + transit
    return arrival, mid_ticks, transmit, mid_true + OFFSET


def test_ns_from_ticks_exact() -> None:
    assert ns_from_ticks(10_000_000, F) == 1_000_000_000
    assert ns_from_ticks(3, F) == 300
    assert ns_from_ticks(5, 0) == 0


def test_stamp_is_mid_exposure_and_ignores_jitter() -> None:
    """Offset 5 s, system latency 4 ms, transit 0.1 ms + random jitter: stamps stay exact."""
    rng = np.random.default_rng(0)
    clock = CaptureClock(F)
    for k in range(600):
        jitter = 0 if k % 7 == 0 else int(rng.integers(0, 3_000_000))
        arrival, mid, transmit, true = _frame(k, TRANSIT + jitter)
        stamp = clock.capture_time_ns(arrival, mid, transmit)
        if k < START - 1 or (k == START - 1 and stamp is None):  # the first 0.5 s of
            assert stamp is None  # arrivals establish the offset: no stamp before
            continue
        assert stamp is not None
        assert abs(stamp - (true + TRANSIT)) <= 3_000_000  # within the jitter at worst
        if k >= 70:  # once the window's minimum is the smallest transit
            assert stamp == true + TRANSIT
        assert stamp <= arrival - 4_000_000
    assert clock.system_latency_ns(0, LAT_TICKS) == 4_000_000


def _run(clock: CaptureClock, frames: range, fault: dict[int, tuple[int, int, int]] | None = None):
    errors = {}
    for k in frames:
        arrival, mid, transmit, true = _frame(k)
        if fault and k in fault:
            mid, transmit = fault[k][0](mid), fault[k][1](transmit)
        stamp = clock.capture_time_ns(arrival, mid, transmit)
        errors[k] = None if stamp is None else stamp - true
    return errors


def test_one_packet_cannot_move_the_offset() -> None:
    """A transmit stamp of 2^62 ticks, and a packet 1 s ahead: rejected, the offset unmoved."""
    clock = CaptureClock(F)
    _run(clock, range(100))
    before = clock.offset_ns
    huge = {100: (lambda m: m, lambda t: 2**62)}
    ahead = {
        101: (lambda m: m + F, lambda t: t + F),  # all stamps +1 s
        102: (lambda m: m + F, lambda t: t),  # mid-exposure +1 s only: latency < 0
    }
    errors = _run(clock, range(100, 200), {**huge, **ahead})
    assert errors[100] is None and errors[101] is None and errors[102] is None
    assert clock.offset_ns == before
    assert all(abs(e) <= TRANSIT for k, e in errors.items() if k > 102)
    assert clock.rejected["latency"] == 2 and clock.rejected["early"] == 1
    assert clock.steps == 0


def test_a_packet_into_the_past_does_not_move_the_offset() -> None:
    clock = CaptureClock(F)
    _run(clock, range(100))
    before = clock.offset_ns
    errors = _run(clock, range(100, 200), {150: (lambda m: m - F, lambda t: t - F)})
    # looks 1 s late: stamped with the estimate (1 s early; the per-body monotonic check of
    # PoseFilter drops it), and the estimate does not move
    assert errors[150] == -1_000_000_000 + TRANSIT
    assert clock.offset_ns == before
    assert all(abs(e) <= TRANSIT for k, e in errors.items() if k != 150)


def test_step_needs_several_consistent_frames() -> None:
    """Server clock jumps +1 s for good: 9 frames rejected, then the new offset, logged."""
    clock = CaptureClock(F)
    _run(clock, range(100))
    step = {k: (lambda m: m + F, lambda t: t + F) for k in range(100, 300)}
    errors = _run(clock, range(100, 300), step)
    assert [errors[k] for k in range(100, 109)] == [None] * 9
    assert clock.steps == 1 and clock.last_step_ns == -1_000_000_000
    # all three stamps moved together: with the new offset the stamps are right again
    assert all(errors[k] == TRANSIT for k in range(109, 300))


def test_burst_of_delayed_packets_is_not_a_step() -> None:
    """A 200 ms stall delivers 24 frames at once: they are late, not a clock step."""
    clock = CaptureClock(F)
    _run(clock, range(100))
    stall_end = _frame(124)[0]
    for k in range(100, 125):
        _, mid, transmit, true = _frame(k)
        stamp = clock.capture_time_ns(stall_end, mid, transmit)
        assert stamp == true + TRANSIT
    assert clock.steps == 0


def test_slow_drift_is_followed() -> None:
    """Server clock 500 ppm slow or fast: the stamps stay within 2 ms of the truth."""
    for ppm in (-500, 500):
        clock = CaptureClock(F)
        worst = 0
        for k in range(2000):  # 16.7 s
            t = k * PERIOD_NS
            arrival, mid, transmit, true = _frame(k, clock_error_ns=int(t * ppm * 1e-6))
            stamp = clock.capture_time_ns(arrival, mid, transmit)
            if stamp is not None:
                worst = max(worst, abs(stamp - true))
        assert worst < 2_000_000, (ppm, worst)
        assert clock.steps == 0


def test_reset_and_fallback() -> None:
    clock = CaptureClock(0)
    assert clock.capture_time_ns(123, 1, 2) == 123  # no frequency: arrival time
    clock.reset(F)
    assert clock.offset_ns is None
    cfg = ClockConfig(step_frames=2)
    clock = CaptureClock(F, window_ns=0, config=cfg)
    assert clock.capture_time_ns(10**9, 0, 10) is None  # one frame does not set the offset
    assert clock.capture_time_ns(10**9 + 500, 0, 10) == 10**9 - 500  # the second smallest
    assert clock.offset_ns == 10**9 - 500


def test_backlog_at_start_does_not_set_the_offset() -> None:
    """The process was busy at start-up: the first 30 frames are read at once, 250 ms late."""
    clock = CaptureClock(F)
    burst = _frame(29)[0] + 250_000_000
    for k in range(30):
        _, mid, transmit, _ = _frame(k)
        assert clock.capture_time_ns(burst + k * 1000, mid, transmit) is None
    errors = _run(clock, range(30, 200))
    assert all(e is None or e == TRANSIT for e in errors.values()) and clock.steps == 0


def test_a_liar_at_start_does_not_set_the_offset() -> None:
    """The very first packet 1 s ahead (the smallest offset of the start): not taken."""
    clock = CaptureClock(F)
    errors = _run(clock, range(90), {0: (lambda m: m + F, lambda t: t + F)})
    assert all(errors[k] is None for k in range(START))
    assert all(errors[k] == TRANSIT for k in range(START, 90))


def test_step_forward_with_delayed_frames_in_between() -> None:
    """Under load: the clock steps +20 ms, every other frame is 30 ms late (in band after the
    step): the early ones are still taken for a step, the late ones are stamped all along."""
    clock = CaptureClock(F)
    _run(clock, range(100))
    step = 200_000  # ticks: +20 ms
    for k in range(100, 160):
        arrival, mid, transmit, _ = _frame(k, TRANSIT + (30_000_000 if k % 2 else 0))
        clock.capture_time_ns(arrival, mid + step, transmit + step)
    assert clock.steps == 1 and clock.last_step_ns == -20_000_000


def test_step_back_is_followed() -> None:
    """Server clock -0.5 s for good: the frames look 0.5 s late; ten of them agreeing are a
    step back, after which the stamps are right again."""
    clock = CaptureClock(F)
    _run(clock, range(100))
    back = {k: (lambda m: m - 5 * F // 10, lambda t: t - 5 * F // 10) for k in range(100, 200)}
    errors = _run(clock, range(100, 200), back)
    assert clock.steps == 1 and clock.last_step_ns == 500_000_000
    assert all(errors[k] == -500_000_000 + TRANSIT for k in range(100, 109))  # dropped by
    assert all(errors[k] == TRANSIT for k in range(109, 200))  # PoseFilter (not monotonic)


def test_step_back_under_jitter_after_a_window() -> None:
    """The same with 0-20 ms jitter (delayed frames do not agree): followed after one window."""
    rng = np.random.default_rng(1)
    clock = CaptureClock(F)
    _run(clock, range(100))
    worst_after = 0
    for k in range(100, 500):
        arrival, mid, transmit, true = _frame(k, TRANSIT + int(rng.integers(0, 20_000_000)))
        stamp = clock.capture_time_ns(arrival, mid - 5 * F // 10, transmit - 5 * F // 10)
        if k >= 100 + 2 * 120 + 1:  # one window (2 s) later
            worst_after = max(worst_after, abs(stamp - true))
    assert clock.steps == 1 and worst_after < 20_000_000
