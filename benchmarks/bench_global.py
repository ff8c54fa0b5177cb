"""How far from the optimum? fast / global and paper / global over random slots, with the time of each.

Usage: python benchmarks/bench_global.py [--per-drop 6] [--paper 10] [--time-limit 120] [--max-boxes 150000]
                                          [--seed 0] [--summarise]
                                          [--out benchmarks/results/global.md] [--data book/data/global_gap.json]

Slots: every altitude in ALTITUDES_M x every UE drop in SEEDS x ``--per-drop`` random cells
(``numpy.random.default_rng(seed)``).  For each psi = 0 slot: ``method="fast"``,
``method="global"`` (tol 1e-3, ``--max-boxes`` boxes or ``--time-limit`` seconds; a slot that hits a limit
still has a certified gap, reported as such) and, on the first ``--paper`` slots,
``method="paper"`` with its default options.  The ratio method / global uses the
global method's *achieved* throughput; ``fast / upper_bound`` is the certified lower
bound on fast / optimum.  psi = 1: ``fast`` against the certified bound of
:func:`aisac_teach.beamforming.global_opt.psi1_upper_bound` (the psi = 0 optimum's DL part plus
echo-free MVDR uplink rates with the psi = 1 time split).  Speed is measured here,
never asserted in tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import time

import numpy as np

import aisac_teach as at
from aisac_teach.beamforming import global_opt
from aisac_teach.beamforming import SlotProblem

ALTITUDES_M = (None, 150.0, 250.0)  # None: the calibrated default
SEEDS = (None, 3, 7)  # None: the calibrated default drop


def timed(f, *a, **k):
    t0 = time.perf_counter()
    try:
        out = f(*a, **k)
    except at.InfeasibleError as e:
        out = e
    return out, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-drop", type=int, default=6)
    ap.add_argument("--paper", type=int, default=10)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--max-boxes", type=int, default=150_000,
                    help="box budget of global per slot (deterministic, unlike a wall-time limit on a shared machine)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--summarise", action="store_true", help="only rewrite the report from --data")
    ap.add_argument("--out", default="benchmarks/results/global.md")
    ap.add_argument("--data", default="book/data/global_gap.json")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    base = at.SystemParams.paper()
    # every (altitude, drop) pair gets per-drop cells; slots run round-robin over the pairs,
    # so a run stopped early still covers every altitude and drop
    pairs = []
    for alt in ALTITUDES_M:
        p = base if alt is None else dataclasses.replace(base, altitude_m=alt)
        for seed in SEEDS:
            cells = [tuple(int(c) for c in rng.integers(0, p.grid_n, 2)) for _ in range(args.per_drop)]
            pairs.append((p, seed, at.Scenario.paper(seed=seed, params=p), cells))
    slots = [(p, seed, sc, cells[i]) for i in range(args.per_drop) for p, seed, sc, cells in pairs]
    rows = []
    if args.summarise:
        with open(args.data) as f:
            rows = json.load(f)["rows"]
        slots = []
    for p, seed, sc, cell in slots:
        if True:
            if True:
                q = sc.position_of(*cell)
                row = {"altitude_m": p.altitude_m, "seed": seed if seed is not None else "default",
                       "cell": list(cell)}
                fast, row["fast_s"] = timed(at.optimize_beamforming, sc, q, 0, "fast")
                glob, row["global_s"] = timed(at.optimize_beamforming, sc, q, 0, "global", tol=1e-3,
                                             time_limit_s=args.time_limit, max_boxes=args.max_boxes)
                if isinstance(glob, Exception):
                    row.update(status="infeasible (certified)", note=str(glob)[:200])
                    row["fast_feasible"] = not isinstance(fast, Exception)
                    rows.append(row)
                    print(row, flush=True)
                    continue
                row.update(status="converged" if glob.gap <= 1e-3 else "box budget",
                           global_tp=glob.throughput, upper_bound=glob.upper_bound, gap=glob.gap,
                           fast_tp=None if isinstance(fast, Exception) else fast.throughput)
                if row["fast_tp"] is not None:
                    row["fast_ratio"] = row["fast_tp"] / glob.throughput
                    row["fast_certified_ratio"] = row["fast_tp"] / glob.upper_bound
                if len(rows) < args.paper:
                    paper, row["paper_s"] = timed(at.optimize_beamforming, sc, q, 0, "paper")
                    if not isinstance(paper, Exception):
                        row["paper_tp"] = paper.throughput
                        row["paper_ratio"] = paper.throughput / glob.throughput
                # psi = 1: fast against the certified bound
                f1, row["fast1_s"] = timed(at.optimize_beamforming, sc, q, 1, "fast")
                prob1 = SlotProblem.at(sc, q, 1)
                g0 = global_opt.GlobalResult(None, glob.throughput * np.log(2), glob.upper_bound * np.log(2),
                                             0, 0, True)
                row["psi1_upper_bound"] = global_opt.psi1_upper_bound(prob1, g0) / np.log(2)
                if not isinstance(f1, Exception):
                    row["fast1_tp"] = f1.throughput
                    row["fast1_certified_ratio"] = f1.throughput / row["psi1_upper_bound"]
                rows.append(row)
                print({k: (round(v, 5) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
        with open(args.data, "w") as f:  # after every slot: an interrupted run keeps what it measured
            json.dump({"command": "(partial)", "rows": rows}, f, indent=1)

    def dist(key):
        xs = [r[key] for r in rows if key in r]
        if not xs:
            return "n/a"
        return (f"n = {len(xs)}, min {min(xs):.4f}, 5 % {np.percentile(xs, 5):.4f}, "
                f"median {statistics.median(xs):.4f}, max {max(xs):.4f}")

    def med(key):
        xs = [r[key] for r in rows if key in r]
        return f"{statistics.median(xs):.3g}" if xs else "n/a"

    solved = [r for r in rows if "gap" in r]
    bad = sorted((r for r in solved if "fast_ratio" in r), key=lambda r: r["fast_ratio"])
    cmd = (f"python benchmarks/bench_global.py --per-drop {args.per_drop} --paper {args.paper} "
           f"--time-limit {args.time_limit:g} --max-boxes {args.max_boxes} --seed {args.seed}")
    lines = [
        "# How far from the optimum? (psi = 0 certified optimum, psi = 1 certified bound)",
        "",
        f"`{cmd}` on {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"aisac_teach {at.__version__}; {len(rows)} slots: altitudes {sorted({r['altitude_m'] for r in rows})} m, "
        f"UE drops {list(dict.fromkeys(str(r['seed']) for r in rows))}, {args.per_drop} random cells each "
        f"(2 shared cores, other jobs running: times are indicative).",
        "",
        f"- global: {sum(r['status'] == 'converged' for r in rows)} converged to gap <= 1e-3, "
        f"{sum(r['status'] != 'converged' and 'gap' in r for r in rows)} stopped at the box budget "
        f"({args.max_boxes} boxes) or the {args.time_limit:g} s limit (their certified gap is below), {sum(r['status'].startswith('infeasible') for r in rows)} "
        "certified infeasible.",
        f"- certified gap of global: {dist('gap')}",
        f"- fast / global (achieved): {dist('fast_ratio')}",
        f"- fast / upper bound (certified lower bound on fast / optimum): {dist('fast_certified_ratio')}",
        f"- paper / global (default options, first {args.paper} slots): {dist('paper_ratio')}",
        f"- psi = 1, fast / certified bound: {dist('fast1_certified_ratio')}",
        f"- slots with fast / global < 0.995: {sum(r['fast_ratio'] < 0.995 for r in bad)} of {len(bad)}",
        "",
        "| method | median s/slot |",
        "| --- | --- |",
        f"| fast (psi = 0) | {med('fast_s')} |",
        f"| global (psi = 0, tol 1e-3) | {med('global_s')} |",
        f"| paper (psi = 0) | {med('paper_s')} |",
        f"| fast (psi = 1) | {med('fast1_s')} |",
        "",
        "Worst slots for fast (the fast method's to-do list):",
        "",
        "| altitude m | UE seed | cell | fast | global | upper bound | fast / global | status |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in bad[:10]:
        lines.append(f"| {r['altitude_m']:g} | {r['seed']} | {tuple(r['cell'])} | {r['fast_tp']:.3f} | "
                     f"{r['global_tp']:.3f} | {r['upper_bound']:.3f} | {r['fast_ratio']:.4f} | {r['status']} |")
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "w") as f:
        f.write(text)
    with open(args.data, "w") as f:
        json.dump({"command": cmd, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
