"""The frequency sweep: its plan, its summary, and the inertia it was made to show."""

from __future__ import annotations

import json

import pytest

from gait_planner.serpenoid import preset
from robot_sim.frequency_sweep import format_row, main, measure, summarise, sweep_plan
from robot_sim.offline_trials import TrialSpec


def test_the_plan_scales_each_trial_to_whole_cycles_of_its_frequency() -> None:
    specs = sweep_plan(["rolling", "slithering"], [0.5, 2.0], [0.0, 0.25], cycles=3)
    assert len(specs) == 8 and len({s.name for s in specs}) == 8
    for s in specs:
        period = preset(s.gait_name).period_s / s.frequency
        assert s.base_gait().period_s == pytest.approx(period)
        assert s.duration == pytest.approx(3 * period)
        assert s.start_time / period in (0.0, 0.25)
        assert s.direction == 1


def test_the_planner_is_not_handed_a_frequency_it_would_ignore() -> None:
    spec = TrialSpec("rolling_x2", "rolling", 0.0, 1, 2.0, "test", 0, frequency=2.0)
    with pytest.raises(ValueError, match="frequency"):
        spec.planner_parameters()
    assert TrialSpec("rolling", "rolling", 0.0, 1, 2.0, "test", 0).planner_parameters()


def _row(gait: str, factor: float, true: float, predicted: float, r: float) -> dict:
    return {
        "gait": gait,
        "factor": factor,
        "start": 0.0,
        "period_s": 2.0 / factor,
        "true_cm_per_cycle": true,
        "predicted_cm_per_cycle": predicted,
        "ratio": true / predicted,
        "r_pct": r,
        "phi_deg": 1.0,
        "theta_deg": 2.0,
        "theta_pct": 50.0,
    }


def test_the_summary_is_over_the_start_points_of_each_gait_and_frequency() -> None:
    rows = [
        _row("rolling", 1.0, 14.0, 16.0, 12.5),
        _row("rolling", 1.0, 20.0, 16.0, 25.0),
        _row("rolling", 0.5, 16.0, 16.0, 0.0),
    ]
    fast, slow = summarise(rows)
    assert (fast.gait, fast.factor, fast.trials, slow.trials) == ("rolling", 1.0, 2, 1)
    assert fast.true_cm_per_cycle == (17.0, 14.0, 20.0)
    assert fast.ratio == pytest.approx((17.0 / 16.0, 14.0 / 16.0, 20.0 / 16.0))
    assert fast.r_pct == pytest.approx(18.75) and slow.ratio == (1.0, 1.0, 1.0)
    # phi for translating gaits, the turn in % for turn-in-place only
    assert format_row(fast.__dict__).endswith("| 1.0 | 2.0 | - |")
    turn = summarise([_row("turn_in_place", 1.0, 3.0, 2.0, 4.0)])[0]
    assert format_row(turn.__dict__).endswith("| 4.0 | - | 2.0 | 50.0 |")


def test_rolling_started_at_its_two_steady_states_differs_less_at_half_speed() -> None:
    """Rolling entered at 0 and at 1/2 of its cycle goes 0.94 and 1.36 times the no-slip
    distance at its preset frequency, 1.03 and 1.25 times at half of it (MuJoCo): the gap is
    inertia, which a joint-angle model cannot see (robot_sim README, "Rolling")."""
    rows = measure(sweep_plan(["rolling"], [0.5, 1.0], [0.0, 0.5], cycles=2), workers=2)
    slow, preset_speed = summarise(rows)
    assert (slow.factor, preset_speed.factor) == (0.5, 1.0)

    def gap(r) -> float:
        return r.ratio[2] - r.ratio[1]

    assert gap(preset_speed) > 0.2, preset_speed
    assert gap(slow) < 0.75 * gap(preset_speed), (slow, preset_speed)


def test_the_command_writes_its_report_and_plot(tmp_path) -> None:
    out = tmp_path / "sweep"
    assert main(["--out", str(out), "--gaits", "turn_in_place", "--factors", "1",
                 "--starts", "0", "--cycles", "1", "--workers", "1"]) == 0  # fmt: skip
    report = json.loads((out / "report.json").read_text())
    assert report["run"]["command"].startswith("python -m robot_sim.frequency_sweep")
    assert len(report["trials"]) == 1 and len(report["summary"]) == 1
    assert report["table_md"].count("\n") == 2  # header, rule, one row
    assert (out / "frequency_sweep.png").stat().st_size > 1000
