"""How often this machine takes the CPU away from a running process, and for how long.

A thread spins reading the monotonic clock for a few seconds; every gap between two readings
longer than a millisecond is time the process did not run (host preemption of a virtual CPU,
an interrupt storm, another process on the same core). The emulated servo bus and the twins'
real-time loops see the same gaps: a reply emulated on time reaches the driver late by the
length of the gap. The test machines of this project (Firecracker VMs, 2 virtual CPUs) show
gaps of tens of milliseconds several times a second even when idle, and the hypervisor does
not report them as steal time. ``make bench`` prints this first, so that the benchmarks'
figures can be read against the machine they ran on; run it on a robot's computer to see
whether it can hold a 50 Hz servo loop with a few milliseconds of packet timeout.

Usage: ``python tools/host_stalls.py [--seconds 5]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

THRESHOLDS_MS = (1.0, 5.0, 10.0, 30.0, 100.0)


def spin_gaps(seconds: float, min_gap_s: float = 1e-3) -> np.ndarray:
    """Gaps (s) longer than ``min_gap_s`` between consecutive clock readings of a spin loop."""
    gaps = []
    last = time.perf_counter()
    end = last + seconds
    while last < end:
        now = time.perf_counter()
        if now - last > min_gap_s:
            gaps.append(now - last)
        last = now
    return np.asarray(gaps)


def steal_ticks() -> int | None:
    """The kernel's count of ticks stolen by the hypervisor (``/proc/stat``), if it says."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    return int(fields[8]) if len(fields) > 8 and fields[0] == "cpu" else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="how long to spin (s)")
    args = parser.parse_args(argv)
    steal0 = steal_ticks()
    gaps_ms = spin_gaps(args.seconds) * 1e3
    steal1 = steal_ticks()
    counts = ", ".join(f">{t:g} ms: {int((gaps_ms > t).sum())}" for t in THRESHOLDS_MS)
    largest = f"{gaps_ms.max():.1f} ms" if gaps_ms.size else "none over 1 ms"
    print(f"host stalls in {args.seconds:g} s of spinning: {counts}; largest {largest}")
    if steal0 is not None and steal1 is not None:
        print(f"hypervisor steal meanwhile: {steal1 - steal0} ticks (/proc/stat, all CPUs)")
    over = {t: int((gaps_ms > t).sum()) for t in (5.0, 30.0)}
    measured = ", ".join(f"{n or 'none'} over {t:g} ms" for t, n in over.items())
    entry = {
        "name": f"the machine: gaps in a {args.seconds:g} s spin loop",
        "measured": f"{measured}, largest {largest}",
        "aim": "(context)",
        "values": {f"gaps_over_{t:g}_ms": int((gaps_ms > t).sum()) for t in THRESHOLDS_MS}
        | {"largest_ms": float(gaps_ms.max()) if gaps_ms.size else None},
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
