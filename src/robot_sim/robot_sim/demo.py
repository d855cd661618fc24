"""The main job (``make demo``): the whole stack on the simulated robots, scored.

1. The snake: the digital twin (MuJoCo, servos on a pty, NatNet) and the stack's nodes as
   separate processes over real DDS (driver, odometry, mocap bridge, gait planner). Each
   gait runs several times from different phases and in both directions (the motion-model
   paper's section 4); each trial is a rosbag2 file of joint states, odometry and ground
   truth.
2. The odometry is tuned on the training trials and scored on the held-out ones with the
   paper's metrics (Tables 2 to 4) and APE/RPE, for the paper's model and for the
   improvements kept behind parameters.
3. The quadruped: the hierarchical gait design (``python -m gait_planner design``), and
   the snake-like, lizard-like and optimal gaits on its twin (granular RFT physics)
   through the driver, the planner and the mocap bridge; its odometry tuned on those
   trials, each gait held out in turn (:mod:`robot_sim.quadruped_odometry`); the optimal
   gait once more on X-series servos (``--quadruped-servo-map``).
4. The quadruped's failure trial (:mod:`robot_sim.failure_trial`): a servo made to fail
   mid-walk, the planner's detection, re-design and switch; displacement per cycle before,
   after with the old gait and after the re-design, beside the planner's predictions.
5. ``results/demo/report.md`` and ``report.json`` with the plots beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from articulated_description import actuated_joint_names
from gait_planner.serpenoid import joint_angles
from robot_sim.errors import SimError
from robot_sim.offline_trials import GAITS, TrialSpec, trial_plan
from robot_sim.quadruped_odometry import score_quadruped_odometry
from robot_sim.report import cpu_share, cpu_times, score_snake_trials, write_report
from robot_sim.stack import Stack, snake_stack
from robot_sim.twin import TwinConfig
from robot_sim.twin_process import TwinProcess

if TYPE_CHECKING:
    from robot_sim.ros_trials import RecordedGait  # rclpy: imported only when trials run

__all__ = ["main"]


class Progress:
    """Progress lines stamped with the time since the start, on stdout."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"[{time.monotonic() - self.t0:6.1f} s] {text}", flush=True)


# Least message rates (Hz) a trial's bag must show, else the trial is run again: a real
# experimenter would also repeat a trial whose motion capture dropped out.
MIN_RATES_HZ = {"/joint_states": 10.0, "/odom": 10.0, "/mocap/snake16/pose": 30.0}
MAX_ATTEMPTS = 2
#: the quadruped's X-series servo map (dynamixel_driver's config/): its optimal gait runs on it
XSERIES_MAP = "quadruped_xm430_servo_map.yaml"
TRIAL_LEAD_S = 0.1  # s of the robot at rest in each trial's bag before the gait starts


def short_topics(counts: dict[str, int], duration_s: float) -> list[str]:
    """Recorded topics with fewer messages than :data:`MIN_RATES_HZ` asks for."""
    return [t for t, rate in MIN_RATES_HZ.items() if counts.get(t, 0) < rate * duration_s]


def run_trial(runner, twin: TwinProcess, spec: TrialSpec, bag: Path) -> RecordedGait:
    """One trial on the running stack, recorded to ``bag``.

    The planner, stopped, is given the trial's gait and phase and moves the robot once to its
    first shape (a ramp from the measured pose); the robot is put back at the start
    in that shape (the twin's reset, standing in for the experimenter's hands); the
    odometry is zeroed; recording starts with the robot at rest (``TRIAL_LEAD_S``); the
    planner runs the gait for the trial's duration and stops.
    """
    if bag.exists():  # a repeated trial starts a fresh bag
        shutil.rmtree(bag)
    runner.trigger("stop")
    runner.set_planner(**spec.planner_parameters())
    runner.spin_for(0.8)
    twin.reset(joint_angles(spec.gait(), 0.0))
    runner.spin_for(0.4)
    runner.trigger("reset_odom")
    return runner.record_gait(bag, spec.duration, lead_s=TRIAL_LEAD_S)


def run_snake_trials(
    plan: list[TrialSpec], out: Path, say: Progress, config: TwinConfig | None = None
) -> dict:
    """Run every trial of ``plan`` on the twin (``config``, default the snake's lockstep
    twin) through the whole stack; bag per trial."""
    config = config or TwinConfig.for_robot("snake16")
    from robot_sim.ros_trials import TrialRunner  # rclpy only when trials run

    bags, logs = out / "bags", out / "logs"
    bags.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)
    names = actuated_joint_names("snake16")
    rate = config.real_time_factor
    pacing = "as fast as it goes" if math.isinf(rate) else f"at most {rate:g}x real time"
    info: dict = {"clock": config.clock, "pacing": pacing, "trials": []}
    t_wall = time.monotonic()
    say("starting the snake's digital twin (MuJoCo, 16 emulated AX-12A, NatNet 4.1 at 120 Hz)")
    with TwinProcess(config, log_path=str(logs / "twin.log")) as twin:
        say(f"starting driver, odometry, mocap bridge, gait planner (servo port {twin.port_name})")
        lockstep = config.clock == "lockstep"
        with Stack(snake_stack(twin.port_name, sim_time=lockstep), logs) as stack:
            runner = TrialRunner(names, twin=twin if lockstep else None)
            try:
                runner.wait_for_stack(timeout_s=90.0)
                say("stack up: /joint_states, /odom and /mocap/snake16/pose are flowing")
                for i, spec in enumerate(plan, start=1):
                    counts, attempts = {}, 0
                    # too few messages: run again on the wall clock; lockstep does not starve
                    while attempts < (1 if lockstep else MAX_ATTEMPTS):
                        attempts += 1
                        counts = run_trial(runner, twin, spec, bags / spec.name).counts
                        stack.check()
                        short = short_topics(counts, spec.duration)
                        if not short:
                            break
                        say(
                            f"trial {spec.name}: too few messages on {', '.join(short)}; "
                            f"{'running it again' if attempts < MAX_ATTEMPTS else 'giving up'}"
                        )
                    if short:
                        raise SimError(
                            f"trial {spec.name}: no data on {', '.join(short)}; "
                            f"see the node logs in {logs}"
                        )
                    info["trials"].append(
                        {
                            "name": spec.name,
                            "messages": counts,
                            "attempts": attempts,
                            "truth_end": twin.truth(),
                            "twin": twin.stats(),  # pacing during this trial
                        }
                    )
                    say(
                        f"trial {i}/{len(plan)} {spec.name} ({spec.split}): from "
                        f"{spec.start_time:.2f} s into the cycle, direction {spec.direction:+d}, "
                        f"{spec.duration:.1f} s, "
                        f"{counts['/joint_states']} joint states, {counts['/odom']} odometry, "
                        f"{counts['/mocap/snake16/pose']} mocap poses"
                    )
                stats = twin.stats()
                info["trials_wall_s"] = round(time.monotonic() - t_wall, 1)
                info["simulated_s"] = round(stats["clock_s"], 3)
                info["lockstep_grace_steps"] = stats["lockstep_grace_steps"]
                for part, seconds in stats["lockstep_wall_s"].items():  # where the time went
                    info[f"lockstep_wall_s_{part}"] = seconds
            finally:
                runner.close()
    return info


def start_quadruped_design(out: Path, say: Progress, grid: int) -> subprocess.Popen:
    """The gait planner's hierarchical design, as a user runs it (its CLI), started in the
    background: it is CPU-bound and needs nothing from the snake's trials, so it runs in the
    CPU time the lockstep chain leaves idle (the chain waits on hand-offs more than it
    computes, and its processes run at a lower niceness: :mod:`robot_sim.priority`). At
    niceness 19 instead, two CPU hogs beside the demo starved it for minutes.
    :func:`finish_quadruped_design` waits for it."""
    design_dir = out / "quadruped"
    design_dir.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        "-m",
        "gait_planner",
        "design",
        "--robot",
        "quadruped",
        "--json",
        str(design_dir / "design.json"),
        "--plots",
        str(design_dir),
        "--grid",
        str(grid),
    ]
    say("quadruped, in the background: " + " ".join(cmd[1:]))
    with (design_dir / "design.log").open("w") as log:  # the child keeps its own copy
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)


def finish_quadruped_design(proc: subprocess.Popen, out: Path, say: Progress) -> dict:
    """Wait for :func:`start_quadruped_design`'s design; its result (``design.json``)."""
    design_dir = out / "quadruped"
    if proc.wait() != 0:
        raise SimError(f"the quadruped's design failed: see {design_dir / 'design.log'}")
    say(f"quadruped design done (its output: {design_dir / 'design.log'})")
    return json.loads((design_dir / "design.json").read_text())


def record_fixture(path: Path, say: Progress, clock: dict | None = None) -> int:
    """One sidewinding cycle through the whole stack, kept as a bag at ``path``."""
    import tempfile

    spec = TrialSpec("sidewinding_replay", "sidewinding", 0.0, 1, 2.0, "test", 0)
    with tempfile.TemporaryDirectory() as tmp:
        run_snake_trials([spec], Path(tmp), say, TwinConfig.for_robot("snake16", **(clock or {})))
        if path.exists():
            shutil.rmtree(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(Path(tmp) / "bags" / spec.name), str(path))
    say(f"fixture bag: {path}")
    return 0


#: the demo's stages run on a twin: report key, and where its simulated and wall seconds are
SPEED_STAGES = {
    "snake trials": ("run", ("simulated_s",), ("trials_wall_s",)),
    "quadruped trials": ("quadruped_trials", ("twin", "clock_s"), ("wall_time_s",)),
    "quadruped, X-series servo map": (
        "quadruped_trials_servo_map",
        ("twin", "clock_s"),
        ("wall_time_s",),
    ),
    "quadruped failure trial": ("quadruped_failure", ("twin", "clock_s"), ("wall_time_s",)),
}


def demo_speed(results: dict) -> dict[str, dict[str, float]]:
    """How much faster than real time each stage on a twin ran: its simulated seconds (the
    twin's lockstep clock) against its wall seconds (the quadruped's with its stack's start),
    and of all of them together; a stage that did not run is left out."""
    rows: dict[str, dict[str, float]] = {}
    for stage, (key, sim_path, wall_path) in SPEED_STAGES.items():
        entry = results.get(key)
        if not isinstance(entry, dict):
            continue
        sim, wall = entry, entry
        for part in sim_path:
            sim = sim.get(part, {}) if isinstance(sim, dict) else {}
        for part in wall_path:
            wall = wall.get(part, {}) if isinstance(wall, dict) else {}
        if isinstance(sim, int | float) and isinstance(wall, int | float) and wall > 0:
            rows[stage] = {"simulated_s": float(sim), "wall_s": float(wall)}
    if rows:
        rows["all of them"] = {
            "simulated_s": sum(r["simulated_s"] for r in rows.values()),
            "wall_s": sum(r["wall_s"] for r in rows.values()),
        }
    for r in rows.values():
        r["x_real_time"] = r["simulated_s"] / r["wall_s"]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/demo"))
    parser.add_argument("--trials-per-gait", type=int, default=8, help="even, >= 4; half held out")
    parser.add_argument(
        "--cycles", type=float, nargs=2, default=(1.5, 2.5), help="range of cycles per trial"
    )
    parser.add_argument("--seed", type=int, default=0, help="start points and lengths")
    parser.add_argument("--gaits", nargs="+", default=list(GAITS), choices=list(GAITS))
    parser.add_argument("--grid", type=int, default=32, help="torus grid of the quadruped design")
    parser.add_argument("--skip-snake", action="store_true")
    parser.add_argument("--skip-quadruped", action="store_true")
    parser.add_argument(
        "--skip-failure-trial",
        action="store_true",
        help="no quadruped failure trial (a servo failing mid-walk) after its gaits",
    )
    parser.add_argument(
        "--real-time",
        action="store_true",
        help="pace the lockstep twins to the wall clock, to watch them live (default: as "
        "fast as the machine allows)",
    )
    parser.add_argument(
        "--wall-clock",
        action="store_true",
        help="no simulated time: the twins run free in wall-clock time and the nodes keep "
        "the system clock (results then depend on the machine's load)",
    )
    parser.add_argument(
        "--quadruped-servo-map",
        metavar="FILE",
        default=XSERIES_MAP,
        help="run the quadruped's optimal gait once more with the twin and the driver on this "
        f"servo map, reported beside the default map's (default {XSERIES_MAP}: X-series "
        "servos, read through Indirect Data in one Fast Sync Read; '' for none)",
    )
    parser.add_argument(
        "--record-fixture",
        type=Path,
        metavar="BAG",
        help="record one short sidewinding trial to BAG and stop (the test/ replay fixture)",
    )
    args = parser.parse_args(argv)
    cpu_at_start = cpu_times()
    say = Progress()
    clock = {"clock": "wall", "real_time_factor": 1.0} if args.wall_clock else {}
    if args.real_time and not args.wall_clock:
        clock["real_time_factor"] = 1.0
    if args.record_fixture:
        return record_fixture(args.record_fixture, say, clock)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    plan = trial_plan(args.trials_per_gait, args.seed, tuple(args.cycles), tuple(args.gaits))
    total_s = sum(s.duration for s in plan)
    say(
        f"{len(plan)} snake trials ({args.trials_per_gait} per gait, half held out), "
        f"{total_s:.0f} s of gait "
        + ("in wall-clock time" if args.wall_clock else "in simulated time (lockstep)")
        + ", then tuning, then the quadruped design"
    )
    results: dict = {"plan": [s.name for s in plan]}
    design = None if args.skip_quadruped else start_quadruped_design(out, say, args.grid)
    scoring = None
    try:
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
            if not args.skip_snake:
                snake = TwinConfig.for_robot("snake16", **clock)
                results["run"] = run_snake_trials(plan, out, say, snake)
                say("scoring the odometry in the background: tuned on training trials, held out")
                scoring = pool.submit(score_snake_trials, plan, out / "bags", out, say)
            if design is not None:
                from robot_sim.quadruped_trials import run_quadruped_trials

                results["gait_design"] = finish_quadruped_design(design, out, say)
                say("quadruped: the designed gaits on its twin (granular RFT) through the stack")
                results["quadruped_trials"] = run_quadruped_trials(
                    results["gait_design"],
                    out,
                    say,
                    gait_file=out / "quadruped" / "quadruped_gaits.yaml",
                    twin_config=TwinConfig.for_robot("quadruped", **clock),
                )
                say("quadruped: its odometry tuned on these trials, each gait held out in turn")
                results["quadruped_odometry"] = score_quadruped_odometry(
                    {g: out / "quadruped_bags" / g for g in results["quadruped_trials"]["gaits"]},
                    out / "quadruped",
                    say,
                )
                if args.quadruped_servo_map:
                    variant = args.quadruped_servo_map
                    say(f"quadruped: the optimal gait with the servos of {variant}")
                    results["quadruped_trials_servo_map"] = {
                        "servo_map_file": variant,
                        **run_quadruped_trials(
                            results["gait_design"],
                            out / f"quadruped_{Path(variant).stem}",
                            say,
                            gait_file=out / "quadruped" / "quadruped_gaits.yaml",
                            gaits=("optimal",),
                            twin_config=TwinConfig.for_robot(
                                "quadruped", servo_map_file=variant, **clock
                            ),
                        ),
                    }
                if args.skip_failure_trial or args.wall_clock:
                    say(
                        "quadruped failure trial: skipped"
                        + (
                            " (it needs the lockstep clock)"
                            if args.wall_clock and not args.skip_failure_trial
                            else ""
                        )
                    )
                else:
                    from robot_sim.failure_trial import REPORT_KEY, run_failure_trial

                    say("quadruped: a servo fails mid-walk (the failure trial)")
                    results[REPORT_KEY] = run_failure_trial(
                        out,
                        say,
                        gait_file=out / "quadruped" / "quadruped_gaits.yaml",
                        twin_config=TwinConfig.for_robot("quadruped", **clock),
                    )
            if scoring is not None:
                results["odometry"] = scoring.result()
    finally:  # a failure on the way: do not leave the design running
        if design is not None and design.poll() is None:
            design.kill()
            design.wait()
    results["speed"] = demo_speed(results)
    results.setdefault("run", {}).update(cpu_share(cpu_at_start, cpu_times()))
    report = write_report(results, out)
    say(f"report: {report} (and {out / 'report.json'})")
    for stage, row in results["speed"].items():
        print(
            f"speed: {stage}: {row['simulated_s']:.1f} s simulated in {row['wall_s']:.1f} s of "
            f"wall time, {row['x_real_time']:.2f}x real time"
        )
    summary = results.get("odometry", {}).get("summary_lines", [])
    for line in summary:
        print(line)
    if "gait_design" in results:
        measured = results.get("quadruped_trials", {}).get("gaits", {})
        on_map = results.get("quadruped_trials_servo_map", {}).get("gaits", {})
        for key in ("snake", "lizard", "optimal"):
            g = results["gait_design"][key]
            through = measured.get(key, {}).get("displacement_per_cycle_m", math.nan)
            print(
                f"quadruped {key:8s} psi12/13/23 = {g['psi12'] / math.pi:.2f}, "
                f"{g['psi13'] / math.pi:.2f}, {g['psi23'] / math.pi:.2f} pi; "
                f"{g['displacement_per_cycle_m'] * 100:.2f} cm/cycle (design, RFT offline), "
                f"{through * 100:.2f} cm/cycle (twin, through the stack)"
                + (
                    f", {on_map[key]['displacement_per_cycle_m'] * 100:.2f} cm/cycle "
                    f"(twin on {args.quadruped_servo_map})"
                    if key in on_map
                    else ""
                )
            )
    if "quadruped_failure" in results:
        from robot_sim.failure_trial import print_table

        r = results["quadruped_failure"]
        print_table(r)
        print(
            f"quadruped failure trial: {r['simulated_s']:.1f} s simulated, "
            f"{r['wall_time_s']:.1f} s wall time (its stack's start included)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
