"""The quadruped's odometry as the demo tunes it (robot_sim.quadruped_odometry).

On synthetic bags of the quadruped's three designed gaits whose truth is the odometry's own
friction model with a known slip factor, each gait held out in turn is tuned on the other two
and recovers the generating parameters; so does the tuning on every gait. And the parameter
file the package ships holds the values the committed demo report's tuning chose.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[3]
SLIP = 4.0  # the generating slip factor (the twin's is about 17: see the report)


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    from articulated_description import actuated_joint_names
    from gait_planner.quadruped_gaits import load_gait_file
    from gait_planner.rft_simulation import QuadrupedRFTSimulation
    from virtual_chassis_odom import OdometryParams, odometry_from_joint_trajectory
    from virtual_chassis_odom.bags import write_trial_bag

    truth = OdometryParams(
        robot="quadruped", tau=0.005, delta=-15.0, body_motion="friction", slip=SLIP
    )
    _, gaits = load_gait_file()
    robot = QuadrupedRFTSimulation().robot
    names = actuated_joint_names("quadruped")
    folder = tmp_path_factory.mktemp("quadruped_bags")
    out = {}
    for gait in ("snake", "lizard", "optimal"):
        theta = np.linspace(0.0, 4 * np.pi, 200)  # two cycles
        q = gaits[gait].joint_positions(robot, theta)
        assert list(robot.joint_names) == list(names)
        poses = odometry_from_joint_trajectory(q, truth)
        stamps = (np.arange(len(theta)) * 20_000_000).astype(np.int64)
        out[gait] = write_trial_bag(
            folder / gait, stamps, names, q, poses, pose_topic="/mocap/quadruped/pose"
        )
    return out


def test_each_held_out_gait_is_tuned_on_the_others_and_recovers_the_model(
    bags, tmp_path: Path
) -> None:
    from robot_sim.quadruped_odometry import score_quadruped_odometry

    report = score_quadruped_odometry(
        bags, tmp_path / "quadruped", say=lambda _: None, variants=["paper", "friction+slip"]
    )
    assert set(report["held_out"]) == set(bags)
    for gait, fold in report["held_out"].items():
        assert sorted(fold["trained_on"]) == sorted(set(bags) - {gait})
        assert fold["improved_variant"] == "friction+slip"
        assert fold["improved_model"]["slip"] == pytest.approx(SLIP, rel=0.02)
        assert fold["improved"]["r_err_pct"] < 1.0 < fold["paper"]["r_err_pct"]
    shipped = report["shipped"]
    assert shipped["variant"] == "friction+slip"
    assert shipped["values"]["slip"] == pytest.approx(SLIP, rel=0.02)
    assert (tmp_path / shipped["file"]).is_file()


def test_the_shipped_parameter_file_holds_the_reports_tuned_values() -> None:
    from robot_sim.quadruped_odometry import TUNED_KEYS

    report = json.loads((ROOT / "results" / "demo" / "report.json").read_text())
    if "quadruped_odometry" not in report:
        pytest.fail("results/demo/report.json has no quadruped_odometry: run make demo")
    shipped = report["quadruped_odometry"]["shipped"]["values"]
    path = ROOT / "src" / "virtual_chassis_odom" / "config" / "quadruped.yaml"
    config = yaml.safe_load(path.read_text())["virtual_chassis_odom"]["ros__parameters"]
    # to 1e-9: two demo runs of one commit tune the same value to its last digits only
    # (floating-point sums; 16.574967168674366 and ...668945 in two runs of 2026-12-25)
    for key in TUNED_KEYS:
        want = shipped[key]
        assert config[key] == (pytest.approx(want, rel=1e-9) if isinstance(want, float) else want)
