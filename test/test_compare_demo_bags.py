"""``tools/compare_demo_bags.py``: two runs' trial bags, on bags written offline whose
differences are known (a run started later, one servo tick apart at one instant)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import compare_demo_bags  # noqa: E402

from virtual_chassis_odom.bags import write_trial_bag  # noqa: E402

NAMES = ["joint_0", "joint_1", "joint_2"]


def _bag(path: Path, start_ns: int, q: np.ndarray) -> None:
    stamps = start_ns + np.arange(len(q), dtype=np.int64) * 25_000_000
    poses = np.column_stack([np.linspace(0, 0.1, len(q)), np.zeros(len(q)), np.zeros(len(q))])
    write_trial_bag(path, stamps, NAMES, q, poses)


def test_a_later_start_is_the_same_run_and_one_tick_is_found(tmp_path, capsys) -> None:
    q = np.sin(np.linspace(0, 3, 40))[:, None] * np.array([1.0, 0.5, -0.3])
    moved = q.copy()
    moved[17, 1] += compare_demo_bags.TICK_RAD
    for run, start in (("a", 1_000_000_000), ("b", 4_850_000_000)):  # 3.85 s later
        _bag(tmp_path / run / "same_00", start, q)
        _bag(tmp_path / run / "tick_00", start, moved if run == "b" else q)
    assert compare_demo_bags.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    same = next(line for line in out.splitlines() if line.startswith("same_00"))
    tick = next(line for line in out.splitlines() if line.startswith("tick_00"))
    assert "40 of 40" in same and "same" in same.split()[1]
    assert "39 of 40" in tick and " 1.0 " in tick
    assert "2 trials: 1 with the same joint states and poses bit for bit, 0 with any stamp" in out


def test_no_shared_bags_is_an_error(tmp_path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    assert compare_demo_bags.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 2
