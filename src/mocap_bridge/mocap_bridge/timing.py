"""Time stamps: a frame's capture (mid-exposure) time on the ROS clock, robust to bad packets.

NatNet 3.0+ frames carry three high-resolution timestamps on the server's clock, in ticks of
``ServerInfo.clock_frequency_hz``: camera mid-exposure, camera data received, and transmit
(SDK "Latency Measurements": system latency = transmit - mid-exposure, and the client adds the
transit time). The server clock and the ROS clock are unrelated, so this module estimates their
offset ``E``. For each frame, ``o = arrival_ros - transmit_server`` is the offset plus that
packet's transit delay (>= 0); the stamp is ``mid_exposure_server + E``: the instant the cameras
exposed the frame, not the instant the packet happened to arrive.

The estimate (integer nanoseconds throughout):

1. **Start.** The first ``step_frames`` (10) frames get no stamp; ``E`` is the second smallest
   ``o`` among them, so one packet cannot set it (and a delayed one does not either).
2. **Steady state.** A frame with ``o`` within ``step_threshold`` of ``E``, or later (``o > E``:
   the packet was delayed), is good. Frames within the threshold enter a sliding minimum over
   ``window`` (2 s): the offset plus the smallest transit seen (tens of microseconds on
   loopback or a LAN). ``E`` follows that minimum at a bounded slope, at most ``max_slope``
   (1 ms per second, ten times the drift of PC clocks), so one packet moves it by at most
   ``max_slope`` times the time since the previous frame (8 us at 120 Hz).
3. **Rejected frames** (no stamp, counted): system latency ``transmit - mid`` negative or above
   ``max_system_latency`` (0.25 s), or ``o < E - step_threshold`` (the packet "arrived before
   it was sent": its clock is ahead of the estimate, e.g. a transmit stamp of 2^62 ticks or
   +1 s).
4. **Steps.** ``step_frames`` rejected "early" frames within the window (delayed frames may
   come in between) that agree within ``step_threshold`` are a step of the server clock
   forward; ``step_frames`` *consecutive* delayed frames (``o > E + step_threshold``) that agree
   within ``step_threshold`` are a step back. ``E`` then jumps to their minimum, the window
   restarts from them and :attr:`CaptureClock.last_step_ns` records it (the receiver logs it:
   Motive's clock restarted without a new server info, or a liar sent ``step_frames``
   consistent frames). A VM or network stall delays a burst of packets sent a frame period
   apart: their ``o`` differ by that period, so a burst is not taken for a step.

**The bound.** With an honest server, ``|stamp - true capture time|`` is the smallest transit
delay in the window plus the clock drift over the window (< 1 ms on a LAN, tens of us on
loopback). A frame whose own stamps lie by ``s`` is rejected if ``s > step_threshold`` and
otherwise stamped with an error of at most ``step_threshold`` (5 ms) if ``s >= 0``; a frame
lying into the past (``s < 0``) looks delayed, and is dropped by the per-body monotonic stamp
check of :class:`~mocap_bridge.poses.PoseFilter` unless ``|s|`` is below one frame period
(8.3 ms at 120 Hz). Fewer than ``step_frames`` bad frames in a row never move ``E`` by more
than ``max_slope`` times their duration.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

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
    max_slope: float = 1e-3
    max_system_latency_ns: int = 250_000_000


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
            cfg = ClockConfig(
                int(window_ns),
                cfg.step_threshold_ns,
                cfg.step_frames,
                cfg.max_slope,
                cfg.max_system_latency_ns,
            )
        self.config = cfg
        self.frequency_hz = int(clock_frequency_hz)
        # (arrival_ns, offset_ns), offsets increasing: front is the window minimum
        self._window: deque[tuple[int, int]] = deque()
        self._late: deque[tuple[int, int]] = deque(maxlen=max(1, cfg.step_frames))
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
        self._late.clear()
        self._early.clear()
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
        offset = arrival_ns - transmit_ns
        est = self._estimate
        thr = cfg.step_threshold_ns
        if est is None:  # start: the second smallest offset of the first step_frames frames
            self._late.append((arrival_ns, offset))
            if len(self._late) < cfg.step_frames:
                self.last_rejection = "clock offset not yet established"
                return None
            offsets = sorted(o for _, o in self._late)
            self._set(arrival_ns, offsets[1] if len(offsets) > 1 else offsets[0], self._late)
            return mid_ns + self._estimate  # type: ignore[operator]
        r = offset - est
        if r < -thr:  # "arrived before it was sent": rejected; step_frames of them agreeing
            early = self._early  # within the window are a step (not necessarily consecutive:
            early.append((arrival_ns, offset))  # delayed frames may come in between)
            self._late.clear()
            while early and early[0][0] < arrival_ns - cfg.window_ns:
                early.popleft()
            recent = list(early)[-cfg.step_frames :]
            if len(recent) == cfg.step_frames and _spread(recent) <= thr:
                self._step(arrival_ns, min(o for _, o in recent), recent)
                return mid_ns + self._estimate  # type: ignore[operator]
            self.rejected["early"] += 1
            self.last_rejection = (
                f"frame arrived {-r / 1e6:.3f} ms before it was sent by the clock offset "
                "estimate (its server timestamps are ahead)"
            )
            return None
        if r > thr:  # delayed, or the server clock stepped back: stamped with the estimate;
            late = self._late  # step_frames consecutive ones agreeing are a step
            late.append((arrival_ns, offset))
            if len(late) == cfg.step_frames and _spread(late) <= thr:
                self._step(arrival_ns, min(o for _, o in late), list(late))
            return mid_ns + self._estimate  # type: ignore[operator]
        self._late.clear()
        self._push_window(arrival_ns, offset)
        target = self._window[0][1]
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
        self._late.clear()
        self._early.clear()
        self._estimate = new
        self._estimate_at = arrival_ns


def _spread(frames: Iterable[tuple[int, int]]) -> int:
    offsets = [o for _, o in frames]
    return max(offsets) - min(offsets)
