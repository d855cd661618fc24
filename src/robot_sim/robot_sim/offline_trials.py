"""Offline odometry trials in the simulator, as in section 4 of the motion-model paper.

Each gait (rolling, sidewinding, slithering, turn-in-place) is run several times, entered at
different points of its cycle (``run_gait``'s ``start_time``), forward and reversed, for a
few cycles of different lengths. A trial records what a real robot has, at the rates it
has it:

- joint angles at the driver's rate (40 Hz: every 2.5 control periods of 10 ms, so the
  sample times alternate 20 / 30 ms; the stamps are the true times), quantised to the
  AX-12A's 300 deg / 1023 tick resolution;
- optionally an IMU on the head (root link ``link_00``) at the 100 Hz control rate: the
  twins' IMU model (:mod:`robot_sim.imu_model`: a BMI088-class gyro with white noise and a
  residual bias, integrated by an attitude filter from the true initial orientation, roll
  and pitch held to gravity, the heading drifting);

and the ground truth of the paper's Figure 8: the virtual chassis of the true world module
positions (:func:`virtual_chassis_odom.virtual_chassis_frames`), as planar poses.

:func:`trial_plan` lays out the trials and their training / held-out split (the held-out
trials start at other points of the cycle than the training ones), :func:`generate_trials`
runs them (in parallel processes) and :func:`write_trial_bags` writes them as rosbag2 trial
bags. Tuning and scoring are the odometry package's own (``python -m virtual_chassis_odom
tune``, :func:`virtual_chassis_odom.cli.tune_bags`): ``python -m robot_sim.offline_trials
--out DIR`` simulates the trials, writes their bags and runs that tool on them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from gait_planner.serpenoid import SerpenoidGait, preset
from robot_sim.gait_runner import run_gait
from robot_sim.imu_model import ImuSpec, simulate_imu
from robot_sim.snake_sim import SnakeSim
from virtual_chassis_odom import (
    Trial,
    planar_pose_from_frame,
    virtual_chassis_frames,
    write_trial_bag,
)

__all__ = [
    "GAITS",
    "ImuSpec",
    "TrialSpec",
    "generate_trial",
    "generate_trials",
    "main",
    "simulate_imu",
    "split_trials",
    "trial_plan",
    "write_trial_bags",
]

GAITS = ("rolling", "sidewinding", "slithering", "turn_in_place")
JOINT_RATE_HZ = 40.0  # the driver's control_rate_hz (dynamixel_driver/config/snake16.yaml)
AX12_RESOLUTION_RAD = math.radians(300.0 / 1023.0)
DEFAULT_IMU = ImuSpec()  #: the head IMU of the trials (the twins' model)


@dataclass(frozen=True)
class TrialSpec:
    """One trial of the plan.

    Attributes
    ----------
    name : str
        ``<gait>_<nn>``.
    gait_name : str
        A ``gait_planner`` preset.
    start_time : float
        Gait time the trial starts at (s), within the first cycle.
    direction : int
        +1 the gait as preset, -1 reversed (``SerpenoidGait.reversed``).
    duration : float
        Gait time run (s).
    split : str
        ``"train"`` or ``"test"``.
    seed : int
        Seed of this trial's sensor noise.
    frequency : float
        The preset's temporal frequencies times this (``SerpenoidGait.scaled``); offline
        trials only (the planner node runs a preset at its own frequency).
    """

    name: str
    gait_name: str
    start_time: float
    direction: int
    duration: float
    split: str
    seed: int
    frequency: float = 1.0

    def base_gait(self) -> SerpenoidGait:
        """The preset at this trial's frequency and direction, from the start of its cycle."""
        gait = preset(self.gait_name).scaled(frequency=self.frequency)
        return gait if self.direction > 0 else gait.reversed()

    def gait(self) -> SerpenoidGait:
        """The gait as this trial runs it from its start (time 0 = ``start_time`` into the
        preset, or into the reversed preset)."""
        gait = self.base_gait()
        return replace(gait, phase=2.0 * math.pi * self.start_time / gait.period_s)

    def planner_parameters(self) -> dict[str, object]:
        """The gait planner node's ``gait``, ``direction`` and ``phase`` for this trial.

        The node runs the preset's phase backwards for ``direction`` -1, so the reversed
        preset entered ``start_time`` in is the preset at phase ``-2 pi start_time / T``.
        """
        if self.frequency != 1.0:
            raise ValueError(f"{self.name}: the planner node runs presets at their frequency")
        period = preset(self.gait_name).period_s
        phase = self.direction * 2.0 * math.pi * self.start_time / period
        return {"gait": self.gait_name, "direction": int(self.direction), "phase": phase}


def trial_plan(
    n_per_gait: int = 12,
    seed: int = 0,
    cycles: tuple[float, float] = (2.0, 3.5),
    gaits: Sequence[str] = GAITS,
) -> list[TrialSpec]:
    """The trials: per gait ``n_per_gait`` runs, half of them held out.

    The cycle is cut into ``n_per_gait // 2`` slots; each slot gets a start point at a random
    place inside it, run forward and reversed, for a random number of cycles in ``cycles``.
    Even slots are training trials, odd slots held out, so the held-out trials enter the
    cycle at points the training trials did not (the paper ran "24 new trials").

    Parameters
    ----------
    n_per_gait : int
        Trials per gait (even, >= 4).
    seed : int
        Seed of the start points, lengths and sensor noise.
    cycles : (float, float)
        Range of the trial length in gait cycles.
    gaits : sequence of str
        Preset names.

    Returns
    -------
    list of TrialSpec
    """
    if n_per_gait < 4 or n_per_gait % 2:
        raise ValueError(f"n_per_gait must be even and >= 4, got {n_per_gait}")
    rng = np.random.default_rng(seed)
    slots = n_per_gait // 2
    specs = []
    for gait_name in gaits:
        period = preset(gait_name).period_s
        k = 0
        for slot in range(slots):
            frac = (slot + rng.uniform(0.1, 0.9)) / slots
            for direction in (1, -1):
                n_cycles = rng.uniform(*cycles)
                specs.append(
                    TrialSpec(
                        name=f"{gait_name}_{k:02d}",
                        gait_name=gait_name,
                        start_time=round(frac * period, 3),
                        direction=direction,
                        duration=round(n_cycles * period / 0.05) * 0.05,
                        split="train" if slot % 2 == 0 else "test",
                        seed=int(rng.integers(2**31)),
                    )
                )
                k += 1
    return specs


def generate_trial(
    spec: TrialSpec,
    sim: SnakeSim | None = None,
    joint_rate_hz: float = JOINT_RATE_HZ,
    joint_resolution_rad: float = AX12_RESOLUTION_RAD,
    imu: ImuSpec | None = DEFAULT_IMU,
) -> Trial:
    """Run one trial in the simulator.

    Parameters
    ----------
    spec : TrialSpec
    sim : SnakeSim, optional
        Reused if given (it is reset); a new one otherwise.
    joint_rate_hz : float
        Joint-angle sampling rate (Hz), at most the control rate.
    joint_resolution_rad : float
        Quantisation of the joint angles (0 for none).
    imu : ImuSpec or None
        The head IMU's errors; None records no IMU.

    Returns
    -------
    Trial
        ``virtual_chassis_odom.Trial`` with the joint angles, the true chassis poses
        (x, y, yaw unwrapped) and, with ``imu``, ``imu_rotations``.
    """
    sim = SnakeSim() if sim is None else sim
    run = run_gait(sim, spec.base_gait(), spec.duration, start_time=spec.start_time)
    dt = float(run.time[1] - run.time[0])
    step = 1.0 / (joint_rate_hz * dt)
    idx = np.unique(np.round(np.arange(0.0, len(run.time) - 0.5, step)).astype(int))
    q = run.joint_positions[idx]
    if joint_resolution_rad > 0:
        q = np.round(q / joint_resolution_rad) * joint_resolution_rad
    origins, rotations = virtual_chassis_frames(run.module_positions[idx])
    truth = planar_pose_from_frame(origins, rotations)
    truth[:, 2] = np.unwrap(truth[:, 2])
    imu_rot = None
    if imu is not None:
        rng = np.random.default_rng(spec.seed)
        imu_rot = simulate_imu(run.root_quat_xyzw, dt, imu, rng)[0][idx]
    stamps = np.round(run.time[idx] * 1e9).astype(np.int64)
    return Trial(spec.name, spec.gait_name, stamps, q, truth, imu_rot)


_WORKER_SIM: SnakeSim | None = None


def _worker(spec: TrialSpec) -> Trial:
    global _WORKER_SIM
    if _WORKER_SIM is None:
        _WORKER_SIM = SnakeSim()
    return generate_trial(spec, _WORKER_SIM)


def generate_trials(specs: Sequence[TrialSpec], workers: int | None = None) -> list[Trial]:
    """Run all trials, in ``workers`` processes (default: the CPU count, at most 4).

    Returns
    -------
    list of Trial, in the order of ``specs`` (each depends only on its spec).
    """
    workers = min(os.cpu_count() or 1, 4) if workers is None else workers
    if workers <= 1:
        sim = SnakeSim()
        return [generate_trial(s, sim) for s in specs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_worker, specs, chunksize=2))


def split_trials(trials: Sequence[Trial], specs: Sequence[TrialSpec]) -> tuple[list, list]:
    """The training and held-out trials, by their specs' ``split``."""
    split = {s.name: s.split for s in specs}
    train = [t for t in trials if split[t.name] == "train"]
    test = [t for t in trials if split[t.name] == "test"]
    return train, test


def write_trial_bags(
    trials: Sequence[Trial], folder: str | Path, imu_topic: str = "/imu"
) -> dict[str, Path]:
    """Each trial as a rosbag2 trial bag ``folder/<name>`` (``virtual_chassis_odom``'s
    :func:`~virtual_chassis_odom.write_trial_bag`): ``/joint_states``, the ground truth on
    ``/mocap/snake16/pose`` and, if the trial has one, the head IMU's orientation as
    ``sensor_msgs/Imu`` on ``imu_topic`` (frame ``link_00``), all at the joint stamps.

    Returns
    -------
    dict of trial name to bag directory
    """
    from articulated_description import actuated_joint_names

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = actuated_joint_names("snake16")
    out = {}
    for t in trials:
        quats = None
        if t.imu_rotations is not None:
            quats = Rotation.from_matrix(t.imu_rotations).as_quat()
        out[t.name] = write_trial_bag(
            folder / t.name,
            t.stamps_ns,
            names,
            t.joint_positions,
            t.true_poses,
            imu_quats_xyzw=quats,
            imu_topic=imu_topic,
        )
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m robot_sim.offline_trials --out DIR [tune options]``: simulate the trials,
    write their bags to ``DIR/bags``, run ``python -m virtual_chassis_odom tune`` on them
    (training / held-out split of the plan; output, plots, parameter files and ``tune.json``
    in ``DIR``). Options after the known ones go to ``tune`` (e.g. ``--variants paper
    paper+slip friction+slip`` for joints only)."""
    from virtual_chassis_odom.cli import tune_main

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="output directory (must be new)")
    ap.add_argument("--n-per-gait", type=int, default=12, help="trials per gait (even)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None, help="simulation processes")
    args, tune_args = ap.parse_known_args(argv)
    specs = trial_plan(args.n_per_gait, args.seed)
    t0 = time.perf_counter()
    print(f"simulating {len(specs)} trials ...", file=sys.stderr)
    trials = generate_trials(specs, args.workers)
    sim_s = sum(s.duration for s in specs)
    wall = time.perf_counter() - t0
    print(f"  {sim_s:.0f} s of gait in {wall:.1f} s wall", file=sys.stderr)
    bags = write_trial_bags(trials, args.out / "bags")
    n_train = sum(s.split == "train" for s in specs)
    print(
        f"offline trials: {len(specs)} ({n_train} training, {len(specs) - n_train} held out), "
        f"seed {args.seed}, joints at {JOINT_RATE_HZ:g} Hz quantised to "
        f"{math.degrees(AX12_RESOLUTION_RAD):.3f} deg, bags in {args.out / 'bags'}"
    )
    (args.out / "offline_trials.json").write_text(
        json.dumps(
            {"specs": [s.__dict__ for s in specs], "simulated_s": sim_s, "simulation_wall_s": wall},
            indent=1,
        )
    )
    return tune_main(
        [
            "--train",
            *(str(bags[s.name]) for s in specs if s.split == "train"),
            "--test",
            *(str(bags[s.name]) for s in specs if s.split == "test"),
            "--out-dir",
            str(args.out),
            "--json",
            str(args.out / "tune.json"),
            *tune_args,
        ]
    )


if __name__ == "__main__":
    raise SystemExit(main())
