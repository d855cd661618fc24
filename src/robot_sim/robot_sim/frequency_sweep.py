"""The snake's gaits against their frequency: how much of the odometry's error is inertia.

The paper's motion model (section 3, eq. 10-15) and every variant of it here see joint
angles only: they predict the same displacement per cycle whatever the gait's speed. A
real body (and the MuJoCo twin) also has inertia. Where a gait's odometry error comes from
its dynamics, it shrinks as the gait slows down towards quasi-static motion, and so does its
spread over the points of the cycle a trial starts at; where it comes from the contact
model (slip, friction), slowing the gait does not remove it.

This runs each gait (``gait_planner`` presets) at several multiples of its frequency
(``SerpenoidGait.scaled``), entered at several points of its cycle, for whole cycles on the
offline twin (``robot_sim.offline_trials.generate_trial``: MuJoCo, joint angles at the
driver's 40 Hz and AX-12A resolution), and scores the paper's model with the paper's
Table 2 weights (``OdometryParams()``) on each (eq. 17-19). Per gait and frequency it
reports the distance travelled per cycle, the ratio of the true distance to the predicted
one (of the turns for turn-in-place; 1: the kinematic model is right) and the eq. 17-19
errors, each over the start points.

``python -m robot_sim.frequency_sweep`` writes ``results/frequency_sweep/report.json`` and
``frequency_sweep.png`` there (``--out DIR`` elsewhere) and prints the table; the robot_sim
README's table is generated from the committed report (``make readme-tables``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gait_planner.serpenoid import preset
from robot_sim.offline_trials import GAITS, TrialSpec, generate_trials
from virtual_chassis_odom.metrics import is_turn_in_place

__all__ = ["FACTORS", "STARTS", "SweepRow", "main", "measure", "summarise", "sweep_plan"]

FACTORS = (0.25, 0.5, 1.0, 1.5)  #: multiples of each preset's frequency
STARTS = (0.0, 0.25, 0.5, 0.75)  #: where in the cycle the trials start (fractions)
CYCLES = 3  #: whole gait cycles per trial


def sweep_plan(
    gaits: Sequence[str] = GAITS,
    factors: Sequence[float] = FACTORS,
    starts: Sequence[float] = STARTS,
    cycles: int = CYCLES,
) -> list[TrialSpec]:
    """One forward trial per gait, frequency factor and start point, ``cycles`` long."""
    specs = []
    for gait in gaits:
        for factor in factors:
            period = preset(gait).scaled(frequency=factor).period_s
            for start in starts:
                specs.append(
                    TrialSpec(
                        name=f"{gait}_x{factor:g}_at{start:g}",
                        gait_name=gait,
                        start_time=start * period,
                        direction=1,
                        duration=cycles * period,
                        split="test",
                        seed=0,
                        frequency=factor,
                    )
                )
    return specs


@dataclass(frozen=True)
class SweepRow:
    """One gait at one frequency factor, over its start points.

    ``true_cm_per_cycle`` and ``ratio`` (true over predicted distance; for turn-in-place,
    true over predicted turn) as (mean, min, max);
    ``r_pct``, ``phi_deg``, ``theta_deg``, ``theta_pct`` the mean eq. 17-19 errors of the
    paper's model (``r_pct`` of the robot length and ``theta_pct`` of the turn for
    turn-in-place, as in Tables 3 and 4).
    """

    gait: str
    factor: float
    period_s: float
    trials: int
    true_cm_per_cycle: tuple[float, float, float]
    ratio: tuple[float, float, float]
    r_pct: float
    phi_deg: float
    theta_deg: float
    theta_pct: float


def measure(specs: Sequence[TrialSpec], workers: int | None = None) -> list[dict]:
    """Run the trials and score the paper's model on each: one dict per trial."""
    from virtual_chassis_odom import OdometryParams
    from virtual_chassis_odom.tuning import evaluate_trials

    workers = workers or 2
    trials = []
    for k in range(0, len(specs), 2 * workers):  # in chunks, to show progress
        chunk = specs[k : k + 2 * workers]
        trials += generate_trials(chunk, workers=min(workers, len(chunk)))
        print(f"[{len(trials)}/{len(specs)}] trials run", file=sys.stderr, flush=True)
    results = evaluate_trials(trials, OdometryParams(), with_evo=False)
    rows = []
    for spec, result in zip(specs, results, strict=True):
        e = result.errors
        period = spec.base_gait().period_s
        cycles = spec.duration / period
        if is_turn_in_place(spec.gait_name):  # what the gait is for: its turn
            true, predicted = e.measured.theta, e.predicted.theta
        else:
            true, predicted = e.measured.r, e.predicted.r
        rows.append(
            {
                "trial": spec.name,
                "gait": spec.gait_name,
                "factor": spec.frequency,
                "start": spec.start_time / period,
                "period_s": period,
                "true_cm_per_cycle": 100.0 * e.measured.r / cycles,
                "predicted_cm_per_cycle": 100.0 * e.predicted.r / cycles,
                "true_turn_deg_per_cycle": math.degrees(e.measured.theta) / cycles,
                "ratio": true / predicted if predicted != 0 else math.inf,
                "r_pct": e.r_pct,
                "phi_deg": e.phi_deg,
                "theta_deg": e.theta_deg,
                "theta_pct": e.theta_pct,
            }
        )
    return rows


def summarise(rows: Sequence[dict]) -> list[SweepRow]:
    """Per gait and frequency factor, over the start points (in the order of ``rows``)."""
    groups: dict[tuple[str, float], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["gait"], row["factor"]), []).append(row)

    def spread(values: list[float]) -> tuple[float, float, float]:
        return (float(np.mean(values)), float(np.min(values)), float(np.max(values)))

    out = []
    for (gait, factor), group in groups.items():
        true = [g["true_cm_per_cycle"] for g in group]
        ratio = [g["ratio"] for g in group]
        out.append(
            SweepRow(
                gait,
                factor,
                group[0]["period_s"],
                len(group),
                spread(true),
                spread(ratio),
                *(float(np.mean([g[k] for g in group])) for k in _ERRORS),
            )
        )
    return out


_ERRORS = ("r_pct", "phi_deg", "theta_deg", "theta_pct")


def format_row(r: dict) -> str:
    """One :class:`SweepRow` (as its dict, as the report holds it) as a Markdown row; the
    turn in % of the turn for turn-in-place only, phi for the translating gaits only."""
    turn = is_turn_in_place(r["gait"])
    true, ratio = r["true_cm_per_cycle"], r["ratio"]
    return (
        f"| {r['gait']} | {r['factor']:g} | {r['period_s']:.2f} | {true[0]:.1f} "
        f"({true[1]:.1f} to {true[2]:.1f}) | {ratio[0]:.2f} ({ratio[1]:.2f} to {ratio[2]:.2f}) "
        f"| {r['r_pct']:.1f} | {'-' if turn else format(r['phi_deg'], '.1f')} "
        f"| {r['theta_deg']:.1f} | {format(r['theta_pct'], '.1f') if turn else '-'} |"
    )


def format_table(rows: Sequence[SweepRow]) -> str:
    """The summary as a Markdown table."""
    lines = [
        "| gait | x frequency | period (s) | true distance (cm/cycle) | true / predicted (turn) "
        "| r (%) | phi (deg) | theta (deg) | theta (% of turn) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(format_row(r.__dict__))
    return "\n".join(lines)


def plot(rows: Sequence[dict], path: Path) -> Path:
    """Per gait: true over predicted distance per trial against the frequency factor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gaits = list(dict.fromkeys(r["gait"] for r in rows))
    fig, axes = plt.subplots(1, len(gaits), figsize=(3.2 * len(gaits), 3.2), squeeze=False)
    for ax, gait in zip(axes[0], gaits, strict=True):
        mine = [r for r in rows if r["gait"] == gait]
        for start in sorted({r["start"] for r in mine}):
            pts = sorted((r["factor"], r["ratio"]) for r in mine if r["start"] == start)
            ax.plot(*zip(*pts, strict=True), "o-", ms=3, label=f"start {start:g}")
        ax.axhline(1.0, color="0.6", lw=0.8)
        ax.set_title(gait)
        ax.set_xlabel("x preset frequency")
    axes[0][0].set_ylabel("true / predicted (distance; turn-in-place: turn)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/frequency_sweep"))
    ap.add_argument("--gaits", nargs="+", default=list(GAITS), choices=GAITS)
    ap.add_argument("--factors", nargs="+", type=float, default=list(FACTORS))
    ap.add_argument("--starts", nargs="+", type=float, default=list(STARTS))
    ap.add_argument("--cycles", type=int, default=CYCLES)
    ap.add_argument("--workers", type=int, default=None, help="simulation processes")
    args = ap.parse_args(argv)
    if any(f <= 0 for f in args.factors) or args.cycles < 1:
        ap.error("--factors must be positive and --cycles at least 1")
    args.out.mkdir(parents=True, exist_ok=True)
    specs = sweep_plan(args.gaits, args.factors, args.starts, args.cycles)
    rows = measure(specs, args.workers)
    summary = summarise(rows)
    from robot_sim.report import run_metadata

    command = "python -m robot_sim.frequency_sweep " + " ".join(argv or sys.argv[1:])
    report = {
        "run": run_metadata({"command": command.strip()}),
        "params": "OdometryParams() (the paper's model, Table 2 weights)",
        "cycles": args.cycles,
        "trials": rows,
        "summary": [s.__dict__ for s in summary],
        "table_md": format_table(summary),  # what the README shows (make readme-tables)
    }
    (args.out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    plot(rows, args.out / "frequency_sweep.png")
    print(report["table_md"])
    print(f"wrote {args.out / 'report.json'} and {args.out / 'frequency_sweep.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
