"""Where ``method="fast"`` spends its time: the share of each stage, per kind of slot, from cProfile.

Usage::

    python benchmarks/profile_fast.py [--slots 40] [--seed 0] [--kinds psi0,clean,echo]
        [--sensing-model paper|radar] [--out FILE.md]

The slots are those of ``bench_beamforming.py`` (altitudes 60-350 m, random UE drops and cells,
calibrated and printed thresholds; the printed sensing channel, or ``--sensing-model radar``), split by kind: ``psi0`` (psi = 0, either ``ul_qos``),
``clean`` and ``echo`` (psi = 1 with that ``ul_qos``); the first ``--slots`` of each kind run.
Each slot runs twice in this process, one run right after the other: unprofiled (the median wall
time per slot) and under cProfile, which reports for every stage of :func:`aisac_teach.beamforming.fast.solve_fast`
its calls and cumulative time per slot and its share of the profiled total.  Stages nest
(a stage marked "·" runs inside the one above it: the dual search holds the interior point, the
QT ascent holds SOCP steps, which hold Clarabel; the climbs hold ascents), so shares do not add
up to 100 %; cProfile slows numpy-bound Python code more than solver calls,
so read shares as "where to look", and time a change with ``bench_beamforming.py``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_beamforming import MODEL_TEXT, WORKER, cpu_model, select_slots  # noqa: E402  (the same slots as the speed benchmark)

import aisac_teach as at  # noqa: E402

#: (label, module path under aisac_teach/ or a library's, function name): the stages reported.
STAGES = (
    ("solve_fast (all)", "beamforming/fast.py", "solve_fast"),
    ("dual search", "beamforming/dual.py", "search_dual"),
    # compiled (dual_jit): cProfile sees each kernel as one call, not the derivatives inside it
    ("· interior point (compiled)", "beamforming/dual_jit.py", "interior_point"),
    ("· repair of explored points (compiled)", "beamforming/dual_jit.py", "repair"),
    ("receivers (V, U closed forms)", "beamforming/steps.py", "update_receivers"),
    ("QT ascent (closed-form and SOCP steps)", "beamforming/steps.py", "ascend"),
    ("· SOCP steps", "beamforming/steps.py", "socp_wstep"),
    ("· · Clarabel solve", "", "'solve' of 'builtins.DefaultSolver'"),
    ("constrained climbs from phase 1 / equal power", "beamforming/fast.py", "_climb"),
    ("phase 1", "beamforming/feasibility.py", "phase_one"),
    ("dark starts (echo QoS)", "beamforming/dark.py", "dark_starts"),
    ("power rounds", "beamforming/rounds.py", "_power_rounds"),
    ("echo-scaled polish (echo QoS)", "beamforming/echo_polish.py", "echo_polish"),
    ("beam polish (SLSQP)", "beamforming/polish.py", "beam_polish"),
    # the beam polish's compiled evaluation (closed_forms_jit.py); a stage that never ran is not reported
    ("· objective and gradients (compiled)", "beamforming/closed_forms_jit.py", "beam_model_evaluate"),
    ("slot state and constraint checks", "beamforming/problem.py", "state"),
)

KINDS = {"psi0": (0, None), "clean": (1, "clean"), "echo": (1, "echo")}


_WORKER: dict = {"__name__": "bench_worker"}
exec(WORKER, _WORKER)
scenario_of = _WORKER["make"]  # (scenario, UAV position) of a slot, as the speed benchmark builds it


def run(slots, psi, prof=None):
    """Each slot unprofiled (its wall time is returned), then again under ``prof`` right after it.

    Adjacent runs of the same slot see the same machine: on a shared machine whose speed drifts,
    separate passes gave an unprofiled median above the profiled one.
    """
    walls = []
    for s in slots:
        sc, q = scenario_of(s)
        t0 = time.perf_counter()
        at.optimize_beamforming(sc, q, psi, "fast", allow_infeasible=True)
        walls.append(time.perf_counter() - t0)
        if prof is not None:
            prof.enable()
            at.optimize_beamforming(sc, q, psi, "fast", allow_infeasible=True)
            prof.disable()
    return walls




def stage_rows(stats: pstats.Stats, n_slots: int):
    total = None
    rows = []
    for label, path, func in STAGES:
        calls, cum = 0, 0.0
        for (file, _line, name), (_cc, nc, _tt, ct, _callers) in stats.stats.items():
            if (file.endswith(path) and name == func) if path else func in name:  # "": a built-in method
                calls, cum = calls + nc, cum + ct
        if total is None:
            total = cum
        if calls:
            rows.append((label, calls / n_slots, 1e3 * cum / n_slots, 100.0 * cum / total))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=40, help="slots per kind (default 40)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kinds", default="psi0,clean,echo", help=f"comma-separated, of {', '.join(KINDS)}")
    ap.add_argument("--sensing-model", default="paper", choices=("paper", "radar"),
                    help="the sensing channel of every slot (default paper, the printed one)")
    ap.add_argument("--out", default=None, help="also write the report to this markdown file")
    args = ap.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        ap.error(f"--kinds must be a comma-separated list of {', '.join(KINDS)}, got {args.kinds!r}")
    if args.slots < 1:
        ap.error(f"--slots must be a positive integer, got {args.slots}")
    pool = select_slots(12 * args.slots, args.seed, sensing_model=args.sensing_model)
    lines = ["# Where fast spends its time", "",
             f"`python benchmarks/profile_fast.py {' '.join(argv if argv is not None else sys.argv[1:])}` on "
             f"{platform.machine()}, {cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
             f"aisac_teach {at.__version__}, {MODEL_TEXT[args.sensing_model]}. "
             "Shares are of the profiled `solve_fast` time; stages nest.", ""]
    for kind in kinds:
        psi, ul_qos = KINDS[kind]
        slots = [s for s in pool if ul_qos is None or s["ul_qos"] == ul_qos][: args.slots]
        run(slots[:1], psi)  # warm-up: imports, first solver calls
        prof = cProfile.Profile()
        walls = run(slots, psi, prof)
        rows = stage_rows(pstats.Stats(prof), len(slots))
        lines += [f"## {kind}: psi = {psi}" + (f", ul_qos = {ul_qos}" if ul_qos else ""), "",
                  f"{len(slots)} slots; unprofiled median {1e3 * statistics.median(walls):.1f} ms per slot "
                  f"(max {max(walls):.2f} s); profiled {rows[0][2]:.1f} ms per slot.", "",
                  "| stage | calls per slot | ms per slot (profiled) | share |", "| --- | --- | --- | --- |"]
        lines += [f"| {label} | {calls:.1f} | {ms:.1f} | {share:.0f} % |" for label, calls, ms, share in rows]
        lines.append("")
        print("\n".join(lines[-(len(rows) + 6):]), flush=True)
    load = np.round(os.getloadavg()[0], 1)
    lines.append(f"Load average (1 min) at the end: {load}.")
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
