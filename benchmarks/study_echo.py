"""Where an echo slot's time goes, and what each part of ``method="fast"`` buys there: an ablation.

Usage::

    python benchmarks/study_echo.py [--slots 60] [--seed 1] [--radar-slots 16] [--radar-seed 11]
        [--variants all] [--out benchmarks/results/study_echo.md]

With ``ul_qos="echo"`` a psi = 1 slot takes seconds (``benchmarks/results/profile_fast.md``: the
constrained SOCP steps of the QT ascent about half, the SLSQP beam polish a third), against
milliseconds for psi = 0.  Before replacing those steps by another algorithm, this study
measures what each one is worth: on every echo slot, ``solve_fast`` runs with its defaults and with
each variant of :data:`VARIANTS` (options of :func:`aisac_teach.beamforming.fast.solve_fast` that
drop or shorten one stage), one after another in this process, so the machine's load is the same
for all of them; every point is re-checked by :func:`aisac_teach.evaluate`.

The slots: the echo slots of ``benchmarks/bench_beamforming.py --slots N --seed S`` (printed
sensing channel, calibrated or printed thresholds; the set whose median is quoted in the README),
and the radar-model echo slots of ``benchmarks/audit_fast.py``'s draw (``--radar-slots``,
``--radar-seed``).  Reported per variant and sensing model: the median wall time per slot and its
ratio to the default's, the throughput against the default's slot by slot (min and median ratio,
how many slots lower by more than 0.1 % and by more than 1 %), and slots where the variant found no
feasible point where the default did.  A variant is a candidate for a cheaper default only where
it loses nothing; the study states no default of its own.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from audit_fast import checked_throughput, make_slots as radar_draw, scenario as audit_scenario  # noqa: E402
from bench_beamforming import cpu_model, make_slots as bench_draw, write_report  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming.fast import solve_fast  # noqa: E402
from aisac_teach.beamforming.problem import SlotProblem  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: name -> (solve_fast options, what the variant drops or shortens)
VARIANTS = {
    "default": ({}, "solve_fast's defaults"),
    "socp_tol 1e-3": ({"socp_tol": 1e-3}, "SOCP steps stop at a relative gain of 1e-3 (default 1e-5)"),
    "fallback 20": ({"fallback_iter": 20}, "at most 20 SOCP steps in a climb from phase 1 (default 60)"),
    "constrained 10": ({"constrained_iter": 10}, "at most 10 SOCP steps after a blocked polish or power step (default 20)"),
    "climb socp": ({"constrained": "socp"}, "no closed-form climb with beam polishes beside the SOCP climb"),
    "climb polish": ({"constrained": "polish"}, "beam polishes instead of SOCP steps in every climb"),
    "no equal start": ({"equal_start": False}, "no second climb from the equal-power beams"),
    "no dark": ({"dark": False}, "no dark starts (the DL optimum with sensing directions kept dark)"),
    "polish 2": ({"n_polish": 2}, "2 dual-search candidates polished (default 6)"),
    "no beam rounds": ({"beam_rounds": 0}, "no beam polish after the power rounds"),
    "no power rounds": ({"power_rounds": 0}, "no power step rounds"),
}


def echo_slots(n: int, seed: int, radar_n: int, radar_seed: int) -> list[dict]:
    """The echo slots of bench_beamforming's draw (printed sensing channel) and of audit_fast's radar-model draw."""
    out = [dict(s, sensing_model="paper", source=f"bench_beamforming --seed {seed}")
           for s in bench_draw(n, seed) if s["ul_qos"] == "echo"]
    out += [dict(s, literal_thresholds=False, source=f"audit_fast --seed {radar_seed}")
            for s in radar_draw(radar_n, radar_seed) if s["ul_qos"] == "echo" and s["sensing_model"] == "radar"]
    return out


def scenario(s: dict):
    """The scenario and UAV position of slot s (as the two benchmarks it comes from build them)."""
    if s["sensing_model"] == "radar":
        return audit_scenario(s)
    kw = dict(altitude_m=s["altitude_m"], ul_qos="echo")
    if s["literal_thresholds"]:
        kw.update(sinr_dl_min_db=0.3, sinr_ul_min_db=0.3)
    sc = at.Scenario.paper(seed=s["ue_seed"], params=at.SystemParams.paper(**kw))
    return sc, sc.position_of(*s["cell"])


def run_slot(s: dict, names) -> dict:
    """Every variant on slot s: ``{name: (wall s, checked throughput or None)}``."""
    sc, q = scenario(s)
    prob = SlotProblem.at(sc, q, 1)
    out = {}
    for name in names:
        t0 = time.perf_counter()
        res = solve_fast(prob, **VARIANTS[name][0])
        wall = time.perf_counter() - t0
        out[name] = (wall, None if res.x is None else checked_throughput(sc, q, prob, res.x))
    return out


def summarise(rows, name) -> dict:
    """Variant ``name`` against the default over ``rows`` (each ``{variant: (wall, thr)}``)."""
    walls = [r[name][0] for r in rows]
    base = statistics.median(r["default"][0] for r in rows)
    pairs = [(r[name][1], r["default"][1]) for r in rows if r["default"][1] is not None]
    ratios = [a / b for a, b in pairs if a is not None and b > 0]
    return {"median_s": statistics.median(walls), "time_ratio": statistics.median(walls) / base,
            "min_ratio": min(ratios) if ratios else float("nan"),
            "median_ratio": statistics.median(ratios) if ratios else float("nan"),
            "below_0.1pct": sum(x < 0.999 for x in ratios), "below_1pct": sum(x < 0.99 for x in ratios),
            "above_0.1pct": sum(x > 1.001 for x in ratios),
            "lost": sum(a is None for a, _ in pairs), "feasible_default": len(pairs), "slots": len(rows)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=60, help="bench_beamforming's draw (its echo slots are used)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--radar-slots", type=int, default=16, help="audit_fast's draw (its radar-model echo slots are used)")
    ap.add_argument("--radar-seed", type=int, default=11)
    ap.add_argument("--variants", default="all", help="comma-separated names of VARIANTS, or all")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_echo.md"))
    a = ap.parse_args(argv)
    names = list(VARIANTS) if a.variants == "all" else ["default"] + [v for v in a.variants.split(",") if v != "default"]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        ap.error(f"--variants: unknown {unknown}; allowed: {', '.join(VARIANTS)}")
    slots = echo_slots(a.slots, a.seed, a.radar_slots, a.radar_seed)
    t_start = time.perf_counter()
    solve_fast(SlotProblem.at(*scenario(slots[0]), 1))  # warm-up, untimed (imports, compiled code)
    rows = []
    for i, s in enumerate(slots):
        r = run_slot(s, names)
        rows.append(r)
        print(f"{i:2d} {s['sensing_model']:5s} h={s['altitude_m']:.0f} cell={s['cell']}: "
              + ", ".join(f"{n} {r[n][0]:.2f}s {r[n][1] if r[n][1] is None else round(r[n][1], 3)}" for n in names),
              flush=True)
    load = os.getloadavg()[0]
    lines = ["# What each part of fast buys on echo slots (psi = 1, `ul_qos=\"echo\"`)", "",
             f"`python benchmarks/study_echo.py --slots {a.slots} --seed {a.seed} --radar-slots {a.radar_slots} "
             f"--radar-seed {a.radar_seed} --variants {a.variants}` on {platform.machine()}, {cpu_model()}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}, aisac_teach {at.__version__}; "
             f"{time.perf_counter() - t_start:.0f} s in all, load average (1 min) at the end {load:.1f}. "
             "Every variant runs on every slot in this process, one after another; throughputs re-checked by "
             "`aisac_teach.evaluate` (a point it finds infeasible counts as none). Ratios are to the default's "
             "throughput on the slots where the default found a feasible point.", ""]
    record = {"args": vars(a), "slots": slots, "rows": rows, "summary": {}}
    for model in ("paper", "radar"):
        group = [r for r, s in zip(rows, slots) if s["sensing_model"] == model]
        if not group:
            continue
        lines += [f"## {'printed sensing channel' if model == 'paper' else 'radar model'}: {len(group)} echo slots", "",
                  "| variant | what it changes | median s per slot | time / default | throughput / default: min | "
                  "median | slots below 0.999 | below 0.99 | above 1.001 | feasible lost |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for name in names:
            m = summarise(group, name)
            record["summary"][f"{model}/{name}"] = m
            lines.append(f"| {name} | {VARIANTS[name][1]} | {m['median_s']:.3f} | {m['time_ratio']:.2f} | "
                         f"{m['min_ratio']:.4f} | {m['median_ratio']:.4f} | {m['below_0.1pct']} | {m['below_1pct']} | "
                         f"{m['above_0.1pct']} | {m['lost']} of {m['feasible_default']} |")
        lines.append("")
    write_report(a.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
