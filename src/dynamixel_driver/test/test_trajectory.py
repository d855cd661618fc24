"""Trajectory validation and following in time (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamixel_driver import DynamixelError, TrajectoryFollower, parse_trajectory

JOINTS = ["a", "b", "c"]
LIMITS = {"a": (-1.0, 1.0), "b": (-1.0, 1.0), "c": (0.0, 1.5)}
FAST = {"a": 100.0, "b": 100.0, "c": 100.0}  # rad/s: no limiting in the interpolation tests
S = 1_000_000_000


def follower(vmax=FAST, amax=0.0) -> TrajectoryFollower:
    return TrajectoryFollower(JOINTS, LIMITS, vmax, amax)


def parse(names, times, positions, clamp=False, velocities=None, velocity_limits=FAST):
    return parse_trajectory(
        names,
        times,
        positions,
        all_joints=JOINTS,
        limits=LIMITS,
        clamp=clamp,
        velocities=velocities,
        velocity_limits=velocity_limits,
    )


@pytest.mark.parametrize(
    ("names", "times", "positions", "match"),
    [
        (["a", "zz"], [S], [[0.0, 0.0]], "unknown joints \\['zz'\\]"),
        (["a", "a"], [S], [[0.0, 0.0]], "names a joint twice"),
        ([], [S], [[]], "names no joints"),
        (["a"], [], [], "no points"),
        (["a"], [S], [[0.0, 1.0]], "point 0 has 2 positions for 1 joints"),
        (["a"], [S, 2 * S], [[0.0], [math.nan]], "point 1 has a non-finite position for a"),
        (["a"], [S], [[math.inf]], "non-finite"),
        (["a"], [2 * S, S], [[0.0], [0.1]], "strictly increase"),
        (["a"], [S, S], [[0.0], [0.1]], "strictly increase"),
        (
            ["c"],
            [S],
            [[-0.5]],
            r"leaves the joint limits: point 0: c = -0\.5 rad outside \[0\.0, 1\.5\]",
        ),
    ],
)
def test_bad_trajectories_are_rejected(names, times, positions, match) -> None:
    with pytest.raises(DynamixelError, match=match):
        parse(names, times, positions)


def test_clamping_is_reported() -> None:
    t = parse(["a", "c"], [S], [[2.0, 0.5]], clamp=True)
    assert t.positions.tolist() == [[1.0, 0.5]]
    assert t.clamped == ("point 0: a = 2.0 rad outside [-1.0, 1.0]",)


def test_follow_interpolates_in_time() -> None:
    f = follower()
    f.set_current({0: 0.0, 1: 0.2, 2: 0.0})
    f.start(parse(["a", "c"], [S, 2 * S], [[0.5, 1.0], [1.0, 0.0]]), start_ns=10 * S, now_ns=10 * S)
    assert f.sample(10 * S) == pytest.approx([0.0, 0.2, 0.0])
    assert f.sample(10 * S + S // 2) == pytest.approx([0.25, 0.2, 0.5])
    assert f.sample(11 * S) == pytest.approx([0.5, 0.2, 1.0])
    assert f.sample(11 * S + S // 2) == pytest.approx([0.75, 0.2, 0.5])
    assert f.sample(20 * S) == pytest.approx([1.0, 0.2, 0.0])
    assert not f.active


def test_new_trajectory_replaces_without_jump() -> None:
    f = follower()
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.start(parse(["a"], [2 * S], [[1.0]]), start_ns=0, now_ns=0)
    mid = f.sample(S)[0]
    assert mid == pytest.approx(0.5)
    f.start(parse(["a"], [S], [[-1.0]]), start_ns=S, now_ns=S)  # arrives at t = 1 s
    assert f.sample(S)[0] == pytest.approx(mid)  # continues from where it was
    assert f.sample(S + S // 2)[0] == pytest.approx((mid - 1.0) / 2)
    assert f.sample(2 * S)[0] == pytest.approx(-1.0)


CYCLE_NS, GRID_NS = 25_000_000, 50_000_000  # the driver's control period, the planner's dt_s


def _gait_plan(t0_ns: int, n: int = 40):
    """A planner's plan of one gait on its time grid: n points from t0, with speeds."""
    t = (t0_ns + GRID_NS * np.arange(n)) * 1e-9
    q = np.column_stack([0.6 * np.sin(2.0 * t), 0.4 * np.cos(3.0 * t), 0.7 + 0.5 * np.sin(t)])
    v = np.column_stack([1.2 * np.cos(2.0 * t), -1.2 * np.sin(3.0 * t), 0.5 * np.cos(t)])
    times = (GRID_NS * np.arange(n)).tolist()
    return parse(JOINTS, times, q.tolist(), velocities=v.tolist())


@pytest.mark.parametrize("amax", [0.0, 20.0])
def test_a_re_sent_plan_commands_the_same_whenever_it_arrives(amax: float) -> None:
    """The planner re-sends its gait every 0.1 s, stamped on its 50 ms grid; in two runs of one
    simulation its messages reach the driver at different instants, one before and one after
    the control cycle (25 ms) inside the plan's first segment. The set-points of every cycle
    are the same, bit for bit (a splice at the arrival instant made them differ by up to
    3 AX-12A ticks in the snake's trials)."""
    runs = []
    for arrival_ns in (1_000_000, 30_000_000):
        f = follower(vmax={"a": 3.0, "b": 3.0, "c": 3.0}, amax=amax)
        f.set_current({0: 0.0, 1: 0.4, 2: 0.7})
        f.start(_gait_plan(0), start_ns=0, now_ns=0)
        plans = [k * 2 * GRID_NS for k in range(1, 9)]  # stamps of the re-sent plans
        out = []
        for cycle in range(1, 40):
            now = cycle * CYCLE_NS
            while plans and plans[0] + arrival_ns < now:  # arrived since the last cycle
                stamp = plans.pop(0)
                f.start(_gait_plan(stamp), stamp, stamp + arrival_ns)
            out.append(f.sample(now))
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_plan_that_does_not_continue_the_path_starts_from_the_set_points() -> None:
    f = follower()
    f.set_current({0: 0.0, 1: 0.4, 2: 0.7})
    f.start(_gait_plan(0), start_ns=0, now_ns=0)
    before = f.sample(50_000_000)
    f.start(_gait_plan(10 * S), start_ns=50_000_000, now_ns=50_000_000)  # another gait
    np.testing.assert_allclose(f.sample(50_000_000), before, atol=1e-12)


def test_points_in_the_past_are_dropped_and_late_trajectories_rejected() -> None:
    f = follower()
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.start(parse(["b"], [S, 3 * S], [[0.9], [0.1]]), start_ns=0, now_ns=2 * S)
    assert f.sample(2 * S)[1] == pytest.approx(0.0)  # from the set-point, not a jump to 0.5
    assert f.sample(3 * S)[1] == pytest.approx(0.1)
    with pytest.raises(DynamixelError, match=r"ended 4\.000 s before it arrived, more than 0 s"):
        f.start(parse(["b"], [S], [[0.5]]), start_ns=0, now_ns=5 * S)


def test_a_late_trajectory_within_the_lateness_goes_to_its_last_point() -> None:
    """A stop that came 0.4 s after its time is still a stop: its last point, at the limit."""
    f = follower({"a": 1.0, "b": 1.0, "c": 1.0})
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.sample(10 * S)
    late = parse(["a", "b"], [S // 2, S], [[0.9, 0.9], [0.2, -0.1]])
    with pytest.raises(DynamixelError, match=r"more than 0\.3 s"):
        f.start(late, start_ns=9 * S - 4 * S // 10, now_ns=10 * S, late_ns=3 * S // 10)
    f.start(late, start_ns=9 * S - 4 * S // 10, now_ns=10 * S, late_ns=S)
    assert f.last_start_late == "it ended 0.400 s before it arrived: going to its last point"
    q = run_cycles(f, 10 * S, 20)
    assert q[4][:2] == pytest.approx([0.1, -0.1])  # 1 rad/s: 0.1 rad in 0.1 s, b there
    assert q[9][:2] == pytest.approx([0.2, -0.1])
    assert not f.active


def test_zero_stamp_point_at_time_zero_means_go_now() -> None:
    """header.stamp = 0 means "now": a single point at time_from_start 0 is a command to go
    there at once (the node passes start_ns = now_ns for a zero stamp)."""
    f = follower()
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.sample(5 * S - S // 100)
    f.start(parse(["a"], [0], [[0.7]]), start_ns=5 * S, now_ns=5 * S)
    assert f.sample(5 * S + S // 100)[0] == pytest.approx(0.7)  # at 100 rad/s: 10 ms
    with pytest.raises(DynamixelError, match="before it arrived"):  # stamped, and late
        f.start(parse(["a"], [0], [[0.2]]), start_ns=5 * S, now_ns=5 * S + 1)


def test_unknown_setpoints_stay_unknown() -> None:
    """A joint whose servo is not armed has no set-point: a trajectory does not give it one."""
    f = follower()
    assert np.isnan(f.sample(0)).all()
    f.start(parse(["a"], [S], [[0.5]]), start_ns=0, now_ns=0)
    assert np.isnan(f.sample(S // 2)).all()
    f.set_current({0: 0.1})  # armed: from where it is, the trajectory for it cancelled
    assert f.sample(S)[0] == pytest.approx(0.1)


# ---------------------------------------------------------------- velocity and acceleration
CYCLE = S // 50  # the quadruped's control cycle, 20 ms


def run_cycles(f: TrajectoryFollower, t0: int, n: int, dt: int = CYCLE) -> list[np.ndarray]:
    return [f.sample(t0 + k * dt) for k in range(1, n + 1)]


def test_a_1_ms_full_range_trajectory_is_followed_at_the_velocity_limit() -> None:
    """Issue 10 item 3: the set-point never moves faster than the limit; it arrives when
    distance / limit says, and the limiting is reported once, at start."""
    vmax = {"a": 2.0, "b": 2.0, "c": 3.0}
    f = follower(vmax)
    f.set_current({0: -1.0, 1: 0.0, 2: 0.0})
    f.sample(0)
    f.start(parse(["a", "c"], [S // 1000], [[1.0, 1.5]]), start_ns=0, now_ns=0)
    assert f.last_start_notes == (
        "a asks 2000.000 rad/s, limited to 2.000 rad/s",
        "c asks 1500.000 rad/s, limited to 3.000 rad/s",
    )
    samples = np.array([f.sample(0), *run_cycles(f, 0, 100)])
    rate = np.abs(np.diff(samples, axis=0)) / (CYCLE / S)
    assert rate[:, 0].max() <= 2.0 + 1e-9 and rate[:, 2].max() <= 3.0 + 1e-9
    assert rate[:, 0].max() == pytest.approx(2.0)  # and it does go at the limit
    # Arrival: 2 rad at 2 rad/s = 1.0 s = cycle 50; 1.5 rad at 3 rad/s = 0.5 s = cycle 25.
    arrived_a = int(np.argmax(samples[:, 0] == 1.0))
    arrived_c = int(np.argmax(samples[:, 2] == 1.5))
    assert (arrived_a, arrived_c) == (50, 25)
    assert samples[:, 1].tolist() == [0.0] * len(samples)  # b not named: held
    assert not f.active and f.ended_ns == 50 * CYCLE


def test_limits_hold_under_irregular_cycles_and_stalls() -> None:
    """A 150 ms stall of the control loop moves the set-point by at most 150 ms x limit."""
    f = follower({"a": 1.5, "b": 1.5, "c": 1.5})
    f.set_current({0: -1.0, 1: -1.0, 2: 0.0})
    f.sample(0)
    f.start(parse(["a", "b"], [1], [[1.0, 1.0]]), start_ns=0, now_ns=0)
    times = [0, 7, 20, 170, 171, 200, 390, 395, 1000, 2000]
    prev, prev_t = f.sample(0), 0
    for ms in times[1:]:
        q = f.sample(ms * 1_000_000)
        assert np.all(np.abs(q[:2] - prev[:2]) <= 1.5 * (ms - prev_t) / 1000 + 1e-12), ms
        prev, prev_t = q, ms
    assert prev[:2].tolist() == [1.0, 1.0]


def test_feasible_trajectories_are_followed_exactly() -> None:
    f = follower({"a": 1.0, "b": 1.0, "c": 1.0})
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.sample(0)
    f.start(parse(["a"], [S], [[0.5]]), start_ns=0, now_ns=0)
    assert f.last_start_notes == ()
    q = run_cycles(f, 0, 50)
    assert [x[0] for x in q] == pytest.approx([0.5 * (k + 1) / 50 for k in range(50)])


def test_velocities_are_honoured_with_cubic_hermite() -> None:
    """Position and velocity at each point as given; in between the Hermite cubic."""
    f = follower({"a": 5.0, "b": 5.0, "c": 5.0})
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.sample(0)
    traj = parse(
        ["a"],
        [S, 2 * S],
        [[0.5], [0.6]],
        velocities=[[1.0], [0.0]],
        velocity_limits=FAST,
    )
    f.start(traj, start_ns=0, now_ns=0)
    q = np.array([x[0] for x in run_cycles(f, 0, 100)])
    t = np.arange(1, 101) * CYCLE / S
    # first segment: q0=0, v0=0 (at rest), q1=0.5, v1=1, h=1
    s = t[:50]
    expected = (-2 * s**3 + 3 * s**2) * 0.5 + (s**3 - s**2) * 1.0
    assert q[:50] == pytest.approx(expected, abs=1e-12)
    v = np.diff(q) / (CYCLE / S)
    assert v[48] == pytest.approx(1.0, abs=0.05) and v[50] == pytest.approx(1.0, abs=0.1)
    assert q[-1] == pytest.approx(0.6)


def test_bad_velocities_are_rejected() -> None:
    with pytest.raises(DynamixelError, match="for every point and joint"):
        parse_trajectory(
            ["a"],
            [S, 2 * S],
            [[0.1], [0.2]],
            velocities=[[0.1], []],
            all_joints=JOINTS,
            limits=LIMITS,
            velocity_limits=FAST,
        )
    with pytest.raises(DynamixelError, match="non-finite velocity for a"):
        parse_trajectory(
            ["a"],
            [S],
            [[0.1]],
            velocities=[[math.nan]],
            all_joints=JOINTS,
            limits=LIMITS,
            velocity_limits=FAST,
        )
    with pytest.raises(DynamixelError, match=r"asks a for -7\.000 rad/s, beyond its velocity"):
        parse_trajectory(
            ["a"],
            [S],
            [[0.1]],
            velocities=[[-7.0]],
            all_joints=JOINTS,
            limits=LIMITS,
            velocity_limits={"a": 6.0},
        )


def test_hermite_overshoot_between_points_is_limited_and_reported() -> None:
    """Velocities within the limit at the points can still ask more in between."""
    f = follower({"a": 2.0, "b": 2.0, "c": 2.0})
    f.set_current({0: 0.0, 1: 0.0, 2: 0.0})
    f.sample(0)
    traj = parse(["a"], [S // 4], [[0.9]], velocities=[[0.0]])
    f.start(traj, start_ns=0, now_ns=0)
    assert len(f.last_start_notes) == 1 and "limited to 2.000" in f.last_start_notes[0]
    q = np.array([f.sample(0)[0]] + [x[0] for x in run_cycles(f, 0, 60)])
    assert np.abs(np.diff(q)).max() <= 2.0 * CYCLE / S + 1e-12
    assert q[-1] == pytest.approx(0.9)


def test_acceleration_limit_gives_a_trapezoid() -> None:
    """vmax 2 rad/s, a 10 rad/s^2, 2 rad: 0.2 s up, 0.8 s at 2 rad/s, 0.2 s down = 1.2 s."""
    f = follower({"a": 2.0, "b": 2.0, "c": 2.0}, amax=10.0)
    f.set_current({0: -1.0, 1: 0.0, 2: 0.0})
    f.sample(0)
    f.start(parse(["a"], [1], [[1.0]]), start_ns=0, now_ns=0)
    dt = S // 1000  # sample at 1 kHz for a fine check
    q = np.array([f.sample(0)[0]] + [x[0] for x in run_cycles(f, 0, 2000, dt)])
    v = np.diff(q) / 1e-3
    assert np.abs(v).max() <= 2.0 + 1e-9
    assert np.abs(np.diff(v)).max() <= 10.0 * 1e-3 * (1 + 1e-6)
    arrival_ms = int(np.argmax(q == 1.0))
    assert 1195 <= arrival_ms <= 1215, arrival_ms
    assert q.max() == pytest.approx(1.0) and q.max() <= 1.0  # no overshoot past the target


def test_a_point_at_exactly_the_limit_is_accepted() -> None:
    """Issue 10 item 6: the driver accepts exactly the URDF limits (no tolerance either way)."""
    from articulated_description import load_servo_map
    from articulated_description.description import joint_limits

    servo_map = load_servo_map("quadruped")
    urdf = joint_limits("quadruped")
    joints = [s.joint for s in servo_map.servos]
    limits = {s.joint: (s.min_rad, s.max_rad) for s in servo_map.servos}
    assert limits == {j: (urdf[j].lower, urdf[j].upper) for j in joints}
    upper = [urdf[j].upper for j in joints]
    traj = parse_trajectory(joints, [S], [upper], all_joints=joints, limits=limits)
    assert traj.positions[0].tolist() == upper
    above = [math.nextafter(u, math.inf) for u in upper]
    with pytest.raises(DynamixelError, match="leaves the joint limits"):
        parse_trajectory(joints, [S], [above], all_joints=joints, limits=limits)


def test_velocity_limits_are_the_lower_of_urdf_and_servo_model() -> None:
    from articulated_description import load_servo_map
    from articulated_description.description import joint_limits
    from dynamixel_driver.trajectory import joint_velocity_limits

    servo_map = load_servo_map("quadruped")
    urdf = {j: lim.velocity for j, lim in joint_limits("quadruped").items()}
    v = joint_velocity_limits(servo_map.servos, urdf)
    ax = math.tau * 59.0 / 60  # AX-12A no-load 59 rpm (e-manual)
    xl = math.tau * 114.0 / 60  # XL-320 114 rpm
    for s in servo_map.servos:
        top = ax if s.model == "AX-12A" else xl
        assert v[s.joint] == pytest.approx(min(urdf[s.joint], top))
    slower = {j: 1.0 for j in urdf}
    assert set(joint_velocity_limits(servo_map.servos, slower, 0.5).values()) == {0.5}
    with pytest.raises(DynamixelError, match=r"in \(0, 1\]"):
        joint_velocity_limits(servo_map.servos, urdf, 1.5)
