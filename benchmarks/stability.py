"""How far ``method="fast"``'s throughput moves when the UAV moves by nanometres: luck, measured.

Usage::

    python benchmarks/stability.py [--slots 40] [--seed 1] [--psi 1] [--ul-qos echo|clean|both]
        [--sensing-model paper|radar] [--shifts-m=-1e-7,-1e-9,1e-9,2e-9,1e-7] [--main DIR]
        [--out benchmarks/results/stability.md]

fast is a local method with many branches (which start wins, which SLSQP iterate is kept, whether
a power step succeeds), so a change that only moves rounding can move a slot's result, up or down,
and a benchmark of one run per slot cannot tell a better method from a luckier one.  This runs
each slot of ``bench_beamforming.py``'s draw (``--seed``, the kept ``--ul-qos`` and model) at its
cell centre and at the centre moved along x by each of ``--shifts-m`` (metres: no channel changes
by more than about 1e-9 relative), in a worker process per checkout (this one, and ``--main DIR``
if given), and reports per slot the value at the centre and the least, median and largest over all
positions, and their spread ``(max - min) / max``.  A slot whose spread is large is one where a
single run says little; the median over positions is the slot's typical value, and comparing two
checkouts by it (the report's last columns) is comparing methods rather than paths.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_beamforming import MODEL_TEXT, Worker, cpu_model, select_slots, write_report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SHIFTS_M = (-1e-7, -1e-9, 1e-9, 2e-9, 1e-7)


def positions(slot: dict, shifts_m) -> list[dict]:
    """The slot at its cell centre, then moved along x by each shift (the worker's ``shift_m``)."""
    return [dict(slot)] + [{**slot, "shift_m": float(d)} for d in shifts_m]


def spread_row(values) -> dict:
    """Centre value, least, median, largest and ``(max - min) / max`` of one slot's feasible values (NaN: none)."""
    vals = [v for v in values if v is not None and np.isfinite(v)]
    if not vals:
        return {"centre": float("nan"), "min": float("nan"), "median": float("nan"), "max": float("nan"),
                "spread": float("nan"), "feasible": 0}
    hi = max(vals)
    return {"centre": values[0] if values[0] is not None else float("nan"), "min": min(vals),
            "median": float(statistics.median(vals)), "max": hi,
            "spread": (hi - min(vals)) / hi if hi > 0 else 0.0, "feasible": len(vals)}


def run_slots(worker, slots, shifts_m, psi) -> list[list]:
    """Per slot, fast's throughput (None where infeasible) at the centre and at each shifted position."""
    out = []
    for s in slots:
        row = []
        for p in positions(s, shifts_m):
            r = worker.run(p, psi)
            row.append(r["throughput"] if r["feasible"] else None)
        out.append(row)
    return out


def _fmt(x, nd=3):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=40, help="slots drawn before the --ul-qos filter (default 40)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--psi", type=int, default=1, choices=(0, 1))
    ap.add_argument("--ul-qos", default="echo", choices=("both", "clean", "echo"))
    ap.add_argument("--sensing-model", default="paper", choices=("paper", "radar"))
    ap.add_argument("--shifts-m", default=",".join(f"{d:g}" for d in DEFAULT_SHIFTS_M),
                    help="comma-separated moves of the UAV along x, in metres, each nonzero and |d| <= 1e-3")
    ap.add_argument("--main", default=None, help="a second checkout whose aisac_teach runs the same positions")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "stability.md"))
    args = ap.parse_args(argv)
    if args.slots < 1:
        ap.error(f"--slots must be a positive integer, got {args.slots}")
    try:
        shifts = [float(d) for d in args.shifts_m.split(",") if d.strip()]
    except ValueError:
        ap.error(f"--shifts-m must be comma-separated numbers (metres), got {args.shifts_m!r}")
    if not shifts or any(not np.isfinite(d) or d == 0.0 or abs(d) > 1e-3 for d in shifts):
        ap.error(f"--shifts-m must be nonzero moves of at most 1e-3 m, got {args.shifts_m!r}")
    slots = select_slots(args.slots, args.seed, args.ul_qos, args.sensing_model)
    trees = {"fast": ROOT} | ({"main fast": Path(args.main)} if args.main else {})
    results = {}
    for name, root in trees.items():
        w = Worker(root)
        try:
            results[name] = run_slots(w, slots, shifts, args.psi)
        finally:
            w.close()
    rows = {name: [spread_row(v) for v in vals] for name, vals in results.items()}
    flags = " ".join(argv if argv is not None else sys.argv[1:])
    lines = ["# How far fast moves when the UAV moves by nanometres", "",
             f"`python benchmarks/stability.py {flags}` on {platform.machine()}, {cpu_model()}, {os.cpu_count()} CPUs, "
             f"Python {platform.python_version()}: {len(slots)} slots of `bench_beamforming.py --seed {args.seed}` "
             f"(psi = {args.psi}, `ul_qos` {args.ul_qos}, {MODEL_TEXT[args.sensing_model]}), each at its cell "
             f"centre and moved along x by {', '.join(f'{d:g}' for d in shifts)} m; "
             + ("this checkout and `" + str(args.main) + "` (main fast)" if args.main else "this checkout") + ".", ""]
    for name in trees:
        sp = [r["spread"] for r in rows[name] if np.isfinite(r["spread"])]
        wide = sum(1 for x in sp if x > 1e-3)
        lines.append(f"- {name}: spread above 0.1 % at {wide} of {len(sp)} slots with a feasible position; "
                     f"largest {_fmt(max(sp) if sp else float('nan'), 4)}, median {_fmt(statistics.median(sp) if sp else float('nan'), 6)}")
    if args.main:
        pairs = [(a["median"], b["median"]) for a, b in zip(rows["fast"], rows["main fast"])
                 if np.isfinite(a["median"]) and np.isfinite(b["median"]) and b["median"] > 0]
        ratios = [a / b for a, b in pairs]
        if ratios:
            lines.append(f"- median over positions, fast / main fast: {sum(r < 1 - 1e-6 for r in ratios)} lower, "
                         f"{sum(r > 1 + 1e-6 for r in ratios)} higher of {len(ratios)}; from {min(ratios):.4f} to {max(ratios):.4f}")
    head = "| altitude m | UE seed | cell | " + " | ".join(f"{n} centre | {n} min | {n} median | {n} max | {n} spread"
                                                     for n in trees) + " |"
    lines += ["", head, "|" + " --- |" * (3 + 5 * len(trees))]
    for i, s in enumerate(slots):
        cells = []
        for name in trees:
            r = rows[name][i]
            cells += [_fmt(r["centre"]), _fmt(r["min"]), _fmt(r["median"]), _fmt(r["max"]), _fmt(r["spread"], 4)]
        lines.append(f"| {s['altitude_m']:.0f} | {s['ue_seed']} | ({s['cell'][0]}, {s['cell'][1]}) | " + " | ".join(cells) + " |")
    lines += ["", f"Load average (1 min) at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs."]
    print("\n".join(lines[:8 + len(trees)]), flush=True)
    write_report(args.out, lines, {"slots": slots, "shifts_m": shifts, "throughput": results, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
