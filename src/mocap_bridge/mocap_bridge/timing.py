"""Time stamps: a frame's capture (mid-exposure) time on the ROS clock, robust to bad packets.

NatNet 3.0+ frames carry three high-resolution timestamps on the server's clock, in ticks of
``ServerInfo.clock_frequency_hz``: camera mid-exposure, camera data received, and transmit
(SDK "Latency Measurements": system latency = transmit - mid-exposure, and the client adds the
transit time). The server clock and the ROS clock are unrelated, so this module estimates their
offset ``E``. For each frame, ``o = arrival_ros - transmit_server`` is the offset plus that
packet's transit delay (>= 0); the stamp is ``mid_exposure_server + E``: the instant the cameras
exposed the frame, not the instant the packet happened to arrive.

The estimate (integer nanoseconds throughout):

1. **Start.** No stamp for the first ``step_frames`` (10) frames and the first quarter window
   (0.5 s) after connecting; ``E`` is then the second smallest ``o`` seen, so one packet cannot
   set it, and a backlog of delayed packets read at start-up does not either.
2. **Steady state.** Every frame not rejected (within ``step_threshold`` (5 ms) of ``E``, or
   later: the packet was delayed) enters a sliding minimum over ``window`` (2 s): the offset
   plus the smallest transit seen (tens of microseconds on loopback or a LAN). ``E`` follows
   that minimum at a bounded slope, at most ``max_slope`` (10 ms per second: a hundred times
   the drift of PC clocks, and a start a few ms off on a loaded machine is corrected within a
   second), so one packet moves it by at most ``max_slope`` times the time since the previous
   frame (83 us at 120 Hz). A delayed frame is stamped with ``E``.
3. **Rejected frames** (no stamp, counted): system latency ``transmit - mid`` negative or above
   ``max_system_latency`` (0.25 s), or ``o < E - step_threshold`` (the packet "arrived before
   it was sent": its clock is ahead of the estimate, e.g. a transmit stamp of 2^62 ticks or
   +1 s).
4. **Steps.** Forward: ``step_frames`` (10) rejected "early" frames within the window whose
   offsets agree within ``step_threshold`` (other frames may come in between; under load the
   lowest ten of them agree, the delayed ones do not need to). Back: ``step_frames``
   consecutive delayed frames agreeing within ``step_threshold``, or (under load, when delayed
   frames do not agree) a whole window without a frame within ``step_threshold`` of ``E``.
   ``E`` then jumps (to the second smallest offset of the early frames in the window, to the
   agreeing delayed frames' minimum, or to the window's minimum), and
   :attr:`CaptureClock.last_step_ns` records it (the receiver logs it: Motive's clock
   restarted without a new server info, or a sender forging the server's address and port
   sent that many consistent frames). A VM or network stall delays a burst of packets sent a
   frame period apart: they are late, not early, and the next prompt frame is in band.

**The bound.** With an honest server, ``|stamp - true capture time|`` is the smallest transit
delay in the window plus the clock drift over the window (< 1 ms on a LAN, tens of us on
loopback). A frame whose own stamps lie by ``s`` is rejected if ``s > step_threshold`` and
otherwise stamped with an error of at most ``step_threshold`` (5 ms) if ``s >= 0``; a frame
lying into the past (``s < 0``) looks delayed, and is dropped by the per-body monotonic stamp
check of :class:`~mocap_bridge.poses.PoseFilter` unless ``|s|`` is below one frame period
(8.3 ms at 120 Hz). Fewer than ``step_frames`` bad frames never move ``E`` by more than
``max_slope`` times their duration. Exceptions, both needing the server's clock to really step
(or a sender forging its address and port): after a step forward, the frames until it is
accepted are rejected, not mis-stamped; after a step back by ``X``, the frames until it is
accepted (``step_frames``, or one window under heavy jitter) are stamped ``X`` early, and
those not after the previous stamp of their body are dropped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, replace

__all__ = ["CaptureClock", "ClockConfig", "ns_from_ticks"]

NS_PER_S = 1_000_000_000


def ns_from_ticks(ticks: int, frequency_hz: int) -> int:
    """Nanoseconds from high-resolution clock ticks (exact integer arithmetic)."""
    if frequency_hz <= 0:
        return 0
    return ticks * NS_PER_S // frequency_hz


@dataclass(frozen=True)
class ClockConfig:
    """Parameters of the offset estimate (see the module docstring for what each bounds)."""

    window_ns: int = 2 * NS_PER_S
    step_threshold_ns: int = 5_000_000
    step_frames: int = 10
    max_slope: float = 1e-2
    max_system_latency_ns: int = 250_000_000
    #: The server stamps frames on the local clock itself (a simulator that owns the ROS
    #: clock, ``use_sim_time``): the offset is zero by construction and not estimated; a
    #: frame whose mid-exposure lies more than ``window_ns`` from its arrival is rejected.
    server_clock_is_local: bool = False

    @property
    def start_ns(self) -> int:
        """Arrival span the start collects over (a quarter of the window, 0.5 s): long enough
        that a backlog read at start-up (packets queued while the process was busy) has
        drained and prompt packets are among those seen."""
        return self.window_ns // 4


class CaptureClock:
    """Maps the server's frame timestamps to capture times on the local (ROS) clock.

    Parameters
    ----------
    clock_frequency_hz : int
        Ticks per second of the server's high-resolution clock (``ServerInfo``); 0 if unknown,
        in which case stamps fall back to the arrival time.
    window_ns : int, optional
        Length of the sliding window of the minimum filter (overrides ``config.window_ns``).
    config : ClockConfig, optional
    """

    def __init__(
        self,
        clock_frequency_hz: int,
        window_ns: int | None = None,
        *,
        config: ClockConfig | None = None,
    ) -> None:
        cfg = config or ClockConfig()
        if window_ns is not None:
            cfg = replace(cfg, window_ns=int(window_ns))
        self.config = cfg
        self.frequency_hz = int(clock_frequency_hz)
        # (arrival_ns, offset_ns), offsets increasing: front is the window minimum
        self._window: deque[tuple[int, int]] = deque()
        self._in_band_at = 0
        self._late: deque[tuple[int, int]] = deque(maxlen=max(1, cfg.step_frames))
        self._start_n = 0
        self._start_at = 0
        self._start_two: list[int] = []
        self._early: deque[tuple[int, int]] = deque()
        self._estimate: int | None = None
        self._estimate_at = 0
        #: Frames rejected, by reason ("latency", "early").
        self.rejected: dict[str, int] = {"latency": 0, "early": 0}
        #: Clock steps accepted since start.
        self.steps = 0
        #: Size of the last accepted step (new minus old offset), ns; 0 if none.
        self.last_step_ns = 0
        #: Why the last frame had no stamp ("" if it had one).
        self.last_rejection = ""

    def reset(self, clock_frequency_hz: int | None = None) -> None:
        """Forget the offset (after a reconnect: the server's clock may have restarted)."""
        if clock_frequency_hz is not None:
            self.frequency_hz = int(clock_frequency_hz)
        self._window.clear()
        self._early.clear()
        self._late.clear()
        self._start_n = 0
        self._start_two = []
        self._estimate = None

    @property
    def offset_ns(self) -> int | None:
        """Current estimate of ``local_clock - server_clock`` in ns, None before it is set."""
        return self._estimate

    def system_latency_ns(self, mid_exposure_ticks: int, transmit_ticks: int) -> int:
        """Server-side latency of a frame (mid-exposure to transmit), ns."""
        return ns_from_ticks(transmit_ticks - mid_exposure_ticks, self.frequency_hz)

    def capture_time_ns(
        self, arrival_ns: int, mid_exposure_ticks: int, transmit_ticks: int
    ) -> int | None:
        """Capture (mid-exposure) time of a frame on the local clock, or None if rejected.

        Parameters
        ----------
        arrival_ns : int
            Local clock when the packet arrived.
        mid_exposure_ticks, transmit_ticks : int
            The frame's ``stamp_camera_mid_exposure`` and ``stamp_transmit``.

        Returns
        -------
        int or None
            Nanoseconds on the local clock; None when the frame's timestamps are rejected or
            the offset is not yet established (:attr:`last_rejection` says which).
        """
        self.last_rejection = ""
        if self.frequency_hz <= 0 or transmit_ticks <= 0:
            return arrival_ns
        cfg = self.config
        transmit_ns = ns_from_ticks(transmit_ticks, self.frequency_hz)
        mid_ns = ns_from_ticks(mid_exposure_ticks, self.frequency_hz)
        latency = transmit_ns - mid_ns
        if not 0 <= latency <= cfg.max_system_latency_ns:
            self.rejected["latency"] += 1
            self.last_rejection = (
                f"system latency {latency / 1e6:.3f} ms outside [0, "
                f"{cfg.max_system_latency_ns / 1e6:g}] ms"
            )
            return None
        if cfg.server_clock_is_local:
            self._estimate = 0
            if abs(mid_ns - arrival_ns) > cfg.window_ns:
                self.rejected["skew"] = self.rejected.get("skew", 0) + 1
                self.last_rejection = (
                    f"mid-exposure {(mid_ns - arrival_ns) / 1e9:+.3f} s from its arrival on the "
                    "shared clock"
                )
                return None
            return mid_ns
        offset = arrival_ns - transmit_ns
        est = self._estimate
        thr = cfg.step_threshold_ns
        if est is None:  # start: the second smallest offset over step_frames and start_ns
            if self._start_n == 0:
                self._start_at = arrival_ns
            self._start_n += 1
            self._start_two = sorted((*self._start_two, offset))[:2]
            self._push_window(arrival_ns, offset)
            if self._start_n < cfg.step_frames or arrival_ns - self._start_at < cfg.start_ns:
                self.last_rejection = "clock offset not yet established"
                return None
            two = self._start_two
            new = two[1] if len(two) > 1 else two[0]
            w = self._window
            while w and w[0][1] < new - thr:  # the one liar the second smallest left out
                w.popleft()
            self._estimate = new
            self._estimate_at = self._in_band_at = arrival_ns
            self._start_n = 0
            self._start_two = []
            return mid_ns + new
        r = offset - est
        if r < -thr:  # "arrived before it was sent": rejected; step_frames of these within
            early = self._early  # the window that agree are a step forward (delayed frames
            early.append((arrival_ns, offset))  # may come in between)
            while early and early[0][0] < arrival_ns - cfg.window_ns:
                early.popleft()
            if _agreeing(early, cfg.step_frames, thr) is not None:
                # the new offset: the low envelope of all of them (a delayed group agrees too),
                # the second smallest so that one liar among them does not set it
                offsets = sorted(o for _, o in early)
                self._step(arrival_ns, offsets[1], list(early))
                return mid_ns + self._estimate  # type: ignore[operator]
            self.rejected["early"] += 1
            self.last_rejection = (
                f"frame arrived {-r / 1e6:.3f} ms before it was sent by the clock offset "
                "estimate (its server timestamps are ahead)"
            )
            return None
        # in band, or delayed (r > thr): a sample of offset + transit for the minimum
        self._push_window(arrival_ns, offset)
        target = self._window[0][1]
        if r <= thr:
            self._in_band_at = arrival_ns
            self._late.clear()
        else:
            late = self._late
            late.append((arrival_ns, offset))
            if len(late) == cfg.step_frames and _agreeing(late, cfg.step_frames, thr):
                # step_frames consecutive delayed frames agreeing: the server clock went back
                self._step(arrival_ns, min(o for _, o in late), list(late))
                return mid_ns + self._estimate  # type: ignore[operator]
            if target > est + thr and arrival_ns - self._in_band_at >= cfg.window_ns:
                # a whole window without one frame near the estimate (the same, under load)
                self._step(arrival_ns, target, list(self._window))
                return mid_ns + self._estimate  # type: ignore[operator]
        dt = max(0, arrival_ns - self._estimate_at)
        limit = int(cfg.max_slope * dt)
        self._estimate = est + max(-limit, min(limit, target - est))
        self._estimate_at = arrival_ns
        return mid_ns + self._estimate

    # -- internals ---------------------------------------------------------------------------
    def _push_window(self, arrival_ns: int, offset: int) -> None:
        w = self._window
        while w and w[-1][1] >= offset:
            w.pop()
        w.append((arrival_ns, offset))
        horizon = arrival_ns - self.config.window_ns
        while len(w) > 1 and w[0][0] < horizon:
            w.popleft()

    def _step(self, arrival_ns: int, new: int, frames: list[tuple[int, int]]) -> None:
        self.steps += 1
        self.last_step_ns = new - (self._estimate or 0)
        self._set(arrival_ns, new, frames)

    def _set(self, arrival_ns: int, new: int, frames: Iterable[tuple[int, int]]) -> None:
        self._window.clear()
        for a, o in frames:
            if o >= new - self.config.step_threshold_ns:
                self._push_window(a, o)
        self._early.clear()
        self._late.clear()
        self._estimate = new
        self._estimate_at = self._in_band_at = arrival_ns


def _agreeing(
    frames: Iterable[tuple[int, int]], count: int, tolerance: int
) -> list[tuple[int, int]] | None:
    """The lowest ``count`` frames whose offsets lie within ``tolerance`` of each other."""
    ordered = sorted(frames, key=lambda f: f[1])
    for i in range(len(ordered) - count + 1):
        if ordered[i + count - 1][1] - ordered[i][1] <= tolerance:
            return sorted(ordered[i : i + count])  # back in arrival order
    return None
