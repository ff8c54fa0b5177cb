"""How far fast's constrained climb from phase 1 is from its limit: the same slots with longer climbs.

Usage::

    python benchmarks/study_climb_length.py [--seed 1] [--slots 8,9,15] [--steps 60,120,240,1000]
        [--socp-tol 1e-7] [--out benchmarks/results/study_climb_length.md]

The slots are the echo slots of ``benchmarks/bench_beamforming.py --seed SEED`` (psi = 1,
``ul_qos="echo"``), numbered as in ``benchmarks/results/study_echo_prices.md`` (the same draws);
the default three are those where the climb from phase 1's point, not a dark or priced start,
gives fast's result.  For each slot, ``optimize_beamforming(..., "fast", fallback_iter=n)`` for
every n of ``--steps`` (the first with fast's own ``socp_tol``, the longer ones with
``--socp-tol``, so that they stop at the cap, not at a small gain), and the ratio of fast's
default result to the longest climb's.  Every throughput is re-checked by
``aisac_teach.evaluate`` (the result's own metrics).  ``tests/test_known_issues.py`` holds slot 9
as a strict xfail.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_beamforming import cpu_model, write_report  # noqa: E402
from study_echo import echo_slots, scenario  # noqa: E402

import aisac_teach as at  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: fast's default number of SOCP steps of the climb from phase 1 (``solve_fast(fallback_iter=...)``).
FAST_STEPS = 60


def echo_slot(seed: int, index: int) -> tuple:
    """``(scenario, q, slot dict)`` of printed echo slot ``index`` of ``study_echo.echo_slots`` (bench_beamforming's draw)."""
    slots = echo_slots(60, seed, 0, 0)
    if not 0 <= index < len(slots):
        raise ValueError(f"slot index must be in [0, {len(slots) - 1}], got {index}")
    sc, q = scenario(slots[index])
    return sc, q, slots[index]


def climb_lengths(sc, q, steps, socp_tol: float) -> list[dict]:
    """fast at each ``fallback_iter`` of ``steps``: throughput (None if infeasible) and wall time."""
    rows = []
    for n in steps:
        opts = {"fallback_iter": n} if n == FAST_STEPS else {"fallback_iter": n, "socp_tol": socp_tol}
        t0 = time.perf_counter()
        res = at.optimize_beamforming(sc, q, 1, "fast", allow_infeasible=True, **opts)
        rows.append({"steps": n, "throughput": float(res.metrics.throughput) if res.feasible else None,
                     "wall_s": time.perf_counter() - t0})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--slots", default="8,9,15")
    ap.add_argument("--steps", default="60,120,240,1000")
    ap.add_argument("--socp-tol", type=float, default=1e-7)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_climb_length.md"))
    args = ap.parse_args(argv)
    slots = [int(v) for v in args.slots.split(",")]
    steps = [int(v) for v in args.steps.split(",")]
    if FAST_STEPS not in steps:
        raise SystemExit(f"--steps must include fast's default {FAST_STEPS}")
    t_all = time.perf_counter()
    record, table = [], []
    for i in slots:
        sc, q, s = echo_slot(args.seed, i)
        rows = climb_lengths(sc, q, steps, args.socp_tol)
        record.append({"slot": i, **s, "climbs": rows})
        fast = next(r["throughput"] for r in rows if r["steps"] == FAST_STEPS)
        longest = rows[-1]["throughput"]
        ratio = f"{fast / longest:.3f}" if fast and longest else "-"
        cells = " | ".join("-" if r["throughput"] is None else f"{r['throughput']:.2f} ({r['wall_s']:.1f} s)" for r in rows)
        table.append(f"| {i} | {s['altitude_m']:g} | ({s['cell'][0]}, {s['cell'][1]}) | {cells} | {ratio} |")
    cmd = (f"python benchmarks/study_climb_length.py --seed {args.seed} --slots {args.slots} --steps {args.steps} "
           f"--socp-tol {args.socp_tol:g}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# fast's climb from phase 1, run longer (psi = 1, `ul_qos=\"echo\"`, printed model)",
        "",
        f"`{cmd}` on {platform.machine()}, {cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"aisac_teach {at.__version__}; {time.perf_counter() - t_all:.0f} s in all, load average (1 min) at the end "
        f"{load:.1f}. Throughput (bit/s/Hz) of `optimize_beamforming(..., \"fast\", fallback_iter=n)` and its wall "
        f"time; n = {FAST_STEPS} is fast as it is, the longer climbs with `socp_tol={args.socp_tol:g}`.",
        "",
        "| slot | altitude m | cell | " + " | ".join(f"n = {n}" for n in steps) + f" | fast / n = {steps[-1]} |",
        "| --- | --- | --- | " + " | ".join("---" for _ in steps) + " | --- |",
        *table,
    ]
    write_report(args.out, lines, {"command": cmd, "slots": record})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
