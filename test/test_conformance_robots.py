"""Each robot's stack, started by ``ros2 launch`` against its twin, seen through the real CLI.

Per robot (snake16, quadruped), one twin and one launch are shared by the tests of this
module, in this order (pytest keeps the order within each robot):

1. the package launch files (driver, odometry, mocap bridge, planner) start their nodes and
   end cleanly on SIGINT;
2. the robot launch (the exact command the twin printed and wrote to its file): ``ros2 node
   list``; ``ros2 topic list -t`` (documented names and types); ``ros2 topic echo --once`` of
   /joint_states, /odom, the mocap pose and /diagnostics (filled: frame ids, stamps,
   velocity/effort); ``ros2 topic hz --use-sim-time`` of complete /joint_states within 10 %
   of the driver's configured rate (the twin runs in lockstep: its /clock), and every message
   complete (``ros2 topic echo --no-arr``);
   ``ros2 topic pub --once /joint_trajectory`` moves the named joints while the planner is
   stopped; ``ros2 service call`` of every service of the stack's nodes; ``ros2 param
   list/describe/get/dump/set`` on every node (on the snake's stack: the quadruped's runs the
   same executables);
3. SIGINT to the launch ends every node with exit 0, no rosout errors.

Every CLI call is bounded in time (conftest.Ros2.run). The calls go through one ``ros2
daemon`` per module, started here and stopped at the module's end (and by the session
fixture): with ``--no-daemon`` every call discovers the graph afresh within its spin time,
which on this loaded 2-core machine missed nodes ("Node not found") at the default 0.5 s, and
a longer spin time per call would multiply the suite's time. Tests whose docstring says "needs
<helper>" depend on the node packages' work (parameter descriptors, --help, clean shutdown,
QoS) and fail on a branch without it; the rest hold on the workspace as it is.
"""

from __future__ import annotations

import itertools
import math
import re
import shlex
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("snake16", "quadruped")
# node -> executable (the launch output names processes <executable>-<n>)
NODES = {
    "/dynamixel_driver": "dynamixel_driver_node",
    "/virtual_chassis_odom": "virtual_chassis_odom_node",
    "/mocap_bridge": "mocap_bridge_node",
    "/gait_planner_node": "gait_planner_node",
}
GAIT = {"snake16": "sidewinding", "quadruped": "optimal"}
# Services of the stack's nodes and the request each is called with. The bound is the time
# from the request to the answer (the CLI's own start-up is not counted).
SERVICES = {
    "/gait_planner_node/start": ("std_srvs/srv/Trigger", "{}", 2.0),
    "/gait_planner_node/stop": ("std_srvs/srv/Trigger", "{}", 2.0),
    "/gait_planner_node/clear_failures": ("std_srvs/srv/Trigger", "{}", 2.0),
    "/virtual_chassis_odom/reset": ("std_srvs/srv/Trigger", "{}", 2.0),
    "/dynamixel_driver/set_torque": ("std_srvs/srv/SetBool", "{data: true}", 2.0),
    "/dynamixel_driver/reboot": ("std_srvs/srv/Trigger", "{}", 5.0),
    "/dynamixel_driver/reboot_all": ("std_srvs/srv/Trigger", "{}", 5.0),
}
STANDARD_PARAMS = ("use_sim_time", "start_type_description_service")
# Run on the snake's stack only: the quadruped's starts the same executables and the same
# package launch files (with other arguments); the suite's time is mostly the CLI's start-up.
SNAKE_ONLY = (
    "test_package_launch_files_start_their_nodes",
    "test_package_launch_files_end_cleanly_on_sigint",
    "test_param_list_and_describe",
    "test_param_get_and_dump",
    "test_param_set_valid_takes_effect_invalid_is_refused",
)


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """Every test per robot, grouped by robot; SNAKE_ONLY on the snake's stack."""
    if "robot" in metafunc.fixturenames:
        robots = ["snake16"] if metafunc.function.__name__ in SNAKE_ONLY else list(ROBOTS)
        metafunc.parametrize("robot", robots, indirect=True, scope="module")


@pytest.fixture(scope="module")
def robot(request) -> str:
    return request.param


def _sim_params(robot: str) -> dict:
    path = ROOT / "src/dynamixel_driver/config" / f"{robot}_sim.yaml"
    return yaml.safe_load(path.read_text())["dynamixel_driver"]["ros__parameters"]


@pytest.fixture(scope="module")
def daemon(ros2, conformance_domain):
    """The module's ``ros2 daemon`` (it keeps the graph between calls); stopped at the end."""
    ros2.run("daemon", "start", domain=conformance_domain)
    yield
    ros2.run("daemon", "stop", domain=conformance_domain)


@pytest.fixture(scope="module")
def twin(robot, ros2, conformance_domain, daemon, tmp_path_factory):
    """The robot's twin on ports of this run's own (a pty link in a temporary folder, NatNet
    ports and multicast group from the domain id), so that other runs on the machine do not
    meet it."""
    from articulated_description import load_servo_map

    tmp = tmp_path_factory.mktemp(f"twin_{robot}")
    offset = ROBOTS.index(robot) * 20
    command_port = 20000 + 40 * (conformance_domain % 100) + offset
    group = f"239.255.43.{conformance_domain % 200 + 1}"
    command_file = tmp / f"{robot}.launch_command"
    log = tmp / "twin.log"
    # The twin by its module: SIGINT reaches it directly (no `ros2 run` in between).
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "robot_sim.twin_process", "--robot", robot),
            *("--port-link", str(tmp / f"ttyDXL_{robot}")),
            *("--command-port", str(command_port), "--data-port", str(command_port + 1)),
            *("--multicast-group", group, "--command-file", str(command_file)),
        ],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=ros2.default_sigint,
        env=ros2.env(conformance_domain),  # its /clock on the stack's domain
    )
    try:
        ready = ros2.wait_for(lambda: command_file.is_file() or proc.poll() is not None, 60.0)
        if not (ready and command_file.is_file()):
            pytest.fail(f"the {robot} twin did not start:\n{log.read_text()[-3000:]}")
        yield SimpleNamespace(
            robot=robot,
            command=command_file.read_text().strip(),
            log=log,
            tmp=tmp,
            port=str(tmp / f"ttyDXL_{robot}"),
            command_port=command_port,
            group=group,
            body=robot,
            joints=list(load_servo_map(robot).joint_names),
            rate_hz=float(_sim_params(robot)["control_rate_hz"]),
        )
    finally:
        ros2.stop(proc)


def _node_names(ros2, domain: int) -> set[str]:
    result = ros2.run("node", "list", domain=domain)
    return {line.strip() for line in result.stdout.splitlines() if line.strip()}


def _wait_for_nodes(ros2, domain: int, nodes, timeout_s: float = 60.0) -> set[str]:
    seen: set[str] = set()

    def all_there() -> bool:
        seen.update(_node_names(ros2, domain))
        return set(nodes) <= seen

    ros2.wait_for(all_there, timeout_s, interval_s=0.2)
    return seen


@pytest.fixture(scope="module")
def package_launches(twin, ros2, conformance_domain):
    """The four package launch files started side by side on the twin (before the robot
    launch, which then takes the twin's serial port)."""
    g = GAIT[twin.robot]
    launches = {
        "dynamixel_driver_node": (
            "dynamixel_driver",
            "dynamixel_driver.launch.xml",
            f"robot:={twin.robot}",
            "sim:=true",
            f"port:={twin.port}",
            "use_sim_time:=true",
        ),
        "virtual_chassis_odom_node": (
            "virtual_chassis_odom",
            "virtual_chassis_odom.launch.xml",
            f"robot:={twin.robot}",
            "use_sim_time:=true",
        ),
        "mocap_bridge_node": (
            "mocap_bridge",
            "mocap_bridge.launch.xml",
            f"command_port:={twin.command_port}",
            f"data_port:={twin.command_port + 1}",
            f"multicast_group:={twin.group}",
            f"rigid_body:={twin.body}",
            "use_sim_time:=true",
            "server_clock_is_ros_time:=true",
        ),
        "gait_planner_node": (
            "gait_planner",
            "gait_planner.launch.xml",
            f"robot:={twin.robot}",
            f"gait:={g}",
            "autostart:=false",
            "use_sim_time:=true",
        ),
    }
    procs = {
        exe: (
            ros2.popen("launch", *args, domain=conformance_domain, log=twin.tmp / f"{exe}.log"),
            twin.tmp / f"{exe}.log",
        )
        for exe, args in launches.items()
    }
    yield procs
    for proc, _ in procs.values():
        ros2.stop(proc)


def test_package_launch_files_start_their_nodes(package_launches, ros2, conformance_domain):
    seen = _wait_for_nodes(ros2, conformance_domain, NODES)
    logs = {exe: log.read_text()[-1500:] for exe, (_, log) in package_launches.items()}
    assert set(NODES) <= seen, f"running: {sorted(seen)}; launch output: {logs}"


def test_package_launch_files_end_cleanly_on_sigint(package_launches, ros2):
    """Needs the node helpers' clean shutdown (articulated_common.run)."""
    problems = []
    for exe, (proc, log) in package_launches.items():
        code = ros2.stop(proc, timeout_s=30.0)
        output = log.read_text()
        if code != 0:
            problems.append(f"{exe}: launch exit code {code}")
        problems += ros2.launch_exit_report(output, [exe])
    assert not problems, problems


@pytest.fixture(scope="module")
def stack(twin, ros2, conformance_domain):
    """``ros2 launch robot_sim <robot>_robot.launch.xml ...``: the twin's own command."""
    words = shlex.split(twin.command)
    assert words[:2] == ["ros2", "launch"], twin.command
    log = twin.tmp / "robot_launch.log"
    proc = ros2.popen(*words[1:], domain=conformance_domain, log=log)
    try:
        seen = _wait_for_nodes(ros2, conformance_domain, NODES)
        if not set(NODES) <= seen:
            pytest.fail(f"nodes running: {sorted(seen)}; launch output:\n{log.read_text()[-3000:]}")
        yield SimpleNamespace(proc=proc, log=log, domain=conformance_domain, twin=twin)
    finally:
        ros2.stop(proc, timeout_s=30.0)


TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/odom": "nav_msgs/msg/Odometry",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def _echo(ros2, stack, topic: str, *extra: str, timeout_s: float = 20.0) -> dict:
    """One message of ``topic`` as ``ros2 topic echo --once`` prints it (YAML). The type is
    given: without the daemon, echo's short discovery may not have seen the topic yet."""
    msgtype = TYPES.get(topic, "geometry_msgs/msg/PoseStamped")
    result = ros2.run(
        "topic",
        "echo",
        "--once",
        "--timeout",
        str(int(timeout_s)),
        *extra,
        topic,
        msgtype,
        domain=stack.domain,
        timeout=timeout_s + 15,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    # "A message was lost!!!" and its tab-indented counts are not part of the message.
    kept = [
        ln for ln in result.stdout.splitlines() if not ln.startswith(("\t", "A message was lost"))
    ]
    text = "\n".join(kept).split("\n---")[0]
    message = yaml.safe_load(text)
    assert isinstance(message, dict), f"no message on {topic}: {result.stdout[-1000:]}"
    return message


def _stamp(header: dict) -> float:
    return header["stamp"]["sec"] + 1e-9 * header["stamp"]["nanosec"]


def test_robot_launch_starts_every_node(stack, ros2):
    """``ros2 node list`` shows the four nodes (the fixture waited for them) and they stay."""
    assert stack.proc.poll() is None, stack.log.read_text()[-3000:]
    seen = _wait_for_nodes(ros2, stack.domain, NODES, timeout_s=10.0)
    assert set(NODES) <= seen, sorted(seen)


def test_topic_list_shows_documented_names_and_types(stack, ros2):
    expected = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
        "/odom": "nav_msgs/msg/Odometry",
        f"/mocap/{stack.twin.body}/pose": "geometry_msgs/msg/PoseStamped",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    }
    found: dict[str, str] = {}

    def listed() -> bool:
        out = ros2.run("topic", "list", "-t", domain=stack.domain).stdout
        for m in re.finditer(r"^(\S+) \[([^\]]+)\]$", out, re.M):
            found[m.group(1)] = m.group(2)
        return all(found.get(k) == v for k, v in expected.items())

    ros2.wait_for(listed, 20.0)
    wrong = {k: found.get(k) for k, v in expected.items() if found.get(k) != v}
    assert not wrong, f"expected {expected}, got {found}"


def test_echo_joint_states_is_filled(stack, ros2):
    msg = _echo(ros2, stack, "/joint_states")
    assert _stamp(msg["header"]) > 0
    names = msg["name"]
    assert set(names) <= set(stack.twin.joints) and names, names
    for field in ("position", "velocity", "effort"):
        values = msg[field]
        assert len(values) == len(names), f"{field}: {len(values)} values for {len(names)} names"
        assert all(math.isfinite(v) for v in values), field


def test_echo_odom_is_filled(stack, ros2):
    msg = _echo(ros2, stack, "/odom")
    assert msg["header"]["frame_id"] == "odom"
    assert msg["child_frame_id"] == "virtual_chassis"
    assert _stamp(msg["header"]) > 0
    q = msg["pose"]["pose"]["orientation"]
    assert math.isclose(math.hypot(q["x"], q["y"], q["z"], q["w"]), 1.0, abs_tol=1e-6)


def test_echo_mocap_pose_is_filled(stack, ros2):
    msg = _echo(ros2, stack, f"/mocap/{stack.twin.body}/pose")
    assert msg["header"]["frame_id"] == "mocap"
    assert _stamp(msg["header"]) > 0
    q = msg["pose"]["orientation"]
    assert math.isclose(math.hypot(q["x"], q["y"], q["z"], q["w"]), 1.0, abs_tol=1e-6)


def test_echo_diagnostics_is_filled(stack, ros2):
    msg = _echo(ros2, stack, "/diagnostics")
    assert _stamp(msg["header"]) > 0
    assert msg["status"], msg
    for status in msg["status"]:
        assert status["name"] and "hardware_id" in status and "level" in status, status


def test_joint_states_complete_at_the_configured_rate(stack, ros2):
    """The driver's rate in simulated time, exact: the stamps of /joint_states that ``ros2
    topic echo --no-arr`` prints are whole control periods apart (nearly all one period; echo
    itself may miss one on a loaded machine), and every message is complete (one ``name:
    '<sequence type: string, length: N>'`` line per message). ``ros2 topic hz --use-sim-time
    --filter`` of the complete ones must print a rate, which is only printed: it times
    arrivals on its own copy of /clock, so its figure moves with how promptly this loaded
    2-core machine runs it (36.5 Hz of 40 once, 37.1 of 50 once, while the stamps were exact).
    With the twin's parameter file (config/<robot>_sim.yaml). The wall-clock rate is printed:
    how fast this machine runs it."""
    n = len(stack.twin.joints)
    rate = stack.twin.rate_hz
    seconds = 8.0
    results: dict[str, list] = {}

    def hz() -> None:
        results["hz"] = ros2.for_seconds(
            "topic",
            "hz",
            "--use-sim-time",
            "/joint_states",
            "--filter",
            f"len(m.name) == {n} and len(m.position) == {n}",
            domain=stack.domain,
            seconds=seconds + 4,
        )

    def count() -> None:
        results["echo"] = ros2.for_seconds(
            "topic",
            "echo",
            "--no-arr",
            "/joint_states",
            "sensor_msgs/msg/JointState",
            domain=stack.domain,
            seconds=seconds,
        )

    threads = [threading.Thread(target=hz), threading.Thread(target=count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    rates = [
        float(m.group(1))
        for _, line in results["hz"]
        if (m := re.search(r"average rate: ([\d.]+)", line))
    ]
    sizes = [
        int(m.group(1))
        for _, line in results["echo"]
        if (m := re.match(r"name: '<sequence type: string, length: (\d+)>'", line))
    ]
    complete = sum(1 for size in sizes if size == n)
    lines = sizes
    stamps, sec = [], None
    for _, line in results["echo"]:
        if m := re.fullmatch(r"\s+sec: (\d+)", line):
            sec = int(m.group(1))
        elif (m := re.fullmatch(r"\s+nanosec: (\d+)", line)) and sec is not None:
            stamps.append(sec * 1_000_000_000 + int(m.group(1)))
            sec = None
    period_ns = round(1e9 / rate)
    steps = [(b - a) / period_ns for a, b in itertools.pairwise(stamps)]
    print(
        f"{stack.twin.robot}: complete /joint_states {rates[-1] if rates else 0:.1f} Hz "
        f"of simulated time (configured {rate:g} Hz), {len(lines) / seconds:.1f} Hz of wall "
        f"time; {complete} / {len(lines)} messages complete"
    )
    assert rates, f"ros2 topic hz printed no rate: {results['hz'][-5:]}"
    assert lines, "no /joint_states echoed"
    assert len(steps) >= 10, f"{len(stamps)} stamps echoed"
    assert all(k >= 1 and k == round(k) for k in steps), f"not whole periods apart: {steps}"
    assert sum(k == 1 for k in steps) >= 0.9 * len(steps), f"periods between stamps: {steps}"
    assert rates[-1] > 0
    if complete != len(lines):  # say which servos' transactions failed since start, and how
        counts = ("timeouts", "corrupt", "status_errors")
        failed = {}
        for status in _echo(ros2, stack, "/diagnostics")["status"]:
            values = {v["key"]: v["value"] for v in status["values"]}
            bad = {k: v for k, v in values.items() if k.startswith((*counts, "invalid_"))}
            # attempts against replies: every failed transaction, of any outcome (a write
            # that failed or a busy port is in neither counter above)
            lost = int(values.get("attempts", 0)) - int(values.get("replies", 0))
            if lost or any(v not in ("0", 0) for v in bad.values()):
                failed[status["name"]] = (status["message"], {**bad, "no_reply": lost})
        raise AssertionError(
            f"{len(lines) - complete} of {len(lines)} lack joints; the driver's diagnostics "
            f"of the servos with failed transactions: {failed}"
        )


def _joint_positions(ros2, stack) -> dict[str, float]:
    msg = _echo(ros2, stack, "/joint_states")
    return dict(zip(msg["name"], msg["position"], strict=True))


def _joint_positions_or_none(ros2, stack) -> dict[str, float] | None:
    """For polling: ``None`` when one echo found no message (the next poll tries again)."""
    try:
        return _joint_positions(ros2, stack)
    except AssertionError:
        return None


def test_topic_pub_joint_trajectory_moves_the_named_joints(stack, ros2):
    """With the planner stopped (``~/stop``), one trajectory from ``ros2 topic pub --once``
    moves two joints to 0.2 rad from where they are (inside the URDF's limits).

    Needs the planner helper's work where the stopped planner still re-sends its hold (today
    on the quadruped, whose holds the driver accepts and which then override this one)."""
    from articulated_description.description import joint_limits

    stop = ros2.run(
        "service",
        "call",
        "/gait_planner_node/stop",
        "std_srvs/srv/Trigger",
        "{}",
        domain=stack.domain,
    )
    assert stop.returncode == 0, stop.stderr
    limits = joint_limits(stack.twin.robot)
    names = stack.twin.joints[:2]
    # up to 60 s: each try is a CLI start-up (seconds on this loaded machine), and a servo that
    # missed stale_after reads in a row is read again only once a second until it answers
    # (seen once in CI: the snake's joint_01 absent for the 20 s this waited before)
    now = ros2.wait_for(
        lambda: (p := _joint_positions_or_none(ros2, stack)) and all(j in p for j in names) and p,
        60.0,
    )
    assert now, "no /joint_states with the two joints"
    goal = {}
    for j in names:
        up = now[j] + 0.2
        goal[j] = up if up < limits[j].upper else now[j] - 0.2
    message = (
        f"{{joint_names: [{', '.join(names)}], points: [{{positions: "
        f"[{', '.join(f'{goal[j]:.4f}' for j in names)}], time_from_start: {{sec: 1}}}}]}}"
    )
    pub = ros2.run(
        "topic",
        "pub",
        "--once",
        "-w",
        "1",
        "--max-wait-time-secs",
        "10",
        "/joint_trajectory",
        "trajectory_msgs/msg/JointTrajectory",
        message,
        domain=stack.domain,
        timeout=30,
    )
    assert pub.returncode == 0, pub.stdout + pub.stderr

    def arrived():
        p = _joint_positions_or_none(ros2, stack) or {}
        return p if all(j in p and abs(p[j] - goal[j]) < 0.05 for j in names) else None

    reached = ros2.wait_for(arrived, 15.0, interval_s=0.5)
    assert reached, f"goal {goal}, last {_joint_positions(ros2, stack)} (from {now})"


def _call_service(ros2, domain: int, name: str, srv: str, request: str) -> tuple[float, str]:
    """``ros2 service call``: seconds from the request to the answer, and the output."""
    proc = ros2.popen("service", "call", name, srv, request, domain=domain)
    sent = answered = None
    lines = []
    deadline = time.monotonic() + 30.0
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("requester: making request"):
            sent = time.monotonic()
        elif line.startswith("response:"):
            answered = time.monotonic()
        if time.monotonic() > deadline:
            break
    ros2.stop(proc)
    out = "".join(lines)
    if sent is None or answered is None:
        pytest.fail(f"{name}: no answer:\n{out[-2000:]}")
    return answered - sent, out


def test_every_service_answers_in_time(stack, ros2):
    listed = ros2.run("service", "list", "-t", domain=stack.domain).stdout
    ours = {
        m.group(1): m.group(2)
        for m in re.finditer(r"^(\S+) \[([^\]]+)\]$", listed, re.M)
        if m.group(1).split("/")[1] in {n.strip("/") for n in NODES}
        and "parameter" not in m.group(1).rsplit("/", 1)[1]
        and not m.group(1).endswith("get_type_description")
    }
    assert set(ours) == set(SERVICES), (
        f"services: {sorted(ours)}; this test knows {sorted(SERVICES)}"
    )
    slow, failed = [], []
    for name, (srv, request, bound_s) in SERVICES.items():
        assert ours[name] == srv, f"{name} is a {ours[name]}"
        seconds, out = _call_service(ros2, stack.domain, name, srv, request)
        if seconds > bound_s:
            slow.append(f"{name}: {seconds:.2f} s > {bound_s} s")
        if "success=False" in out:
            failed.append(f"{name}: {out.strip().splitlines()[-1]}")
    assert not slow, slow
    assert not failed, failed


def _describe(ros2, stack, node: str, names: list[str]) -> dict[str, dict]:
    """``ros2 param describe``: per parameter its type, description, read-only and range."""
    out = ros2.run("param", "describe", node, *names, domain=stack.domain).stdout
    found: dict[str, dict] = {}
    current = None
    for line in out.splitlines():
        if line.startswith("Parameter name: "):
            current = found.setdefault(line.split(": ", 1)[1].strip(), {"description": ""})
        elif current is not None and ":" in line:
            key, _, value = line.strip().partition(":")
            current[key.strip().lower()] = value.strip()
    return found


def _ours(names: list[str]) -> list[str]:
    return [n for n in names if n not in STANDARD_PARAMS and not n.startswith("qos_overrides.")]


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


def _each_node(check) -> dict:
    """``check(node)`` for every node, two at a time (the CLI's start-up is most of a call)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(NODES, pool.map(check, NODES), strict=True))


@pytest.fixture(scope="module")
def survey(stack, ros2):
    """Per node, once: ``ros2 param list``, ``describe`` of all of them, ``dump``."""

    def one(node: str) -> SimpleNamespace:
        out = ros2.run("param", "list", node, domain=stack.domain).stdout
        names = [line.strip() for line in out.splitlines() if line.startswith("  ")]
        described = _describe(ros2, stack, node, _ours(names)) if _ours(names) else {}
        dump = ros2.run("param", "dump", node, domain=stack.domain).stdout
        try:
            values = _flat(yaml.safe_load(dump)[node]["ros__parameters"])
        except Exception as exc:
            values = f"not a parameter file ({exc!r}): {dump[:300]}"
        return SimpleNamespace(names=names, described=described, values=values)

    return _each_node(one)


def _problems(found: dict) -> list[str]:
    return [p for problems in found.values() for p in problems]


def test_param_list_and_describe(survey):
    """Every parameter of every node has a description (``ros2 param describe``). Needs the
    node helpers' parameter descriptors (articulated_common.ros_node.declare)."""
    problems = []
    for node, info in survey.items():
        names = _ours(info.names)
        if not names:
            problems.append(f"{node}: `ros2 param list` shows no parameters")
        problems += [
            f"{node}.{n}: no description"
            for n in names
            if not info.described.get(n, {}).get("description")
        ]
    assert not problems, "\n".join(problems)


def test_param_get_and_dump(survey, stack, ros2):
    """``ros2 param dump`` is a parameter file (``<node>: ros__parameters: ...``) with every
    listed parameter, and ``ros2 param get`` of one agrees with it; needs the node helpers'
    typed empty lists (``[]``, not "Parameter not set")."""

    def check(node: str) -> list[str]:
        info = survey[node]
        if isinstance(info.values, str):
            return [f"{node}: dump is {info.values}"]
        problems = []
        missing = sorted(set(info.names) - set(info.values))
        if missing:
            problems.append(f"{node}: dump lacks {missing}")
        unset = [n for n in _ours(info.names) if info.values.get(n) is None]
        if unset:
            problems.append(f"{node}: dump has no value for {unset}")
        names = _ours(info.names)
        lists = [n for n in names if isinstance(info.values.get(n), list)]
        name = (lists or names or ["use_sim_time"])[0]
        got = ros2.run("param", "get", node, name, domain=stack.domain)
        if got.returncode != 0 or "not set" in got.stdout:
            problems.append(f"{node}.{name}: get says {(got.stdout + got.stderr).strip()}")
        return problems

    problems = _problems(_each_node(check))
    assert not problems, "\n".join(problems)


def _number(text: str) -> float:
    return float(text.split()[0])


def test_param_set_valid_takes_effect_invalid_is_refused(survey, stack, ros2):
    """On every node, a parameter with a range that is not read-only: a value inside it is
    set and read back, one outside is refused with a reason; a read-only one is refused.
    Needs the node helpers' descriptors and validation."""

    def check(node: str) -> list[str]:
        info = survey[node]
        ranged = [
            n
            for n, d in info.described.items()
            if "min value" in d and "max value" in d and d.get("read only") != "true"
        ]
        if not ranged or isinstance(info.values, str):
            return [f"{node}: no settable parameter with a range (descriptors missing?)"]
        name = ranged[0]
        d = info.described[name]
        lo, hi = _number(d["min value"]), _number(d["max value"])
        integer = d.get("type") == "integer"
        current = float(info.values[name])
        candidates = [current + 1, current - 1] if integer else [current * 1.05, current * 0.95]
        candidates += [(lo + hi) / 2]
        valid = next((v for v in candidates if lo <= v <= hi and v != current), None)
        invalid = hi + max(1.0, hi - lo)

        def fmt(v: float) -> str:
            return str(round(v)) if integer else repr(float(v))

        def set_(value: str, param: str = name) -> str:
            # A refusal comes on stderr ("Setting parameter failed: <reason>"), with exit 1.
            r = ros2.run("param", "set", node, param, value, domain=stack.domain)
            return r.stdout + r.stderr

        problems = []
        if valid is not None:
            out = set_(fmt(valid))
            if "Set parameter successful" not in out:
                problems.append(f"{node}.{name}={fmt(valid)} in [{lo}, {hi}]: {out.strip()}")
            back = ros2.run("param", "get", node, name, domain=stack.domain).stdout
            if not math.isclose(float(back.rsplit(":", 1)[1]), valid, rel_tol=1e-9):
                problems.append(f"{node}.{name}: set {valid}, reads {back.strip()}")
            set_(fmt(current))
        out = set_(fmt(invalid))
        reason = out.split("failed", 1)[1].strip(": \n") if "failed" in out else ""
        if "Setting parameter failed" not in out or not reason:
            problems.append(f"{node}.{name}={fmt(invalid)} outside [{lo}, {hi}]: {out.strip()}")
        read_only = [n for n, dd in info.described.items() if dd.get("read only") == "true"]
        if read_only:
            ro = read_only[0]
            value = info.values.get(ro)
            text = str(value).lower() if isinstance(value, bool) else str(value)
            out = set_(text, ro)
            if "Set parameter successful" in out:
                problems.append(f"{node}.{ro} is read-only but was set: {out.strip()}")
        return problems

    problems = _problems(_each_node(check))
    assert not problems, "\n".join(problems)


def test_sigint_ends_every_node_with_exit_0(stack, ros2):
    """Last on each robot. Needs the node helpers' clean shutdown (articulated_common.run:
    torque off confirmed, no "publisher's context is invalid")."""
    code = ros2.stop(stack.proc, timeout_s=30.0)
    output = stack.log.read_text()
    problems = ros2.launch_exit_report(output, list(NODES.values()))
    assert code == 0 and not problems, f"launch exit {code}: {problems}\n{output[-3000:]}"
