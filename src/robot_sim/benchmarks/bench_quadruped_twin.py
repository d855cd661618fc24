"""Real-time factor of the quadruped's twin (granular RFT), run alone, for each designed gait.

Usage: ``python src/robot_sim/benchmarks/bench_quadruped_twin.py [--cycles C] [--repeats N]``.
For each gait of the planner's gait file it writes the gait's joint goals into the emulated
servos every tick (as the driver would, in ticks, at the twin's 50 Hz), steps the twin
without pacing, and prints simulated seconds per wall second (median and best of the
repeats) and the displacement per cycle, beside the RFT simulation of the ideal gait.
No pty, no NatNet: the physics and the servo binding only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from dynamixel_driver.units import ticks_from_rad
from gait_planner.quadruped_gaits import load_gait_file
from robot_sim.quadruped_twin import QuadrupedTwin
from robot_sim.twin import TwinConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=float, default=2.0, help="gait cycles per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs per gait")
    args = parser.parse_args(argv)
    family, gaits = load_gait_file()
    with tempfile.TemporaryDirectory() as tmp:
        config = TwinConfig.for_robot("quadruped", port_link=str(Path(tmp) / "tty"))
        twin = QuadrupedTwin(config)
        servos = [twin.bus.servo_for_joint(j) for j in twin.sim.joint_names]
        for s in servos:
            s.set("torque_enable", 1)
        dt = twin.control_dt
        steps = round(args.cycles / family.frequency_hz / dt)
        print(
            f"quadruped on poppy seeds (granular RFT): tick {dt * 1e3:.0f} ms, "
            f"{args.cycles:g} cycles at {family.frequency_hz:g} Hz per run, {args.repeats} runs"
        )
        print(f"{'gait':8s} {'RTF median':>10s} {'RTF best':>9s} {'twin m/cycle':>13s} {'RFT':>7s}")
        medians: dict[str, float] = {}
        for name, gait in gaits.items():
            theta = 2 * np.pi * family.frequency_hz * dt * np.arange(steps + 1)
            q = gait.joint_positions(twin.sim.robot, theta)
            rtfs = []
            for _ in range(args.repeats):
                twin.reset(q[0])
                t0 = time.perf_counter()
                for k in range(1, steps + 1):
                    for s, qi in zip(servos, q[k], strict=True):
                        s.goal_position_ticks = ticks_from_rad(float(qi), s.entry)
                    twin.tick()
                rtfs.append(twin.time / (time.perf_counter() - t0))
            ideal = twin.sim.simulate_gait(gait, cycles=args.cycles).displacement_per_cycle_m
            print(
                f"{name:8s} {statistics.median(rtfs):10.2f} {max(rtfs):9.2f} "
                f"{twin.pose[0] / args.cycles:13.4f} {ideal:7.4f}"
            )
            medians[name] = statistics.median(rtfs)
    entry = {
        "name": "quadruped twin on granular RFT, alone",
        "measured": f"{min(medians.values()):.1f}-{max(medians.values()):.1f}x real time",
        "aim": "> 1x",
        "values": {"real_time_factor_median": medians},
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
