"""Every executable of every package under the real ``ros2 run``, and the CLI's daemon.

``ros2 run <pkg> <exe> --help`` must print its usage and exit 0 without starting: no node,
no serial port, no DDS (issue 11, item 5). The nodes' ``--help`` comes from
``articulated_common.ros_node.run`` (the node helpers' work: the node executables fail here
until their branches are merged); robot_sim's and the tools' from argparse.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _executables() -> list[tuple[str, str]]:
    """(package, executable) of every console script in the packages' setup.py."""
    found = []
    for setup in sorted(ROOT.glob("src/*/setup.py")):
        text = setup.read_text()
        block = re.search(r'"console_scripts":\s*\[(.*?)\]', text, re.S)
        for name in re.findall(r'"([\w-]+)\s*=', block.group(1) if block else ""):
            found.append((setup.parent.name, name))
    return found


EXECUTABLES = _executables()


def test_every_executable_is_what_ros2_pkg_lists(ros2, conformance_domain) -> None:
    result = ros2.run("pkg", "executables", domain=conformance_domain)
    assert result.returncode == 0, result.stderr
    listed = {tuple(line.split()) for line in result.stdout.splitlines() if line.strip()}
    assert set(EXECUTABLES) <= listed, sorted(set(EXECUTABLES) - listed)


@pytest.mark.parametrize("package,executable", EXECUTABLES, ids=lambda v: v)
def test_ros2_run_help_exits_0_without_starting(ros2, conformance_domain, package, executable):
    """Needs the node helpers' work for the *_node executables (articulated_common.run)."""
    result = ros2.run("run", package, executable, "--help", domain=conformance_domain, timeout=15)
    out = result.stdout + result.stderr
    assert result.returncode == 0, f"exit {result.returncode}:\n{out[-2000:]}"
    assert "usage" in out.lower(), out[-2000:]
    # A node that started would have logged (rclpy's "[INFO] [...]" lines).
    assert not re.search(r"^\[(INFO|WARN|ERROR)\]", out, re.M), out[-2000:]


def test_the_daemon_is_stopped(ros2, conformance_domain) -> None:
    """A verb without --no-daemon starts `ros2 daemon`; `ros2 daemon stop` ends it (the
    session fixture does so for every domain the tests used)."""
    domain = conformance_domain
    ros2.run("daemon", "stop", domain=domain)
    assert ros2.run("topic", "list", domain=domain).returncode == 0  # starts the daemon
    status = ros2.run("daemon", "status", domain=domain)
    assert "is running" in status.stdout, status.stdout
    assert ros2.run("daemon", "stop", domain=domain).returncode == 0
    status = ros2.run("daemon", "status", domain=domain)
    assert "not running" in status.stdout, status.stdout
