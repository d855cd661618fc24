"""The demo's speed entry: each stage's simulated against wall seconds, from the report's own
fields (no DDS, no twin)."""

from __future__ import annotations

import pytest

from robot_sim.demo import demo_speed


def test_each_stage_and_all_of_them_from_their_report_fields() -> None:
    results = {
        "run": {"simulated_s": 200.0, "trials_wall_s": 160.0},
        "quadruped_trials": {"twin": {"clock_s": 23.0}, "wall_time_s": 46.0},
        "quadruped_failure": {"twin": {"clock_s": 30.0}, "wall_time_s": 60.0},
    }
    speed = demo_speed(results)
    assert list(speed) == [
        "snake trials",
        "quadruped trials",
        "quadruped failure trial",
        "all of them",
    ]
    assert speed["snake trials"] == {"simulated_s": 200.0, "wall_s": 160.0, "x_real_time": 1.25}
    assert speed["quadruped trials"]["x_real_time"] == pytest.approx(0.5)
    assert speed["all of them"] == {
        "simulated_s": 253.0,
        "wall_s": 266.0,
        "x_real_time": pytest.approx(253.0 / 266.0),
    }


def test_a_stage_that_did_not_run_or_lacks_a_figure_is_left_out() -> None:
    assert demo_speed({}) == {}
    speed = demo_speed({"run": {"simulated_s": 10.0}, "quadruped_trials": {"twin": {}}})
    assert speed == {}
    speed = demo_speed({"quadruped_trials": {"twin": {"clock_s": 5.0}, "wall_time_s": 0.0}})
    assert speed == {}
