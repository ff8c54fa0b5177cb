"""What fast's beam polish buys: ``method="fast"`` with and without it, on the same random psi = 1 slots.

Usage::

    python benchmarks/bench_polish.py [--slots 60] [--seed 11] [--out benchmarks/results/polish.md]

The slots are those of ``benchmarks/audit_fast.py`` (random altitude 60-350 m, UE drop, cell,
``sensing_model`` paper or radar, ``ul_qos`` clean or echo; psi = 1).  On each, ``solve_fast``
runs with ``beam_rounds=0, constrained="socp"`` (steps 1-5 without any beam polish: dual search,
QT polish, phase 1 with the SOCP ascent, power rounds) and with the default (the beam polish
of :mod:`aisac_teach.beamforming.polish` where (P1a) or the echo QoS is near binding, and
``constrained="both"``'s polished climb from each start of step 3), both re-checked by
:func:`aisac_teach.evaluate`.  Reported per sensing model and UL reading: how often the
polish runs, the throughput ratio (with / without: min, median, max; slots above 1.02) and
the median time per slot of each.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.problem import SlotProblem

from audit_fast import checked_throughput, make_slots, scenario

ROOT = Path(__file__).resolve().parent.parent


def run(s: dict) -> dict:
    sc, q = scenario(s)
    prob = SlotProblem.at(sc, q, 1)
    out = dict(s)
    for name, kw in (("without", {"beam_rounds": 0, "constrained": "socp"}), ("with", {})):
        t0 = time.perf_counter()
        res = solve_fast(prob, **kw)
        out[name + "_s"] = time.perf_counter() - t0
        out[name] = None if res.x is None else checked_throughput(sc, q, prob, res.x)
        if name == "with":
            out["polishes"] = res.log.beam_polishes
    out["ratio"] = None if out["with"] is None or out["without"] is None else out["with"] / out["without"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=60)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "polish.md"))
    a = ap.parse_args()
    rows = []
    for s in make_slots(a.slots, a.seed):
        r = run(s)
        rows.append(r)
        print(f"{s['sensing_model']:5s} {s['ul_qos']:5s} h={s['altitude_m']:.0f} cell={s['cell']}: "
              f"without {r['without']}, with {r['with']} ({r['polishes']} polishes)", flush=True)
    lines = ["# What fast's beam polish buys (psi = 1)", "",
             f"`python benchmarks/bench_polish.py --slots {a.slots} --seed {a.seed}` on {platform.machine()}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}. `solve_fast` with `beam_rounds=0, constrained=\"socp\"` "
             "(without) and the default (with); throughputs re-checked by `aisac_teach.evaluate` (bit/s/Hz).", "",
             "| sensing_model | ul_qos | slots | polish accepted at | with / without: min | median | max | "
             "above 1.02 | median s without | median s with |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for model in ("paper", "radar"):
        for ul in ("clean", "echo"):
            group = [r for r in rows if r["sensing_model"] == model and r["ul_qos"] == ul]
            if not group:
                continue
            ratios = [r["ratio"] for r in group if r["ratio"] is not None]
            lines.append(f"| {model} | {ul} | {len(group)} | {sum(r['polishes'] > 0 for r in group)} | "
                         + (f"{min(ratios):.4f} | {np.median(ratios):.4f} | {max(ratios):.4f} | "
                            f"{sum(x > 1.02 for x in ratios)} | " if ratios else "- | - | - | - | ")
                         + f"{np.median([r['without_s'] for r in group]):.3f} | "
                           f"{np.median([r['with_s'] for r in group]):.3f} |")
    lost = [r for r in rows if r["without"] is not None and r["with"] is None]
    lines += ["", f"Slots where the polish lost a feasible point: {len(lost)} (it cannot: a polish is kept only "
                  "if `SlotProblem.state` finds it feasible and higher)."]
    out = Path(a.out)
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
