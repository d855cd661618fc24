"""``evaluate`` and ``tune``: the paper's errors and parameter tuning on rosbag2 trials.

``python -m virtual_chassis_odom evaluate BAG...`` replays each bag's joint states through
the model and prints eq. 17 to 20 per trial and per gait (and APE/RPE from ``evo``);
``python -m virtual_chassis_odom tune --train BAG... --test BAG...`` searches (τ, δ) and
prints Tables 2 to 4 with a Figure-7 heatmap. Both write ``--json FILE`` and PNG plots.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from virtual_chassis_odom.bags import (
    DEFAULT_JOINT_TOPIC,
    DEFAULT_ODOM_TOPIC,
    joint_input_from_config,
    read_trial,
)
from virtual_chassis_odom.config import load_config, params_from_config
from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.joint_input import REASONS
from virtual_chassis_odom.model import MotionModel
from virtual_chassis_odom.tuning import (
    DEFAULT_DELTAS,
    DEFAULT_TAUS,
    evaluate_trials,
    format_summary_table,
    plot_heatmap,
    plot_paths,
    summarise,
    tune,
)

__all__ = ["evaluate_main", "main", "tune_main"]


def _clean(obj):
    """JSON-safe: NaN and infinity become null, numpy scalars floats."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        default="snake16",
        help="parameter YAML, or a robot name for this package's config/<robot>.yaml",
    )
    parser.add_argument("--tau", type=float, help="override tau (m)")
    parser.add_argument("--delta", type=float, help="override delta")
    parser.add_argument("--gait", help="gait label for every bag (default: from the bag's name)")
    parser.add_argument("--joint-topic", default=DEFAULT_JOINT_TOPIC)
    parser.add_argument("--pose-topic", help="ground-truth PoseStamped topic (default: config)")
    parser.add_argument("--odom-topic", default=DEFAULT_ODOM_TOPIC)
    parser.add_argument("--json", type=Path, help="write the results as JSON to this file")
    parser.add_argument("--out-dir", type=Path, default=Path("."), help="where PNGs go")
    parser.add_argument("--no-plots", action="store_true")


def _setup(args):
    config = load_config(args.config)
    if args.tau is not None:
        config["tau"] = args.tau
    if args.delta is not None:
        config["delta"] = args.delta
    params = params_from_config(config)
    pose_topic = args.pose_topic or str(config["pose_topic"])
    return params, pose_topic, config


def _read(paths: Sequence[str], args, params, pose_topic: str, config):
    names = MotionModel.from_params(params).joint_names
    return [
        read_trial(
            p,
            names,
            gait=args.gait,
            joint_topic=args.joint_topic,
            pose_topic=pose_topic,
            odom_topic=args.odom_topic,
            joint_input=joint_input_from_config(config, names),  # a fresh one per bag
        )
        for p in paths
    ]


def _dropped_lines(bag_trials) -> list[str]:
    """One line per trial: joint states read, used, and every dropped one by reason."""
    lines = []
    for b in bag_trials:
        used = len(b.trial.stamps_ns)
        reasons = ", ".join(
            f"{n} {REASONS.get(k, 'outside the ground truth time span')} ({k})"
            for k, n in b.dropped.items()
        )
        held = f"; {b.held} with held joints (degraded)" if b.held else ""
        lines.append(
            f"{b.trial.name}: {b.read} joint states, {used} used, "
            f"{b.read - used} dropped{': ' + reasons if reasons else ''}{held}"
        )
    return lines


def _trial_table(results) -> str:
    head = (
        f"{'trial':<24}{'gait':<15}{'r_true(m)':>10}{'r_est':>8}{'eps_r':>8}{'eps_phi':>9}"
        f"{'eps_th':>8}{'eq.20':>8}{'APE(m)':>8}{'RPE(m)':>8}"
    )
    rows = [head, "-" * len(head)]
    for r in results:
        e = r.errors
        rows.append(
            f"{r.trial:<24}{r.gait:<15}{e.measured.r:10.3f}{e.predicted.r:8.3f}{e.eps_r:8.3f}"
            f"{e.eps_phi:9.3f}{e.eps_theta:8.3f}{e.total:8.3f}"
            f"{r.evo.get('ape_rmse_m', math.nan):8.3f}{r.evo.get('rpe_rmse_m', math.nan):8.3f}"
        )
    return "\n".join(rows)


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    """The ``evaluate`` tool."""
    parser = argparse.ArgumentParser(
        prog="evaluate", description="Paper's errors (eq. 17-20) and APE/RPE on trial bags."
    )
    parser.add_argument("bags", nargs="+", help="rosbag2 directories, one trial each")
    parser.add_argument(
        "--use-recorded-odom",
        action="store_true",
        help="evaluate the odometry recorded in the bag instead of replaying the joint states",
    )
    parser.add_argument("--no-evo", action="store_true", help="skip APE/RPE")
    _common(parser)
    args = parser.parse_args(argv)
    try:
        params, pose_topic, config = _setup(args)
        bag_trials = _read(args.bags, args, params, pose_topic, config)
        trials = [b.trial for b in bag_trials]
        replay = evaluate_trials(trials, params, with_evo=not args.no_evo)
        deviations = {}
        for b, r in zip(bag_trials, replay, strict=True):
            if b.recorded_odom is not None:
                deviations[b.trial.name] = float(np.abs(b.recorded_odom - r.poses).max())
        results = replay
        if args.use_recorded_odom:
            missing = [b.trial.name for b in bag_trials if b.recorded_odom is None]
            if missing:
                raise OdometryError(f"bags {missing} hold no odometry on {args.odom_topic}")
            results = evaluate_trials(
                trials,
                params,
                with_evo=not args.no_evo,
                estimates=[b.recorded_odom for b in bag_trials],
            )
    except OdometryError as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 2
    print(f"tau = {params.tau:g} m, delta = {params.delta:g}")
    print("\n".join(_dropped_lines(bag_trials)))
    print(_trial_table(results))
    print()
    print(format_summary_table(summarise(results), "per gait"))
    for name, dev in deviations.items():
        print(f"{name}: recorded {args.odom_topic} vs offline replay, max |difference| = {dev:.3g}")
    out = {
        "tau_m": params.tau,
        "delta": params.delta,
        "source": "recorded_odom" if args.use_recorded_odom else "replay",
        "trials": [r.as_dict() for r in results],
        "summary": [s.as_dict() for s in summarise(results)],
        "recorded_vs_replay_max_abs": deviations,
        "rejected_joint_states": {b.trial.name: b.rejected for b in bag_trials},
        "dropped_joint_states": {b.trial.name: b.dropped for b in bag_trials},
    }
    if args.json:
        args.json.write_text(json.dumps(_clean(out), indent=2))
    if not args.no_plots:
        args.out_dir.mkdir(parents=True, exist_ok=True)
        print(f"plot: {plot_paths(results, trials, args.out_dir / 'evaluate_paths.png')}")
    return 0


def tune_main(argv: Sequence[str] | None = None) -> int:
    """The ``tune`` tool."""
    parser = argparse.ArgumentParser(
        prog="tune", description="Grid search of tau and delta (Tables 2-4, Figure 7)."
    )
    parser.add_argument("--train", nargs="+", required=True, help="training trial bags")
    parser.add_argument("--test", nargs="+", required=True, help="held-out trial bags")
    parser.add_argument("--taus", type=float, nargs="+", default=list(DEFAULT_TAUS), help="m")
    parser.add_argument("--deltas", type=float, nargs="+", default=list(DEFAULT_DELTAS))
    _common(parser)
    args = parser.parse_args(argv)
    try:
        params, pose_topic, config = _setup(args)
        train_bags = _read(args.train, args, params, pose_topic, config)
        test_bags = _read(args.test, args, params, pose_topic, config)
        train = [b.trial for b in train_bags]
        test = [b.trial for b in test_bags]
        result = tune(train, test, params, args.taus, args.deltas)
    except OdometryError as exc:
        print(f"tune: {exc}", file=sys.stderr)
        return 2
    print("\n".join(_dropped_lines(train_bags + test_bags)))
    print(result.tables())
    if args.json:
        args.json.write_text(json.dumps(_clean(result.as_dict()), indent=2))
    if not args.no_plots:
        args.out_dir.mkdir(parents=True, exist_ok=True)
        print(f"heatmap: {plot_heatmap(result, args.out_dir / 'tune_heatmap.png')}")
        print(f"paths: {plot_paths(result.general, test, args.out_dir / 'tune_paths.png')}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m virtual_chassis_odom evaluate|tune ...``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    tools = {"evaluate": evaluate_main, "tune": tune_main}
    if not argv or argv[0] not in tools:
        print("usage: python -m virtual_chassis_odom {evaluate,tune} [--help]", file=sys.stderr)
        return 2
    return tools[argv[0]](argv[1:])


def _evaluate_entry() -> None:
    raise SystemExit(evaluate_main())


def _tune_entry() -> None:
    raise SystemExit(tune_main())
