"""The README's tables of results are generated from the committed reports, not copied by hand:
every generated block equals what ``tools/readme_tables.py`` renders from its report file, the
report files are under git, and a number edited by hand in a block fails the check.
No DDS, no build: the tool reads JSON only."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import readme_tables  # noqa: E402
import run_benchmarks  # noqa: E402

README = ROOT / "README.md"
# The blocks the README must keep (item 7 of issue 13): the demo's tables (the failure trial's:
# issue 17 item 5).
EXPECTED_BLOCKS = {
    ("results/demo/report.json", "snake_odometry"),
    ("results/demo/report.json", "quadruped"),
    ("results/demo/report.json", "quadruped_failure"),
    ("results/bench/report.json", "bench"),
    ("results/demo/report.json", "demo_speed"),
}


def test_the_readme_has_the_generated_blocks() -> None:
    assert set(readme_tables.blocks(README.read_text())) >= EXPECTED_BLOCKS


@pytest.mark.parametrize("markdown", readme_tables.MARKDOWN, ids=lambda p: p.parent.name)
def test_the_readmes_tables_equal_what_the_committed_reports_give(markdown: Path) -> None:
    text = markdown.read_text()
    assert readme_tables.blocks(text), f"{markdown} has no generated block"
    rendered = readme_tables.render(text, markdown.parent)
    if rendered != text:
        diff = subprocess.run(
            [sys.executable, str(ROOT / "tools" / "readme_tables.py"), "--check"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout
        pytest.fail(f"{markdown}'s generated tables differ from the reports:\n" + diff)


@pytest.mark.parametrize("markdown", readme_tables.MARKDOWN, ids=lambda p: p.parent.name)
def test_the_reports_the_readme_is_generated_from_are_committed(markdown: Path) -> None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: nothing to say about what is committed")
    for source in {s for s, _ in readme_tables.blocks(markdown.read_text())}:
        done = subprocess.run(
            ["git", "ls-files", "--error-unmatch", str((markdown.parent / source).resolve())],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, f"{source} is not tracked by git: {done.stderr}"


def test_a_number_edited_by_hand_fails_the_check(tmp_path: Path) -> None:
    text = README.read_text()
    for source in {s for s, _ in readme_tables.blocks(text)}:
        (tmp_path / source).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / source, tmp_path / source)
    begin = text.index("(results/demo/report.json, snake_odometry) -->")
    row = text.index("| rolling |", begin)
    end = text.index("\n", row)
    edited = text[:row] + re.sub(r"\d+\.\d", "99.9", text[row:end], count=1) + text[end:]
    assert edited != text
    readme = tmp_path / "README.md"
    readme.write_text(edited)
    assert readme_tables.main(["--check", str(readme)]) == 1
    assert readme.read_text() == edited  # --check changes nothing
    assert readme_tables.main(["--write", str(readme)]) == 0
    assert readme.read_text() == text
    assert readme_tables.main(["--check", str(readme)]) == 0


def _report() -> dict:
    row = {"r_err_pct": 17.76, "phi_err_deg": 0.96, "theta_err_deg": 3.02, "theta_err_pct": 24.2}
    turn = {"r_err_pct": 6.43, "phi_err_deg": 1.0, "theta_err_deg": 9.9, "theta_err_pct": 9.24}
    return {
        "run": {"commit": "abc123", "wall_time_s": 123.456, "lockstep": {"speed_up": 3.25}},
        "odometry": {
            "rolling": {
                **row,
                "improved": {**row, "r_err_pct": 4.04},
                "paper_table3": {"r_err_pct": 9, "phi_err_deg": 10, "theta_err_deg": 15},
            },
            "turn_in_place": {
                **turn,
                "improved": turn,
                "paper_table3": {"r_err_pct": 12, "phi_err_deg": None, "theta_err_pct": 70},
            },
            "n_train": 16,
        },
        "gait_design": {
            "optimal": {
                "psi12": 1.0026,
                "psi13": 2.1319,
                "psi23": 1.1293,
                "displacement_per_cycle_m": 0.165888,
                "paper": {"psi12": 3.55, "psi13": 2.7646015, "psi23": 0.7853982},
            },
            "psi23_sweep": [],
        },
        "quadruped_trials": {"gaits": {"optimal": {"displacement_per_cycle_m": 0.13614}}},
    }


def test_the_snake_table_shows_the_reports_numbers_and_every_run_field() -> None:
    out = readme_tables.snake_odometry(_report(), "r.json")
    assert "`commit` abc123" in out
    assert "`wall_time_s` 123.5" in out
    assert "`lockstep.speed_up` 3.25" in out  # a field the tool has never heard of
    assert "| rolling | 17.8 % / 1.0° / 3.0° | 4.0 % / 1.0° / 3.0° | 9 % / 10° / 15° |" in out
    # turn-in-place: no phi, theta in % of the turn
    assert "| turn-in-place | 6.4 % / - / 9.2 % | 6.4 % / - / 9.2 % | 12 % / - / 70 % |" in out
    assert "n-train" not in out and "n_train" not in out


def test_the_quadruped_table_shows_offsets_design_twin_and_paper() -> None:
    out = readme_tables.quadruped(_report(), "r.json")
    assert "| optimal | 0.32, 0.68, 0.36 | 16.59 | 13.61 | - | 1.13, 0.88, 0.25 |" in out
    assert "psi23_sweep" not in out
    variant = {"servo_map_file": "x.yaml", "gaits": {"optimal": {"displacement_per_cycle_m": 0.1}}}
    out = readme_tables.quadruped(_report() | {"quadruped_trials_servo_map": variant}, "r.json")
    assert "the same on x.yaml" in out
    assert "| optimal | 0.32, 0.68, 0.36 | 16.59 | 13.61 | 10.00 | 1.13, 0.88, 0.25 |" in out


def test_the_quadruped_odometry_and_snake_failure_tables_show_their_reports_numbers() -> None:
    row = {"r_err_pct": 29.8, "phi_err_deg": 18.6, "theta_err_deg": 0.22}
    report = _report() | {
        "quadruped_odometry": {
            "held_out": {
                "optimal": {
                    "trained_on": ["snake", "lizard"],
                    "paper": {**row, "r_err_pct": 99.9},
                    "improved": row,
                    "improved_variant": "friction+slip",
                    "improved_model": {"slip": 18.63},
                }
            },
            "shipped": {"variant": "friction+slip", "values": {"tau": 0.005, "slip": 16.57}},
        }
    }
    out = readme_tables.quadruped_odometry(report, "r.json")
    assert "| optimal | snake, lizard | 99.9 % / 18.6° / 0.2° | 29.8 % / 18.6° / 0.2° | " in out
    assert "friction+slip, 18.6 |" in out and "slip 16.6" in out and "tau 0.50 cm" in out
    choice = {
        "joint": "joint_08",
        "healthy_m": 0.265,
        "healthy_best_m": 0.466,
        "old_gait_m": 0.181,
        "best_m": 0.224,
        "gain": 1.2376,
        "candidates_m": {"A x1, psi x1": 0.181, "A x1.25, psi x1": 0.224},
    }
    failure = {
        "run": {"command": "c"},
        "held_rad": 0.0,
        "gaits": {"sidewinding": {"choices": [choice]}},
    }
    out = readme_tables.snake_failure(failure, "f.json")
    assert "sidewinding, healthy: 26.50 cm/cycle with the preset, 46.60 with the best" in out
    assert "| joint_08 | 18.10 | 22.40 | A x1.25, psi x1 | 1.24 |" in out
    with pytest.raises(readme_tables.TableError):
        readme_tables.snake_failure({"gaits": {}}, "f.json")


def _failure() -> dict:
    def window(cycles, lo, hi, measured, predicted):
        return {
            "cycles": cycles,
            "from_s": lo,
            "to_s": hi,
            "displacement_per_cycle_m": measured,
            "predicted_m": predicted,
            "heading_per_cycle_deg": 10.34,
            "rft_simulation_m": 0.165888,
        }

    return {
        "gait": "optimal",
        "joint": "upper_back_joint",
        "fault": "unresponsive",
        "windows": {
            "before": window(3, 2.0, 8.0, 0.16611, 0.1631),
            "after_old_gait": window(3, 8.0, 14.0, 0.099, 0.0913),
            "after_redesign": window(3, 16.0, 22.0, 0.10444, None),
        },
        "instants_s": {"fault": 8.0, "detected": 12.74, "switch": None},
        "planner": {"state": "re-designed: new offsets", "redesign_time_s": 1.7},
    }


def test_the_failure_table_shows_each_window_and_its_own_run() -> None:
    report = _report() | {"quadruped_failure": _failure()}
    out = readme_tables.quadruped_failure(report, "r.json")
    assert "written by `make demo`), run: `commit` abc123" in out  # the demo's run
    assert "| before the failure | 3 (2 to 8 s) | 16.61 | 16.31 | 16.59 | 10.3 |" in out
    assert "| after it, old gait (joint held) | 3 (8 to 14 s) | 9.90 | 9.13 | 16.59 | 10.3 |" in out
    assert "| after the re-design | 3 (16 to 22 s) | 10.44 | - | 16.59 | 10.3 |" in out
    assert "detected by the planner at 12.74 s" in out and "switched at never" in out
    report["quadruped_failure"]["run"] = {"commit": "def456", "command": "python -m x"}
    out = readme_tables.quadruped_failure(report, "r.json")  # run alone and merged in
    assert "written by `python -m x`), run: `commit` def456; `command` python -m x" in out
    del report["quadruped_failure"]["windows"]["after_redesign"]
    with pytest.raises(readme_tables.TableError, match="no quadruped_failure windows"):
        readme_tables.quadruped_failure(report, "r.json")


def test_the_speed_table_shows_each_stage_and_needs_the_entry() -> None:
    speed = {
        "snake trials": {"simulated_s": 207.375, "wall_s": 161.1, "x_real_time": 1.2873},
        "all of them": {"simulated_s": 260.0, "wall_s": 250.0, "x_real_time": 1.04},
    }
    out = readme_tables.demo_speed(_report() | {"speed": speed}, "r.json")
    assert "written by `make demo`), run: `commit` abc123" in out
    assert "| snake trials | 207.4 s | 161.1 s | 1.29x |" in out
    assert "| all of them | 260.0 s | 250.0 s | 1.04x |" in out
    with pytest.raises(readme_tables.TableError, match="no speed entry"):
        readme_tables.demo_speed(_report(), "r.json")


def test_a_report_without_run_metadata_says_so() -> None:
    report = _report()
    del report["run"]
    assert "run: not recorded in the report" in readme_tables.quadruped(report, "r.json")


def test_bad_markers_and_reports_are_errors_not_silent(tmp_path: Path) -> None:
    (tmp_path / "r.json").write_text(json.dumps(_report()))
    begin = "<!-- generated by: make readme-tables (r.json, {}) -->\n"
    end = "<!-- end generated -->\n"
    assert "16.59" in readme_tables.render(begin.format("quadruped") + end, tmp_path)
    with pytest.raises(readme_tables.TableError, match="unknown table"):
        readme_tables.render(begin.format("nonsense") + end, tmp_path)
    with pytest.raises(readme_tables.TableError, match="no '<!-- end generated -->'"):
        readme_tables.render(begin.format("quadruped") + "text\n", tmp_path)
    with pytest.raises(readme_tables.TableError, match="no '<!-- end generated -->'"):
        readme_tables.render(begin.format("quadruped") * 2 + end, tmp_path)
    with pytest.raises(readme_tables.TableError, match=r"missing\.json"):
        readme_tables.render(
            begin.replace("r.json", "missing.json").format("bench") + end, tmp_path
        )
    with pytest.raises(readme_tables.TableError, match="no benchmarks"):
        readme_tables.render(begin.format("bench") + end, tmp_path)


def test_the_bench_table_shows_each_entry_and_marks_a_failed_one() -> None:
    report = {
        "run": {"commit": "abc"},
        "benchmarks": [
            {"name": "a | b", "measured": "255 cycles/s", "aim": ">= 200", "exit": 0},
            {"name": "c", "measured": "no figures reported (exit 1)", "aim": "-", "exit": 1},
        ],
    }
    out = readme_tables.bench(report, "b.json")
    assert "`commit` abc" in out and "written by `make bench`" in out
    assert "| a / b | 255 cycles/s | >= 200 |" in out
    assert "| c | no figures reported (exit 1) (exit 1) | - |" in out


def test_every_benchmark_prints_its_table_row_for_the_runner() -> None:
    scripts = [ROOT / "tools" / "host_stalls.py", *ROOT.glob("src/*/benchmarks/bench_*.py")]
    missing = [
        str(s.relative_to(ROOT)) for s in scripts if run_benchmarks.PREFIX not in s.read_text()
    ]
    assert not missing, f"no {run_benchmarks.PREFIX!r} line: {missing}"


def test_the_runner_collects_bench_result_lines(tmp_path: Path) -> None:
    script = tmp_path / "bench_fake.py"
    entry = {"name": "fake", "measured": "3 things/s", "aim": "> 1", "values": {"n": 3}}
    script.write_text(
        "import json\n"
        "print('warming up')\n"
        f"print('bench-result:', json.dumps({entry!r}))\n"
        "print('bench-result: {not json')\n"
        "print('bench-result: [1, 2]')\n"
    )
    rc, seconds, entries = run_benchmarks.run_script(script)
    assert rc == 0 and seconds >= 0
    assert entries == [entry]  # malformed and non-object lines are not entries
    assert run_benchmarks.parse_result('bench-result: {"measured": "x"}') is None  # no name
