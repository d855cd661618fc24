"""The ``robot_sim_twin`` command: it says how to connect a stack, and stops cleanly.

``--help`` exits 0 without starting anything; a running twin writes the ``ros2 launch``
command for its pty link and NatNet ports to its command file, and Ctrl-C (SIGINT) or SIGTERM
ends it with exit 0 and removes the file.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robot_sim.twin_process import main


def test_help_exits_0(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--command-file" in out and "--robot" in out


def _default_sigint() -> None:  # a background test run may have it ignored (POSIX)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_running_twin_writes_its_launch_command_and_stops_cleanly(tmp_path: Path, stop_signal):
    link, command_file = tmp_path / "ttyDXL", tmp_path / "snake16.launch_command"
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "robot_sim.twin_process", "--robot", "snake16"),
            *("--port-link", str(link), "--unicast", "--command-port", "0", "--data-port", "0"),
            *("--command-file", str(command_file)),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:
        deadline = time.monotonic() + 60.0
        while not command_file.is_file() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert command_file.is_file(), proc.stdout.read() if proc.poll() is not None else ""
        words = command_file.read_text().split()
        assert words[:4] == ["ros2", "launch", "robot_sim", "snake16_robot.launch.xml"]
        given = dict(w.split(":=", 1) for w in words[4:])
        assert given["port"] == str(link) and Path(link).exists()
        assert given["multicast"] == "false" and int(given["command_port"]) > 0
        assert given["sim"] == "true" and given["rigid_body"] == "snake16"
        proc.send_signal(stop_signal)
        out, _ = proc.communicate(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    assert "snake twin stopped" in out
    assert not command_file.exists()
