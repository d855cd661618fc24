"""How late emulated servos answer: the bare bus emulator beside the quadruped's twin.

Usage: ``python src/robot_sim/benchmarks/bench_reply_latency.py [--cycles N]``.

ROBOTIS' SDK, in this process, sync-reads Present Position of the quadruped's eight XL-320
(Protocol 2.0) at 50 Hz, as the driver does, from four servers side by side:

1. the servo-bus emulator alone, in its own process (``dynamixel_bus_emulator``);
2. the quadruped twin in its own process (``TwinProcess``, as the simulated stack runs it),
   at rest: no force balance to compute;
3. the same twin walking: goals of the optimal gait written every cycle, so every twin tick
   solves the RFT force balance (about 8 ms of Python);
4. the walking twin in *this* process, as the robot_sim tests run it, where the SDK's own
   reading loop shares the interpreter with the twin's threads.

A sync read of eight XL-320 takes about 4.2 ms here even when nothing is late: their default
Return Delay Time is 250 x 2 us, and the emulator honours it. The figures are the time from
the request to the last reply (median, 99th percentile, largest) and how many reads took
longer than 8.3 ms (what the robot's parameter file, ``packet_timeout_ms: 4.0``, allows
beyond the return delays and transfer), 25 ms (the twins' parameter file
``config/quadruped_sim.yaml``) and 35 ms (the SDK's own timeout for this packet, which a read
that long would have failed). The SDK waits up to
about 0.5 s here, so that late replies are measured instead of lost. Compare with
``tools/host_stalls.py`` (which ``make bench`` prints first): where the bare emulator is late
too, the machine, not the twin, delays the replies.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import dynamixel_sdk as sdk
import numpy as np

from articulated_description import load_servo_map
from dynamixel_driver.emulator import emulator_process
from dynamixel_driver.units import ticks_from_rad
from gait_planner.quadruped_gaits import load_gait_file
from gait_planner.rft_simulation import QuadrupedRFTSimulation
from robot_sim.quadruped_twin import QuadrupedTwin
from robot_sim.twin import TwinConfig
from robot_sim.twin_process import TwinProcess

PRESENT_POSITION, GOAL_POSITION, TORQUE_ENABLE = 37, 30, 24  # XL-320 (e-manual)
AX_GOAL_POSITION, AX_TORQUE_ENABLE = 30, 24  # AX-12A (e-manual)
RATE_HZ = 50.0
# 8.3 ms: the eight replies' return delays and transfer (4.3 ms) plus the shipped configs'
# 4 ms packet timeout (config/quadruped.yaml); 25 ms: config/quadruped_sim.yaml; 35 ms: the SDK's.
THRESHOLDS_MS = (8.3, 25.0, 35.0)


class Client:
    """The SDK on one port: torque on, then per cycle goals (optional) and one sync read."""

    def __init__(self, port_name: str) -> None:
        sdk.port_handler.LATENCY_TIMER = 250  # ~0.5 s timeout: measure late replies, keep them
        self.port = sdk.PortHandler(port_name)
        if not (self.port.openPort() and self.port.setBaudRate(1_000_000)):
            raise RuntimeError(f"cannot open {port_name}")
        self.servo_map = load_servo_map("quadruped")
        self.p = {1.0: sdk.PacketHandler(1.0), 2.0: sdk.PacketHandler(2.0)}
        self.protocol = {e.id: e.protocol for e in self.servo_map.servos}
        self.xl_ids = [i for i, p in self.protocol.items() if p == 2.0]
        for dxl_id, proto in self.protocol.items():
            self.p[proto].write1ByteTxRx(self.port, dxl_id, TORQUE_ENABLE, 1)

    def write_goals(self, q: np.ndarray, joint_names: list[str]) -> None:
        groups = {
            proto: sdk.GroupSyncWrite(self.port, self.p[proto], GOAL_POSITION, 2)
            for proto in self.p
        }
        for e in self.servo_map.servos:
            ticks = ticks_from_rad(float(q[joint_names.index(e.joint)]), e)
            groups[e.protocol].addParam(e.id, [ticks & 0xFF, ticks >> 8])
        for group in groups.values():
            group.txPacket()

    def sync_read_ms(self) -> tuple[float, bool]:
        reader = sdk.GroupSyncRead(self.port, self.p[2.0], PRESENT_POSITION, 2)
        for dxl_id in self.xl_ids:
            reader.addParam(dxl_id)
        start = time.perf_counter()
        ok = reader.txRxPacket() == sdk.COMM_SUCCESS
        return (time.perf_counter() - start) * 1e3, ok

    def close(self) -> None:
        self.port.closePort()


def run(client: Client, cycles: int, goals: Callable[[int], np.ndarray] | None, names) -> dict:
    """``cycles`` control cycles at 50 Hz; read latencies (ms) and failures."""
    latencies, failures = [], 0
    start = time.perf_counter()
    for k in range(cycles):
        if goals is not None:
            client.write_goals(goals(k), names)
        ms, ok = client.sync_read_ms()
        latencies.append(ms)
        failures += not ok
        time.sleep(max(0.0, start + (k + 1) / RATE_HZ - time.perf_counter()))
    return {"ms": np.asarray(latencies), "failures": failures}


def report(label: str, result: dict) -> dict:
    ms = result["ms"]
    late = "  ".join(f"{int((ms > t).sum()):>6d}" for t in THRESHOLDS_MS)
    print(
        f"{label:44s} {np.median(ms):6.2f} {np.percentile(ms, 99):6.2f} {ms.max():7.1f}  "
        f"{late}  {result['failures']:>5d}  / {ms.size}",
        flush=True,
    )
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "over_35_ms": int((ms > 35).sum()),
        "reads": int(ms.size),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=400, help="sync reads per server")
    args = parser.parse_args(argv)
    sim = QuadrupedRFTSimulation()
    names = list(sim.joint_names)
    family, gaits = load_gait_file()
    theta = 2 * np.pi * family.frequency_hz / RATE_HZ * np.arange(args.cycles)
    walk = gaits["optimal"].joint_positions(sim.robot, theta)
    print(
        f"SDK sync read of 8 XL-320 at {RATE_HZ:g} Hz, {args.cycles} reads per server "
        f"(ms from request to last reply)"
    )
    print(
        f"{'server':44s} {'median':>6s} {'p99':>6s} {'max':>7s}  "
        + "  ".join(f"{f'>{t:g}ms':>6s}" for t in THRESHOLDS_MS)
        + "  fails"
    )
    servers: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "tty_bus"
        with emulator_process(["--robot", "quadruped", "--no-motion", "--link", str(link)]) as port:
            client = Client(port)
            servers["bare emulator"] = report(
                "1 servo-bus emulator alone (own process)", run(client, args.cycles, None, names)
            )
            client.close()
        config = TwinConfig.for_robot(
            "quadruped",
            clock="wall",  # the free-running twin's replies (lockstep answers between steps)
            real_time_factor=1.0,
            port_link=str(Path(tmp) / "tty_twin"),
            natnet_multicast=False,
            natnet_command_port=0,
            natnet_data_port=0,
        )
        with TwinProcess(config) as twin:
            twin.reset(walk[0])
            client = Client(twin.port_name)
            servers["twin at rest"] = report(
                "2 quadruped twin at rest (own process)", run(client, args.cycles, None, names)
            )
            twin.reset(walk[0])
            result = run(client, args.cycles, lambda k: walk[k], names)
            servers["twin walking"] = report("3 quadruped twin walking (own process)", result)
            client.close()
        with QuadrupedTwin(config) as in_process:
            in_process.reset(walk[0])
            client = Client(in_process.port_name)
            result = run(client, args.cycles, lambda k: walk[k], names)
            servers["twin in the SDK's process"] = report(
                "4 quadruped twin walking (client's process)", result
            )
            client.close()
    figures = servers.values()
    entry = {
        "name": f"SDK sync read of 8 XL-320: {' / '.join(servers)}",
        "measured": "median "
        + " / ".join(f"{f['median_ms']:.2f}" for f in figures)
        + " ms; reads over 35 ms "
        + " / ".join(str(f["over_35_ms"]) for f in figures)
        + f" of {args.cycles}",
        "aim": "(context: why emulated replies come late, `src/robot_sim/README.md`)",
        "values": servers,
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
