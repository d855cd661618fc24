"""Scoring the demo's trials and writing its report (``report.md``, ``report.json``, PNGs).

The odometry's own tool does the work: :func:`virtual_chassis_odom.cli.tune_bags`, the
function behind ``python -m virtual_chassis_odom tune`` (bag reading, the (tau, delta) grid
search of Figure 7 and the model variants, the choice per gait on the training bags only,
Tables 2 to 4, the parameter files for the node, the plots; APE/RPE through evo). This
module picks the demo's numbers out of its result and puts them next to the paper's.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, is_dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from robot_sim.offline_trials import TrialSpec
from virtual_chassis_odom.metrics import is_turn_in_place

__all__ = [
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "format_comparison",
    "paper_table3_row",
    "run_metadata",
    "score_snake_trials",
    "write_report",
]

POSE_TOPIC = "/mocap/snake16/pose"
# The motion-model paper's held-out errors on the real robot: (r % mean, dev, phi deg mean,
# dev, theta mean, dev); for turn-in-place r in % of the robot length, no phi, theta in %.
PAPER_TABLE3 = {
    "rolling": (9, 2, 10, 7, 15, 6),
    "sidewinding": (5, 2, 11, 6, 19, 11),
    "slithering": (6, 3, 13, 9, 21, 3),
    "turn_in_place": (12, 4, None, None, 70, 2),
}
PAPER_TABLE4 = {
    "rolling": (9, 2, 9, 3, 12, 11),
    "sidewinding": (18, 2, 11, 7, 14, 6),
    "slithering": (6, 3, 9, 6, 10, 7),
    "turn_in_place": (9, 7, None, None, 34, None),
}
#: The row of the report's "improved" model: the tool's choice among the joints-only
#: variants (the IMU ones, when the bags hold an IMU, are reported as "improved_imu").
IMPROVED = "improved: joints only"
PROGRESS_PERIOD_S = 15.0  # how often the demo's log shows the tuning's progress


def row_dict(s) -> dict[str, float]:
    """A :class:`~virtual_chassis_odom.tuning.GaitSummary` as the report's row (means, stds)."""
    return {
        "n": s.n,
        "tau": s.tau,
        "delta": s.delta,
        "r_err_pct": s.r_pct[0],
        "r_err_pct_std": s.r_pct[1],
        "phi_err_deg": s.phi_deg[0],
        "phi_err_deg_std": s.phi_deg[1],
        "theta_err_deg": s.theta_deg[0],
        "theta_err_deg_std": s.theta_deg[1],
        "theta_err_pct": s.theta_pct[0],
        "theta_err_pct_std": s.theta_pct[1],
    }


def _evo_means(results) -> dict[str, dict[str, float]]:
    by: dict[str, list] = {}
    for r in results:
        by.setdefault(r.gait, []).append(r.evo)
    return {
        g: {k: float(np.nanmean([e.get(k, math.nan) for e in evs])) for k in evs[0]}
        for g, evs in by.items()
        if evs and evs[0]
    }


def _table_row(label: str, cells: Sequence[float | None], turn: bool) -> str:
    r, rd, p, pd, t, td = (math.nan if c is None else float(c) for c in cells)
    unit = "%" if turn else "d"
    phi = f"{'-':>9}{'-':>6}" if turn else f"{p:9.1f}{pd:6.1f}"
    return f"  {label:<24}{r:9.1f}{rd:7.1f} {phi} {t:8.1f}{unit}{td:6.1f}{unit}"


def format_comparison(results: Mapping[str, object]) -> str:
    """Per gait, each result's held-out rows (``TuningResult``: Table 3 with each gait's
    parameters, Table 4 with the general ones) above the paper's real-robot row."""
    from virtual_chassis_odom.tuning import summarise

    head = f"  {'model':<24}{'r(%)':>9}{'dev':>7} {'phi(deg)':>9}{'dev':>6} {'theta':>9}{'dev':>7}"
    lines = []
    for title, attr, table in (
        ("Table 3: held out, per-gait parameters", "specific", PAPER_TABLE3),
        ("Table 4: held out, general parameters", "general", PAPER_TABLE4),
    ):
        lines += [f"### {title} (simulated trials; the paper's real-robot row last)", head]
        summaries = {
            k: {s.gait: s for s in summarise(getattr(r, attr))} for k, r in results.items()
        }
        for gait in sorted(set().union(*summaries.values())):
            turn = is_turn_in_place(gait)
            lines.append(gait + (" (r in % of length, theta in %)" if turn else ""))
            for label, summ in summaries.items():
                s = summ.get(gait)
                if s is not None:
                    th = s.theta_pct if turn else s.theta_deg
                    lines.append(_table_row(label, (*s.r_pct, *s.phi_deg, *th), turn))
            if gait in table:
                lines.append(_table_row("paper, real robot", table[gait], turn))
        lines.append("")
    return "\n".join(lines)


def score_snake_trials(
    plan: Sequence[TrialSpec],
    bag_dir: Path,
    out: Path,
    say: Callable[[str], None] = print,
    *,
    variants: Sequence[str] | None = None,
    taus: Sequence[float] | None = None,
    deltas: Sequence[float] | None = None,
    friction_ratios: Sequence[float] | None = None,
) -> dict:
    """Run the odometry's ``tune`` tool (:func:`virtual_chassis_odom.cli.tune_bags`) on the
    trial bags ``bag_dir/<name>`` with the plan's split and gait labels; score the live
    node's recorded ``/odom`` too. Writes the tool's plots into ``out`` and its parameter
    files as ``out/odometry_params/tuned*.yaml``; returns the report's ``odometry`` entry.

    ``variants``, ``taus``, ``deltas``, ``friction_ratios``: the tool's options (default:
    every variant on its own grid, as ``tune`` without options).
    """
    from virtual_chassis_odom import evaluate_trials, load_config, params_from_config
    from virtual_chassis_odom.cli import tune_bags
    from virtual_chassis_odom.tuning import VARIANTS, format_summary_table, summarise

    params = params_from_config(load_config("snake16"))
    last = [-math.inf]

    def progress(message: str) -> None:  # the tool's per-trial progress, every 15 s at most
        if time.monotonic() - last[0] >= PROGRESS_PERIOD_S:
            last[0] = time.monotonic()
            say(f"tuning: {message}")

    outcome = tune_bags(
        [bag_dir / s.name for s in plan if s.split == "train"],
        [bag_dir / s.name for s in plan if s.split == "test"],
        "snake16",
        gait={s.name: s.gait_name for s in plan},
        pose_topic=POSE_TOPIC,
        variants=variants,
        taus=taus,
        deltas=deltas,
        friction_ratios=friction_ratios,
        params_out=out / "odometry_params" / "tuned",
        out_dir=out,
        progress=progress,
        workers=os.cpu_count() or 1,
    )
    report = outcome.report
    paper = report.paper
    joints_only = [v.label for v in VARIANTS if not v.use_imu]
    improved = report.select(joints_only, IMPROVED)
    ran_imu = any(v.use_imu for v in VARIANTS if v.label in report.variants)
    with_imu = report.chosen if ran_imu else None
    say(
        "tuned (paper's model): "
        + ", ".join(f"{g} tau={t * 100:.2g} cm delta={d:g}" for g, (t, d) in paper.best.items())
    )
    say("improved (joints only): " + ", ".join(f"{g} {v}" for g, v in improved.chosen.items()))
    bags = outcome.train_bags + outcome.test_bags
    dropped = {b.trial.name: b.dropped for b in bags if b.dropped}
    if dropped:  # joint states the node's checks refused, or outside the truth's span
        say(f"joint states left out of the scoring: {dropped}")

    # What the live node published during the held-out trials, with its configured pair.
    held = [b for b in outcome.test_bags if b.recorded_odom is not None]
    live = evaluate_trials(
        [b.trial for b in held], params, estimates=[b.recorded_odom for b in held]
    )
    replay = evaluate_trials([b.trial for b in held], params, with_evo=False)
    node_vs_replay = max(
        (float(np.abs(b.recorded_odom - r.poses).max()) for b, r in zip(held, replay, strict=True)),
        default=math.nan,
    )
    shown = {"paper": paper, **report.variants, IMPROVED: improved}
    if with_imu is not None:
        shown["improved: with IMU"] = with_imu
    tables = "\n\n".join(
        [
            report.tables(),
            format_comparison(shown),
            format_summary_table(
                summarise(live),
                f"live node's /odom, held out (tau={params.tau:g} m, delta={params.delta:g})",
            ),
        ]
    )
    (out / "odometry_tables.txt").write_text(tables + "\n")
    per_gait: dict[str, dict] = {}
    best = {s.gait: s for s in summarise(improved.specific)}
    imu_rows = {s.gait: s for s in summarise(with_imu.specific)} if with_imu else {}
    general = {s.gait: s for s in summarise(paper.general)}
    for s in summarise(paper.specific):
        key = s.gait if s.gait in improved.params else "all"
        per_gait[s.gait] = {
            **row_dict(s),
            "general": row_dict(general[s.gait]) if s.gait in general else {},
            "improved": row_dict(best[s.gait]) if s.gait in best else {},
            "improved_model": improved.params[key],
            "improved_variant": improved.chosen.get(key, ""),
        }
        if s.gait in imu_rows:
            per_gait[s.gait]["improved_imu"] = row_dict(imu_rows[s.gait])
    for gait, values in _evo_means(paper.specific).items():
        per_gait[gait].update(values)
    summary_lines = [
        f"{'gait':15s} {'r err %':>8s} {'phi deg':>8s} {'theta':>9s} | {'improved':>26s} |"
        " paper Table 3 (r %, phi deg, theta)"
    ]
    for gait, row in per_gait.items():
        ref = PAPER_TABLE3.get(gait, (math.nan,) * 6)
        turn = is_turn_in_place(gait)
        theta, theta_i = (
            (row["theta_err_pct"], row["improved"].get("theta_err_pct", math.nan))
            if turn
            else (row["theta_err_deg"], row["improved"].get("theta_err_deg", math.nan))
        )
        unit = "%" if turn else "d"
        imp = row["improved"]
        # phi means nothing for turn-in-place (it hardly moves; the paper reports none)
        phi = f"{'-':>8s}" if turn else f"{row['phi_err_deg']:8.1f}"
        phi_i = f"{'-':>8s}" if turn else f"{imp.get('phi_err_deg', math.nan):8.1f}"
        summary_lines.append(
            f"{gait:15s} {row['r_err_pct']:8.1f} {phi} {theta:8.1f}{unit} |"
            f" {imp.get('r_err_pct', math.nan):8.1f} {phi_i} {theta_i:8.1f}{unit} |"
            f" {ref[0]}, {ref[2] if ref[2] is not None else '-'}, {ref[4]}{'%' if turn else ' deg'}"
        )
    return {
        **per_gait,
        "general_params": {"tau": paper.best["all"][0], "delta": paper.best["all"][1]},
        "variants": {label: r.as_dict() for label, r in shown.items()},
        "skipped_variants": dict(report.skipped),
        "dropped_joint_states": dropped,
        "params_files": {k: str(Path(v).relative_to(out)) for k, v in outcome.params_files.items()},
        "live_node": {
            "tau": params.tau,
            "delta": params.delta,
            "per_gait": {s.gait: row_dict(s) for s in summarise(live)},
            "max_abs_difference_to_offline_replay": node_vs_replay,
        },
        "tables": tables,
        "figures": {k: str(Path(v).relative_to(out)) for k, v in outcome.figures.items()},
        "summary_lines": summary_lines,
        "n_train": len(outcome.train_bags),
        "n_test": len(outcome.test_bags),
    }


def _fmt(x: object, digits: int = 1) -> str:
    if isinstance(x, float):
        return "n/a" if not math.isfinite(x) else f"{x:.{digits}f}"
    return str(x)


def write_report(results: dict, out: Path) -> Path:
    """``report.md`` and ``report.json`` in ``out``; returns the Markdown file's path."""
    json_results = {k: v for k, v in results.items() if k != "run"}
    run = results.get("run", {})
    odo = json_results.get("odometry", {})
    odo_json = {k: v for k, v in odo.items() if k not in ("tables", "summary_lines")}
    payload = {**json_results, "odometry": odo_json}
    snake_trials = run.get("trials", [])
    if snake_trials:
        paced = [t["twin"] for t in snake_trials]
        payload["snake_twin"] = {
            "min_real_time_factor": min(p["real_time_factor"] for p in paced),
            "max_busy_fraction": max(p["busy_fraction"] for p in paced),
            "overruns": sum(p["overruns"] for p in paced),
            "trials_run_again": [t["name"] for t in snake_trials if t["attempts"] > 1],
        }
    # What the README's tables show beside the run (tools/readme_tables.py reads only this
    # file): the paper's Table 3 per gait, and the run the report came from.
    for gait, ref in PAPER_TABLE3.items():
        if isinstance(odo_json.get(gait), dict):
            odo_json[gait] = {**odo_json[gait], "paper_table3": paper_table3_row(gait, ref)}
    payload["run"] = run_metadata(run)
    (out / "report.json").write_text(json.dumps(_jsonable(payload), indent=2))
    lines = ["# Demo report: the whole stack on the simulated robots", ""]
    lines += [
        "Run: "
        + "; ".join(
            f"{k} {'not recorded' if v is None else f'{v:.4g}' if isinstance(v, float) else v}"
            for k, v in payload["run"].items()
        ),
        "",
    ]
    if snake_trials:
        tw = payload["snake_twin"]
        again = tw["trials_run_again"]
        lines += [
            f"The snake's twin kept real time beside the whole stack: real-time factor at "
            f"least {tw['min_real_time_factor']:.3f} in every trial, its physics loop busy at "
            f"most {100 * tw['max_busy_fraction']:.0f} % of the wall time, {tw['overruns']} "
            f"overruns. Trials run again for lack of data: {', '.join(again) or 'none'}.",
            "",
        ]
    if odo:
        with_imu = any(isinstance(r, dict) and r.get("improved_imu") for r in odo.values())
        lines += [
            "## Snake odometry (virtual chassis) against ground truth",
            "",
            f"{odo['n_train']} training and {odo['n_test']} held-out trials through the whole "
            "stack (twin, driver, odometry, mocap bridge, planner over DDS). Held-out means "
            "with gait-specific (tau, delta) tuned on the training trials, next to the "
            "paper's Table 3 (turn-in-place: theta in %). *Improved*: per gait the model "
            "variant (slip factor, friction body motion) the odometry's `tune` tool chose "
            "among the joints-only ones on the training trials only (a richer variant only "
            "if its training error is lower by more than the margin, 5 %); its parameter "
            "files are in `odometry_params/`."
            + (
                " *With IMU*: the same choice among all the variants, those that take the "
                "heading from the twin's IMU (`/imu/data` in the bags) included."
                if with_imu
                else ""
            ),
            "",
            "| gait | tau (cm) | delta | r err % | phi err deg | theta err | improved r % | "
            "improved phi deg | improved theta | "
            + ("with IMU r % | with IMU phi deg | with IMU theta | " if with_imu else "")
            + "paper r % | paper phi deg | paper theta |",
            "|---|---|---|---|---|---|---|---|---|---|"
            + ("---|---|---|" if with_imu else "")
            + "---|---|",
        ]
        for gait, ref in PAPER_TABLE3.items():
            row = odo.get(gait)
            if not row:
                continue
            turn = is_turn_in_place(gait)
            theta = "theta_err_pct" if turn else "theta_err_deg"
            unit = " %" if turn else ""
            imp = row.get("improved", {})
            cells = [imp] + ([row.get("improved_imu", {})] if with_imu else [])
            variants = "".join(
                f"{_fmt(c.get('r_err_pct', math.nan))} | "
                f"{'-' if turn else _fmt(c.get('phi_err_deg', math.nan))} | "
                f"{_fmt(c.get(theta, math.nan))}{unit} | "
                for c in cells
            )
            lines.append(
                f"| {gait} | {_fmt(row['tau'] * 100, 2)} | {_fmt(row['delta'], 0)} | "
                f"{_fmt(row['r_err_pct'])} | {'-' if turn else _fmt(row['phi_err_deg'])} | "
                f"{_fmt(row[theta])}{unit} | {variants}{ref[0]} | "
                f"{'-' if ref[2] is None else ref[2]} | {ref[4]}{unit} |"
            )
        lines += ["", "Tables 2-4 layout, all variants, APE/RPE:", "", "```", odo["tables"], "```"]
        lines += [""] + [f"![{name}]({name})" for name in odo.get("figures", {}).values()] + [""]
    design = json_results.get("gait_design")
    if design:
        pi = math.pi
        lines += [
            "## Quadruped on poppy seeds: hierarchical gait design",
            "",
            "| gait | psi12 / pi | psi13 / pi | psi23 / pi | RFT sim m/cycle | predicted m | "
            "paper psi12, psi13, psi23 / pi |",
            "|---|---|---|---|---|---|---|",
        ]
        paper = {"snake": (0.75, 1.25, 0.5), "lizard": (1, 1, 0), "optimal": (1.13, 0.88, 0.25)}
        for key in ("snake", "lizard", "optimal"):
            g = design[key]
            lines.append(
                f"| {key} | {g['psi12'] / pi:.2f} | {g['psi13'] / pi:.2f} | "
                f"{g['psi23'] / pi:.2f} | {g['displacement_per_cycle_m']:.4f} | "
                f"{g['displacement_predicted_m']:.4f} | {', '.join(map(str, paper[key]))} |"
            )
        trials = json_results.get("quadruped_trials", {}).get("gaits", {})
        if trials:
            lines += [
                "",
                "The designed gaits on the quadruped's twin (granular RFT physics, 2 AX-12A and "
                "8 XL-320 emulated on one bus) through the real driver, planner and mocap "
                "bridge, from rest, against the design tool's offline RFT simulation:",
                "",
                "| gait | through the stack (cm/cycle) | design, offline (cm/cycle) | cycles |",
                "|---|---|---|---|",
            ]
            for key, g in trials.items():
                lines.append(
                    f"| {key} | {100 * g['displacement_per_cycle_m']:.2f} | "
                    f"{100 * g.get('design_displacement_per_cycle_m', math.nan):.2f} | "
                    f"{g.get('cycles', math.nan):.2f} |"
                )
            lines += ["", "![quadruped_displacement.png](quadruped_displacement.png)"]
        lines += [""] + [
            f"![{png.name}](quadruped/{png.name})"
            for png in sorted((out / "quadruped").glob("*.png"))
        ]
        lines.append("")
    failure = json_results.get("quadruped_failure")
    if failure:
        lines += failure_section(failure)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def failure_section(r: dict) -> list[str]:
    """The report's section on the quadruped's failure trial (:mod:`robot_sim.failure_trial`)."""
    from robot_sim.failure_trial import WINDOWS

    inst = r.get("instants_s", {})

    def at(key: str) -> str:
        return "never" if inst.get(key) is None else f"{inst[key]:.2f} s"

    lines = [
        "## Quadruped: a servo fails mid-walk",
        "",
        f"The {r.get('gait', 'optimal')} gait on the twin through the stack; the servo of "
        f"`{r['joint']}` made {r.get('fault', 'unresponsive')} at {at('fault')} into the "
        f"gait, the planner's detection from the driver's `/diagnostics` at {at('detected')}, "
        f"its switch to the re-designed gait at {at('switch')} (cross-fade until "
        f"{at('switch_done')}). Planner: {r['planner'].get('line', '')}",
        "",
        "| window | whole cycles | through the stack, mocap (cm/cycle) | planner's RFT "
        "prediction (cm/cycle) | RFT simulation, offline (cm/cycle) | lateral (cm/cycle) | "
        "heading (deg/cycle) |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, label in WINDOWS.items():
        w = r["windows"][key]
        lines.append(
            f"| {label} | {w['cycles']} ({w['from_s']:.0f} to {w['to_s']:.0f} s) | "
            f"{_fmt(100 * w['displacement_per_cycle_m'], 2)} | {_fmt(100 * w['predicted_m'], 2)} | "
            f"{_fmt(100 * w.get('rft_simulation_m', math.nan), 2)} | "
            f"{_fmt(100 * w['lateral_per_cycle_m'], 2)} | {_fmt(w['heading_per_cycle_deg'], 2)} |"
        )
    figure = r.get("figure", "quadruped_failure.png")
    lines += ["", f"![{figure}]({figure})", ""]
    return lines


def paper_table3_row(gait: str, ref: Sequence[float | None]) -> dict[str, float | None]:
    """One row of the motion-model paper's Table 3 (real robot, held out, per-gait
    parameters) under the keys of the demo's rows: ``(r %, dev, phi deg, dev, theta, dev)``,
    theta in % of the turn for turn-in-place, else in degrees; None where the paper has none."""
    theta = "theta_err_pct" if is_turn_in_place(gait) else "theta_err_deg"
    keys = ("r_err_pct", "r_err_pct_std", "phi_err_deg", "phi_err_deg_std", theta, theta + "_std")
    return dict(zip(keys, ref, strict=True))


def _git(*args: str) -> str | None:
    """``git args`` in this module's checkout (then the working directory); None outside git."""
    for cwd in (Path(__file__).resolve().parent, Path.cwd()):
        try:
            done = subprocess.run(
                ["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10, check=False
            )
        except (OSError, subprocess.SubprocessError):
            continue
        if done.returncode == 0:
            return done.stdout.strip()
    return None


def _process_wall_time_s() -> float | None:
    """Seconds since this process started (Linux ``/proc``, proc(5): ``starttime`` is field
    22 of ``/proc/self/stat`` in clock ticks after boot); None where there is no ``/proc``."""
    try:
        stat = Path("/proc/self/stat").read_text()
        uptime_s = float(Path("/proc/uptime").read_text().split()[0])
        start_ticks = int(stat.rsplit(")", 1)[1].split()[19])
        return uptime_s - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def cpu_times() -> list[int] | None:
    """The machine's CPU time so far, all CPUs together, in clock ticks: user, nice, system,
    idle, iowait, irq, softirq, steal (the first line of ``/proc/stat``, proc(5)); None where
    there is no ``/proc``."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return [int(v) for v in fields[1:9]]
    except (OSError, ValueError, IndexError):
        return None


def cpu_share(start: list[int] | None, end: list[int] | None) -> dict:
    """What the machine's CPUs did between two :func:`cpu_times`: ``cpu_busy_pct`` (running
    code: user, nice, system, irq, softirq) and ``cpu_steal_pct`` (wanting to run while the
    hypervisor ran other guests), in % of all CPUs' time; the context of a run's wall time.
    Empty without both samples."""
    if start is None or end is None:
        return {}
    d = [b - a for a, b in zip(start, end, strict=True)]
    total = sum(d)
    if total <= 0:
        return {}
    not_running = d[3] + d[4] + d[7]  # idle, iowait, steal
    return {
        "cpu_busy_pct": round(100.0 * (total - not_running) / total, 1),
        "cpu_steal_pct": round(100.0 * d[7] / total, 1),
    }


def run_metadata(run: dict | None = None) -> dict:
    """The run a report comes from: ``commit`` (``git rev-parse HEAD``, "unknown" outside
    git), ``dirty`` (tracked files outside ``results/`` differ from it), ``date`` (UTC, when
    the report was written), ``wall_time_s`` (of the process that wrote it: ``make demo``
    from its start), ``load_avg_1_5_15`` (os.getloadavg() then), and any plain value of the
    demo's own ``run`` dict (its per-trial list stays out), which override these."""
    # results/ is left out: a demo's own report.json is tracked and rewritten by every run.
    status = _git(
        "status", "--porcelain", "--untracked-files=no", "--", ":(top)", ":(top,exclude)results"
    )
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    wall = _process_wall_time_s()
    meta: dict = {
        "commit": _git("rev-parse", "HEAD") or "unknown",
        "dirty": None if status is None else bool(status),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "wall_time_s": None if wall is None else round(wall, 1),
        "load_avg_1_5_15": load,
    }
    for key, value in (run or {}).items():  # the report's own fields above take precedence
        if key != "trials" and not isinstance(value, list | tuple):
            meta.setdefault(key, value)
    return meta


def _jsonable(obj: object) -> object:
    """Plain JSON values: dataclasses and arrays unpacked, NaN and infinities as null."""
    if is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
