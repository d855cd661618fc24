"""The driver as a program: signals, an exception, kill -9, ``--help``, and ``ros2 param``.

Each test starts the node as its own process (``ros2 run`` when the real ``ros2`` CLI is on
PATH, else the installed executable, or ``python -c`` for the injected exception) against the
emulator running in this process, and checks the outcome on the emulated servos: what
Torque Enable reads afterwards, not what the node says about it.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from articulated_description import load_servo_map
from dynamixel_driver import ServoBusEmulator

pytestmark = [pytest.mark.dds, pytest.mark.slow]
PKG = Path(__file__).resolve().parents[1]
ROOT = PKG.parents[1]
QUAD = load_servo_map("quadruped")
IDS = range(1, 11)
EXE = ROOT / "install" / "dynamixel_driver" / "lib" / "dynamixel_driver" / "dynamixel_driver_node"
# As in test_node.py: the test machines stall for tens of ms, so a servo that answers late
# must not read as silent. The shipped configs keep 4 ms.
PATIENT = ["-p", "packet_timeout_ms:=250.0"]


def wait_for(condition: Callable[[], Any], timeout: float = 30.0, what: str = "") -> Any:
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or condition}")
        time.sleep(0.02)


def ros2_env() -> dict[str, str]:
    env = os.environ.copy()
    venv = ROOT / ".venv"
    env["AMENT_PREFIX_PATH"] = f"{venv}:{env.get('AMENT_PREFIX_PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def ros2() -> str | None:
    return shutil.which("ros2", path=f"{ROOT / '.venv' / 'bin'}:{os.environ.get('PATH', '')}")


def node_command(*ros_args: str, ros2_run: bool = False) -> list[str]:
    """The installed executable, as the launch system starts it (signals reach the node
    itself), or ``ros2 run dynamixel_driver dynamixel_driver_node`` where the CLI is."""
    cli = ros2() if ros2_run else None
    if cli:
        return [cli, "run", "dynamixel_driver", "dynamixel_driver_node", "--ros-args", *ros_args]
    if not EXE.is_file():
        pytest.fail(f"{EXE} missing: colcon build the package first")
    return [str(EXE), "--ros-args", *ros_args]


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[ServoBusEmulator]:
    with ServoBusEmulator(QUAD, link=tmp_path / "ttyDXL") as bus:
        yield bus


class Driver:
    """The node as a child process; its output collected to a file."""

    def __init__(self, command: list[str], log: Path) -> None:
        self.log = log
        self._out = log.open("wb")
        # A new session: signals reach the node (and ros2 run's child) only when the test
        # sends them, and SIGINT is not inherited as ignored.
        self.proc = subprocess.Popen(
            command,
            stdout=self._out,
            stderr=subprocess.STDOUT,
            env=ros2_env(),
            start_new_session=True,
        )

    @property
    def output(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.log.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        os.killpg(self.proc.pid, sig)  # the group: ros2 run and the node it started

    def wait(self, timeout: float = 30.0) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            self.close()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.signal(signal.SIGKILL)
            self.proc.wait()
        self._out.close()


def torque(emulator: ServoBusEmulator) -> list[bool]:
    return [emulator.servo(i).torque_enabled for i in IDS]


def start_driver(
    emulator: ServoBusEmulator, tmp_path: Path, *extra: str, ros2_run: bool = False
) -> Driver:
    config = str(PKG / "config" / "quadruped.yaml")
    args = ["--params-file", config, "-p", f"port:={emulator.port_name}", *PATIENT, *extra]
    cmd = node_command(*args, ros2_run=ros2_run)
    driver = Driver(cmd, tmp_path / "driver.log")
    try:
        wait_for(lambda: all(torque(emulator)), 60, "torque on at start")
    except AssertionError:
        driver.close()
        raise AssertionError(driver.output) from None
    return driver


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_end_with_torque_off_confirmed(
    ros_domain_id: int, emulator: ServoBusEmulator, tmp_path: Path, sig: int
) -> None:
    """Issue 10 item 8, issue 11 item 5: exit 0, every servo limp, said per servo, no rosout
    errors."""
    driver = start_driver(emulator, tmp_path)
    time.sleep(0.5)  # a few control cycles
    driver.signal(sig)
    code = driver.wait()
    out = driver.output
    assert code == 0, out
    assert not any(torque(emulator)), out
    assert "torque off confirmed by all 10 servos" in out, out
    assert "Failed to publish log message to rosout" not in out, out
    assert "Traceback" not in out, out


def test_an_exception_in_a_callback_ends_with_torque_off_and_exit_1(
    ros_domain_id: int, emulator: ServoBusEmulator, tmp_path: Path
) -> None:
    """The control cycle raises (a bug, injected here by wrapping the bus's feedback read in
    the child process; nothing in the driver knows about it): torque off, exit code 1."""
    code = (
        "import sys\n"
        "from dynamixel_driver import bus, node\n"
        "calls = [0]\n"
        "read = bus.DynamixelBus.read_feedback\n"
        "def failing(self):\n"
        "    calls[0] += 1\n"
        "    if calls[0] > 40:\n"
        "        raise RuntimeError('injected fault in the control cycle')\n"
        "    return read(self)\n"
        "bus.DynamixelBus.read_feedback = failing\n"
        "node.main(sys.argv[1:])\n"
    )
    config = str(PKG / "config" / "quadruped.yaml")
    cmd = [sys.executable, "-c", code, "--ros-args", "--params-file", config]
    cmd += ["-p", f"port:={emulator.port_name}", *PATIENT]
    driver = Driver(cmd, tmp_path / "driver.log")
    try:
        wait_for(lambda: all(torque(emulator)), 60, "torque on at start")
    except AssertionError:
        driver.close()
        raise AssertionError(driver.output) from None
    rc = driver.wait(timeout=60)
    out = driver.output
    assert rc == 1, out
    assert "RuntimeError: injected fault in the control cycle" in out, out
    assert not any(torque(emulator)), out
    assert "torque off confirmed by all 10 servos" in out, out


def test_kill_9_leaves_torque_on(
    ros_domain_id: int, emulator: ServoBusEmulator, tmp_path: Path
) -> None:
    """What no software can catch: SIGKILL ends the process at once. The AX-12A and XL-320
    have no watchdog, so they keep torque and their last goal (README "Safety" says what to
    do about it: servo power on a relay, or servos with a bus watchdog)."""
    driver = start_driver(emulator, tmp_path)
    goals = [emulator.servo(i).goal_position_ticks for i in IDS]
    driver.signal(signal.SIGKILL)
    driver.wait()
    time.sleep(0.5)
    assert all(torque(emulator))
    assert [emulator.servo(i).goal_position_ticks for i in IDS] == goals


def test_help_prints_usage_without_touching_the_port(emulator: ServoBusEmulator) -> None:
    before = len(emulator.rx_log)
    cmd = node_command("-p", f"port:={emulator.port_name}", ros2_run=True)
    cmd.insert(cmd.index("--ros-args"), "--help")
    done = subprocess.run(cmd, capture_output=True, text=True, env=ros2_env(), timeout=60)
    assert done.returncode == 0, done.stderr
    for name in ("velocity_scale", "on_servo_alarm", "command_timeout_s", "~/reboot_all"):
        assert name in done.stdout
    time.sleep(0.2)
    assert len(emulator.rx_log) == before  # not one packet on the bus
    assert not any(torque(emulator))


def test_param_dump_loads_back_with_params_file(
    ros_domain_id: int, emulator: ServoBusEmulator, tmp_path: Path
) -> None:
    """Issue 11 item 4 with the real CLI: ``ros2 param dump`` of the running driver is a file
    that ``--params-file`` accepts and that gives the same parameters; ``describe`` explains
    them; ``set`` refuses out-of-range values with the node's reason."""
    cli = ros2()
    if cli is None:
        pytest.skip("the ros2 CLI is not installed (../shared/tools/ros2-clients-install)")
    env = ros2_env()

    def param(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [cli, "param", *args, "--no-daemon", "--timeout", "20"],
            capture_output=True,
            text=True,
            env=env,
            timeout=90,
        )

    driver = start_driver(emulator, tmp_path, "-p", "velocity_scale:=0.5", ros2_run=True)
    try:
        dumped = param("dump", "/dynamixel_driver")
        assert dumped.returncode == 0, dumped.stderr
        described = param("describe", "/dynamixel_driver", "velocity_scale")
        refused = param("set", "/dynamixel_driver", "command_timeout_s", "0.01")
    finally:
        driver.signal(signal.SIGINT)
        assert driver.wait() == 0, driver.output
    assert "fraction of each joint's velocity limit" in described.stdout, described.stdout
    assert "Min value: 0.01" in described.stdout, described.stdout
    assert "shorter than two control cycles" in refused.stdout + refused.stderr
    first = yaml.safe_load(dumped.stdout)
    params = first["/dynamixel_driver"]["ros__parameters"]
    assert params["velocity_scale"] == 0.5 and params["port"] == emulator.port_name
    dump_file = tmp_path / "dump.yaml"
    dump_file.write_text(dumped.stdout)

    again = Driver(
        node_command("--params-file", str(dump_file), ros2_run=True), tmp_path / "again.log"
    )
    try:
        wait_for(lambda: all(torque(emulator)), 60, "torque on from the dumped file")
        second = param("dump", "/dynamixel_driver")
    finally:
        again.signal(signal.SIGINT)
        code = again.wait()
    assert code == 0, again.output
    assert second.returncode == 0, second.stderr
    assert yaml.safe_load(second.stdout) == first


def test_snake16_config_arms_all_and_sigint_turns_all_off(
    ros_domain_id: int, tmp_path: Path
) -> None:
    """The snake's 16 AX-12A with its shipped YAML: every servo armed, and every one limp and
    confirmed after SIGINT (issue 11 saw three of them unconfirmed)."""
    snake = load_servo_map("snake16")
    ids = [s.id for s in snake.servos]
    with ServoBusEmulator(snake, link=tmp_path / "ttySNAKE") as bus:
        config = str(PKG / "config" / "snake16.yaml")
        cmd = node_command("--params-file", config, "-p", f"port:={bus.port_name}", *PATIENT)
        driver = Driver(cmd, tmp_path / "driver.log")
        try:
            wait_for(lambda: all(bus.servo(i).torque_enabled for i in ids), 60, "all armed")
        except AssertionError:
            driver.close()
            raise AssertionError(driver.output) from None
        time.sleep(0.5)
        driver.signal(signal.SIGINT)
        code = driver.wait()
        out = driver.output
        assert code == 0, out
        assert not any(bus.servo(i).torque_enabled for i in ids), out
        assert f"torque off confirmed by all {len(ids)} servos" in out, out
        assert "Failed to publish log message to rosout" not in out, out
