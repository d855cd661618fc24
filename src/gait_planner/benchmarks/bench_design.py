"""Benchmark: hierarchical design vs brute-force (psi_12, psi_13) search by RFT simulation.

Both run here, in the same process: the hierarchical design (coordinate descent on the tori
[legs, upper back] and [legs, lower back], through height functions) and a brute-force search
that RFT-simulates every gait of an N x N grid of offsets (N = 32 by default). Printed: the best
forward displacement each finds (both checked by RFT simulation), the number of RFT
force-balance solves (one shape and shape velocity each) and gait simulations, the wall time,
and their ratios. Run: ``make bench`` or ``python src/gait_planner/benchmarks/bench_design.py``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gait_planner.hierarchy import hierarchical_design, rft_phase_connection
from gait_planner.quadruped_gaits import QuadrupedGait, load_gait_file
from gait_planner.rft_simulation import QuadrupedRFTSimulation
from gait_planner.shape_space import TorusGrid, wrap


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--brute", type=int, default=32, help="brute-force grid points per offset")
    ap.add_argument("--grid", type=int, default=48, help="torus grid of the hierarchical design")
    ap.add_argument("--steps-per-cycle", type=int, default=120)
    args = ap.parse_args()
    family, _ = load_gait_file()
    PI = np.pi

    sim = QuadrupedRFTSimulation()
    t0 = time.perf_counter()
    A_prime = rft_phase_connection(sim.model, family.subsystems(sim.robot))
    res = hierarchical_design(A_prime, 3, TorusGrid(args.grid))
    design_solves = sim.n_solves
    hier = QuadrupedGait(
        "hierarchical", float(wrap(-res.offsets[1])), float(wrap(-res.offsets[2])), family
    )
    hier_d = float(sim.displacement_per_cycle([hier], args.steps_per_cycle)[0])
    t_hier = time.perf_counter() - t0
    hier_solves = sim.n_solves

    sim_b = QuadrupedRFTSimulation()
    t0 = time.perf_counter()
    a = np.linspace(0, 2 * PI, args.brute, endpoint=False)
    best, best_d = None, -np.inf
    chunk = 128
    gaits = [QuadrupedGait("b", p12, p13, family) for p12 in a for p13 in a]
    for k in range(0, len(gaits), chunk):
        d = sim_b.displacement_per_cycle(gaits[k : k + chunk], args.steps_per_cycle)
        i = int(np.argmax(d))
        if d[i] > best_d:
            best, best_d = gaits[k + i], float(d[i])
    t_brute = time.perf_counter() - t0
    brute_solves = sim_b.n_solves

    print(
        f"quadruped on poppy seeds, granular RFT; brute force {args.brute} x {args.brute} gaits, "
        f"{args.steps_per_cycle} steps per cycle; hierarchical torus grid {args.grid} x {args.grid}"
    )
    print(
        f"{'':14} {'best m/cycle':>12} {'psi12/pi':>9} {'psi13/pi':>9} "
        f"{'RFT solves':>11} {'gait sims':>9} {'wall s':>8}"
    )
    print(
        f"{'hierarchical':14} {hier_d:12.4f} {hier.psi12 / PI:9.3f} {hier.psi13 / PI:9.3f} "
        f"{hier_solves:11d} {1:9d} {t_hier:8.2f}"
    )
    print(
        f"{'brute force':14} {best_d:12.4f} {best.psi12 / PI:9.3f} {best.psi13 / PI:9.3f} "
        f"{brute_solves:11d} {len(gaits):9d} {t_brute:8.2f}"
    )
    print(
        f"ratios (brute / hierarchical): RFT solves {brute_solves / hier_solves:.1f}x, "
        f"wall time {t_brute / t_hier:.1f}x; "
        f"displacement hierarchical / brute {hier_d / best_d:.3f}"
    )
    print(
        f"(hierarchical: {len(res.steps)} coordinate steps, converged={res.converged}, "
        f"{design_solves} solves for the connection on the tori)"
    )
    entry = {
        "name": f"hierarchical gait design against a {args.brute} x {args.brute} brute force",
        "measured": f"best {hier_d:.4f} vs {best_d:.4f} m/cycle with "
        f"{brute_solves / hier_solves:.1f}x fewer RFT solves, {t_brute / t_hier:.1f}x less time",
        "aim": "-",
        "values": {
            "hierarchical_m_per_cycle": hier_d,
            "brute_force_m_per_cycle": best_d,
            "solves": [hier_solves, brute_solves],
            "wall_s": [t_hier, t_brute],
        },
    }
    print("bench-result:", json.dumps(entry, default=float), flush=True)  # tools/run_benchmarks.py
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
