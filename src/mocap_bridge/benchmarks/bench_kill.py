"""Measurement of the recording's crash safety: poses lost when the bridge is killed with SIGKILL.

The emulator streams one rigid body at 120 Hz (unicast, loopback); the bridge runs as its own
process (``python -m mocap_bridge.node``) recording to a bag with ``record_flush_period_s``
0.25; a subscriber in this process receives every published pose. After a few seconds the
bridge gets SIGKILL. The bag is then opened as it was left (rosbags, no repair step), and the
poses received by the subscriber but missing from the bag are the loss. Stated bound (README,
"The bound"): at most one flush period of messages (0.25 s, 30 poses at 120 Hz), plus what is
still queued if the disk is slower than the stream.

Run: ``python src/mocap_bridge/benchmarks/bench_kill.py`` (part of ``make bench``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PKG = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(PKG))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from articulated_common.bags import messages  # noqa: E402
from articulated_common.stamps import to_ns  # noqa: E402
from mocap_bridge.emulator import NatNetServerEmulator  # noqa: E402 (after the path)

RUNS = 5
FLUSH_S = 0.25
RATE_HZ = 120.0


def main() -> int:
    try:
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
    except ImportError as exc:
        print(f"kill measurement not run: {exc}")
        return 0
    domain = 150 + os.getpid() % 80
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init(domain_id=domain)
    results = []
    try:
        for run in range(RUNS):
            with (
                tempfile.TemporaryDirectory() as tmp,
                NatNetServerEmulator("4.1", RATE_HZ, multicast=False, command_port=0) as em,
            ):
                em.set_rigid_body("robot", 1, (0.0, 0.0, 0.1), (0, 0, 0, 1))
                bag = Path(tmp) / "trial"
                probe = Node("kill_probe")
                got: list[int] = []
                probe.create_subscription(
                    PoseStamped,
                    "/mocap/robot/pose",
                    lambda m, got=got: got.append(to_ns(m.header.stamp)),
                    1000,
                )
                ex = SingleThreadedExecutor()
                ex.add_node(probe)
                env = dict(
                    os.environ, PYTHONPATH=f"{PKG}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"
                )
                proc = subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "mocap_bridge.node",
                        "--ros-args",
                        "-p",
                        "multicast:=false",
                        "-p",
                        f"command_port:={em.command_port}",
                        "-p",
                        f"record_path:={bag}",
                        "-p",
                        f"record_flush_period_s:={FLUSH_S}",
                    ],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
                try:
                    end = time.monotonic() + 30
                    while len(got) < 300 and time.monotonic() < end:  # ~2.5 s of poses
                        ex.spin_once(timeout_sec=0.01)
                    proc.send_signal(signal.SIGKILL)
                    proc.wait(timeout=10)
                    drain = time.monotonic() + 0.5
                    while time.monotonic() < drain:
                        ex.spin_once(timeout_sec=0.01)
                finally:
                    if proc.poll() is None:
                        proc.kill()
                        proc.wait()
                    ex.shutdown()
                    probe.destroy_node()
                recorded = {to_ns(m.header.stamp) for _, _, m in messages(bag)}
                lost = [s for s in got if s not in recorded]
                span_ms = (max(got) - max(recorded)) / 1e6 if recorded else float("nan")
                results.append((len(got), len(recorded), len(lost), span_ms))
                print(
                    f"run {run + 1}: received {len(got):4d}, in the bag {len(recorded):4d}, "
                    f"lost {len(lost):3d} (the last {span_ms:6.1f} ms before the kill)"
                )
    finally:
        rclpy.try_shutdown()
    worst = max(r[2] for r in results)
    worst_ms = max(r[3] for r in results)
    print(
        f"SIGKILL with record_flush_period_s {FLUSH_S}: at most {worst} poses lost "
        f"({worst_ms:.1f} ms), bound {FLUSH_S * RATE_HZ:.0f} poses + one period "
        f"({FLUSH_S * 1000 + 1000 / RATE_HZ:.0f} ms)"
    )
    entry = {
        "name": f"mocap recording killed (SIGKILL, {len(results)} runs at {RATE_HZ:g} Hz)",
        "measured": f"at most {worst} poses lost ({worst_ms:.0f} ms)",
        "aim": f"<= {FLUSH_S * RATE_HZ:.0f} poses + one period (record_flush_period_s {FLUSH_S:g})",
        "values": {"worst_lost": worst, "worst_ms": worst_ms, "runs": results},
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
