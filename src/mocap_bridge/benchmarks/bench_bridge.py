"""Benchmark of the mocap bridge: frames/s parsed + published, and arrival-to-publication latency.

10 rigid bodies and 40 labeled markers per frame (NatNet 4.1). Printed next to the 120 and
360 frames/s of real OptiTrack systems (Flex13 at 120 Hz; Prime cameras at 360 Hz).

1. throughput: packets injected into the node's receiver as fast as it takes them (parse,
   Y-up to Z-up, one PoseStamped per body published over DDS);
2. latency: the emulator streams over loopback UDP (unicast) at 120 and 360 Hz; the latency is
   ``time.perf_counter_ns()`` at packet arrival to the return of the last ``publish`` of that
   frame.

The parsing measured here is :mod:`mocap_bridge.frames` (no rclpy; its known-answer and fuzz
tests run without DDS); rclpy is imported only for the node's parts, so without ROS the
parse-only figure is still printed.

Run: ``make bench`` or ``python src/mocap_bridge/benchmarks/bench_bridge.py``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.frames import parse_frame_packet

BODIES = 10
MARKERS_PER_BODY = 4


def _feed(em: NatNetServerEmulator) -> None:
    rng = np.random.default_rng(0)
    for i in range(BODIES):
        p = rng.normal(size=3)
        q = rng.normal(size=4)
        em.set_rigid_body(
            f"body_{i}", i + 1, p, q / np.linalg.norm(q), markers=p + 0.05 * rng.normal(size=(4, 3))
        )


def main() -> int:
    # -- 1. throughput: parsing alone (core), then the node's parse + publish ----------------
    em = NatNetServerEmulator("4.1", 120.0, multicast=False, command_port=0)
    _feed(em)
    packets = [em.frame_packet() for _ in range(3000)]
    t = time.perf_counter()
    for pkt in packets:
        parse_frame_packet(pkt, (4, 1))
    parse_fps = len(packets) / (time.perf_counter() - t)
    print(
        f"frame: {BODIES} rigid bodies, {BODIES * MARKERS_PER_BODY} markers, NatNet 4.1, "
        f"{len(packets[0])} bytes"
    )
    print(f"parse only            : {parse_fps:8.0f} frames/s")
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        from mocap_bridge.node import MocapBridgeNode
    except ImportError as exc:  # no ROS: the parse figure only
        print(f"node parts skipped: {exc}")
        return 0

    rclpy.init(domain_id=150 + os.getpid() % 80)
    try:
        em.start()  # the node's handshake gets the names from it
        node = MocapBridgeNode(
            parameter_overrides=[
                Parameter("multicast", value=False),
                Parameter("command_port", value=em.command_port),
                # the emulator is paused while packets are injected: no reconnection meanwhile
                Parameter("server_timeout_s", value=60.0),
            ]
        )
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        end = time.monotonic() + 10
        while node.frames_published < 20 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        em.pause()
        time.sleep(0.2)
        # fresh packets: their capture stamps follow the streamed ones (stamps increase per
        # body), each injected with the arrival time it would have had if streamed as built
        # (injected faster than built, they would "arrive before they were sent")
        fresh = [(em.frame_packet(), time.time_ns()) for _ in range(len(packets))]
        rx = node.receiver
        before = node.poses_published
        t = time.perf_counter()
        for pkt, arrival in fresh:
            rx.process_packet(pkt, arrival, time.perf_counter_ns())
        dt = time.perf_counter() - t
        published_fps = len(packets) / dt
        assert node.poses_published - before == BODIES * len(packets), (
            "not every pose published",
            node.poses_published - before,
            node.counters(),
            rx.clock.last_rejection,
        )
        print(
            f"parse + publish (DDS) : {published_fps:8.0f} frames/s "
            f"= {published_fps / 120:5.1f} x 120 Hz, {published_fps / 360:5.1f} x 360 Hz "
            f"(aim > 1000)"
        )

        # -- 2. latency over loopback --------------------------------------------------------
        latency_ms: dict[float, tuple[float, float]] = {}
        for rate in (120.0, 360.0):
            em.stop()
            em.rate_hz = rate
            em.start()
            em.resume()
            end = time.monotonic() + 1.5  # the unicast client re-registers by its keep-alive
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            node.latency = type(node.latency)()
            start = node.frames_published
            t0 = time.monotonic()
            while time.monotonic() < t0 + 3.0:
                ex.spin_once(timeout_sec=0.01)
            frames = node.frames_published - start
            lat = node.latency.snapshot() / 1e6
            print(
                f"streamed at {rate:5.0f} Hz : {frames / 3.0:6.1f} frames/s published, "
                f"arrival->publication median {np.median(lat):.3f} ms, "
                f"p99 {np.percentile(lat, 99):.3f} ms (aim median < 1 ms)"
            )
            latency_ms[rate] = (float(np.median(lat)), float(np.percentile(lat, 99)))
        median, p99 = latency_ms[120.0]
        entry = {
            "name": f"mocap bridge, {BODIES} bodies and {BODIES * MARKERS_PER_BODY} markers "
            "a frame",
            "measured": f"{published_fps:,.0f} frames/s parsed and published; at 120 Hz latency "
            f"median {median:.2f} ms, p99 {p99:.2f} ms",
            "aim": "> 1,000, < 1 ms",
            "values": {
                "parse_fps": parse_fps,
                "published_fps": published_fps,
                "latency_ms_median_p99": {f"{r:g}_hz": v for r, v in latency_ms.items()},
            },
        }
        # the entry tools/run_benchmarks.py collects
        print("bench-result:", json.dumps(entry, default=float), flush=True)
        ex.shutdown()
        node.destroy_node()
        em.stop()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
