"""``tools/compare_demo_reports.py``: every figure of the README's demo tables, from both
reports, with the largest difference per kind (standard library only, no build)."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import compare_demo_reports  # noqa: E402

REPORT = ROOT / "results" / "demo" / "report.json"


def test_it_reads_every_table_of_the_committed_report() -> None:
    names = compare_demo_reports.figures(json.loads(REPORT.read_text()))
    for expected in (
        "snake sidewinding improved r_err_pct",
        "quadruped optimal cm/cycle",
        "quadruped optimal servo map cm/cycle",
        "quadruped failure after_redesign cm/cycle",
        "quadruped lizard odometry improved phi_err_deg",
    ):
        assert expected in names, expected


def test_a_changed_figure_is_the_largest_difference_of_its_kind(tmp_path: Path, capsys) -> None:
    a = json.loads(REPORT.read_text())
    b = copy.deepcopy(a)
    window = b["quadruped_failure"]["windows"]["after_redesign"]
    window["displacement_per_cycle_m"] += 0.0025  # 0.25 cm/cycle
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    assert compare_demo_reports.main([str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    out = capsys.readouterr().out
    assert "largest |B - A|: " in out and "cm/cycle 0.25" in out
    assert compare_demo_reports.main([str(tmp_path / "a.json"), str(tmp_path / "none.json")]) == 2
