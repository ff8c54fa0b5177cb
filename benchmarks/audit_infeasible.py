"""Does ``method="fast"`` miss feasible psi = 1 slots, or certify a feasible one as infeasible?

Usage::

    python benchmarks/audit_infeasible.py [--slots 40] [--seed 5] [--model radar|paper] [--jobs 2] [--rounds 2]
        [--max-iter 120] [--out benchmarks/results/audit_infeasible_<model>.md]

Issue 10, item 5: for psi = 1, phase 1 must find a feasible point wherever one exists, and
the error must say whether infeasibility is certified or only "not found".  This audit
draws hard psi = 1 slots (random altitude 60-350 m, UE drop and cell, ``ul_qos`` clean or
echo) and runs ``solve_fast`` on each.  ``--model radar``: the radar sensing model with a
sensing threshold of 6-12 dB (the default is 3 dB); ``--model paper``: the printed sensing
channel, where sensing is nearly free, with DL and UL thresholds of -6 to 4 dB (the default is
-5.2 dB), so that the echo and the users' interference bind.  On every slot where fast returns no feasible point, a
search that shares none of fast's steps looks for one: SciPy's SLSQP on the real and
imaginary parts of all beams ``[w, r]`` plus a margin t, maximising t subject to every
relative constraint value of (P1a)-(P1d) (``SlotProblem.state(...).slack``) being at least
t, with the receivers V, U fixed during a solve and reset in closed form between
``--rounds`` solves.  Its starts: maximum-ratio beams on the users, the same with a quarter
and with half of the power on sensing beams towards the sensing locations, and two random
beam sets.  A point counts as feasible only if :func:`aisac_teach.evaluate` says so.

Reported: how many slots fast solved, certified infeasible and left "not found"; on the
"not found" ones how many SLSQP made feasible (fast missed a point: a failure of item 5);
on the certified ones how many SLSQP made feasible (a wrong certificate: a bug); and the
best margin SLSQP reached on each slot fast did not solve.  So that "SLSQP found none" means
something, the same search also runs on the first ``--control`` slots (default 10) whether fast
solved them or not, and the report says on how many of those that fast solved (feasible
slots) the search found a feasible point.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parent))
from audit_fast import _pack, _unpack, checked_throughput  # noqa: E402  (the same beam packing and re-check)
from bench_beamforming import write_report  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.beamforming.fast import solve_fast  # noqa: E402
from aisac_teach.beamforming.problem import SlotProblem, VectorBeams  # noqa: E402
from aisac_teach.beamforming.steps import update_receivers  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ALTITUDES_M = (60.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0)


#: per sensing model: the thresholds drawn (dB, uniform in the range) and their range
HARD = {"radar": (("sinr_sens_min_db",), (6.0, 12.0)), "paper": (("sinr_dl_min_db", "sinr_ul_min_db"), (-6.0, 4.0))}


def make_slots(n: int, seed: int, model: str = "radar") -> list[dict]:
    rng = np.random.default_rng(seed)
    fields, (lo, hi) = HARD[model]
    return [{"altitude_m": float(rng.choice(ALTITUDES_M)), "ue_seed": int(rng.integers(0, 10_000)),
             "cell": [int(c) for c in rng.integers(0, 20, 2)], "sensing_model": model,
             "thresholds_db": {f: float(np.round(rng.uniform(lo, hi), 1)) for f in fields},
             "ul_qos": ("clean", "echo")[i % 2]}
            for i in range(n)]


def scenario(s: dict):
    params = at.SystemParams.paper(altitude_m=s["altitude_m"], ul_qos=s["ul_qos"], sensing_model=s["sensing_model"],
                                   **s["thresholds_db"])
    sc = at.Scenario.paper(seed=s["ue_seed"], params=params)
    return sc, sc.position_of(*s["cell"])


def starts(prob: SlotProblem, rng, n_random: int = 2) -> list[tuple[str, VectorBeams]]:
    """Maximum-ratio beams with 0, 1/4 and 1/2 of the power on sensing beams along b_j, and ``n_random`` random sets."""
    mrt = prob.hd / np.linalg.norm(prob.hd, axis=1, keepdims=True)
    b = prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True)
    v = prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True)
    out = []
    for share in (0.0, 0.25, 0.5):
        out.append((f"mrt, {share:g} sensing", VectorBeams(w=mrt * np.sqrt((1 - share) / prob.K), v=v.copy(),
                                                           r=b * np.sqrt(share / prob.J), u=b.copy())))
    for i in range(n_random):
        w = rng.standard_normal((prob.K, prob.Q)) + 1j * rng.standard_normal((prob.K, prob.Q))
        r = rng.standard_normal((prob.J, prob.Q)) + 1j * rng.standard_normal((prob.J, prob.Q))
        scale = np.sqrt(np.sum(np.abs(w) ** 2) + np.sum(np.abs(r) ** 2))
        out.append((f"random {i + 1}", VectorBeams(w=w / scale, v=v.copy(), r=r / scale, u=b.copy())))
    return [(name, update_receivers(prob, x)) for name, x in out]


def max_margin(prob: SlotProblem, x: VectorBeams, max_iter: int) -> tuple[float, VectorBeams]:
    """SLSQP: maximise t subject to every relative constraint value >= t, receivers of x fixed.

    Returns the best minimum constraint value met at any iterate and that iterate.
    """
    memo = {}

    def slack(z):
        key = z[:-1].tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = prob.state(_unpack(z[:-1], x)).slack
        return memo[key]

    z0 = _pack(x)
    s0 = prob.state(x).slack
    best = [float(np.min(s0)), x]

    def keep(z):
        m = float(np.min(slack(z)))
        if m > best[0]:
            best[:] = [m, _unpack(z[:-1].copy(), x)]

    t0 = float(np.min(s0))
    res = minimize(lambda z: -z[-1], np.append(z0, t0), method="SLSQP", callback=keep,
                   constraints=[{"type": "ineq", "fun": lambda z: slack(z) - z[-1]}],
                   options={"maxiter": max_iter, "ftol": 1e-10})
    keep(res.x)
    return best[0], best[1]


def search(sc, q, prob: SlotProblem, s: dict, rounds: int, max_iter: int, n_random: int = 2) -> dict:
    """SLSQP's feasibility search from every start in turn; stops at the first point evaluate() finds feasible."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(s["ue_seed"])
    best_m, found = -np.inf, None
    for name, x in starts(prob, rng, n_random):
        for _ in range(rounds):
            m, x = max_margin(prob, x, max_iter)
            x = update_receivers(prob, x)
            m = max(m, float(np.min(prob.state(x).slack)))
            if checked_throughput(sc, q, prob, x) is not None:
                found = name
                break
        best_m = max(best_m, m)
        if found:
            break
    return {"slsqp_margin": best_m, "slsqp_feasible": found is not None, "slsqp_from": found,
            "slsqp_s": time.perf_counter() - t0}


def audit(job) -> dict:
    s, rounds, max_iter, control, n_random = job
    sc, q = scenario(s)
    prob = SlotProblem.at(sc, q, 1)
    t0 = time.perf_counter()
    out = solve_fast(prob)
    row = {**s, "fast_s": time.perf_counter() - t0,
           "fast": None if out.x is None else checked_throughput(sc, q, prob, out.x),
           "certified": bool(out.certified_infeasible), "slsqp_margin": None, "slsqp_feasible": None,
           "slsqp_from": None, "slsqp_s": 0.0}
    if row["fast"] is None or control:  # a slot fast solved: the search's control (can it see feasibility?)
        row.update(search(sc, q, prob, s, rounds, max_iter, n_random))
    return row


def _thresholds(r: dict) -> str:
    return ", ".join(f"{k.removeprefix('sinr_').removesuffix('_min_db')} {v:.1f}" for k, v in r["thresholds_db"].items())


def fmt(v, spec=".3f") -> str:
    return "-" if v is None else format(v, spec)


def verdict(row: dict) -> str:
    """What fast did on one audited slot: "solved", "certified" (infeasible) or "not found"."""
    return "solved" if row["fast"] is not None else "certified" if row["certified"] else "not found"


def report(rows: list[dict], a: argparse.Namespace, seconds: float) -> list[str]:
    """The markdown report of ``rows`` (in slot order) for the command line ``a``."""
    solved, certified, not_found = ([r for r in rows if verdict(r) == v] for v in ("solved", "certified", "not found"))
    control = [r for r in solved if r["slsqp_feasible"] is not None]
    fields, (lo, hi) = HARD[a.model]
    lines = [f"# Does `method=\"fast\"` miss feasible psi = 1 slots? ({a.model} sensing model, "
             f"{' and '.join(fields)} {lo:g} to {hi:g} dB)", "",
             f"`python benchmarks/audit_infeasible.py --slots {a.slots} --seed {a.seed} --model {a.model} --jobs {a.jobs} "
             f"--rounds {a.rounds} "
             f"--max-iter {a.max_iter} --control {a.control} --random-starts {a.random_starts}"
             + ("" if a.only is None else f" --only {a.only}") + f"` on {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
             f"{seconds:.0f} s. Where fast found no feasible point, SLSQP maximises the smallest "
             "relative constraint value over all beams (receivers fixed per solve, reset in closed form between "
             "rounds) from maximum-ratio beams with 0, 1/4 and 1/2 of the power on sensing beams and from "
             f"{a.random_starts} random beam sets; a point counts only if `aisac_teach.evaluate` finds it feasible.", "",
             f"- fast solved {len(solved)} of {len(rows)} slots, certified {len(certified)} infeasible, "
             f"found no point and no certificate on {len(not_found)}",
             f"- \"not found\" slots that SLSQP made feasible (fast missed a feasible point): "
             f"{sum(bool(r['slsqp_feasible']) for r in not_found)} of {len(not_found)}",
             f"- certified slots that SLSQP made feasible (a wrong certificate): "
             f"{sum(bool(r['slsqp_feasible']) for r in certified)} of {len(certified)}",
             f"- control, the search on slots fast solved: it found a feasible point on "
             f"{sum(bool(r['slsqp_feasible']) for r in control)} of {len(control)}",
             f"- median time per slot: fast {np.median([r['fast_s'] for r in rows]):.2f} s", "",
             "| slot | altitude m | ul_qos | thresholds dB | cell | fast | fast bit/s/Hz | SLSQP best margin | SLSQP feasible |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['index']} | {r['altitude_m']:.0f} | {r['ul_qos']} | {_thresholds(r)} | {tuple(r['cell'])} | "
                     f"{verdict(r)} | {fmt(r['fast'])} | {fmt(r['slsqp_margin'], '.4f')} | "
                     f"{'-' if r['slsqp_feasible'] is None else ('yes, from ' + r['slsqp_from']) if r['slsqp_feasible'] else 'no'} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=40)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--model", choices=sorted(HARD), default="radar", help="sensing model (default radar)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--max-iter", type=int, default=120)
    ap.add_argument("--control", type=int, default=10, help="also search on the first N slots, solved or not (default 10)")
    ap.add_argument("--random-starts", type=int, default=2, help="random beam sets among the starts (default 2)")
    ap.add_argument("--only", default=None,
                    help="comma-separated indices (from 0) of the drawn slots to audit, e.g. a deeper search on near misses")
    ap.add_argument("--out", default=None, help="default benchmarks/results/audit_infeasible_<model>.md")
    a = ap.parse_args(argv)
    for name in ("slots", "jobs", "rounds", "max_iter"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(a, name)}")
    if a.control < 0:
        ap.error(f"--control must be >= 0, got {a.control}")
    if a.random_starts < 0:
        ap.error(f"--random-starts must be >= 0, got {a.random_starts}")
    slots = make_slots(a.slots, a.seed, a.model)
    try:
        only = range(a.slots) if a.only is None else sorted({int(i) for i in a.only.split(",")})
    except ValueError:
        ap.error(f"--only must be comma-separated slot indices, got {a.only!r}")
    if any(not 0 <= i < a.slots for i in only):
        ap.error(f"--only indices must be in [0, {a.slots - 1}] (the slots drawn), got {a.only}")
    jobs = [({**slots[i], "index": i}, a.rounds, a.max_iter, i < a.control, a.random_starts) for i in only]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        rows = []
        for r in pool.map(audit, jobs):
            rows.append(r)
            print(f"h={r['altitude_m']:.0f} {r['ul_qos']:5s} {_thresholds(r)} cell={r['cell']}: fast "
                  f"{verdict(r)}" + ("" if r["slsqp_feasible"] is None else
                                  f"; SLSQP {'FEASIBLE' if r['slsqp_feasible'] else 'none'}, best margin "
                                  f"{r['slsqp_margin']:.3f}"), flush=True)
    lines = report(rows, a, time.perf_counter() - t0)
    print("\n".join(lines[:9]))
    write_report(a.out or ROOT / "benchmarks" / "results" / f"audit_infeasible_{a.model}.md", lines, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
