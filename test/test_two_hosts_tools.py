"""The two-host test bed's tools on their own: the evaluation's clock check on a bag
recorded across two clocks, the clock offset library, the namespaces' clean-up after a
failure. Fast; the namespace test needs root (skipped elsewhere, never under CI=true)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT / "tools"
sys.path.insert(0, str(TOOLS))

import netns_testbed  # noqa: E402

NAMES = [f"joint_{i:02d}" for i in range(1, 17)]


def _write_bag(path: Path, robot_ahead_ns: int, latency_ns: int = 2_000_000) -> None:
    """Joint states and odometry stamped on a robot clock ``robot_ahead_ns`` ahead of the
    recorder's, poses on the recorder's clock; received ``latency_ns`` (+ jitter) later."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types

    def header(ns: int):
        return t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id="",
        )

    start = 1_800_000_000 * 10**9
    with Writer(path, version=9) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        pose = w.add_connection(
            "/mocap/snake16/pose", "geometry_msgs/msg/PoseStamped", typestore=store
        )
        events = []
        for i in range(100):  # 50 Hz joint states, lab time of the sample
            lab_ns = start + i * 20_000_000
            msg = t["sensor_msgs/msg/JointState"](
                header=header(lab_ns + robot_ahead_ns),
                name=NAMES,
                position=np.zeros(16),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            recv = lab_ns + latency_ns + (i * 37 % 100) * 50_000  # jitter 0..5 ms, least 0
            events.append((recv, js, msg))
        for i in range(240):  # 120 Hz poses
            lab_ns = start + i * 8_333_333
            msg = t["geometry_msgs/msg/PoseStamped"](
                header=header(lab_ns),
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            )
            events.append((lab_ns + 4_000_000 + latency_ns, pose, msg))
        for recv, conn, msg in sorted(events, key=lambda e: e[0]):
            w.write(conn, recv, store.serialize_cdr(msg, msg.__msgtype__))


@pytest.mark.parametrize("robot_ahead_ns", [1_500_000_000, -300_000_000])
def test_evaluate_refuses_two_clocks_and_estimates_the_offset_past_the_jitter(
    tmp_path: Path, robot_ahead_ns: int
) -> None:
    """The bag's clock estimate (``virtual_chassis_odom.bags``) on a bag as a lab records
    it: delays of 2 to 7 ms, jittered. Biased by the shortest delays (the poses' 6 ms against
    the joint states' third shortest, 2.1 ms), not by the jitter's spread."""
    from virtual_chassis_odom import read_trial

    bag = tmp_path / "sidewinding_00"
    _write_bag(bag, robot_ahead_ns)
    b = read_trial(bag, NAMES, align_clocks=True)
    assert b.clock_offset_ns == robot_ahead_ns + 3_900_000
    assert b.clock_shift_ns == -b.clock_offset_ns
    evaluate = [sys.executable, "-m", "virtual_chassis_odom", "evaluate", str(bag), "--no-plots"]
    refused = subprocess.run(evaluate, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2
    way = "ahead of" if robot_ahead_ns > 0 else "behind"
    assert f"s {way} the ground truth's" in refused.stderr and "chrony" in refused.stderr


NO_CC = subprocess.run(["which", "cc"], capture_output=True).returncode != 0


@pytest.fixture(scope="module")
def clock_offset_lib(tmp_path_factory) -> Path:
    if NO_CC:
        pytest.skip("no C compiler (cc)")
    lib = tmp_path_factory.mktemp("preload") / "libclockoffset.so"
    src = TOOLS / "clock_offset_preload.c"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-o", str(lib), str(src), "-ldl"], check=True)
    return lib


def test_clock_offset_library_moves_the_wall_clock_only(clock_offset_lib: Path) -> None:
    probe = (
        "import time, datetime; m = time.monotonic(); w = time.time_ns(); "
        "print(w, time.clock_gettime_ns(time.CLOCK_MONOTONIC), time.time())"
    )
    env = dict(os.environ, LD_PRELOAD=str(clock_offset_lib), CLOCK_OFFSET_NS="-2500000000")
    before = (time.time_ns(), time.monotonic_ns())
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    after = (time.time_ns(), time.monotonic_ns())
    wall, mono, wall_s = out.stdout.split()
    assert before[0] - 2.5e9 <= int(wall) <= after[0] - 2.5e9
    assert before[1] <= int(mono) <= after[1]  # monotonic untouched
    assert abs(float(wall_s) - int(wall) * 1e-9) < 0.1


# Under the library: a sleep until 0.2 s from now on the shifted clock (clock_nanosleep,
# TIMER_ABSTIME), and how often an rclpy timer at 40 Hz fires in 2 s (Fast DDS's wait set
# waits on absolute CLOCK_REALTIME deadlines). Without the deadlines moved back, the sleep
# lasted 1.7 s and the timer fired 2 times in 3 s.
DEADLINE_PROBE = """
import ctypes, time
import rclpy
libc = ctypes.CDLL(None)

class Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]

wake = time.time_ns() + 200_000_000
t0 = time.monotonic()
REALTIME, ABSTIME = 0, 1
libc.clock_nanosleep(REALTIME, ABSTIME, ctypes.byref(Timespec(wake // 10**9, wake % 10**9)), None)
slept = time.monotonic() - t0
rclpy.init()
node = rclpy.create_node("clock_offset_probe")
fired = []
node.create_timer(1 / 40, lambda: fired.append(1))
t0 = time.monotonic()
while time.monotonic() - t0 < 2.0:
    rclpy.spin_once(node, timeout_sec=0.1)
print(slept, len(fired))
"""


@pytest.mark.parametrize("offset_ns", [1_500_000_000, -1_500_000_000])
def test_clock_offset_library_keeps_deadlines_on_the_processes_clock(
    clock_offset_lib: Path, offset_ns: int
) -> None:
    env = dict(os.environ, LD_PRELOAD=str(clock_offset_lib), CLOCK_OFFSET_NS=str(offset_ns))
    env["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)  # no other test's nodes
    out = subprocess.run(
        [sys.executable, "-c", DEADLINE_PROBE], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    slept, fired = out.stdout.split()
    assert 0.19 < float(slept) < 0.7, slept  # the offset is 1.5 s: late by it is 1.7 s
    # 80 due; at least half of them on a busy machine, against 2 with wrong deadlines
    assert int(fired) >= 40, fired


def test_testbed_removes_namespaces_and_processes_after_a_failure() -> None:
    why = netns_testbed.unavailable()
    if why and os.environ.get("CI") == "true":
        pytest.fail(f"CI must run the namespace tests, but: {why}")
    if why:
        pytest.skip(why)
    bed = netns_testbed.Testbed(f"tt{os.getpid() % 100000}", subnet="10.78.0")
    sleeper = None
    # a duration no other process on the machine uses: the check below reads all of ps
    nap = f"300.{os.getpid()}"
    with pytest.raises(RuntimeError, match="on purpose"), bed:
        sleeper = bed.popen("lab", ["sleep", nap])
        # a grandchild that left the session: only `ip netns pids` finds it
        bed.run("robot", ["sh", "-c", f"setsid sleep {nap} >/dev/null 2>&1 &"], 10.0)
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert all(ns in listed for ns in bed.namespaces())
        raise RuntimeError("on purpose")
    assert sleeper is not None and sleeper.poll() is not None
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not [ns for ns in bed.namespaces() if ns in listed], listed
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert f"sleep {nap}" not in ps
