"""The quadruped's designed gaits on the granular twin, through the whole stack (demo step 3).

:func:`run_quadruped_trials` starts the quadruped's twin (granular RFT physics, ten emulated
servos on one pty, NatNet) and the driver, the mocap bridge and the gait planner as
processes, and runs each gait (snake-like, lizard-like, optimal) for two cycles from rest:
the planner's trajectories go through the real driver over the real bytes to the emulated
servos, the twin moves the body, the bridge receives its pose over UDP. Each trial is a
bag (joint states, mocap pose, trajectories); the displacement per cycle is measured from
the bag's mocap poses and set beside the design tool's offline RFT simulation
(``displacement_per_cycle_m`` of its JSON) and beside the same RFT simulation run on the
joint angles the driver read back (what separates the stack's effect from the model's).
The plot is the paper's Fig. 5a: forward displacement over the two cycles, per gait.

rclpy is imported only inside :func:`run_quadruped_trials` (:mod:`ros_quadruped_trials`).
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import yaml

from articulated_common import se2
from gait_planner.quadruped_gaits import QuadrupedGait, config_path, load_gait_file
from robot_sim.twin import TwinConfig

__all__ = [
    "GAITS",
    "GAIT_LABELS",
    "analyse_trial",
    "plot_displacement",
    "read_quadruped_bag",
    "run_quadruped_trials",
    "starved_trial",
    "write_gait_file_from_design",
]

GAITS = ("snake", "lizard", "optimal")
GAIT_LABELS = {"snake": "snake-like", "lizard": "lizard-like", "optimal": "optimal"}

# The driver reads the servos at 50 Hz. A trial whose complete joint states came slower than
# this while the gait ran, or with more than MAX_PARTIAL of them partial, had its twin or
# driver starved of CPU by the machine (the stall shows in the twin's servo replies); it is
# run again, once, as an experimenter repeats a trial whose logging hiccupped.
MIN_JOINT_STATE_RATE_HZ = 30.0
MAX_PARTIAL = 0.05
MAX_ATTEMPTS = 2


def starved_trial(data: dict, start_ns: int, stop_ns: int) -> str | None:
    """Why a recorded trial's feedback was too thin to trust, or ``None``."""
    joint_ns = np.asarray(data["joint_ns"])
    running = np.count_nonzero((joint_ns >= start_ns) & (joint_ns <= stop_ns))
    rate = running / max((stop_ns - start_ns) * 1e-9, 1e-9)
    partial = int(data["partial"]) / max(len(joint_ns) + int(data["partial"]), 1)
    if rate < MIN_JOINT_STATE_RATE_HZ:
        return f"complete joint states at {rate:.0f} Hz while the gait ran"
    if partial > MAX_PARTIAL:
        return f"{partial:.0%} of the joint states partial"
    return None


def write_gait_file_from_design(design_json: dict, path: Path) -> Path:
    """A planner gait file with the design JSON's offsets and family (what the CLI writes)."""
    from gait_planner.quadruped_gaits import QuadrupedFamily, save_gait_file

    family = QuadrupedFamily(**{k: float(v) for k, v in design_json["model"]["family"].items()})
    gaits = {
        k: {
            kk: float(design_json[k][kk])
            for kk in ("psi12", "psi13", "psi23", "displacement_per_cycle_m")
            if kk in design_json[k]
        }
        for k in GAITS
        if k in design_json
    }
    save_gait_file(path, family, gaits, "# Written by robot_sim from the design JSON.")
    return path


def _offline_numbers(gait_file: Path) -> dict[str, float]:
    """The ``displacement_per_cycle_m`` a designed gait file carries, per gait (if any)."""
    data = yaml.safe_load(Path(gait_file).read_text()) or {}
    return {
        name: float(g["displacement_per_cycle_m"])
        for name, g in (data.get("gaits") or {}).items()
        if isinstance(g, dict) and "displacement_per_cycle_m" in g
    }


def read_quadruped_bag(
    path: Path, joint_names: Sequence[str], pose_topic: str = "/mocap/quadruped/pose"
) -> dict[str, np.ndarray]:
    """The mocap poses and joint states of a trial bag, on their header stamps, as
    :func:`virtual_chassis_odom.read_trial` reads them (the odometry's checks on every joint
    state; joint states outside the truth's time span left out).

    Returns ``pose_ns`` (P,), ``poses`` (P, 3: x, y, yaw unwrapped), ``joint_ns`` (J,),
    ``q`` (J, n) and ``partial`` (how many joint states lacked some joints). The driver
    publishes only the servos that answered in a cycle; such partial samples are left out
    (``max_joint_age_s`` 0: no joint is held, as the odometry node would; holding the
    missing joints' last values would bend the path in shape space that the RFT integrates,
    leaving them out interpolates it instead).
    """
    from virtual_chassis_odom import read_trial
    from virtual_chassis_odom.joint_input import JointInput

    gate = JointInput(joint_names, max_joint_age_s=0.0)
    bag = read_trial(path, joint_names, pose_topic=pose_topic, joint_input=gate)
    return {
        "pose_ns": bag.truth_ns,
        "poses": bag.truth_poses,
        "joint_ns": bag.trial.stamps_ns,
        "q": bag.trial.joint_positions,
        "partial": np.int64(
            bag.dropped.get("stale_joint", 0) + bag.dropped.get("missing_joint", 0)
        ),
    }


def analyse_trial(
    data: dict[str, np.ndarray],
    start_ns: int,
    stop_ns: int,
    frequency_hz: float,
    sim=None,
    resample_dt_s: float = 0.005,
) -> dict:
    """Displacement of one recorded trial.

    Parameters
    ----------
    data : :func:`read_quadruped_bag` of the trial.
    start_ns, stop_ns : when the planner started and stopped the gait (ROS clock).
    frequency_hz : the gait's frequency.
    sim : QuadrupedRFTSimulation for the offline check on the recorded joints (optional).
    resample_dt_s : the joint path between the read-back samples is integrated this finely.

    Returns
    -------
    dict: ``cycles`` (run by the planner), the rest poses before the start and at the end,
    the total and per-cycle forward displacement in the start frame, lateral offset, heading
    change, the displacement curve (cycles, metres) and, with ``sim``, the RFT simulation of
    the joint trajectory the driver read back.
    """
    t, poses = data["pose_ns"], data["poses"]
    before = np.flatnonzero(t <= start_ns)
    i0 = int(before[-1]) if len(before) else 0
    p0, p1 = poses[i0], poses[-1]
    rel = se2.relative(p0, poses[i0:])
    cycles = (stop_ns - start_ns) * 1e-9 * frequency_hz
    out = {
        "cycles": float(cycles),
        "start_pose": [float(v) for v in p0],
        "end_pose": [float(v) for v in p1],
        "total_displacement_m": float(rel[-1, 0]),
        "displacement_per_cycle_m": float(rel[-1, 0] / cycles),
        "lateral_m": float(rel[-1, 1]),
        "heading_change_deg": float(np.degrees(rel[-1, 2])),
        "mocap_poses": len(t),
        "joint_states_complete": len(data["joint_ns"]),
        "joint_states_partial": int(data["partial"]),
        "curve_cycles": ((t[i0:] - start_ns) * 1e-9 * frequency_hz).tolist(),
        "curve_m": rel[:, 0].tolist(),
    }
    if sim is not None:
        jt, q = data["joint_ns"], data["q"]
        ts = (jt - jt[0]) * 1e-9
        keep = np.concatenate([[True], np.diff(ts) > 0.0])  # repeated stamps: no interval
        ts, q = ts[keep], q[keep]
        # Along the straight path between samples, finely: an interval's contact is judged at
        # its midpoint, and a long one across a foot touch-down would lose that stance.
        fine = np.arange(0.0, ts[-1], resample_dt_s)
        fine = np.append(fine, ts[-1]) if fine[-1] < ts[-1] else fine
        qf = np.column_stack([np.interp(fine, ts, q[:, j]) for j in range(q.shape[1])])
        tr = sim.simulate(fine, qf)
        out["rft_on_recorded_joints_per_cycle_m"] = float(tr.displacement[0] / cycles)
    return out


def plot_displacement(
    results: dict[str, dict], offline: dict[str, tuple[np.ndarray, np.ndarray]], path: Path
) -> Path:
    """Fig. 5a style: forward displacement (cm) against gait cycles, per gait.

    ``results``: :func:`analyse_trial` per gait (mocap through the bridge, solid);
    ``offline``: per gait (cycles, metres) of the RFT simulation of the gait (dashed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"snake": "tab:green", "lizard": "tab:orange", "optimal": "tab:blue"}
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, r in results.items():
        c = colours.get(name)
        label = GAIT_LABELS.get(name, name)
        ax.plot(
            r["curve_cycles"],
            np.asarray(r["curve_m"]) * 100,
            color=c,
            lw=2,
            label=f"{label}: twin via driver + mocap, {r['displacement_per_cycle_m'] * 100:.1f} "
            "cm/cycle",
        )
        if name in offline:
            x, d = offline[name]
            ax.plot(x, d * 100, color=c, ls="--", lw=1, label=f"{label}: RFT simulation (offline)")
    ax.set_xlabel("gait cycles since the planner started")
    ax.set_ylabel("forward displacement (cm)")
    ax.set_title("Quadruped on poppy seeds: displacement over two cycles")
    ax.set_xlim(left=-0.1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_quadruped_trials(
    design_json: dict | None,
    out: Path,
    say: Callable[[str], None] = print,
    *,
    gait_file: Path | None = None,
    gaits: Sequence[str] = GAITS,
    cycles: float = 2.0,
    twin_config: TwinConfig | None = None,
    stack_timeout_s: float = 60.0,
) -> dict:
    """Run the designed gaits on the quadruped's twin through the whole stack.

    Parameters
    ----------
    design_json : the design CLI's JSON (``python -m gait_planner design --json``), for its
        offline ``displacement_per_cycle_m``; ``None``: the numbers in the gait file.
    out : directory for the bags (``quadruped_bags/<gait>``), node logs
        (``quadruped_logs/``) and the plot (``quadruped_displacement.png``).
    say : progress messages.
    gait_file : the planner's gait file (the design CLI writes ``quadruped_gaits.yaml``
        beside its JSON). Default: written into ``out`` from ``design_json`` (the same
        offsets), or the planner's own ``config/quadruped_gaits.yaml`` without one.
    gaits, cycles : which gaits, and how many cycles each runs from rest.
    twin_config : the twin's settings (default ``TwinConfig.for_robot("quadruped")``); its
        NatNet transport and ports are given to the bridge.

    Returns
    -------
    dict: ``gaits`` (per gait: ``displacement_per_cycle_m`` measured from the mocap pose
    through the bridge, ``design_displacement_per_cycle_m`` of the design's offline RFT
    simulation, ``rft_on_recorded_joints_per_cycle_m``, ``cycles``, displacements, message
    counts, bag), ``figure`` (file name in ``out``), ``gait_file``, ``twin`` (real-time
    statistics), ``wall_time_s``.
    """
    from articulated_description import actuated_joint_names
    from gait_planner.rft_simulation import QuadrupedRFTSimulation
    from robot_sim.ros_quadruped_trials import QuadrupedTrialRunner
    from robot_sim.stack import Stack, bridge_params, quadruped_stack
    from robot_sim.twin_process import TwinProcess

    t_wall = time.monotonic()
    out = Path(out)
    bags, logs = out / "quadruped_bags", out / "quadruped_logs"
    bags.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)
    if gait_file is None:
        if design_json is not None:
            gait_file = write_gait_file_from_design(design_json, out / "quadruped_gaits.yaml")
        else:
            gait_file = config_path("quadruped_gaits.yaml")
    gait_file = Path(gait_file).resolve()
    family, designed = load_gait_file(gait_file)
    missing = [g for g in gaits if g not in designed]
    if missing:
        raise ValueError(f"{gait_file} has no gait {', '.join(missing)}")
    if design_json is not None:
        offline_numbers = {
            g: float(design_json[g]["displacement_per_cycle_m"]) for g in gaits if g in design_json
        }
        for g in gaits:
            if g in design_json and not math.isclose(
                designed[g].psi12, float(design_json[g]["psi12"]), abs_tol=1e-9
            ):
                say(f"quadruped: warning: {gait_file} and the design JSON differ for {g}")
    else:
        offline_numbers = _offline_numbers(gait_file)
    config = twin_config or TwinConfig.for_robot("quadruped")
    bridge = bridge_params(config)
    sim = QuadrupedRFTSimulation()
    names = actuated_joint_names("quadruped")
    if list(names) != list(sim.joint_names):
        raise ValueError("the description and the RFT model disagree on the joints")
    period_s = 1.0 / family.frequency_hz
    pose_topic = f"/mocap/{config.body_name}/pose"

    results: dict[str, dict] = {}
    offline_curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    say(
        "quadruped: starting its twin (granular RFT on poppy seeds, the servos of "
        f"{config.servo_map_file or 'its servo map'} on one pty, NatNet rigid body "
        f"{config.body_name!r})"
    )
    with TwinProcess(config, log_path=str(logs / "twin.log")) as twin:
        say(f"quadruped: starting driver, mocap bridge, gait planner (servo port {twin.port_name})")
        lockstep = config.clock == "lockstep"
        specs = quadruped_stack(
            twin.port_name,
            str(gait_file),
            bridge,
            sim_time=lockstep,
            servo_map_file=config.servo_map_file,
        )
        with Stack(specs, logs) as stack:
            runner = QuadrupedTrialRunner(
                names, body=config.body_name, twin=twin if lockstep else None
            )
            try:
                runner.wait_for_stack(timeout_s=stack_timeout_s)
                say(f"quadruped: stack up, /joint_states and {pose_topic} flowing")
                for name in gaits:
                    gait: QuadrupedGait = designed[name]
                    q0 = gait.joint_positions(sim.robot, np.array([0.0]))[0]
                    # a starved trial is run again on the wall clock; in lockstep a busy
                    # machine only slows the run down
                    for attempt in range(1, 1 + (1 if lockstep else MAX_ATTEMPTS)):
                        if (bags / name).exists():  # a re-run replaces the earlier bag
                            shutil.rmtree(bags / name)
                        rec = runner.run_gait(twin, name, q0, bags / name, cycles * period_s)
                        stack.check()
                        data = read_quadruped_bag(rec.bag, names, pose_topic)
                        thin = starved_trial(data, rec.start_ns, rec.stop_ns)
                        if thin is None:
                            break
                        say(
                            f"quadruped {GAIT_LABELS[name]}: {thin} (the machine stalled); "
                            + (
                                "running it again"
                                if attempt < MAX_ATTEMPTS and not lockstep
                                else "keeping it"
                            )
                        )
                    r = analyse_trial(
                        data,
                        rec.start_ns,
                        rec.stop_ns,
                        family.frequency_hz,
                        sim,
                    )
                    r["design_displacement_per_cycle_m"] = offline_numbers.get(name, math.nan)
                    r["messages"] = rec.counts
                    r["attempts"] = attempt
                    r["bag"] = str(rec.bag)
                    results[name] = r
                    sim_tr = sim.simulate_gait(gait, cycles=cycles)
                    offline_curves[name] = (
                        sim_tr.t * family.frequency_hz,
                        se2.relative(sim_tr.poses[0], sim_tr.poses)[:, 0],
                    )
                    say(
                        f"quadruped {GAIT_LABELS[name]}: {r['cycles']:.3f} cycles, "
                        f"{r['displacement_per_cycle_m'] * 100:.2f} cm/cycle from the mocap pose "
                        f"(design's RFT simulation "
                        f"{r['design_displacement_per_cycle_m'] * 100:.2f}; RFT on the "
                        f"read-back joints {r['rft_on_recorded_joints_per_cycle_m'] * 100:.2f}), "
                        f"{rec.counts['/joint_states']} joint states "
                        f"({r['joint_states_partial']} partial), "
                        f"{rec.counts[pose_topic]} mocap poses"
                    )
                stats = twin.stats()
            finally:
                runner.close()
    figure = plot_displacement(results, offline_curves, out / "quadruped_displacement.png")
    say(f"quadruped: plot {figure}")
    for r in results.values():  # the curves are in the plot; keep the JSON small
        r.pop("curve_cycles")
        r.pop("curve_m")
    return {
        "gaits": results,
        "figure": figure.name,
        "gait_file": str(gait_file),
        "cycles_per_trial": float(cycles),
        "frequency_hz": float(family.frequency_hz),
        "twin": stats,
        "twin_config": asdict(config),
        "wall_time_s": time.monotonic() - t_wall,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m robot_sim.quadruped_trials``: the trials alone, a table on stdout."""
    import argparse
    import json

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/quadruped_trials"))
    parser.add_argument("--design-json", type=Path, help="the design CLI's JSON")
    parser.add_argument("--gait-file", type=Path, help="default: see run_quadruped_trials")
    parser.add_argument("--gaits", nargs="+", default=list(GAITS), choices=list(GAITS))
    parser.add_argument("--cycles", type=float, default=2.0)
    args = parser.parse_args(argv)
    t0 = time.monotonic()

    def say(text: str) -> None:
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    design = json.loads(args.design_json.read_text()) if args.design_json else None
    gait_file = args.gait_file
    if gait_file is None and args.design_json is not None:
        beside = args.design_json.with_name("quadruped_gaits.yaml")
        gait_file = beside if beside.is_file() else None
    result = run_quadruped_trials(
        design, args.out, say, gait_file=gait_file, gaits=args.gaits, cycles=args.cycles
    )
    print(
        f"{'gait':12s} {'stack cm/cycle':>14s} {'design RFT':>10s} {'RFT read-back':>13s} "
        f"{'cycles':>6s} {'lateral cm':>10s} {'heading deg':>11s} {'partial':>9s}"
    )
    for name, r in result["gaits"].items():
        print(
            f"{GAIT_LABELS[name]:12s} {r['displacement_per_cycle_m'] * 100:14.2f} "
            f"{r['design_displacement_per_cycle_m'] * 100:10.2f} "
            f"{r['rft_on_recorded_joints_per_cycle_m'] * 100:13.2f} {r['cycles']:6.3f} "
            f"{r['lateral_m'] * 100:10.2f} {r['heading_change_deg']:11.2f} "
            f"{r['joint_states_partial']:4d}/{r['messages']['/joint_states']:<4d}"
        )
    tw = result["twin"]
    print(
        f"twin: real-time factor {tw['real_time_factor']:.3f}, busy {tw['busy_fraction']:.2f}, "
        f"{tw['overruns']} overruns; wall time {result['wall_time_s']:.1f} s; "
        f"plot {args.out / result['figure']}"
    )
    (args.out / "quadruped_trials.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
