#!/usr/bin/env python3
"""Two `make demo` reports side by side: are their results the same, and how far apart?

    python tools/compare_demo_reports.py results/demo/report.json /tmp/run2/report.json

Prints every result figure the README's tables show (the snake's held-out odometry errors,
paper's model, improved and improved with the IMU; the quadruped's displacement per cycle
through the stack, on the servo map variant and in each window of the failure trial; the
quadruped's held-out odometry errors) from both reports, their difference, and the largest
difference of each kind; then the runs' metadata (wall time, load, lockstep steps without
the driver, CPU share). Exit 0, or 2 if a report cannot be read. Standard library only
(runs from a clean clone).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from readme_tables import shown_errors  # tools/, beside this script

#: the quadruped odometry table's columns (it walks, so every error is in distance and degrees)
ERRORS = ("r_err_pct", "phi_err_deg", "theta_err_deg")


def figures(report: dict) -> dict[str, float]:
    """``name -> value`` of the result figures of one report."""
    out: dict[str, float] = {}
    for gait, row in report.get("odometry", {}).items():
        if not isinstance(row, dict) or "improved" not in row:
            continue
        models = (("paper", row), ("improved", row["improved"]))
        models += (("improved_imu", row.get("improved_imu") or {}),)  # the twin's IMU, if any
        for model, values in models:
            for key in shown_errors(row):  # as the README's table (no phi for turn-in-place)
                if isinstance(values.get(key), (int, float)):
                    out[f"snake {gait} {model} {key}"] = float(values[key])
    for key, label in (("quadruped_trials", ""), ("quadruped_trials_servo_map", " servo map")):
        for gait, row in report.get(key, {}).get("gaits", {}).items():
            value = row.get("displacement_per_cycle_m")
            if isinstance(value, (int, float)):
                out[f"quadruped {gait}{label} cm/cycle"] = 100.0 * float(value)
    for window, row in report.get("quadruped_failure", {}).get("windows", {}).items():
        value = row.get("displacement_per_cycle_m")
        if isinstance(value, (int, float)):
            out[f"quadruped failure {window} cm/cycle"] = 100.0 * float(value)
    for gait, row in report.get("quadruped_odometry", {}).get("held_out", {}).items():
        for model in ("paper", "improved"):
            values = row.get(model) or {}
            for key in ERRORS:
                if isinstance(values.get(key), (int, float)):
                    out[f"quadruped {gait} odometry {model} {key}"] = float(values[key])
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        a, b = (json.loads(Path(p).read_text()) for p in args)
    except (OSError, ValueError) as exc:
        print(f"compare_demo_reports: {exc}", file=sys.stderr)
        return 2
    fa, fb = figures(a), figures(b)
    worst: dict[str, float] = {}
    print(f"{'figure':44s} {'A':>10s} {'B':>10s} {'B - A':>10s}")
    for name in sorted(set(fa) | set(fb)):
        va, vb = fa.get(name), fb.get(name)
        if va is None or vb is None:
            print(f"{name:44s} {va!s:>10s} {vb!s:>10s}   (only in one)")
            continue
        d = vb - va
        kind = name.split()[-1]
        worst[kind] = max(worst.get(kind, 0.0), abs(d))
        print(f"{name:44s} {va:10.4f} {vb:10.4f} {d:+10.4f}")
    print("largest |B - A|: " + ", ".join(f"{k} {v:.4g}" for k, v in sorted(worst.items())))
    for label, r in (("A", a), ("B", b)):
        run = r.get("run", {})
        keys = ("commit", "date", "wall_time_s", "load_avg_1_5_15", "clock", "pacing")
        keys += ("simulated_s", "lockstep_grace_steps", "cpu_busy_pct", "cpu_steal_pct")
        print(f"{label}: " + ", ".join(f"{k} {run.get(k)}" for k in keys if k in run))
    return 0


if __name__ == "__main__":
    sys.exit(main())
