"""Run every benchmark of the workspace: src/<package>/benchmarks/bench_*.py, one after another.

Each benchmark is a script that measures and prints its own figures (ratios measured side
by side in the same run). This runner finds them, runs them (``tools/host_stalls.py`` first:
the machine the figures come from), echoes what they print, reports failures, and writes
``results/bench/report.json``: the run (``robot_sim.report.run_metadata``: commit, date, wall
time, load) and one entry per benchmark, from which ``make readme-tables`` renders the
README's benchmark table.

A benchmark gives its entry as one line on stdout::

    bench-result: {"name": "...", "measured": "...", "aim": "...", "values": {...}}

(JSON; ``name``, ``measured`` and ``aim`` are the table's text, ``values`` the figures behind
it). The runner adds ``script``, ``exit`` and ``seconds``; a script that prints no such line
gets an entry saying so.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PREFIX = "bench-result:"
REPORT = ROOT / "results" / "bench" / "report.json"


def parse_result(line: str) -> dict | None:
    """The entry of one ``bench-result:`` line; None for other lines or a malformed one."""
    if not line.startswith(PREFIX):
        return None
    try:
        entry = json.loads(line[len(PREFIX) :])
    except json.JSONDecodeError:
        return None
    if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
        return None
    return entry


def run_script(script: Path) -> tuple[int, float, list[dict]]:
    """Run one script from the workspace root, echoing its output; (exit, seconds, entries)."""
    start = time.monotonic()
    entries: list[dict] = []
    with subprocess.Popen(
        [sys.executable, str(script)], cwd=ROOT, stdout=subprocess.PIPE, text=True, bufsize=1
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            print(line, end="", flush=True)
            entry = parse_result(line)
            if entry is not None:
                entries.append(entry)
    return proc.returncode, time.monotonic() - start, entries


def run_metadata() -> dict:
    """The run, as the demo's report records it (one definition: robot_sim.report)."""
    try:
        from robot_sim.report import run_metadata as metadata
    except ImportError as exc:  # outside the sourced workspace
        return {"commit": "unknown", "note": f"run metadata not recorded: {exc}"}
    return metadata()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--only", action="append", default=[], metavar="TEXT", help="scripts whose path has TEXT"
    )
    parser.add_argument(
        "--out",
        type=Path,
        help=f"report file (default {REPORT.relative_to(ROOT)}; none with --only unless given)",
    )
    args = parser.parse_args(argv)
    out = args.out or (None if args.only else REPORT)
    scripts = [ROOT / "tools" / "host_stalls.py", *sorted(ROOT.glob("src/*/benchmarks/bench_*.py"))]
    if args.only:
        scripts = [s for s in scripts if any(t in str(s.relative_to(ROOT)) for t in args.only)]
    if len(scripts) < 2 and not args.only:
        print("make bench: no benchmark scripts found under src/*/benchmarks/")
        return 1
    failed, benchmarks = [], []
    for script in scripts:
        name = str(script.relative_to(ROOT))
        print(f"\n=== {name}", flush=True)
        rc, seconds, entries = run_script(script)
        print(f"=== {name}: exit {rc} after {seconds:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
        extra = {"script": name, "exit": rc, "seconds": round(seconds, 1)}
        if not entries:
            entries = [{"name": name, "measured": f"no figures reported (exit {rc})", "aim": "-"}]
        benchmarks += [{**entry, **extra} for entry in entries]
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        report = {"run": run_metadata(), "benchmarks": benchmarks}
        out.write_text(json.dumps(report, indent=2) + "\n")
        print(f"\nreport: {out} (the README's table: make readme-tables)")
    if failed:
        print("failed benchmarks: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
