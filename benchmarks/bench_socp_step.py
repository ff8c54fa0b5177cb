"""The constrained surrogate step (``socp_direct.solve_surrogate_step``): this tree's against another checkout's.

Usage:
    python benchmarks/bench_socp_step.py --main PATH [--slots 4] [--seed 0] [--out benchmarks/results/socp_step.md]

Runs ``method="fast"`` on ``--slots`` random psi = 1 slots of each kind (printed-model echo QoS,
radar-model clean QoS, radar-model echo QoS; altitudes, UE drops and cells as in
``bench_beamforming.py``), records every constrained step the ascents hand to Clarabel, and then
solves each recorded step with this tree's ``solve_surrogate_step`` and with the one of the
checkout at ``--main`` (its module loaded from that file; each with the step's ``dl_first``, the
DL cones fast asks for first, where that version takes it), alternating which goes first.  It
prints, per kind, the median wall time per step of each (set-up and solve), their ratio, the
largest relative difference of the surrogate's optimum, and the smallest relative DL SINR slack
(12b) of each one's beams.  Speed is a ratio within one run, never an absolute threshold.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming import socp_direct  # noqa: E402
from bench_beamforming import make_slots  # noqa: E402

KINDS = {"printed, echo": ("echo", "paper"), "radar, clean": ("clean", "radar"), "radar, echo": ("echo", "radar")}


def record_steps(slots, ul_qos, model):
    """Every (prob, beta, Phi, F_weights, sensing_data, dl_first) that fast hands to the compact SOCP on these slots."""
    steps = []
    orig = socp_direct.solve_surrogate_step

    def rec(prob, beta, Phi, F_weights=None, sensing_data=None, dl_first=None):
        steps.append((prob, beta, Phi, F_weights, sensing_data, dl_first))
        return orig(prob, beta, Phi, F_weights, sensing_data, dl_first=dl_first)

    socp_direct.solve_surrogate_step = rec
    try:
        run_fast(slots, ul_qos, model)
    finally:
        socp_direct.solve_surrogate_step = orig
    return steps


def run_fast(slots, ul_qos, model):
    """``method="fast"`` with psi = 1 on each slot of ``make_slots``, with this ``ul_qos`` and sensing model."""
    for s in slots:
        kw = dict(altitude_m=s["altitude_m"], ul_qos=ul_qos, sensing_model=model)
        if s["literal_thresholds"]:
            kw.update(sinr_dl_min_db=0.3, sinr_ul_min_db=0.3)
        sc = at.Scenario.paper(seed=s["ue_seed"], params=at.SystemParams.paper(**kw))
        at.optimize_beamforming(sc, sc.position_of(*s["cell"]), 1, "fast", allow_infeasible=True)


def load_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def dl_slack(prob, w, r):
    """Smallest relative slack of (12b) over the UEs (>= 0 met)."""
    g = np.abs(prob.hd.conj() @ w.T) ** 2
    gr = np.abs(prob.hd.conj() @ r.T) ** 2
    sig = np.diag(g)
    return float(np.min(sig / (g.sum(axis=1) - sig + gr.sum(axis=1) + 1.0) / prob.gamma_dl - 1.0))


def solve(mod, step):
    """``mod.solve_surrogate_step`` on a recorded step, with its ``dl_first`` where that version takes one."""
    if "dl_first" in inspect.signature(mod.solve_surrogate_step).parameters:
        return mod.solve_surrogate_step(*step[:5], dl_first=step[5])
    return mod.solve_surrogate_step(*step[:5])


def compare(steps, new, old):
    rows = []
    for i, step in enumerate(steps):
        out = {}
        for label, mod in ((("new", new), ("main", old)) if i % 2 == 0 else (("main", old), ("new", new))):
            t0 = time.perf_counter()
            w, r, status, value, _ = solve(mod, step)
            out[label] = (time.perf_counter() - t0, w, r, status, value)
        row = {"new_s": out["new"][0], "main_s": out["main"][0], "new_status": out["new"][3], "main_status": out["main"][3]}
        if out["new"][1] is not None and out["main"][1] is not None:
            row["rel_diff"] = abs(out["new"][4] - out["main"][4]) / max(abs(out["main"][4]), 1.0)
            row["new_dl_slack"] = dl_slack(step[0], out["new"][1], out["new"][2])
            row["main_dl_slack"] = dl_slack(step[0], out["main"][1], out["main"][2])
        rows.append(row)
    return rows


def summary(rows):
    solved = [r for r in rows if "rel_diff" in r]
    med_new = statistics.median(r["new_s"] for r in rows)
    med_main = statistics.median(r["main_s"] for r in rows)
    return {
        "steps": len(rows),
        "median_main_ms": 1e3 * med_main,
        "median_new_ms": 1e3 * med_new,
        "ratio": med_main / med_new,
        "unsolved_main": sum(r["main_status"] not in ("optimal", "optimal_inaccurate") for r in rows),
        "unsolved_new": sum(r["new_status"] not in ("optimal", "optimal_inaccurate") for r in rows),
        "max_rel_diff": max((r["rel_diff"] for r in solved), default=float("nan")),
        "min_dl_slack_main": min((r["main_dl_slack"] for r in solved), default=float("nan")),
        "min_dl_slack_new": min((r["new_dl_slack"] for r in solved), default=float("nan")),
    }


def by_kind(slots, record, summarise, none_text):
    """``{kind: summarise(record(slots, ul_qos, model))}`` over :data:`KINDS`, printing each (kinds with nothing recorded left out)."""
    results = {}
    for kind, (ul_qos, model) in KINDS.items():
        recorded = record(slots, ul_qos, model)
        if recorded:
            results[kind] = summarise(recorded)
        print(kind, results.get(kind, none_text), flush=True)
    return results


def write_report(lines, args, results):
    """Print the markdown report; with ``--out``, write it and the json of the arguments and results beside it."""
    report = "\n".join(lines) + "\n"
    print(report)
    if args.out:
        Path(args.out).write_text(report)
        Path(args.out).with_suffix(".json").write_text(json.dumps({"args": vars(args), "results": results}, indent=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--main", required=True, help="a checkout whose aisac_teach/beamforming/socp_direct.py is the baseline")
    ap.add_argument("--slots", type=int, default=4, help="slots per kind (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="also write the report (markdown, and json beside it)")
    args = ap.parse_args(argv)
    old = load_module(Path(args.main) / "aisac_teach" / "beamforming" / "socp_direct.py", "socp_direct_main")
    slots = make_slots(args.slots, args.seed)
    results = by_kind(slots, record_steps, lambda steps: summary(compare(steps, socp_direct, old)), "no constrained steps")
    lines = [
        "# The constrained surrogate step: this tree against a baseline, one run",
        "",
        f"`python benchmarks/bench_socp_step.py --main {args.main} --slots {args.slots} --seed {args.seed}`: "
        "every constrained QT step that fast's ascents solved on these slots, solved again by each version "
        "(set-up and Clarabel solve, alternating which goes first).",
        "",
        "| kind | steps | median per step, main -> new | ratio | unsolved main / new | largest relative difference of the optimum | smallest DL SINR slack, main / new |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for kind, s in results.items():
        lines.append(f"| {kind} | {s['steps']} | {s['median_main_ms']:.1f} -> {s['median_new_ms']:.1f} ms | {s['ratio']:.2f}x | "
                     f"{s['unsolved_main']} / {s['unsolved_new']} | {s['max_rel_diff']:.1e} | "
                     f"{s['min_dl_slack_main']:.1e} / {s['min_dl_slack_new']:.1e} |")
    write_report(lines, args, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
