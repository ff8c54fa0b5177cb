"""Cold rate maps (20 x 20, psi = 0 and 1, method "fast") of this checkout against main's, and the warm-start sweep.

Usage::

    python benchmarks/bench_ratemap.py [--jobs 2] [--psi 0,1] [--baseline-rev 82cff4f | --main DIR] [--no-maps] [--no-warm]
        [--warm-rows 20] [--out benchmarks/results/ratemap.md]

Maps: for this checkout and for ``--main`` (each in its own subprocess, one after
the other in the same run), ``at.rate_map(Scenario.paper(), psi, jobs=J,
cache_dir=<new temporary folder>)``: the cold wall time, then the two maps
compared cell by cell (how many cells differ by more than 1e-6 relative, in
which direction, the largest change, feasibility changes).

Warm start (this checkout, psi = 0, in this process): the cells in serpentine
order (row by row, alternating direction, so consecutive cells are
neighbours); at each cell the cold default ``optimize_beamforming(..., "fast")``
and the warm call ``warm_start=<previous cell's result.dual_powers>`` with fewer
cold starts (``n_explore=128, n_local=8``).  Reported: median time of each,
cells where warm is lower / higher than cold.  Timings depend on the load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

MAP_WORKER = r'''
import json, sys, time
import numpy as np
import aisac_teach as at
psi, jobs, cache, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
sc = at.Scenario.paper()
t0 = time.perf_counter()
m = at.rate_map(sc, psi, jobs=jobs, cache_dir=cache, progress=False)
wall = time.perf_counter() - t0
np.save(out, m)
print(json.dumps({"wall_s": wall}))
'''


def cold_map(root: str, psi: int, jobs: int, tmp: Path, tag: str):
    cache = tmp / f"cache_{tag}_{psi}"
    out = tmp / f"map_{tag}_{psi}.npy"
    env = {**os.environ, "PYTHONPATH": root, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", MAP_WORKER, str(psi), str(jobs), str(cache), str(out)],
                          capture_output=True, text=True, env=env, cwd=root, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])["wall_s"], np.load(out)


def compare_maps(new, old):
    fin_n, fin_o = np.isfinite(new), np.isfinite(old)
    both = fin_n & fin_o
    rel = np.zeros_like(new)
    rel[both] = (new[both] - old[both]) / np.abs(old[both])
    return {"cells": int(new.size), "feasible_new": int(fin_n.sum()), "feasible_main": int(fin_o.sum()),
            "higher": int(np.sum(rel > 1e-6)), "lower": int(np.sum(rel < -1e-6)),
            "max_rise": float(rel.max()), "max_drop": float(rel.min()),
            "lost": int(np.sum(fin_o & ~fin_n)), "gained": int(np.sum(fin_n & ~fin_o))}


def serpentine(n):
    return [(ix, iy if ix % 2 == 0 else n - 1 - iy) for ix in range(n) for iy in range(n)]


def warm_sweep(rows: int):
    sys.path.insert(0, str(ROOT))
    import aisac_teach as at

    sc = at.Scenario.paper()
    n = sc.params.grid_n
    cells = serpentine(n)[: rows * n]
    at.optimize_beamforming(sc, sc.position_of(0, 0), 0, "fast", allow_infeasible=True)  # warm-up
    prev, out = None, []
    for ix, iy in cells:
        q = sc.position_of(ix, iy)
        t0 = time.perf_counter()
        cold = at.optimize_beamforming(sc, q, 0, "fast", allow_infeasible=True)
        t1 = time.perf_counter()
        if prev is None:
            warm, t2 = cold, t1
        else:
            warm = at.optimize_beamforming(sc, q, 0, "fast", allow_infeasible=True, warm_start=prev,
                                           n_explore=128, n_local=8)
            t2 = time.perf_counter()
        prev = warm.dual_powers if warm.dual_powers is not None else cold.dual_powers
        out.append({"cell": [ix, iy], "cold_s": t1 - t0, "warm_s": t2 - t1, "cold": cold.throughput,
                    "warm": warm.throughput, "cold_feasible": cold.feasible, "warm_feasible": warm.feasible})
    return out[1:]  # the first cell has no neighbour


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--psi", default="0,1")
    ap.add_argument("--main", default=None, help="checkout whose aisac_teach is the baseline")
    ap.add_argument("--baseline-rev", default="82cff4f", help="commit checked out as the baseline without --main")
    ap.add_argument("--no-maps", action="store_true")
    ap.add_argument("--no-warm", action="store_true")
    ap.add_argument("--warm-rows", type=int, default=20, help="grid rows of the warm-start sweep")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "ratemap.md"))
    args = ap.parse_args(argv)
    from bench_beamforming import baseline_of, write_report  # the beamforming bench's baseline and report writer

    args.main, baseline, flag = baseline_of(args.main, args.baseline_rev)
    load0 = os.getloadavg()[0]
    lines = ["# Rate-map benchmark", "",
             f"`python benchmarks/bench_ratemap.py --jobs {args.jobs} --psi {args.psi} --warm-rows {args.warm_rows}"
             f"{' --no-maps' if args.no_maps else ''}{' --no-warm' if args.no_warm else ''}{flag}` on {platform.machine()}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}; baseline {baseline}; default scenario "
             "(`Scenario.paper()`), method \"fast\", cold cache.", ""]
    record = {}
    if not args.no_maps:
        lines += ["| psi | code | cold wall s | feasible cells |", "| --- | --- | --- | --- |"]
        notes = []
        with tempfile.TemporaryDirectory(prefix="bench_ratemap_") as tmp:
            tmp = Path(tmp)
            total = {"this": 0.0, "main": 0.0}
            for psi in [int(p) for p in args.psi.split(",")]:
                t_new, m_new = cold_map(str(ROOT), psi, args.jobs, tmp, "this")
                t_old, m_old = cold_map(args.main, psi, args.jobs, tmp, "main")
                total["this"] += t_new
                total["main"] += t_old
                for tag, t, m in (("this", t_new, m_new), ("main", t_old, m_old)):
                    lines.append(f"| {psi} | {tag} | {t:.1f} | {int(np.isfinite(m).sum())} / {m.size} |")
                    print(lines[-1], flush=True)
                c = compare_maps(m_new, m_old)
                record[f"map_psi{psi}"] = {"this_s": t_new, "main_s": t_old, **c}
                notes.append(f"psi = {psi}: main / this cold time = {t_old / t_new:.1f}x; cells vs main: {c['higher']} higher, "
                             f"{c['lower']} lower (largest rise {100 * c['max_rise']:.3f} %, largest drop "
                             f"{100 * c['max_drop']:.3f} %), feasibility lost {c['lost']}, gained {c['gained']}")
                print(notes[-1], flush=True)
            notes.append(f"20 x 20 x {len(args.psi.split(','))} cold, jobs = {args.jobs}: this {total['this']:.1f} s, "
                         f"main {total['main']:.1f} s")
        lines += ["", *[f"- {n}" for n in notes], ""]
    if not args.no_warm:
        rows = warm_sweep(args.warm_rows)
        lower = [r for r in rows if r["warm"] < r["cold"] - 1e-6 * abs(r["cold"])]
        higher = [r for r in rows if r["warm"] > r["cold"] + 1e-6 * abs(r["cold"])]
        worst = min((r["warm"] / r["cold"] for r in rows if r["cold"] > 0), default=float("nan"))
        mc, mw = statistics.median(r["cold_s"] for r in rows), statistics.median(r["warm_s"] for r in rows)
        record["warm"] = rows
        lines += ["## Warm start from the neighbouring cell (psi = 0)", "",
                  f"{len(rows)} cells in serpentine order. Median time per cell: cold default {1e3 * mc:.1f} ms, "
                  f"warm (`warm_start=` previous cell's `dual_powers`, `n_explore=128, n_local=8`) {1e3 * mw:.1f} ms "
                  f"({mc / mw:.1f}x). Warm lower than cold on {len(lower)} cells (worst warm / cold = {worst:.6f}), "
                  f"higher on {len(higher)}; so the cold default is never worse than warm on "
                  f"{len(rows) - len(higher)} of {len(rows)} cells.", ""]
        print(lines[-2], flush=True)
    lines.append(f"Load average (1 min) at start / end: {load0:.1f} / {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs.")
    write_report(args.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
