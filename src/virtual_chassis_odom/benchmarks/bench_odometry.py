"""Benchmark: odometry updates per second for the 16-module snake.

Measured in one run, side by side:
  * the node's code path: ``VirtualChassisOdomNode._on_joint_state`` called with
    ``sensor_msgs/JointState`` messages (name mapping, checks, model, Odometry message and
    publish; no DDS peer), single-threaded;
  * ``VirtualChassisOdometry.update`` alone (the core's online step);
  * offline replay, ``odometry_from_joint_trajectory`` over a whole (T, 16) sequence;
  * a straightforward per-module Python loop of the same equations
    (``virtual_chassis_odom.reference_loop``),
and prints the ratios. Everything but the node path is rclpy-free core code (tested
without DDS); without rclpy the core figures are still printed. Run: ``make bench`` or
``python src/virtual_chassis_odom/benchmarks/bench_odometry.py`` with the workspace sourced.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from virtual_chassis_odom import (
    MotionModel,
    OdometryParams,
    VirtualChassisOdometry,
    odometry_from_joint_trajectory,
)
from virtual_chassis_odom.reference_loop import LoopOdometry
from virtual_chassis_odom.synthetic import sidewinding


def _rate(fn, n: int, repeats: int = 3) -> float:
    """Best of ``repeats`` runs of ``fn()`` (which performs n updates), updates per second."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = max(best, n / (time.perf_counter() - start))
    return best


def main() -> None:
    n = 2000
    q = sidewinding(np.linspace(0, 4 * np.pi, n))  # 1 kHz feedback for 2 s of sidewinding
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000

    def core() -> None:
        odo = VirtualChassisOdometry()
        for k in range(n):
            odo.update(q[k], int(stamps[k]))

    def offline() -> None:
        odometry_from_joint_trajectory(q)

    model = MotionModel.from_params(OdometryParams())
    n_loop = 300

    def loop() -> None:
        ref = LoopOdometry(model, 0.075, -15.0)
        for k in range(n_loop):
            ref.update(q[k])

    node_rate = float("nan")
    try:
        import rclpy
        from rclpy.context import Context
        from sensor_msgs.msg import JointState

        from virtual_chassis_odom.node import VirtualChassisOdomNode

        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        context = Context()
        rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
        try:
            node = VirtualChassisOdomNode("snake16", context=context)
            names = list(node.odometry.joint_names)
            msgs = []
            for k in range(n):
                msg = JointState()
                msg.header.stamp.sec = int(stamps[k] // 1_000_000_000)
                msg.header.stamp.nanosec = int(stamps[k] % 1_000_000_000)
                msg.name = names
                msg.position = q[k].tolist()
                msgs.append(msg)

            def node_path() -> None:
                node.reset_state()
                for msg in msgs:
                    node._on_joint_state(msg)

            node_rate = _rate(node_path, n)
            node.destroy_node()
        finally:
            context.try_shutdown()
    except ImportError as exc:  # no rclpy: report the core figures only
        print(f"node path skipped: {exc}")

    core_rate = _rate(core, n)
    offline_rate = _rate(offline, n)
    loop_rate = _rate(loop, n_loop, repeats=2)
    print("virtual_chassis_odom, snake16 (16 modules), single thread, updates per second:")
    print(f"  node code path (JointState -> Odometry):   {node_rate:10.0f}")
    print(f"  core online update (VirtualChassisOdometry): {core_rate:8.0f}")
    print(f"  offline replay (odometry_from_joint_trajectory, T={n}): {offline_rate:8.0f}")
    print(f"  per-module Python loop of the same equations: {loop_rate:8.0f}")
    print(
        f"  ratios vs the loop: node {node_rate / loop_rate:.1f}x, "
        f"core {core_rate / loop_rate:.1f}x, offline {offline_rate / loop_rate:.1f}x"
    )
    target = 5000
    measured = node_rate == node_rate  # NaN without rclpy
    node_text = f"{node_rate:,.0f} updates/s" if measured else "node path not measured (no rclpy)"
    entry = {
        "name": "odometry update, 16-module snake, node code path",
        "measured": f"{node_text} ({node_rate / loop_rate:.1f}x a per-module Python loop; "
        f"offline replay {offline_rate / loop_rate:.0f}x)",
        "aim": f">= {target:,}",
        "values": {
            "node": node_rate,
            "core": core_rate,
            "offline": offline_rate,
            "loop": loop_rate,
        },
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    if node_rate != node_rate:  # NaN: no rclpy here
        print(f"  node path not measured: the {target} updates/s aim is for it")
        return
    verdict = "meets" if node_rate >= target else "MISSES"
    print(f"  node path {verdict} the {target} updates/s aim (1 kHz feedback x 5)")


if __name__ == "__main__":
    main()
