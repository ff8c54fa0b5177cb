"""Echo QoS priced into the dual uplink: a prototype search for psi = 1 echo slots, against fast.

Usage::

    python benchmarks/study_echo_prices.py [--slots 60] [--seed 1] [--radar-slots 16] [--radar-seed 11]
        [--scales -1,4,11] [--n-explore 64] [--out benchmarks/results/study_echo_prices.md]

With ``ul_qos="echo"`` the UL QoS of UE k is, at fixed combiners, a linear cap on the echo sources
``e_j = b_j^H S b_j`` (eq. (7), (12c)): ``sum_j m_kj e_j <= s_k / gamma_ul - clean_k``.  Priced by
Lagrange multipliers ``mu_j >= 0`` beside the power budget, the DL part of the slot is a sum-rate
problem under the weighted power ``sum_k w_k^H (I + sum_j mu_j b_j b_j^H) w_k``, and the
uplink-downlink duality holds for such general linear constraints (Yu and Lan, IEEE Trans. Signal
Process. 55(6), 2007): the dual uplink's noise covariance is ``N = I + sum_j mu_j b_j b_j^H``.  In
the whitened channels ``N^{-1/2} hd_k`` it is the psi = 0 problem that
:func:`aisac_teach.beamforming.dual.search_dual` solves, so for each price vector this prototype

1. runs the dual search on ``sqrt(P) N^{-1/2} hd_k`` and maps its beams back,
   ``w_k = sqrt(P) N^{-1/2} u_k``, rescaling ``P`` over a few rounds so that the true power is P_max;
2. sets the closed-form receivers, and where (P1a) fails gives each location the sensing beam
   along ``b_j`` that its floor needs (:func:`aisac_teach.beamforming.dark._light_dark`);
3. keeps the point if it meets every constraint.

The prices are ``mu_j = s g_j`` for scales ``s`` on a log grid (``--scales lo,hi,n``: ``10^lo`` to
``10^hi``), ``g_j = max_k gamma_ul m_kj / s_k`` (the echo weight of location j relative to the UL
signal it must not drown, at the closed-form combiners of the regularised zero-forcing start); the
limit ``mu_j -> infinity`` of a set of locations is :func:`aisac_teach.beamforming.dark.dark_starts`,
added as candidates.  The best ``3`` feasible candidates then take the closed-form QT ascent
(:func:`aisac_teach.beamforming.steps.ascend` without SOCP steps) and the best end is the answer.
No SOCP is solved.

Against ``solve_fast``'s default on the echo slots of ``benchmarks/study_echo.py`` (the same draws),
in one process; every point re-checked by :func:`aisac_teach.evaluate`.  Reported per sensing model:
the throughput of the priced search over fast's (min, median, max; slots above 1.02 and below 0.98),
where only one of them found a feasible point, and the median time per slot of each.  The prototype
is numpy around the compiled dual search, one search per price vector: its time says what the
search costs, not what a compiled method would.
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
from audit_fast import checked_throughput  # noqa: E402
from bench_beamforming import cpu_model, write_report  # noqa: E402
from study_echo import echo_slots, scenario  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming.dark import _light_dark, _Projected, dark_starts  # noqa: E402
from aisac_teach.beamforming.dual import search_dual  # noqa: E402
from aisac_teach.beamforming.fast import solve_fast  # noqa: E402
from aisac_teach.beamforming.problem import SlotProblem, VectorBeams  # noqa: E402
from aisac_teach.beamforming.steps import Log, ascend, initial_beams, update_receivers  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def echo_scale(prob: SlotProblem, x: VectorBeams) -> np.ndarray:
    """``g_j = max_k gamma_ul m_kj / s_k`` (J,): location j's echo weight against the UL signals, at x's combiners."""
    s, _ = prob.ul_clean_terms(x.v)
    return (prob.echo_weights(x.v) * prob.gamma_ul / s[:, None]).max(axis=0)


def priced_beams(prob: SlotProblem, mu: np.ndarray, rng, n_explore: int, n_local: int, rounds: int = 3):
    """Steps 1-2 for echo prices ``mu`` (J,): the beams (receivers set), or None when the dual search finds none."""
    N = np.eye(prob.Q) + (prob.b.T * mu[None, :]) @ prob.b.conj()  # I + sum_j mu_j b_j b_j^H
    ev, U = np.linalg.eigh(N)
    N_mhalf = (U / np.sqrt(ev)[None, :]) @ U.conj().T
    P, w = 1.0, None
    for _ in range(rounds):
        # hd_k^H w_k = (sqrt(P) N^{-1/2} hd_k)^H u_k: dark's projected channels with the Hermitian
        # sqrt(P) N^{-1/2} for the projector (and its floors a little above (12b) for the sensing beams)
        found = search_dual(_Projected(prob, np.sqrt(P) * N_mhalf), rng, n_explore, n_local, n_keep=1)
        if not found:
            return None
        w = np.sqrt(P) * found[0][1] @ N_mhalf.T
        P /= float(np.sum(np.abs(w) ** 2))  # the weighted budget that spends exactly P_max
    w = w / np.sqrt(np.sum(np.abs(w) ** 2))
    x = VectorBeams(w=w, v=prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True),
                    r=np.zeros((prob.J, prob.Q), complex), u=prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True))
    x = update_receivers(prob, x)
    if np.any(prob.state(x).slack_sens < 0):
        x = _light_dark(prob, x, range(prob.J))
    return x


def solve_priced(prob: SlotProblem, rng, scales, n_explore: int = 64, n_local: int = 8, n_ascend: int = 3):
    """The prototype: ``(beams or None, feasible candidates, candidates)``."""
    g = echo_scale(prob, update_receivers(prob, initial_beams(prob, "rzf")))
    cands = [x for x in (priced_beams(prob, s * g, rng, n_explore, n_local) for s in scales) if x is not None]
    cands += dark_starts(prob, rng, n_explore=n_explore, n_local=n_local)
    states = [prob.state(x) for x in cands]
    feasible = sorted(((st.objective_nats, i) for i, st in enumerate(states) if st.feasible), reverse=True)
    best, best_obj = None, -np.inf
    for _, i in feasible[:n_ascend]:
        y, _ = ascend(prob, cands[i], Log(), 40, 1e-7, allow_socp=False)
        st = prob.state(y)
        if st.feasible and st.objective_nats > best_obj:
            best, best_obj = y, st.objective_nats
    return best, len(feasible), len(cands)


def run_slot(s: dict, scales, n_explore: int) -> dict:
    """fast and the priced search on slot s: times and throughputs re-checked by evaluate."""
    sc, q = scenario(s)
    prob = SlotProblem.at(sc, q, 1)
    t0 = time.perf_counter()
    res = solve_fast(prob)
    t1 = time.perf_counter()
    x, n_feasible, n_cands = solve_priced(prob, np.random.default_rng(0), scales, n_explore)
    t2 = time.perf_counter()
    return {"fast_s": t1 - t0, "priced_s": t2 - t1, "feasible_candidates": n_feasible, "candidates": n_cands,
            "fast": None if res.x is None else checked_throughput(sc, q, prob, res.x),
            "priced": None if x is None else checked_throughput(sc, q, prob, x)}


def _summary(group) -> dict:
    both = [r for r in group if r["fast"] is not None and r["priced"] is not None]
    ratios = [r["priced"] / r["fast"] for r in both]
    return {"slots": len(group), "both": len(both),
            "min": min(ratios) if ratios else float("nan"), "median": statistics.median(ratios) if ratios else float("nan"),
            "max": max(ratios) if ratios else float("nan"),
            "above_1.02": sum(x > 1.02 for x in ratios), "below_0.98": sum(x < 0.98 for x in ratios),
            "fast_only": sum(r["fast"] is not None and r["priced"] is None for r in group),
            "priced_only": sum(r["fast"] is None and r["priced"] is not None for r in group),
            "fast_s": statistics.median(r["fast_s"] for r in group),
            "priced_s": statistics.median(r["priced_s"] for r in group)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--radar-slots", type=int, default=16)
    ap.add_argument("--radar-seed", type=int, default=11)
    ap.add_argument("--scales", default="-1,4,11", help="lo,hi,n: price scales 10^lo .. 10^hi, n of them (log grid)")
    ap.add_argument("--n-explore", type=int, default=64, help="random starts of each dual search")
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
    solve_priced(warm, np.random.default_rng(0), scales[:1], a.n_explore)
    rows = []
    for i, s in enumerate(slots):
        r = run_slot(s, scales, a.n_explore)
        rows.append(r)
        fmt = lambda v: "none" if v is None else f"{v:.3f}"  # noqa: E731
        print(f"{i:2d} {s['sensing_model']:5s} h={s['altitude_m']:.0f} cell={s['cell']}: fast {fmt(r['fast'])} "
              f"({r['fast_s']:.2f} s), priced {fmt(r['priced'])} ({r['priced_s']:.2f} s, "
              f"{r['feasible_candidates']} of {r['candidates']} candidates feasible)", flush=True)
    lines = ["# The echo QoS priced into the dual uplink: a prototype against fast (psi = 1, `ul_qos=\"echo\"`)", "",
             f"`python benchmarks/study_echo_prices.py --slots {a.slots} --seed {a.seed} --radar-slots {a.radar_slots} "
             f"--radar-seed {a.radar_seed} --scales {a.scales} --n-explore {a.n_explore}` on {platform.machine()}, "
             f"{cpu_model()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, aisac_teach {at.__version__}; "
             f"{time.perf_counter() - t_start:.0f} s in all, load average (1 min) at the end {os.getloadavg()[0]:.1f}. "
             "Throughputs in bit/s/Hz re-checked by `aisac_teach.evaluate`; ratios are priced / fast on the slots where "
             "both found a feasible point. The method is in the script's docstring.", "",
             "| sensing model | slots | both feasible | priced / fast: min | median | max | above 1.02 | below 0.98 | "
             "only fast feasible | only priced feasible | median s: fast | priced |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    record = {"args": vars(a), "slots": slots, "rows": rows, "summary": {}}
    for model in ("paper", "radar"):
        group = [r for r, s in zip(rows, slots) if s["sensing_model"] == model]
        if not group:
            continue
        m = _summary(group)
        record["summary"][model] = m
        lines.append(f"| {'printed' if model == 'paper' else 'radar'} | {m['slots']} | {m['both']} | {m['min']:.4f} | "
                     f"{m['median']:.4f} | {m['max']:.4f} | {m['above_1.02']} | {m['below_0.98']} | {m['fast_only']} | "
                     f"{m['priced_only']} | {m['fast_s']:.3f} | {m['priced_s']:.3f} |")
    lines += ["", "| slot | sensing model | altitude m | cell | fast | priced | priced / fast |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, (s, r) in enumerate(zip(slots, rows)):
        ratio = "-" if r["fast"] is None or r["priced"] is None else f"{r['priced'] / r['fast']:.4f}"
        lines.append(f"| {i} | {s['sensing_model']} | {s['altitude_m']:.0f} | {tuple(s['cell'])} | "
                     f"{'-' if r['fast'] is None else round(r['fast'], 3)} | "
                     f"{'-' if r['priced'] is None else round(r['priced'], 3)} | {ratio} |")
    write_report(a.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
