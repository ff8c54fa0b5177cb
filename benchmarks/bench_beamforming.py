"""Median time per slot of optimize_beamforming "paper" vs "fast" on the same cells, psi in {0, 1}.

Usage: python benchmarks/bench_beamforming.py [--cells 20] [--seed 0] [--out benchmarks/results/beamforming.md]

Reports, per method and psi: the median wall time per slot, the share of it spent inside the
conic solver (Clarabel/SCS as reported by cvxpy) versus everything else (cvxpy compilation,
numpy, Python), the first (cold, includes compiling the cvxpy problems) call's time, the
median throughput and the share of feasible slots; and the paper/fast ratio of median times
measured in the same run.  Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

import aisac_teach as at


def run(method, sc, cells, psi):
    rows = []
    for i, cell in enumerate(cells):
        q = sc.position_of(*cell)
        t0 = time.perf_counter()
        res = at.optimize_beamforming(sc, q, psi, method, allow_infeasible=True)
        wall = time.perf_counter() - t0
        rows.append((wall, res.solver_time_s, res.throughput, res.feasible, i == 0))
    return rows


def summarise(rows):
    walls = [r[0] for r in rows]
    warm = [r for r in rows if not r[4]] or rows
    med = statistics.median(r[0] for r in warm)
    solver_share = sum(r[1] for r in warm) / max(sum(r[0] for r in warm), 1e-12)
    return {
        "median_s": med,
        "cold_s": rows[0][0],
        "max_s": max(walls),
        "solver_share": solver_share,
        "throughput": statistics.median(r[2] for r in rows),
        "feasible": sum(r[3] for r in rows) / len(rows),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/beamforming.md")
    args = ap.parse_args()
    sc = at.Scenario.paper()
    n = sc.params.grid_n
    rng = np.random.default_rng(args.seed)
    cells = [tuple(int(c) for c in rng.integers(0, n, 2)) for _ in range(args.cells)]
    lines = [
        "# Beamforming benchmark",
        "",
        f"`python benchmarks/bench_beamforming.py --cells {args.cells} --seed {args.seed}` on "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"aisac_teach {at.__version__}; default scenario, the same {len(cells)} random cells for every row.",
        "",
        "| psi | method | median s/slot | cold first call s | max s | solver share | median throughput | feasible |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    ratios = []
    for psi in (0, 1):
        stats = {}
        for method in ("fast", "paper"):
            stats[method] = s = summarise(run(method, sc, cells, psi))
            lines.append(
                f"| {psi} | {method} | {s['median_s']:.3f} | {s['cold_s']:.2f} | {s['max_s']:.2f} | "
                f"{100 * s['solver_share']:.0f} % | {s['throughput']:.2f} | {100 * s['feasible']:.0f} % |"
            )
            print(lines[-1], flush=True)
        ratios.append(f"psi = {psi}: paper / fast median time = {stats['paper']['median_s'] / stats['fast']['median_s']:.0f}x; "
                      f"median throughput fast / paper = {stats['fast']['throughput'] / max(stats['paper']['throughput'], 1e-12):.3f}")
    lines += ["", *[f"- {r}" for r in ratios], "",
              "Solver share: time inside the conic solver over wall time (the rest is cvxpy compilation, "
              "numpy and Python). The cold column is the first call of the run, which compiles the cvxpy problems."]
    with open(args.out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(ratios))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
