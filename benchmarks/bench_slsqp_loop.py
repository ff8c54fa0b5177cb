"""The beam polish's SLSQP: the direct loop of ``slsqp_loop.minimize_slsqp`` against ``scipy.optimize.minimize``.

Usage:
    python benchmarks/bench_slsqp_loop.py [--slots 4] [--seed 0] [--repeats 2] [--out benchmarks/results/slsqp_loop.md]

Runs ``method="fast"`` on ``--slots`` random psi = 1 slots of each kind (printed-model echo QoS,
radar-model clean QoS, radar-model echo QoS; altitudes, UE drops and cells as in
``bench_beamforming.py``), records every call of ``polish.beam_polish`` (the beam rounds and
the echo-scaled polish), and then runs each recorded call again through the direct loop and
through ``minimize`` (``slsqp_loop._slsqp`` set to None, as on a scipy without the C routine),
alternating which goes first, ``--repeats`` times each (the least CPU time counts).  It prints,
per kind, the total CPU time of each, their ratio, the median per-call ratio, and whether every
call returned the same point (bit for bit).  Speed is a ratio within one run, never an absolute
threshold.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

from aisac_teach.beamforming import polish, slsqp_loop  # noqa: E402
from bench_beamforming import make_slots  # noqa: E402
from bench_socp_step import by_kind, run_fast, write_report  # noqa: E402  (the same three kinds of slot)


def record_polishes(slots, ul_qos, model):
    """Every ``(prob, x, kwargs)`` fast hands to ``beam_polish`` on these slots (outermost calls)."""
    calls = []
    orig = polish.beam_polish

    def rec(prob, x, **kw):
        calls.append((prob, x.copy(), dict(kw)))
        return orig(prob, x, **kw)

    polish.beam_polish = rec
    import aisac_teach.beamforming.echo_polish as echo_polish  # imports beam_polish by name
    orig_echo = echo_polish.beam_polish
    echo_polish.beam_polish = rec
    try:
        run_fast(slots, ul_qos, model)
    finally:
        polish.beam_polish = orig
        echo_polish.beam_polish = orig_echo
    return calls


def _run(call, direct: bool):
    prob, x, kw = call
    routine = slsqp_loop._slsqp
    slsqp_loop._slsqp = routine if direct else None
    try:
        t0 = time.process_time()
        out = polish.beam_polish(prob, x, **kw)
        return time.process_time() - t0, out
    finally:
        slsqp_loop._slsqp = routine


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a[1] == b[1] and np.array_equal(a[0].w, b[0].w) and np.array_equal(a[0].r, b[0].r)


def compare(calls, repeats: int):
    rows = []
    for i, call in enumerate(calls):
        times = {True: [], False: []}
        outs = {}
        for rep in range(repeats):
            for direct in ((True, False) if (i + rep) % 2 == 0 else (False, True)):
                t, out = _run(call, direct)
                times[direct].append(t)
                outs.setdefault(direct, out)
        rows.append({"direct_s": min(times[True]), "minimize_s": min(times[False]),
                     "same": _same(outs[True], outs[False]), "gained": outs[True] is not None})
    return rows


def summary(rows):
    total_d = sum(r["direct_s"] for r in rows)
    total_m = sum(r["minimize_s"] for r in rows)
    return {
        "calls": len(rows),
        "gained": sum(r["gained"] for r in rows),
        "total_minimize_s": total_m,
        "total_direct_s": total_d,
        "ratio_of_totals": total_m / total_d,
        "median_call_ratio": statistics.median(r["minimize_s"] / r["direct_s"] for r in rows),
        "all_same": all(r["same"] for r in rows),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=4, help="slots per kind (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2, help="runs of each call by each loop (the least counts)")
    ap.add_argument("--out", default=None, help="also write the report (markdown, and json beside it)")
    args = ap.parse_args(argv)
    if slsqp_loop._slsqp is None:
        print("this scipy has no C SLSQP routine (scipy < 1.16): both loops are minimize's")
        return 1
    slots = make_slots(args.slots, args.seed)
    results = by_kind(slots, record_polishes, lambda calls: summary(compare(calls, args.repeats)), "no beam polish")
    lines = [
        "# The beam polish's SLSQP: the direct loop against minimize, one run",
        "",
        f"`python benchmarks/bench_slsqp_loop.py --slots {args.slots} --seed {args.seed} --repeats {args.repeats}`: "
        "every beam polish of fast on these slots, run again through `slsqp_loop.minimize_slsqp`'s loop and "
        "through `scipy.optimize.minimize` (alternating which goes first; the least CPU time of the repeats).",
        "",
        "| kind | polishes (of them gaining) | CPU time, minimize -> direct | ratio of totals | median per-call ratio | the same point every time |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind, s in results.items():
        lines.append(f"| {kind} | {s['calls']} ({s['gained']}) | {s['total_minimize_s']:.2f} -> {s['total_direct_s']:.2f} s | "
                     f"{s['ratio_of_totals']:.2f}x | {s['median_call_ratio']:.2f}x | {'yes' if s['all_same'] else 'NO'} |")
    write_report(lines, args, results)
    return 0 if all(s["all_same"] for s in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
