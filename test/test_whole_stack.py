"""The whole stack over real DDS for a few seconds, on the simulated snake.

The digital twin (MuJoCo, 16 emulated AX-12A on a pty, NatNet ground truth) in its own
process, in lockstep: it publishes ``/clock`` and steps one driver period once the driver
has read every servo; driver, odometry, mocap bridge and gait planner as separate processes
from their installed executables, all on ``use_sim_time``. A sidewinding trial: every
``/joint_states`` message complete and exactly one control period apart in simulated time,
the joints read back follow the gait, one odometry message per joint state, mocap at 120 Hz
of simulated time, and the odometry agrees with the ground truth in the direction of motion.

Run twice: with the driver's production timing (``config/snake16.yaml``'s 4 ms packet
timeout), and with the twin's parameter file (250 ms) beside four CPU-bound processes.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from articulated_description import actuated_joint_names
from gait_planner.serpenoid import joint_angles
from robot_sim.demo import run_trial
from robot_sim.offline_trials import TrialSpec
from robot_sim.stack import Stack, bridge_params, snake_stack
from robot_sim.twin import TwinConfig
from robot_sim.twin_process import TwinProcess
from virtual_chassis_odom import read_trial, relative_pose


@pytest.fixture
def cpu_hogs():
    """``cpu_hogs(n)``: n CPU-bound processes until the test ends (killed by PID)."""
    procs: list[subprocess.Popen] = []

    def start(n: int) -> None:
        for _ in range(n):
            procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))

    yield start
    for p in procs:
        p.kill()
        p.wait()


@pytest.mark.dds
@pytest.mark.slow
def test_sidewinding_through_the_whole_stack(ros_domain_id: int, tmp_path: Path) -> None:
    """With the driver's production packet timeout (4 ms, the robot's file), the data path:
    what holds on a VM whose virtual CPUs stall for tens of ms now and then
    (tools/host_stalls.py). A reply later than 4 ms in wall time is missed, and the servo is
    then read only once a second of the node's (simulated) clock until it answers again (the
    driver's stale probing):
    messages may lack a joint (up to a quarter here; one run at load 4 lost more than 5 %),
    and the odometry holds the missing joint meanwhile, so how closely the read-back joints
    follow the gait is asserted on the twin's own timing (the test beside the hogs), not
    here (one CI run's held joints strayed 0.28 rad on average)."""
    _sidewinding_trial(
        ros_domain_id, tmp_path, {"packet_timeout_ms": "4.0"}, max_partial=0.25, motion=False
    )


@pytest.mark.dds
@pytest.mark.slow
def test_sidewinding_beside_four_cpu_hogs(ros_domain_id: int, tmp_path: Path, cpu_hogs) -> None:
    """The twin's parameter file (250 ms packet timeout) and four CPU-bound processes on this
    2-core machine: lockstep makes the load slow the run down, nothing else."""
    cpu_hogs(4)
    _sidewinding_trial(ros_domain_id, tmp_path, {}, max_partial=0.0)


def _warnings(logs: Path) -> str:
    """The nodes' warnings and errors (``[WARN]``, ``[ERROR]`` lines of their logs), to say
    why a trial went wrong when it does."""
    lines = [
        f"{log.stem}: {line[:300]}"
        for log in sorted(logs.glob("*.log"))
        for line in log.read_text(errors="replace").splitlines()
        if line.startswith(("[WARN]", "[ERROR]"))
    ]
    return "\n".join(lines) or "(no warnings)"


def _sidewinding_trial(
    ros_domain_id: int,
    tmp_path: Path,
    driver: dict[str, str],
    max_partial: float,
    motion: bool = True,
) -> None:
    """One sidewinding trial; ``driver``: parameter overrides; ``max_partial``: the share of
    joint states that may lack a joint; ``motion``: also assert that the joints follow the
    gait and that the odometry goes where the truth goes."""
    from robot_sim.ros_trials import TrialRunner

    spec = TrialSpec("sidewinding_test", "sidewinding", 0.0, 1, 3.0, "test", 0)
    names = actuated_joint_names("snake16")
    config = TwinConfig(
        port_link=str(tmp_path / "ttyDXL"),
        natnet_command_port=1510 + 2 * ros_domain_id,  # distinct per test run
        natnet_data_port=1511 + 2 * ros_domain_id,
        natnet_multicast=False,
    )
    with TwinProcess(config, log_path=str(tmp_path / "twin.log")) as twin:
        specs = snake_stack(twin.port_name, bridge_params(config))
        specs[0] = replace(specs[0], overrides={**specs[0].overrides, **driver})
        with Stack(specs, tmp_path / "logs") as stack:
            runner = TrialRunner(names, domain_id=ros_domain_id, twin=twin)
            try:
                runner.wait_for_stack(timeout_s=60.0)
                recorded = run_trial(runner, twin, spec, tmp_path / spec.name)
                stack.check()
            finally:
                runner.close()
    bag = read_trial(tmp_path / spec.name, names, pose_topic="/mocap/snake16/pose")
    trial = bag.trial
    duration = spec.duration
    counts = recorded.counts
    # Joint states one control period apart in simulated time (the bag holds the lead, the
    # gait and a moment after the stop), mocap at 120 Hz of simulated time, and one odometry
    # message for every complete joint state, at its stamp (the node skips joint states
    # that lack a joint; recorded_odom is None if any complete one has no odometry).
    stamps = np.array(sorted(bag.trial.stamps_ns))
    span = (stamps[-1] - stamps[0]) * 1e-9
    assert span >= duration
    assert bag.read == counts["/joint_states"]
    assert bag.rejected <= max_partial * bag.read, f"{bag.rejected} partial: {bag.dropped}"
    if max_partial == 0.0:  # every cycle published, complete, each 25 ms after the previous
        assert {k: n for k, n in bag.dropped.items() if n and k != "outside_truth"} == {}
        assert np.all(np.diff(stamps) == 25_000_000), np.unique(np.diff(stamps))
    assert bag.recorded_odom is not None and len(bag.recorded_odom) == len(stamps)
    poses = counts["/mocap/snake16/pose"]
    if max_partial == 0.0:  # the joint states span the bag's window: so do the poses
        assert abs(poses - 120 * span) <= 3, f"{poses} mocap poses over {span:.3f} s"
    else:  # joint states dropped at the window's ends shorten the span, not the poses
        assert poses >= 120 * span - 3, f"{poses} mocap poses over {span:.3f} s"
    if not motion:
        return
    # The trajectory reached the servos: the joints read back move as the gait says, from
    # the planner's start (its first trajectory's stamp; before it the robot holds the gait's
    # shape at phase 0).
    q = trial.joint_positions
    since_start = np.maximum(trial.stamps_ns - recorded.start_ns, 0) * 1e-9
    assert trial.stamps_ns[0] <= recorded.start_ns, "the bag must hold the start"
    expected = joint_angles(spec.gait(), since_start)
    assert np.ptp(q, axis=0).max() > 0.5
    moving = np.abs(q - expected).mean()
    # the servos follow a goal one control period behind and at most at their no-load speed
    assert moving < 0.1, (
        f"joint states stray {moving:.3f} rad on average from the gait; the nodes said:\n"
        + _warnings(tmp_path / "logs")
    )
    # Odometry and ground truth agree in the direction of motion (start frames).
    truth = relative_pose(trial.true_poses[0], trial.true_poses)[-1, :2]
    est = relative_pose(bag.recorded_odom[0], bag.recorded_odom)[-1, :2]
    assert np.linalg.norm(truth) > 0.2, "sidewinding should carry the snake 20 cm or more"
    angle = math.degrees(math.acos(truth @ est / np.linalg.norm(truth) / np.linalg.norm(est)))
    assert angle < 30.0, f"odometry heads {angle:.0f} degrees away from the truth"
