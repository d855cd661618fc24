#!/usr/bin/env python3
"""Two `make demo` runs' trial bags side by side: where do two runs of one commit part?

    python tools/compare_demo_bags.py results/demo/bags /tmp/run2/bags

For every trial bag the two runs share, per topic: the message counts, whether every stamp
is the same relative to the trial's first joint state (two runs start their trials at
different absolute simulated times, after stack start-ups of different lengths), and for
``/joint_states`` how many messages hold the same positions bit for bit, and the largest
difference (rad, and in ticks of the AX-12A's 0.29 deg, e-manual "Present Position"). Then
a summary over all trials. Needs the workspace's venv and install (rosbags, numpy, the
packages); exit 0, or 2 if a directory holds no bags.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from articulated_common.bags import messages
from articulated_common.stamps import to_ns
from dynamixel_driver.control_table import model_by_name

#: one AX-12A position tick (the driver's model table: 300 deg over 1024 ticks)
TICK_RAD = model_by_name("AX-12A").rad_per_tick


def read_bag(path: Path) -> dict[str, tuple[list[int], list[np.ndarray]]]:
    """``topic -> (stamps ns, payload)``: joint positions for JointState, else position."""
    out: dict[str, tuple[list[int], list[np.ndarray]]] = {}
    for topic, _, msg in messages(path):
        if msg.__msgtype__ == "sensor_msgs/msg/JointState":
            value = np.asarray(msg.position, dtype=float)
        elif hasattr(msg, "pose"):
            pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
            value = np.array([pose.position.x, pose.position.y, pose.position.z])
        else:
            value = np.zeros(0)
        stamps, values = out.setdefault(topic, ([], []))
        stamps.append(to_ns(msg.header.stamp))
        values.append(value)
    return out


def compare_trial(a: Path, b: Path) -> dict[str, object]:
    """One trial's comparison (see the module docstring)."""
    ra, rb = read_bag(a), read_bag(b)
    t0a, t0b = ra["/joint_states"][0][0], rb["/joint_states"][0][0]
    row: dict[str, object] = {"trial": a.name, "topics": {}}
    for topic in sorted(set(ra) | set(rb)):
        sa, va = ra.get(topic, ([], []))
        sb, vb = rb.get(topic, ([], []))
        same_stamps = [s - t0a for s in sa] == [s - t0b for s in sb]
        entry: dict[str, object] = {"n": (len(sa), len(sb)), "same_stamps": same_stamps}
        if len(va) == len(vb) and va and va[0].size:
            pairs = zip(va, vb, strict=True)
            diff = np.array([abs(x - y).max() if x.shape == y.shape else np.inf for x, y in pairs])
            entry["identical"] = int(np.count_nonzero(diff == 0))
            entry["max_diff"] = float(diff.max())
        row["topics"][topic] = entry
    return row


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    dirs = [Path(p) for p in args]
    names = [sorted(p.name for p in d.iterdir() if (p / "metadata.yaml").exists()) for d in dirs]
    shared = sorted(set(names[0]) & set(names[1]))
    if not shared:
        print(f"no trial bags in both {dirs[0]} and {dirs[1]}", file=sys.stderr)
        return 2
    bit_identical = 0
    worst = {"stamps": 0, "joint_rad": 0.0, "pose_m": 0.0}
    print(
        f"{'trial':20s} {'stamps':>7s} {'joint states same':>18s} {'max rad':>8s} "
        f"{'ticks':>5s} {'max pose m':>10s}"
    )
    for name in shared:
        row = compare_trial(dirs[0] / name, dirs[1] / name)
        topics = row["topics"]
        stamps_same = all(t["same_stamps"] for t in topics.values())
        js = topics["/joint_states"]
        poses = [t.get("max_diff", 0.0) for k, t in topics.items() if k.startswith("/mocap")]
        pose = max(poses, default=0.0)
        worst["stamps"] += not stamps_same
        worst["joint_rad"] = max(worst["joint_rad"], js.get("max_diff", np.inf))
        worst["pose_m"] = max(worst["pose_m"], pose)
        bit_identical += js.get("identical") == js["n"][0] and pose == 0.0 and stamps_same
        print(
            f"{name:20s} {'same' if stamps_same else 'DIFFER':>7s} "
            f"{js.get('identical', 0):>8d} of {js['n'][0]:<7d} {js.get('max_diff', np.inf):8.4f} "
            f"{js.get('max_diff', np.inf) / TICK_RAD:5.1f} {pose:10.5f}"
        )
    print(
        f"{len(shared)} trials: {bit_identical} with the same joint states and poses bit for "
        f"bit, {worst['stamps']} with any stamp apart; largest joint difference "
        f"{worst['joint_rad']:.4f} rad ({worst['joint_rad'] / TICK_RAD:.1f} AX-12A ticks), "
        f"largest pose difference {worst['pose_m'] * 1000:.2f} mm"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
