"""From phase 1's point on an echo slot: fast's SOCP climb run longer, the echo-scaled polish, and fast.

Usage::

    python benchmarks/study_climb_length.py [--seed 1] [--slots 8,9,15] [--steps 60,120,240,1000]
        [--socp-tol 1e-7] [--out benchmarks/results/study_climb_length.md]

The slots are the echo slots of ``benchmarks/bench_beamforming.py --seed SEED`` (psi = 1,
``ul_qos="echo"``), numbered as in ``benchmarks/results/study_echo_prices.md`` (the same draws);
the default three are those where, before the echo-scaled polish, fast's result was the
constrained climb from phase 1's point.  For each slot, from
``feasibility.phase_one``'s point: the constrained QT ascent (``steps.ascend``, SOCP steps where a
closed-form step breaks a constraint) for every n of ``--steps`` (n = 60 with fast's own
``socp_tol``, the longer ones with ``--socp-tol``, so that they stop at the cap, not at a small
gain); ``echo_polish.echo_polish`` from the same point; and ``optimize_beamforming(..., "fast")``.
Every throughput is ``aisac_teach.evaluate``'s of the beams (an independent re-check), with the
wall time of each.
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
from aisac_teach.beamforming import SlotProblem  # noqa: E402
from aisac_teach.beamforming.echo_polish import echo_polish  # noqa: E402
from aisac_teach.beamforming.feasibility import phase_one  # noqa: E402
from aisac_teach.beamforming.steps import Log, ascend  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: fast's default number of steps of its climb from phase 1, and their stopping gain (``solve_fast(fallback_iter=..., socp_tol=...)``).
FAST_STEPS, FAST_SOCP_TOL = 60, 1e-5


def echo_slot(seed: int, index: int) -> tuple:
    """``(scenario, q, slot dict)`` of printed echo slot ``index`` of ``study_echo.echo_slots`` (bench_beamforming's draw)."""
    slots = echo_slots(60, seed, 0, 0)
    if not 0 <= index < len(slots):
        raise ValueError(f"slot index must be in [0, {len(slots) - 1}], got {index}")
    sc, q = scenario(slots[index])
    return sc, q, slots[index]


def _throughput(sc, q, prob, x) -> float | None:
    """``aisac_teach.evaluate``'s throughput (bit/s/Hz) of scaled beams x, None if they break a constraint."""
    m = at.evaluate(sc, q, prob.to_beams(x), 1)
    return float(m.throughput) if m.feasible else None


def from_phase_one(sc, q, steps, socp_tol: float) -> dict:
    """The climbs of n SOCP-capable steps (every n of ``steps``), the echo-scaled polish and fast, from phase 1's point."""
    prob = SlotProblem.at(sc, q, 1)
    x0, ok = phase_one(prob)
    if not ok:
        raise ValueError("phase 1 found no feasible point at this slot: nothing to climb from")
    climbs = []
    for n in steps:
        t0 = time.perf_counter()
        y, _ = ascend(prob, x0, Log(), n, 1e-7, allow_socp=True, socp_tol=FAST_SOCP_TOL if n == FAST_STEPS else socp_tol)
        climbs.append({"steps": n, "throughput": _throughput(sc, q, prob, y), "wall_s": time.perf_counter() - t0})
    t0 = time.perf_counter()
    y, hist = echo_polish(prob, x0)
    polished = {"throughput": _throughput(sc, q, prob, y), "rounds": len(hist) - 1, "wall_s": time.perf_counter() - t0}
    t0 = time.perf_counter()
    res = at.optimize_beamforming(sc, q, 1, "fast", allow_infeasible=True)
    fast = {"throughput": float(res.metrics.throughput) if res.feasible else None, "wall_s": time.perf_counter() - t0}
    return {"phase_one": _throughput(sc, q, prob, x0), "climbs": climbs, "echo_polish": polished, "fast": fast}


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
        out = from_phase_one(sc, q, steps, args.socp_tol)
        record.append({"slot": i, **s, **out})
        cells = [out["phase_one"]] + [r["throughput"] for r in out["climbs"]]
        times = [None] + [r["wall_s"] for r in out["climbs"]]
        cells += [out["echo_polish"]["throughput"], out["fast"]["throughput"]]
        times += [out["echo_polish"]["wall_s"], out["fast"]["wall_s"]]
        longest, fast = out["climbs"][-1]["throughput"], out["fast"]["throughput"]
        ratio = f"{fast / longest:.3f}" if fast and longest else "-"
        text = " | ".join("-" if v is None else (f"{v:.2f}" if t is None else f"{v:.2f} ({t:.1f} s)")
                          for v, t in zip(cells, times))
        table.append(f"| {i} | {s['altitude_m']:g} | ({s['cell'][0]}, {s['cell'][1]}) | {text} | {ratio} |")
    cmd = (f"python benchmarks/study_climb_length.py --seed {args.seed} --slots {args.slots} --steps {args.steps} "
           f"--socp-tol {args.socp_tol:g}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# From phase 1's point on an echo slot: the SOCP climb run longer, the echo-scaled polish, fast "
        "(psi = 1, `ul_qos=\"echo\"`, printed model)",
        "",
        f"`{cmd}` on {platform.machine()}, {cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"aisac_teach {at.__version__}; {time.perf_counter() - t_all:.0f} s in all, load average (1 min) at the end "
        f"{load:.1f}. Throughput (bit/s/Hz, by `aisac_teach.evaluate`) and wall time of: phase 1's point; the "
        f"constrained QT ascent from it with n steps (n = {FAST_STEPS} with fast's `socp_tol`, the longer ones with "
        f"`socp_tol={args.socp_tol:g}`); `echo_polish` from it; `optimize_beamforming(..., \"fast\")`.",
        "",
        "| slot | altitude m | cell | phase 1 | " + " | ".join(f"climb n = {n}" for n in steps)
        + f" | echo polish | fast | fast / climb n = {steps[-1]} |",
        "| --- | --- | --- | --- | " + " | ".join("---" for _ in steps) + " | --- | --- | --- |",
        *table,
    ]
    write_report(args.out, lines, {"command": cmd, "slots": record})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
