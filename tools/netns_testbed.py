"""A lab of several hosts on one machine: Linux network namespaces on a private switch.

Each host is a network namespace (``ip netns``, ip-netns(8)) with its own loopback and one
interface ``eth0`` (a veth pair, veth(4)) plugged into a bridge (the "switch") that lives in
a namespace of its own. Addresses come from a private test subnet (``10.<a>.<b>.0/24``) that
exists only inside these namespaces: no interface of the machine's own namespace is
connected, no host has a default route, so nothing the hosts send can leave them (the test
checks it with :meth:`Testbed.isolation_report`). Multicast is routed to ``eth0``
(``224.0.0.0/4``), as a lab PC's default route would; the bridge floods multicast (IGMP
snooping off, like an unmanaged switch).

Processes run on a host through ``ip netns exec`` in a session of their own; the test bed
keeps every process it started and :meth:`Testbed.down` stops them (SIGINT, then SIGKILL of
the whole process group), kills whatever else is still inside its namespaces
(``ip netns pids``) and deletes the namespaces (which destroys their interfaces). ``up``
first removes namespaces left by an earlier run that was killed before it could clean up.

Needs root (CAP_SYS_ADMIN and CAP_NET_ADMIN) and iproute2. :func:`unavailable` says why the
test bed cannot run here, or returns ``None``.

Command line (by hand, for a look inside): ``python tools/netns_testbed.py up --prefix tb1``
then ``ip netns exec tb1-lab bash``; ``python tools/netns_testbed.py down --prefix tb1``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Host", "Testbed", "unavailable"]

SWITCH = "switch"
_IP_TIMEOUT_S = 10.0


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["ip", *args], capture_output=True, text=True, timeout=_IP_TIMEOUT_S, check=check
    )


def unavailable() -> str | None:
    """Why network namespaces cannot be made here (``None``: they can)."""
    if sys.platform != "linux":
        return f"network namespaces are Linux only (this is {sys.platform})"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed"
    if os.geteuid() != 0:
        return "making network namespaces needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN)"
    probe = f"tbprobe{os.getpid()}"
    try:
        made = _ip("netns", "add", probe, check=False)
        if made.returncode != 0:
            return f"`ip netns add` failed: {made.stderr.strip()}"
    finally:
        _ip("netns", "del", probe, check=False)
    return None


@dataclass(frozen=True)
class Host:
    """One host of the test bed: its short name, namespace and address on the test subnet."""

    name: str
    netns: str
    address: str
    interface: str = "eth0"


class Testbed:
    """Hosts (network namespaces) on one switch; see the module docstring.

    Parameters
    ----------
    prefix : names the namespaces ``<prefix>-<host>``; distinct per test run.
    hosts : the hosts' short names (at most 9 characters each: interface names are short).
    subnet : the first three octets of the private /24, e.g. ``"10.77.96"``.
    """

    def __init__(
        self,
        prefix: str,
        hosts: Sequence[str] = ("robot", "lab", "motive"),
        subnet: str = "10.77.0",
    ) -> None:
        if len(prefix) > 12 or any(len(h) > 9 for h in hosts):
            raise ValueError("prefix up to 12 and host names up to 9 characters")
        self.prefix = prefix
        self.subnet = subnet
        self.hosts = {
            name: Host(name, f"{prefix}-{name}", f"{subnet}.{i}") for i, name in enumerate(hosts, 1)
        }
        self.switch = f"{prefix}-{SWITCH}"
        self._procs: list[subprocess.Popen] = []
        self._up = False

    # ------------------------------------------------------------------ life cycle
    def namespaces(self) -> list[str]:
        return [self.switch, *(h.netns for h in self.hosts.values())]

    def up(self) -> Testbed:
        """Make the switch and the hosts (removes leftovers of the same prefix first)."""
        self._remove_namespaces(leftovers=True)
        self._up = True
        try:
            _ip("netns", "add", self.switch)
            sw = ("-n", self.switch)
            _ip(*sw, "link", "set", "lo", "up")
            _ip(*sw, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip(*sw, "link", "set", "br0", "up")
            for i, host in enumerate(self.hosts.values(), 1):
                _ip("netns", "add", host.netns)
                hn = ("-n", host.netns)
                _ip(*hn, "link", "set", "lo", "up")
                # both ends made inside namespaces: nothing appears in the machine's own
                port = f"p{i}"
                _ip(
                    *sw, "link", "add", port, "type", "veth", "peer", "name", host.interface,
                    "netns", host.netns,
                )  # fmt: skip
                _ip(*sw, "link", "set", port, "master", "br0")
                _ip(*sw, "link", "set", port, "up")
                _ip(*hn, "addr", "add", f"{host.address}/24", "dev", host.interface)
                _ip(*hn, "link", "set", host.interface, "up")
                _ip(*hn, "route", "add", "224.0.0.0/4", "dev", host.interface)
        except BaseException:
            self.down()
            raise
        return self

    def down(self) -> list[str]:
        """Stop every process, remove every namespace; what was still running (names)."""
        left: list[str] = []
        for proc in reversed(self._procs):
            if stop_process(proc):
                left.append(" ".join(map(str, proc.args[4:6])))
        self._procs.clear()
        self._remove_namespaces(leftovers=False)
        self._up = False
        return left

    def _remove_namespaces(self, leftovers: bool) -> None:
        listed = _ip("netns", "list", check=False).stdout.split()
        mine = set(self.namespaces())
        if leftovers:  # from an earlier run with this prefix that was killed
            mine |= {n for n in listed if n.startswith(self.prefix + "-")}
        for ns in mine:
            if ns not in listed:
                continue
            pids = _ip("netns", "pids", ns, check=False).stdout.split()
            for pid in pids:
                with contextlib.suppress(ProcessLookupError, ValueError):
                    os.kill(int(pid), signal.SIGKILL)
            deadline = time.monotonic() + 5.0
            while pids and time.monotonic() < deadline:
                pids = _ip("netns", "pids", ns, check=False).stdout.split()
                time.sleep(0.05)
            _ip("netns", "del", ns, check=False)

    def __enter__(self) -> Testbed:
        return self.up()

    def __exit__(self, *exc: object) -> None:
        self.down()

    # ------------------------------------------------------------------ processes
    def command(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run on ``host`` (``ip netns exec``; it execs, so the pid is the program's)."""
        return ["ip", "netns", "exec", self.hosts[host].netns, *map(str, argv)]

    def popen(
        self,
        host: str,
        argv: Sequence[str],
        env: Mapping[str, str] | None = None,
        log: Path | None = None,
        **kwargs,
    ) -> subprocess.Popen:
        """Start ``argv`` on ``host`` in its own session; stopped by :meth:`down` at the latest.

        ``log``: stdout and stderr go to this file (else as ``kwargs`` say).
        """
        if not self._up:
            raise RuntimeError("the test bed is not up")
        if log is not None:
            out = Path(log).open("w")  # noqa: SIM115 (the child keeps it)
            kwargs.setdefault("stdout", out)
            kwargs.setdefault("stderr", subprocess.STDOUT)
        proc = subprocess.Popen(
            self.command(host, argv),
            env=dict(env if env is not None else os.environ),
            start_new_session=True,
            **kwargs,
        )
        if log is not None:
            out.close()
        self._procs.append(proc)
        return proc

    def run(
        self, host: str, argv: Sequence[str], timeout_s: float, env: Mapping[str, str] | None = None
    ) -> subprocess.CompletedProcess:
        """Run ``argv`` on ``host`` to completion (killed after ``timeout_s``), output captured."""
        proc = self.popen(
            host, argv, env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            out, err = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            stop_process(proc)
            out, err = proc.communicate()
            raise subprocess.TimeoutExpired(proc.args, timeout_s, out, err) from None
        finally:
            with contextlib.suppress(ValueError):
                self._procs.remove(proc)
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    # ------------------------------------------------------------------ checks
    def interface_bytes(self, host: str) -> tuple[int, int]:
        """(received, sent) bytes on the host's ``eth0`` since it was made."""
        base = Path("/sys/class/net") / self.hosts[host].interface / "statistics"
        out = self.run(host, ["cat", base / "rx_bytes", base / "tx_bytes"], 10.0).stdout.split()
        return int(out[0]), int(out[1])

    def isolation_report(self) -> dict[str, dict[str, list[str]]]:
        """Per namespace: its links and routes (``ip -o link``, ``ip route``, all tables)."""
        report = {}
        for ns in self.namespaces():
            links = _ip("-n", ns, "-o", "link", "show").stdout.splitlines()
            routes = _ip("-n", ns, "route", "show", "table", "all").stdout.splitlines()
            report[ns] = {
                "links": [line.split(":")[1].strip().split("@")[0] for line in links],
                "routes": [r for r in routes if r.strip()],
            }
        return report


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> bool:
    """SIGINT to the process's group, then SIGKILL; True if it had still been running."""
    if proc.poll() is not None:
        return False
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5.0)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("up", "down"))
    parser.add_argument("--prefix", default="tb")
    parser.add_argument("--subnet", default="10.77.0")
    args = parser.parse_args(argv)
    why = unavailable()
    if why:
        print(f"cannot make the test bed: {why}", file=sys.stderr)
        return 2
    bed = Testbed(args.prefix, subnet=args.subnet)
    if args.action == "up":
        bed.up()
        for h in bed.hosts.values():
            print(f"{h.name:8s} netns {h.netns:16s} {h.interface} {h.address}/24")
    else:
        bed._remove_namespaces(leftovers=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
