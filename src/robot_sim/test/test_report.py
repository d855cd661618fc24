"""What ``robot_sim.report`` puts in ``report.json`` for the README's generated tables
(``tools/readme_tables.py``): the run it came from and the paper's Table 3 beside each gait."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from datetime import datetime
from pathlib import Path

import pytest

from robot_sim.report import (
    PAPER_TABLE3,
    cpu_share,
    cpu_times,
    paper_table3_row,
    run_metadata,
    write_report,
)

ROOT = Path(__file__).resolve().parents[3]


def test_run_metadata_names_commit_date_wall_time_and_keeps_the_demos_plain_fields() -> None:
    meta = run_metadata({"trials": [{"name": "rolling_00"}], "speed_up": 3.5, "seed": 0})
    assert "trials" not in meta  # the per-trial list stays out of the run entry
    assert meta["speed_up"] == 3.5 and meta["seed"] == 0
    assert datetime.fromisoformat(meta["date"]).utcoffset().total_seconds() == 0
    assert meta["wall_time_s"] is None or meta["wall_time_s"] >= 0
    if shutil.which("git") and (ROOT / ".git").exists():
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        assert meta["commit"] == head
        assert isinstance(meta["dirty"], bool)
    else:
        assert meta["commit"] == "unknown" or re.fullmatch(r"[0-9a-f]{40}", meta["commit"])


def test_paper_rows_carry_the_demo_rows_keys() -> None:
    rolling = paper_table3_row("rolling", PAPER_TABLE3["rolling"])
    assert rolling == {
        "r_err_pct": 9,
        "r_err_pct_std": 2,
        "phi_err_deg": 10,
        "phi_err_deg_std": 7,
        "theta_err_deg": 15,
        "theta_err_deg_std": 6,
    }
    turn = paper_table3_row("turn_in_place", PAPER_TABLE3["turn_in_place"])
    assert turn["theta_err_pct"] == 70 and turn["phi_err_deg"] is None
    with pytest.raises(ValueError):
        paper_table3_row("rolling", (1, 2, 3))


def test_report_json_gets_the_run_entry_and_the_paper_rows(tmp_path: Path) -> None:
    row = {"tau": 0.004, "delta": -1.0, "r_err_pct": 17.0, "phi_err_deg": 1.0}
    row |= {"theta_err_deg": 3.0, "theta_err_pct": 24.0}
    results = {
        "plan": ["rolling_00"],
        "run": {"trials": [], "grace_periods_used": 0},
        "odometry": {
            "rolling": {**row, "improved": row},
            "n_train": 1,
            "n_test": 1,
            "tables": "",
            "summary_lines": [],
            "figures": {},
        },
    }
    write_report(results, tmp_path)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["run"]["grace_periods_used"] == 0
    assert {"commit", "dirty", "date", "wall_time_s", "load_avg_1_5_15"} <= set(report["run"])
    assert report["odometry"]["rolling"]["paper_table3"]["r_err_pct"] == 9
    assert report["odometry"]["rolling"]["r_err_pct"] == 17.0
    markdown = (tmp_path / "report.md").read_text()
    assert f"commit {report['run']['commit']}" in markdown  # the Markdown names the run too


def test_the_headline_table_has_the_imu_columns_when_the_bags_had_an_imu(tmp_path: Path) -> None:
    """With ``improved_imu`` rows (the twins' bags hold /imu/data) each gait's row gives the
    joints-only choice and the one with the IMU; without them the columns are not there."""
    row = {"tau": 0.004, "delta": -1.0, "r_err_pct": 17.0, "phi_err_deg": 1.0}
    row |= {"theta_err_deg": 3.0, "theta_err_pct": 24.0}
    imu = {**row, "r_err_pct": 12.5, "phi_err_deg": 0.75, "theta_err_deg": 0.125}

    def markdown(rolling: dict) -> str:
        odometry = {"rolling": rolling, "n_train": 1, "n_test": 1, "tables": "", "figures": {}}
        write_report({"plan": [], "run": {}, "odometry": odometry}, tmp_path)
        return (tmp_path / "report.md").read_text()

    with_imu = markdown({**row, "improved": row, "improved_imu": imu})
    header = next(line for line in with_imu.splitlines() if line.startswith("| gait | tau"))
    assert "with IMU r %" in header
    line = next(line for line in with_imu.splitlines() if line.startswith("| rolling |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert len(cells) == len(header.strip("|").split("|"))
    names = [c.strip() for c in header.strip("|").split("|")]
    assert cells[names.index("with IMU r %")] == "12.5"
    assert cells[names.index("with IMU theta")] == "0.1"  # _fmt: one decimal
    assert cells[names.index("improved r %")] == "17.0"
    without = markdown({**row, "improved": row})
    assert "with IMU" not in without


def test_cpu_share_is_busy_and_steal_time_in_percent_of_all_cpus() -> None:
    # user nice system idle iowait irq softirq steal, in ticks
    start = [100, 0, 20, 500, 10, 0, 0, 5]
    end = [250, 0, 50, 560, 20, 0, 0, 25]  # 180 busy (150 + 30), 70 idle or iowait, 20 steal
    assert cpu_share(start, end) == {"cpu_busy_pct": 66.7, "cpu_steal_pct": 7.4}
    assert cpu_share(None, end) == {} and cpu_share(start, start) == {}
    now = cpu_times()
    if now is not None:  # Linux: eight counters that only grow
        assert len(now) == 8 and all(v >= 0 for v in now)
        assert all(b >= a for a, b in zip(now, cpu_times(), strict=True))
