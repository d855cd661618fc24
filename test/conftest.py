"""The real ROS 2 command line for the workspace tests (``ros2``, ``ros2 launch``).

``ros2`` is looked for on PATH (a full ROS 2 install, or the workspace's venv, where `make
test` installs it from ``../shared/ros2-clients`` when that folder exists). Without it the
tests that need it are skipped with the reason, except in CI (``CI=true``), where a missing
tool is a failure: CI must run them.

Nothing outlives the run: verbs that have it get ``--no-daemon``; the ones that do not
(``topic hz``, ``topic pub``, ``service call``) may start a ``ros2 daemon``, so the session
fixture stops the daemon of every domain the tests used.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_lo, _hi = (int(x) for x in os.environ.get("TEST_ROS_DOMAIN_IDS", "1-100").split("-"))
# The conformance tests take domains from the top of the range, one per running launch: the
# per-test ids of the root conftest cycle through the same range, but no test runs beside a
# module's launch (pytest runs tests one after another).
_conformance_ids = iter(range(_hi, _lo - 1, -1))


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _ament_prefix_path() -> str:
    """AMENT_PREFIX_PATH with the venv's prefix when the CLI's index entries live there."""
    current = os.environ.get("AMENT_PREFIX_PATH", "")
    venv = Path(sys.prefix)
    if (venv / "share/ament_index/resource_index/packages/ros2cli").is_file():
        parts = current.split(os.pathsep) if current else []
        if str(venv) not in parts:
            return os.pathsep.join([*parts, str(venv)])
    return current


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default. A test run started in the
    background by a non-interactive shell inherits SIGINT ignored, and so would every
    process it starts: `ros2 launch` and the nodes would then not stop on Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def find_ros2() -> str | None:
    """The ``ros2`` executable: PATH first, then the venv's bin (``make test`` installs it)."""
    found = shutil.which("ros2")
    if found:
        return found
    candidate = Path(sys.prefix) / "bin" / "ros2"
    return str(candidate) if candidate.is_file() else None


class Ros2:
    """Runs the real ``ros2`` with a domain id; remembers the domains it used."""

    def __init__(self, exe: str) -> None:
        self.exe = exe
        self.domains: set[int] = set()

    def env(self, domain: int) -> dict[str, str]:
        env = dict(os.environ)
        env.update(
            ROS_DOMAIN_ID=str(domain),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            AMENT_PREFIX_PATH=_ament_prefix_path(),
            PYTHONUNBUFFERED="1",
        )
        env.pop("ROS_LOCALHOST_ONLY", None)
        self.domains.add(domain)
        return env

    def run(
        self, *args: str, domain: int, timeout: float = 30.0
    ) -> subprocess.CompletedProcess[str]:
        """``ros2 ARGS``; its exit code, stdout and stderr.

        A verb that hangs is stopped with its whole process group (``ros2 run`` starts the
        executable as a child of its own), after a SIGABRT that makes it print where each
        of its threads was (``PYTHONFAULTHANDLER``), and is run once more: ``ros2 param get``
        once printed its value and then did not exit in 30 s (ci-local, 2026-12-25), which is
        the CLI's shutdown, not the node. A second hang fails the test with both traces.
        """
        hangs = []
        for _ in range(2):
            done = self._run_once(args, domain, timeout)
            if isinstance(done, subprocess.CompletedProcess):
                if hangs:
                    warnings.warn(f"`ros2 {' '.join(args)}` hung once:\n{hangs[0]}", stacklevel=2)
                return done
            hangs.append(done)
        pytest.fail(f"`ros2 {' '.join(args)}` did not end within {timeout} s, twice:\n" +
                    "\n--- again:\n".join(hangs))  # fmt: skip

    def _run_once(
        self, args: Sequence[str], domain: int, timeout: float
    ) -> subprocess.CompletedProcess[str] | str:
        """One run; what it printed (its last 3000 characters) if it hung."""
        env = self.env(domain)
        env["PYTHONFAULTHANDLER"] = "1"
        proc = subprocess.Popen(
            [self.exe, *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
            preexec_fn=_default_sigint,
        )
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGABRT)  # its threads' stacks, then it ends
            try:
                out, err = proc.communicate(timeout=10.0)
            except subprocess.TimeoutExpired:
                out, err = "", ""
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)  # and anything it started
            if proc.returncode is None:
                more_out, more_err = proc.communicate()
                out, err = out + more_out, err + more_err
            return (out + err)[-3000:]
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    def popen(self, *args: str, domain: int, log: Path | None = None) -> subprocess.Popen:
        """``ros2 ARGS`` in the background, in its own process group (output to ``log``)."""
        out = log.open("w") if log is not None else subprocess.PIPE
        return subprocess.Popen(
            [self.exe, *args],
            env=self.env(domain),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
            preexec_fn=_default_sigint,
        )

    def for_seconds(self, *args: str, domain: int, seconds: float) -> list[tuple[float, str]]:
        """Run a verb that runs until Ctrl-C (``topic hz``, ``topic echo``) for ``seconds``,
        then SIGINT it; its output lines with the time (s since start) each arrived."""
        proc = self.popen(*args, domain=domain)
        lines: list[tuple[float, str]] = []
        start = time.monotonic()

        def read() -> None:
            assert proc.stdout is not None
            for line in proc.stdout:
                lines.append((time.monotonic() - start, line.rstrip("\n")))

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        time.sleep(seconds)
        stop_process(proc)
        reader.join(timeout=5.0)
        return lines

    # The helpers below are reached through the fixture (test modules cannot import this file).
    default_sigint = staticmethod(_default_sigint)

    @staticmethod
    def stop(proc: subprocess.Popen, timeout_s: float = 20.0) -> int:
        return stop_process(proc, timeout_s)

    @staticmethod
    def wait_for(predicate, timeout_s: float, interval_s: float = 0.5):
        return wait_for(predicate, timeout_s, interval_s)

    @staticmethod
    def launch_exit_report(output: str, executables: Sequence[str]) -> list[str]:
        return launch_exit_report(output, executables)

    def stop_daemons(self) -> None:
        for domain in sorted(self.domains):
            subprocess.run(
                [self.exe, "daemon", "stop"],
                env=self.env(domain),
                capture_output=True,
                timeout=30,
                stdin=subprocess.DEVNULL,
            )


def stop_process(proc: subprocess.Popen, timeout_s: float = 20.0) -> int:
    """SIGINT (what Ctrl-C sends), then SIGKILL of its process group if it hangs."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10.0)
    return proc.returncode


@pytest.fixture(scope="session")
def ros2() -> Ros2:
    """The real ``ros2``; skipped (failed in CI) with the reason when it is not installed."""
    exe = find_ros2()
    if exe is None:
        reason = (
            "the conformance tests did not run: no `ros2` command (not on PATH and not in the "
            f"venv {sys.prefix}); `make test` installs it from ../shared/ros2-clients when that "
            "folder exists, or source a full ROS 2 Jazzy install"
        )
        if _in_ci():
            pytest.fail("CI=true: " + reason)
        pytest.skip(reason)
    cli = Ros2(exe)
    yield cli
    cli.stop_daemons()


@pytest.fixture(scope="module")
def conformance_domain() -> int:
    """A ROS domain id for one module's launches (from the top of TEST_ROS_DOMAIN_IDS)."""
    try:
        return next(_conformance_ids)
    except StopIteration:
        pytest.fail(f"TEST_ROS_DOMAIN_IDS={_lo}-{_hi} has too few ids for the modules")


def wait_for(predicate, timeout_s: float, interval_s: float = 0.5):
    """Call ``predicate()`` until it returns something true or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval_s)


def launch_exit_report(output: str, executables: Sequence[str]) -> list[str]:
    """What went wrong when a launch was stopped: nodes not finished cleanly, rosout errors."""
    problems = []
    for exe in executables:
        clean = [ln for ln in output.splitlines() if f"[{exe}-" in ln and "finished cleanly" in ln]
        if not clean:
            died = [ln for ln in output.splitlines() if f"[{exe}-" in ln and "process has" in ln]
            problems.append(f"{exe}: {died[-1] if died else 'no exit reported'}")
    for marker in ("Failed to publish log message to rosout", "Traceback (most recent call"):
        if marker in output:
            problems.append(f"output contains {marker!r}")
    return problems
