"""Time the trajectory schemes on synthetic 20 x 20 rate maps and compare them with the exact optimum.

Usage::

    python benchmarks/bench_trajectory.py [--seeds 20] [--repeat 3]

For each period (N = 20 and N = 50 slots), each schedule (psi = 0, psi = 1,
sensing policy 2) and each seed, a synthetic rate map is drawn: a smooth
throughput landscape with bumps near random "UEs", lower and with random
infeasible holes (10 % of the cells) when sensing.  Every scheme plans on it;
the table reports the mean and worst ratio of its average throughput to the
``"dp"`` optimum, the distinct (cell, psi) rates it looked at (its Alg. 4 runs
with an empty cache) and the median wall time per plan.  Timings depend on the
machine; the ratios and lookups do not.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

import aisac_teach as at


def synthetic_maps(sc: at.Scenario, seed: int, hole: float = 0.10) -> dict:
    """{psi: (grid_n, grid_n)} synthetic slot throughputs; psi = 1 has -inf holes."""
    rng = np.random.default_rng(seed)
    n = sc.params.grid_n
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    base = np.full((n, n), 4.0)
    for _ in range(6):
        cx, cy = rng.uniform(0, n, size=2)
        height, width = rng.uniform(1.0, 4.0), rng.uniform(1.5, 4.0)
        base += height * np.exp(-((ix - cx) ** 2 + (iy - cy) ** 2) / (2 * width**2))
    base += rng.normal(0.0, 0.05, size=(n, n))
    sens = 0.8 * base
    holes = rng.random((n, n)) < hole
    for c in (sc.start_cell, sc.end_cell):
        holes[c] = False
    sens[holes] = -np.inf
    return {0: base, 1: sens}


def time_plan(sc, psi, scheme, rates, repeat):
    times, tr = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        tr = at.plan_trajectory(sc, psi, scheme, rates=rates)
        times.append(time.perf_counter() - t0)
    return tr, statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="random maps per setting (default 20)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per plan, median reported (default 3)")
    args = ap.parse_args(argv)

    base = at.Scenario.paper()
    print(f"{'N':>3} {'schedule':>9} {'scheme':>6} {'mean/dp':>8} {'worst/dp':>8} {'lookups':>7} {'ms/plan':>8} {'infeas':>6}")
    for N in (20, 50):
        sc = at.Scenario(dataclasses.replace(base.params, N=N), base.ue_positions)
        schedules = {"psi=0": 0, "psi=1": 1, "policy 2": at.sensing_schedule(2, N)}
        for name, psi in schedules.items():
            rows = {s: {"ratio": [], "lookups": [], "ms": [], "fail": 0} for s in at.SCHEMES}
            for seed in range(args.seeds):
                rates = at.rates_from_maps(synthetic_maps(sc, seed))
                try:
                    dp, t_dp = time_plan(sc, psi, "dp", rates, args.repeat)
                except at.InfeasibleError:
                    continue
                for scheme in at.SCHEMES:
                    try:
                        tr, t = (dp, t_dp) if scheme == "dp" else time_plan(sc, psi, scheme, rates, args.repeat)
                    except at.InfeasibleError:
                        rows[scheme]["fail"] += 1
                        continue
                    r = rows[scheme]
                    r["ratio"].append(tr.average / dp.average)
                    r["lookups"].append(tr.lookups)
                    r["ms"].append(1e3 * t)
            for scheme, r in rows.items():
                if not r["ratio"]:
                    continue
                print(
                    f"{N:>3} {name:>9} {scheme:>6} {np.mean(r['ratio']):8.4f} {np.min(r['ratio']):8.4f} "
                    f"{np.mean(r['lookups']):7.0f} {np.median(r['ms']):8.2f} {r['fail']:>6}"
                )


if __name__ == "__main__":
    main()
