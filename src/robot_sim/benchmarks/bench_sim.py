"""Real-time factor of the snake's MuJoCo simulation, run alone, for each gait preset.

Usage: ``python src/robot_sim/benchmarks/bench_sim.py [--seconds S] [--repeats N]`` (``make
bench`` runs it). For each gait it runs ``SnakeSim`` open-loop (goals every 10 ms, as the
driver would send them, physics at 2 ms), and prints simulated seconds per wall second
(median of the repeats, and the best), then the gait's motion per cycle in the body frame
(x toward the head, y left; cycles 2.. of the run), forward and reversed.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics

from gait_planner.serpenoid import preset
from robot_sim import CycleMotion, RealTimePacer, SnakeSim, cycle_motion, run_gait

GAITS = ("rolling", "sidewinding", "slithering", "turn_in_place")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="gait time per run (s)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per gait")
    args = parser.parse_args(argv)

    sim = SnakeSim()
    print(
        f"snake16 on MuJoCo: timestep {sim.timestep * 1e3:.0f} ms, control "
        f"{sim.control_dt * 1e3:.0f} ms, {args.seconds:.0f} s of gait per run, {args.repeats} runs"
    )
    print(f"{'gait':14s} {'RTF median':>10s} {'RTF best':>9s}   per cycle (fwd | reversed)")
    total_sim = total_wall = 0.0
    for name in GAITS:
        gait = preset(name)
        rtfs, motion = [], None
        for _ in range(args.repeats):
            run = run_gait(sim, gait, args.seconds, sample_dt=0.1)
            rtfs.append(run.real_time_factor)
            total_sim += run.time[-1]
            total_wall += run.wall_time_s
            motion = motion or cycle_motion(run)
        rev = cycle_motion(run_gait(sim, gait.reversed(), args.seconds, sample_dt=0.1))

        def fmt(m: CycleMotion) -> str:
            return (
                f"x {m.forward_m * 100:+6.1f} cm, y {m.left_m * 100:+6.1f} cm, "
                f"yaw {math.degrees(m.yaw_rad):+6.1f} deg"
            )

        print(
            f"{name:14s} {statistics.median(rtfs):10.1f} {max(rtfs):9.1f}   "
            f"{fmt(motion)} | {fmt(rev)}   (period {gait.period_s:.1f} s)"
        )
    print(f"all gaits: {total_sim / total_wall:.1f} simulated s per wall s")

    # Lock-step with the wall clock: sidewinding paced at 1x for a few seconds, to show the
    # headroom (share of wall time spent simulating rather than sleeping).
    from gait_planner.serpenoid import joint_angles

    gait = preset("sidewinding")
    sim.reset(joint_angles(gait, 0.0))
    pacer = RealTimePacer(rate=1.0)
    pacer.start(sim.time)
    steps = round(sim.control_dt / sim.timestep)
    while sim.time < 3.0:
        sim.set_joint_targets(joint_angles(gait, sim.time + sim.control_dt))
        sim.step(steps)
        pacer.wait(sim.time)
    print(
        f"paced at 1x (3 s of sidewinding): achieved {pacer.real_time_factor:.3f} simulated s"
        f" per wall s, busy {100 * pacer.busy_fraction:.0f} % of the wall time,"
        f" {pacer.overruns} overruns"
    )
    entry = {
        "name": "snake on MuJoCo, alone",
        "measured": f"{total_sim / total_wall:.0f}x real time over the four gaits; "
        f"{pacer.real_time_factor:.3f}x when paced",
        "aim": "> 1x",
        "values": {"real_time_factor": total_sim / total_wall, "paced": pacer.real_time_factor},
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
