"""Trials from rosbag2 files and the evaluate / tune tools, on bags written offline."""

from __future__ import annotations

import json
import sqlite3
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from virtual_chassis_odom import (
    MotionModel,
    OdometryError,
    OdometryParams,
    odometry_from_joint_trajectory,
    read_trial,
    write_trial_bag,
)
from virtual_chassis_odom.bags import raw_messages
from virtual_chassis_odom.cli import main
from virtual_chassis_odom.synthetic import sidewinding, slithering

NAMES = MotionModel.from_params(OdometryParams()).joint_names


def _write(path, gait, phase: float, scale: float = 1.1, n: int = 200):
    t = np.linspace(phase, phase + 2 * np.pi, n)
    q = gait(t)
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * 20_000_000
    truth = odometry_from_joint_trajectory(q) * [scale, scale, 1.0]
    # put the truth in some world frame: rotated and shifted
    c, s = np.cos(0.7), np.sin(0.7)
    world = np.column_stack(
        [
            2 + c * truth[:, 0] - s * truth[:, 1],
            -1 + s * truth[:, 0] + c * truth[:, 1],
            truth[:, 2] + 0.7,
        ]
    )
    write_trial_bag(path, stamps, NAMES, q, world)
    return q, stamps, world


def test_read_trial_round_trip(tmp_path) -> None:
    q, stamps, world = _write(tmp_path / "sidewind_01", sidewinding, 0.0)
    bag = read_trial(tmp_path / "sidewind_01", NAMES)
    assert bag.trial.gait == "sidewind" and bag.rejected == 0 and bag.recorded_odom is None
    np.testing.assert_array_equal(bag.trial.stamps_ns, stamps)
    np.testing.assert_allclose(bag.trial.joint_positions, q, atol=0)
    np.testing.assert_allclose(bag.trial.true_poses, world, atol=1e-12)
    with pytest.raises(OdometryError, match="no /mocap/other topic"):
        read_trial(tmp_path / "sidewind_01", NAMES, pose_topic="/mocap/other")


def test_raw_messages_of_one_topic_and_of_none(tmp_path) -> None:
    _, stamps, _ = _write(tmp_path / "sidewind_01", sidewinding, 0.0, n=20)
    joints = raw_messages(tmp_path / "sidewind_01", "/joint_states")
    assert len(joints) == len(stamps)
    assert raw_messages(tmp_path / "sidewind_01", "/no_such_topic") == []


def test_evaluate_cli_prints_tables_and_json(tmp_path, capsys) -> None:
    _write(tmp_path / "sidewind_01", sidewinding, 0.0, scale=1.1)
    _write(tmp_path / "slither_01", slithering, 0.5, scale=0.8)
    out_json = tmp_path / "eval.json"
    rc = main(
        [
            "evaluate",
            str(tmp_path / "sidewind_01"),
            str(tmp_path / "slither_01"),
            "--json",
            str(out_json),
            "--out-dir",
            str(tmp_path),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "sidewind_01" in text and "per gait" in text
    data = json.loads(out_json.read_text())
    by = {t["trial"]: t for t in data["trials"]}
    # truth = 1.1 x the model's path: eps_r = (1.1 - 1) / 1.1, no angle errors
    assert by["sidewind_01"]["eps_r"] == pytest.approx(0.1 / 1.1, abs=1e-9)
    assert by["sidewind_01"]["eps_phi"] == pytest.approx(0.0, abs=1e-9)
    assert by["sidewind_01"]["eps_theta"] == pytest.approx(0.0, abs=1e-9)
    assert by["slither_01"]["eps_r"] == pytest.approx(-0.2 / 0.8, abs=1e-9)
    assert by["sidewind_01"]["ape_rmse_m"] > 0
    assert (tmp_path / "evaluate_paths.png").stat().st_size > 1000


def test_tune_cli_and_module_entry_point(tmp_path) -> None:
    for k, phase in enumerate((0.0, 1.0, 2.0)):
        _write(tmp_path / f"sidewind_{k}", sidewinding, phase)
    out_json = tmp_path / "tune.json"
    cmd = [
        sys.executable,
        "-m",
        "virtual_chassis_odom",
        "tune",
        "--train",
        str(tmp_path / "sidewind_0"),
        str(tmp_path / "sidewind_1"),
        "--test",
        str(tmp_path / "sidewind_2"),
        "--taus",
        "0.01",
        "0.075",
        "--deltas",
        "-15",
        "1",
        "--variants",  # the friction fit is slow; the tuner's own tests search it
        "paper",
        "paper+slip",
        "--json",
        str(out_json),
        "--out-dir",
        str(tmp_path),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Table 2" in done.stdout and "Table 4" in done.stdout
    assert "paper+slip: trial 2/2" in done.stderr  # progress
    data = json.loads(out_json.read_text())
    assert set(data["paper"]["best"]) == {"sidewind", "all"}
    assert set(data["params_files"]) == {"sidewind", "all"}
    assert (tmp_path / "tune_heatmap.png").stat().st_size > 1000


def test_cli_reports_bad_bags(tmp_path, capsys) -> None:
    assert main(["evaluate", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err == f"evaluate: cannot read {tmp_path / 'missing'}: no such bag directory\n"


def _corrupt(bag: Path, kind: str) -> None:
    """Spoil a written bag in one of the ways a disk, a copy or a crash does."""
    db3 = next(bag.glob("*.db3"))
    meta = bag / "metadata.yaml"
    if kind == "missing_db3":
        db3.unlink()
    elif kind == "truncated_db3":
        data = db3.read_bytes()
        db3.write_bytes(data[: len(data) // 3])
    elif kind == "corrupt_db3":  # the sqlite header and first pages overwritten
        data = bytearray(db3.read_bytes())
        data[:4096] = bytes(range(256)) * 16
        db3.write_bytes(bytes(data))
    elif kind == "garbage_metadata":
        meta.write_bytes(b"\x00\xff{[: not: yaml: ][\n\t- - -\n")
    elif kind == "wrong_metadata":  # valid YAML, not a rosbag2 description
        meta.write_text("rosbag2_bagfile_information: 42\n")
    elif kind == "missing_metadata":
        meta.unlink()
    elif kind == "corrupt_message":  # one joint state's CDR cut short
        with sqlite3.connect(db3) as db:
            db.execute("UPDATE messages SET data = x'000100' WHERE id = 7")
    elif kind == "nan_truth":
        with sqlite3.connect(db3) as db:
            (topic_id,) = db.execute(
                "SELECT id FROM topics WHERE name = '/mocap/snake16/pose'"
            ).fetchone()
            rows = db.execute(
                "SELECT id, data FROM messages WHERE topic_id = ? ORDER BY id LIMIT 3", (topic_id,)
            ).fetchall()
            for row_id, data in rows:  # the pose ends the CDR: position x, y, z, orientation
                data = bytearray(data)
                data[-7 * 8 : -6 * 8] = struct.pack("<d", float("nan"))  # position.x
                db.execute("UPDATE messages SET data = ? WHERE id = ?", (bytes(data), row_id))
    else:
        raise AssertionError(kind)


CORRUPT_KINDS = (
    "missing_db3",
    "truncated_db3",
    "corrupt_db3",
    "garbage_metadata",
    "wrong_metadata",
    "missing_metadata",
    "corrupt_message",
    "nan_truth",
)


@pytest.mark.parametrize("kind", CORRUPT_KINDS)
def test_evaluate_on_an_unreadable_bag_says_why_in_one_line(tmp_path, kind) -> None:
    """Through the CLI as a user runs it: exit 2, one line on stderr, no traceback."""
    bag = tmp_path / "sidewind_01"
    _write(bag, sidewinding, 0.0, n=60)
    _corrupt(bag, kind)
    done = subprocess.run(
        [sys.executable, "-m", "virtual_chassis_odom", "evaluate", str(bag), "--no-plots"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"evaluate: cannot read {bag}: "), lines[0]
    assert "Traceback" not in done.stderr + done.stdout
    if kind == "nan_truth":
        assert "NaN" in lines[0] and "ground truth" in lines[0]


def test_tune_on_an_unreadable_bag_says_why_in_one_line(tmp_path) -> None:
    good, bad = tmp_path / "sidewind_0", tmp_path / "sidewind_1"
    _write(good, sidewinding, 0.0, n=60)
    _write(bad, sidewinding, 1.0, n=60)
    _corrupt(bad, "truncated_db3")
    done = subprocess.run(
        [
            *(sys.executable, "-m", "virtual_chassis_odom", "tune", "--train", str(good)),
            *("--test", str(bad), "--taus", "0.075", "--deltas", "-15", "--no-plots"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.splitlines() == [done.stderr.strip()]
    assert done.stderr.startswith(f"tune: cannot read {bad}: ")


@pytest.mark.parametrize("ahead_ns", [1_500_000_000, -60_000_000])
def test_clocks_apart_are_refused_and_aligned_on_request(tmp_path, capsys, ahead_ns) -> None:
    """A robot clock 1.5 s ahead of (or 60 ms behind) the recorder's, which stamped the
    truth: evaluate refuses the bag; --align-clocks evaluates it as if synchronised."""
    synced, skewed = tmp_path / "sidewind_synced", tmp_path / "sidewind_skewed"
    q, stamps, world = _write(synced, sidewinding, 0.0)
    write_trial_bag(skewed, stamps, NAMES, q, world, robot_clock_ahead_ns=ahead_ns)
    assert read_trial(synced, NAMES).clock_offset_ns == 0
    no_evo = ["--no-plots", "--no-evo"]
    assert main(["evaluate", str(skewed), *no_evo]) == 2
    err = capsys.readouterr().err
    way = "ahead of" if ahead_ns > 0 else "behind"
    assert f"clock {abs(ahead_ns) * 1e-9:.3f} s {way} the ground truth's" in err, err
    assert "chrony" in err and "--align-clocks" in err
    rows = {}
    for name, bag, extra in (("synced", synced, []), ("aligned", skewed, ["--align-clocks"])):
        out = tmp_path / f"{name}.json"
        assert main(["evaluate", str(bag), *no_evo, "--json", str(out), *extra]) == 0
        rows[name] = json.loads(out.read_text())
    assert rows["aligned"]["clock_offset_s"]["sidewind_skewed"] == pytest.approx(ahead_ns * 1e-9)
    assert rows["aligned"]["clock_shift_s"]["sidewind_skewed"] == pytest.approx(-ahead_ns * 1e-9)
    for k in ("eps_r", "eps_phi", "eps_theta"):
        assert rows["aligned"]["trials"][0][k] == rows["synced"]["trials"][0][k], k
    aligned = read_trial(skewed, NAMES, align_clocks=True)
    np.testing.assert_array_equal(aligned.trial.stamps_ns, stamps)


def test_clock_check_can_be_loosened_and_then_pairs_the_wrong_instants(tmp_path) -> None:
    """60 ms behind, read with the limit raised: the truth is paired 60 ms off (what the
    check exists to prevent), and the estimate is still reported."""
    q, stamps, world = _write(tmp_path / "sidewind_synced", sidewinding, 0.0)
    write_trial_bag(tmp_path / "b", stamps, NAMES, q, world, robot_clock_ahead_ns=-60_000_000)
    b = read_trial(tmp_path / "b", NAMES, max_clock_offset_s=0.1)
    assert b.clock_offset_ns == -60_000_000 and b.clock_shift_ns == 0
    np.testing.assert_array_equal(b.trial.stamps_ns, stamps[3:] - 60_000_000)  # 3 outside truth


def test_missing_ground_truth_is_an_error_not_a_metric(tmp_path, capsys) -> None:
    bag = tmp_path / "sidewind_01"
    t = np.linspace(0.0, 2 * np.pi, 50)
    stamps = 1_000_000_000 + np.arange(50, dtype=np.int64) * 20_000_000
    write_trial_bag(bag, stamps, NAMES, sidewinding(t))  # the pose topic, with no message
    assert main(["evaluate", str(bag), "--no-plots"]) == 2
    assert "no ground truth" in capsys.readouterr().err


def test_dropped_samples_are_counted_on_stdout_with_the_reason(tmp_path, capsys) -> None:
    """A future stamp mid-bag drops that one sample (not the 129 after it), and says so."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    n = 150
    q, stamps, _ = _write(tmp_path / "clean", sidewinding, 0.0, n=n)
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    bag = tmp_path / "sidewind_02"

    def joint_state(ns: int, row) -> bytes:
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id="",
        )
        msg = types["sensor_msgs/msg/JointState"](
            header=header,
            name=list(NAMES),
            position=np.asarray(row, float),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        return store.serialize_cdr(msg, msg.__msgtype__)

    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "clean"]) as reader:
        poses = [
            (ts, bytes(raw)) for c, ts, raw in reader.messages() if c.topic == "/mocap/snake16/pose"
        ]
    with Writer(bag, version=9) as writer:
        js = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        ps = writer.add_connection(
            "/mocap/snake16/pose", "geometry_msgs/msg/PoseStamped", typestore=store
        )
        for k in range(n):
            ns = int(stamps[k])
            writer.write(js, ns, joint_state(ns, q[k]))
            if k == 20:  # stamped 10^6 s ahead of the recording clock
                writer.write(js, ns + 1, joint_state(ns + 10**15, q[k]))
            if k == 30:  # one joint at 1e300 rad
                row = q[k].copy()
                row[3] = 1e300
                writer.write(js, ns + 1, joint_state(ns + 1, row))
        for ts, raw in poses[5:]:  # the truth starts 5 samples late
            writer.write(ps, ts, raw)
    out = tmp_path / "e.json"
    assert main(["evaluate", str(bag), "--no-plots", "--no-evo", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith("sidewind_02:"))
    assert line.startswith(f"sidewind_02: {n + 2} joint states, {n - 5} used, 7 dropped: ")
    assert "1 stamp more than max_clock_skew_s ahead of the clock (future_stamp)" in line
    assert "(out_of_limits)" in line and "5 outside the ground truth time span" in line
    dropped = json.loads(out.read_text())["dropped_joint_states"]["sidewind_02"]
    assert dropped == {"future_stamp": 1, "out_of_limits": 1, "outside_truth": 5}
    # the sample 10^6 s ahead does not count as a clock 10^6 s ahead (bags.py, _LAG_RANK)
    assert json.loads(out.read_text())["clock_offset_s"]["sidewind_02"] == 0.0


def test_imu_in_a_bag_is_matched_as_the_node_matches_it(tmp_path) -> None:
    """A bag with sensor_msgs/Imu: read_trial finds the topic, gives each joint state the
    IMU orientation at its stamp, and NaN where the IMU is silent (a 0.2 s gap); the offline
    replay then equals the online model fed the same rotations (None in the gap), which is
    what the node does, and ``evaluate --params-file`` with imu_topic set uses them."""
    from scipy.spatial.transform import Rotation

    from virtual_chassis_odom import VirtualChassisOdometry
    from virtual_chassis_odom.bags import AUTO
    from virtual_chassis_odom.config import DEFAULTS, write_params_file

    n = 200
    q = sidewinding(np.linspace(0, 2 * np.pi, n))
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * 20_000_000
    yaw = np.linspace(0, 1.0, n)  # the root link turns by 1 rad, whatever the joints say
    quats = Rotation.from_euler("z", yaw[:, None]).as_quat()
    gap = (np.arange(n) >= 80) & (np.arange(n) < 90)  # 10 samples, 0.2 s > imu_max_age_s
    write_trial_bag(
        tmp_path / "sidewind_imu",
        stamps,
        NAMES,
        q,
        odometry_from_joint_trajectory(q),
        imu_quats_xyzw=quats[~gap],
        imu_stamps_ns=stamps[~gap],
    )
    trial = read_trial(tmp_path / "sidewind_imu", NAMES, imu_topic=AUTO).trial
    assert trial.imu_rotations.shape == (n, 3, 3)
    missing = ~np.isfinite(trial.imu_rotations).all(axis=(1, 2))
    # the first 40 ms of the gap take the last sample before it (within imu_max_age_s 0.05 s;
    # the one after the gap is not recorded yet when they are), the rest have none
    want = gap.copy()
    want[80:82] = False
    np.testing.assert_array_equal(missing, want)
    np.testing.assert_allclose(
        trial.imu_rotations[~gap], Rotation.from_quat(quats[~gap]).as_matrix(), atol=1e-12
    )
    np.testing.assert_allclose(trial.imu_rotations[80:82], trial.imu_rotations[[79, 79]])
    offline = odometry_from_joint_trajectory(q, imu_rotations=trial.imu_rotations)
    odo = VirtualChassisOdometry()
    online = np.array(
        [
            odo.update(q[k], int(stamps[k]), None if missing[k] else trial.imu_rotations[k])
            for k in range(n)
        ]
    )
    np.testing.assert_allclose(online, offline, atol=1e-9)
    assert offline[-1, 2] != pytest.approx(odometry_from_joint_trajectory(q)[-1, 2], abs=0.05)
    params = write_params_file(tmp_path / "imu.yaml", {**DEFAULTS, "imu_topic": "/imu"})
    out = tmp_path / "imu.json"
    rc = main(
        [
            "evaluate",
            str(tmp_path / "sidewind_imu"),
            "--params-file",
            str(params),
            *("--json", str(out), "--no-plots", "--no-evo"),
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["imu_topic"] == "/imu"
    truth = odometry_from_joint_trajectory(q)
    theta_true = truth[-1, 2] - truth[0, 2]
    assert data["trials"][0]["eps_theta"] == pytest.approx(
        (theta_true - offline[-1, 2]) / np.pi, abs=1e-9
    )
