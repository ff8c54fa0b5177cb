"""The echo QoS priced into the dual uplink: the priced search alone, and fast (which now uses it), on echo slots.

Usage::

    python benchmarks/study_echo_prices.py [--slots 60] [--seed 1] [--radar-slots 16] [--radar-seed 11]
        [--scales -1,4,11] [--n-explore 64] [--common-scale-only] [--out benchmarks/results/study_echo_prices.md]

The priced search is :mod:`aisac_teach.beamforming.priced` (the method, with Yu and Lan's
duality, is in its docstring): price vectors on a common log scale (``--scales lo,hi,n``:
``10^lo`` to ``10^hi``) and, unless ``--common-scale-only``, driven per UE; each one's DL optimum by
the dual search on whitened channels, with sensing beams where (P1a) needs them.  Here it runs as
an independent solver of the slot, as first prototyped: its candidates and the dark starts
(:func:`aisac_teach.beamforming.dark.dark_starts` without priced points), the best 3 feasible by
objective, each climbed by the closed-form QT ascent (no SOCP), the best end kept: *priced*.
*finished* continues from that point with fast's steps after its candidates (:func:`finish`).

``solve_fast`` takes the best priced points as starts of its own (``dark_starts(priced=True)``, its
default with ``ul_qos="echo"``), so *priced / fast* <= 1 is what fast should now give: fast at least
as good as this independent search.  Slots: the echo slots of ``benchmarks/study_echo.py`` (the
same draws), in one process; every point re-checked by :func:`aisac_teach.evaluate`.  Reported per
sensing model: the ratios (min, median, max; slots above 1.02 and below 0.98), where only one found
a feasible point, and the median time per slot of each.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from audit_fast import checked_throughput  # noqa: E402
from bench_beamforming import cpu_model, write_report  # noqa: E402
from study_echo import echo_slots, scenario  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming import dark as dark_module  # noqa: E402
from aisac_teach.beamforming.dark import dark_starts  # noqa: E402
from aisac_teach.beamforming.fast import finish_point, polish_start, solve_fast  # noqa: E402
from aisac_teach.beamforming.priced import priced_candidates  # noqa: E402
from aisac_teach.beamforming.problem import SlotProblem, VectorBeams  # noqa: E402
from aisac_teach.beamforming.steps import Log, ascend  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def solve_priced(prob: SlotProblem, rng, scales, n_explore: int = 64, n_local: int = 8, n_ascend: int = 3,
                 per_ue: bool = True):
    """The prototype: ``(beams or None, feasible candidates, candidates)``; ``per_ue``: also the per-UE prices."""
    cands = priced_candidates(prob, rng, scales, per_ue=per_ue, n_explore=n_explore, n_local=n_local)
    cands += dark_starts(prob, rng, n_explore=n_explore, n_local=n_local, priced=False)
    states = [prob.state(x) for x in cands]
    feasible = sorted(((st.objective_nats, i) for i, st in enumerate(states) if st.feasible), reverse=True)
    best, best_obj = None, -np.inf
    for _, i in feasible[:n_ascend]:
        y, _ = ascend(prob, cands[i], Log(), 40, 1e-7, allow_socp=False)
        st = prob.state(y)
        if st.feasible and st.objective_nats > best_obj:
            best, best_obj = y, st.objective_nats
    return best, len(feasible), len(cands)


def finish(prob: SlotProblem, x: VectorBeams) -> VectorBeams:
    """fast's steps after its candidates, from the feasible point x: what ``solve_fast`` would do with x as a start.

    fast's own functions with its defaults: the polish of a start
    (:func:`~aisac_teach.beamforming.fast.polish_start`: the closed-form QT ascent, then SOCP steps
    where a closed-form step stopped at a constraint), then steps 5 and 6
    (:func:`~aisac_teach.beamforming.fast.finish_point`: the power rounds and, where (P1a) or the
    echo QoS is near binding, the beam polishes); each step is monotone and keeps every
    constraint, so the result is feasible and not below x.
    """
    log = Log()
    x, hist, _ = polish_start(prob, x, log)
    x, _ = finish_point(prob, x, hist, log)
    return x


def run_slot(s: dict, scales, n_explore: int, per_ue: bool = True) -> dict:
    """fast, the priced search, and fast's finishing steps from the priced point on slot s (throughputs by evaluate)."""
    sc, q = scenario(s)
    # a fresh problem for each solver: none inherits another's warm state
    t0 = time.perf_counter()
    res = solve_fast(SlotProblem.at(sc, q, 1))
    t1 = time.perf_counter()
    with mock.patch.object(dark_module, "dark_starts", functools.partial(dark_starts, priced=False)):
        unpriced = solve_fast(SlotProblem.at(sc, q, 1))  # fast before the priced starts: the dark sets alone
    t_unpriced = time.perf_counter() - t1
    prob = SlotProblem.at(sc, q, 1)
    t1 = time.perf_counter()
    x, n_feasible, n_cands = solve_priced(prob, np.random.default_rng(0), scales, n_explore, per_ue=per_ue)
    t2 = time.perf_counter()
    y = None if x is None else finish(prob, x)
    t3 = time.perf_counter()
    return {"fast_s": t1 - t0, "priced_s": t2 - t1, "finish_s": t3 - t2, "feasible_candidates": n_feasible,
            "candidates": n_cands, "unpriced_s": t_unpriced,
            "fast": None if res.x is None else checked_throughput(sc, q, prob, res.x),
            "unpriced": None if unpriced.x is None else checked_throughput(sc, q, prob, unpriced.x),
            "priced": None if x is None else checked_throughput(sc, q, prob, x),
            "finished": None if y is None else checked_throughput(sc, q, prob, y)}


def _ratios(group, num: str, den: str) -> dict:
    both = [r for r in group if r[num] is not None and r[den] is not None]
    ratios = [r[num] / r[den] for r in both]
    nan = float("nan")
    return {"both": len(both), "min": min(ratios) if ratios else nan,
            "median": statistics.median(ratios) if ratios else nan, "max": max(ratios) if ratios else nan,
            "above_1.02": sum(x > 1.02 for x in ratios), "below_0.98": sum(x < 0.98 for x in ratios),
            f"{den}_only": sum(r[den] is not None and r[num] is None for r in group),
            f"{num}_only": sum(r[den] is None and r[num] is not None for r in group)}


def _summary(group) -> dict:
    return {"slots": len(group), "priced/fast": _ratios(group, "priced", "fast"),
            "finished/fast": _ratios(group, "finished", "fast"),
            "fast/unpriced": _ratios(group, "fast", "unpriced"),
            "fast_s": statistics.median(r["fast_s"] for r in group),
            "unpriced_s": statistics.median(r["unpriced_s"] for r in group),
            "priced_s": statistics.median(r["priced_s"] for r in group),
            "priced_finish_s": statistics.median(r["priced_s"] + r["finish_s"] for r in group)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--radar-slots", type=int, default=16)
    ap.add_argument("--radar-seed", type=int, default=11)
    ap.add_argument("--scales", default="-1,4,11", help="lo,hi,n: price scales 10^lo .. 10^hi, n of them (log grid)")
    ap.add_argument("--n-explore", type=int, default=64, help="random starts of each dual search")
    ap.add_argument("--common-scale-only", action="store_true",
                    help="only the common price scales and dark starts (the first prototype), no per-UE prices")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "study_echo_prices.md"))
    a = ap.parse_args(argv)
    try:
        lo, hi, n = (float(v) for v in a.scales.split(","))
        if n < 1 or n != int(n) or not lo <= hi:
            raise ValueError
    except ValueError:
        ap.error(f"--scales must be lo,hi,n with lo <= hi and n a whole number >= 1, got {a.scales!r}")
    scales = np.logspace(lo, hi, int(n))
    slots = echo_slots(a.slots, a.seed, a.radar_slots, a.radar_seed)
    t_start = time.perf_counter()
    warm = SlotProblem.at(*scenario(slots[0]), 1)  # warm-up, untimed (imports, compiled code)
    solve_fast(warm)
    solve_priced(warm, np.random.default_rng(0), scales[:1], a.n_explore)  # (and priced.py's first call)
    rows = []
    for i, s in enumerate(slots):
        r = run_slot(s, scales, a.n_explore, per_ue=not a.common_scale_only)
        rows.append(r)
        fmt = lambda v: "none" if v is None else f"{v:.3f}"  # noqa: E731
        print(f"{i:2d} {s['sensing_model']:5s} h={s['altitude_m']:.0f} cell={s['cell']}: fast {fmt(r['fast'])} "
              f"({r['fast_s']:.2f} s; without priced starts {fmt(r['unpriced'])}, {r['unpriced_s']:.2f} s), priced {fmt(r['priced'])} ({r['priced_s']:.2f} s, "
              f"{r['feasible_candidates']} of {r['candidates']} candidates feasible), finished {fmt(r['finished'])} "
              f"(+{r['finish_s']:.2f} s)", flush=True)
    lines = ["# The echo QoS priced into the dual uplink: the priced search alone, and fast with its starts "
             "(psi = 1, `ul_qos=\"echo\"`)", "",
             f"`python benchmarks/study_echo_prices.py --slots {a.slots} --seed {a.seed} --radar-slots {a.radar_slots} "
             f"--radar-seed {a.radar_seed} --scales {a.scales} --n-explore {a.n_explore}"
             f"{' --common-scale-only' if a.common_scale_only else ''}` on {platform.machine()}, "
             f"{cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, aisac_teach {at.__version__}; "
             f"{time.perf_counter() - t_start:.0f} s in all, load average (1 min) at the end {os.getloadavg()[0]:.1f}. "
             "Throughputs in bit/s/Hz re-checked by `aisac_teach.evaluate`; a ratio is over the slots where both "
             "found a feasible point. *priced*: the priced search (common scales, per-UE prices, dark starts, "
             "closed-form ascent); *finished*: fast's steps after its candidates (SOCP steps at a constraint, "
             "power rounds, beam polishes) from the priced point. The method is in the script's docstring.", "",
             "| sensing model | slots | priced / fast: both | min | median | max | above 1.02 | below 0.98 | "
             "finished / fast: both | min | median | max | above 1.02 | below 0.98 | only fast feasible | "
             "median s: fast | priced | priced + finish |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    record = {"args": vars(a), "slots": slots, "rows": rows, "summary": {}}
    for model in ("paper", "radar"):
        group = [r for r, s in zip(rows, slots) if s["sensing_model"] == model]
        if not group:
            continue
        m = _summary(group)
        record["summary"][model] = m
        p, f = m["priced/fast"], m["finished/fast"]
        lines.append(f"| {'printed' if model == 'paper' else 'radar'} | {m['slots']} | "
                     + " | ".join(f"{d['both']} | {d['min']:.4f} | {d['median']:.4f} | {d['max']:.4f} | "
                                  f"{d['above_1.02']} | {d['below_0.98']}" for d in (p, f))
                     + f" | {f['fast_only']} | {m['fast_s']:.3f} | {m['priced_s']:.3f} | {m['priced_finish_s']:.3f} |")
    lines += ["", "fast with the priced starts against fast without them (`dark_starts(priced=False)`, as before "
              "`aisac_teach.beamforming.priced`), in the same run. Their times are not compared here: in this "
              "process the first solver of a slot (fast, and so the first table's fast column, an upper bound) "
              "ran about twice as long as the second even where neither reaches the priced starts; "
              "`benchmarks/bench_beamforming.py --baseline-rev` times the commit before them in a subprocess "
              "(`beamforming_priced.md`).", "",
              "| sensing model | both feasible | fast / without: min | median | max | above 1.02 | below 0.98 |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for model, m in record["summary"].items():
        u = m["fast/unpriced"]
        lines.append(f"| {'printed' if model == 'paper' else 'radar'} | {u['both']} | {u['min']:.4f} | {u['median']:.4f} | "
                     f"{u['max']:.4f} | {u['above_1.02']} | {u['below_0.98']} |")
    lines += ["", "| slot | sensing model | altitude m | cell | fast | without priced starts | priced | finished | "
              "priced / fast | s: fast | priced + finish |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    fmt = lambda v: "-" if v is None else round(v, 3)  # noqa: E731
    for i, (s, r) in enumerate(zip(slots, rows)):
        ratio = "-" if r["fast"] is None or r["priced"] is None else f"{r['priced'] / r['fast']:.4f}"
        lines.append(f"| {i} | {s['sensing_model']} | {s['altitude_m']:.0f} | {tuple(s['cell'])} | {fmt(r['fast'])} | "
                     f"{fmt(r['unpriced'])} | {fmt(r['priced'])} | {fmt(r['finished'])} | {ratio} | {r['fast_s']:.2f} | "
                     f"{r['priced_s'] + r['finish_s']:.2f} |")
    write_report(a.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
