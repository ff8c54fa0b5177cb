"""Is ``method="fast"`` locally beatable?  A generic NLP solver against fast on random psi = 1 slots.

Usage::

    python benchmarks/audit_fast.py [--slots 24] [--seed 3] [--rounds 3] [--out benchmarks/results/audit_fast.md]

For every slot (random altitude 60-350 m, UE drop, cell, ``sensing_model`` paper or radar,
``ul_qos`` clean or echo; psi = 1, where no certified optimum exists) ``solve_fast`` runs,
then a solver that shares none of fast's steps tries to beat it: SciPy's SLSQP on the
real and imaginary parts of all beams ``[w, r]`` (finite-difference gradients), maximising
the slot objective under every constraint of (P1a)-(P1d) as ``SlotProblem.state`` states
them, with the receivers V, U fixed during a solve and reset in closed form between
``--rounds`` solves.  It starts from fast's own beams (can fast's point be improved
locally?) and from two starts fast does not use: maximum-ratio beams with the power on
the users, and the same with a quarter of it on sensing beams towards the sensing
locations.  Every point is re-checked by :func:`aisac_teach.evaluate` (feasibility
and throughput) before it counts.  Reported: per slot fast's throughput, the best
re-checked SLSQP throughput and their ratio; how many slots SLSQP beats fast by more
than 2 % (the bar of issue 10); where fast found no point and SLSQP did.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

import aisac_teach as at
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.problem import SlotProblem, VectorBeams
from aisac_teach.beamforming.steps import update_receivers
from bench_beamforming import write_report  # the same markdown + JSON writer (benchmarks/ is sys.path[0])

ROOT = Path(__file__).resolve().parent.parent
ALTITUDES_M = (60.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0)


def fmt(v) -> str:
    """A throughput or ratio with three decimals, or "none"."""
    return "none" if v is None else f"{v:.3f}"


def make_slots(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [{"altitude_m": float(rng.choice(ALTITUDES_M)), "ue_seed": int(rng.integers(0, 10_000)),
             "cell": [int(c) for c in rng.integers(0, 20, 2)],
             "sensing_model": ("paper", "radar")[i % 2], "ul_qos": ("clean", "clean", "echo", "echo")[i % 4]}
            for i in range(n)]


def scenario(s: dict):
    params = at.SystemParams.paper(altitude_m=s["altitude_m"], ul_qos=s["ul_qos"], sensing_model=s["sensing_model"])
    sc = at.Scenario.paper(seed=s["ue_seed"], params=params)
    return sc, sc.position_of(*s["cell"])


def _pack(x: VectorBeams) -> np.ndarray:
    z = np.concatenate([x.w.ravel(), x.r.ravel()])
    return np.concatenate([z.real, z.imag])


def _unpack(z: np.ndarray, like: VectorBeams) -> VectorBeams:
    n = z.size // 2
    c = z[:n] + 1j * z[n:]
    y = like.copy()
    y.w = c[:like.w.size].reshape(like.w.shape)
    y.r = c[like.w.size:].reshape(like.r.shape)
    return y


def echo_scaling(prob: SlotProblem, x: VectorBeams):
    """``T`` (Q, Q) for SLSQP on ``y`` with beams ``T y`` under the echo QoS (12c), or None without it.

    With x's combiners, UE k meets (12c) iff ``sum_j m_kj b_j^H S b_j <= budget_k``; each beam
    enters that through ``sum_j (m_kj / budget_k) b_j b_j^H``, whose weights reach 1e7 under the
    printed alpha, while the objective is curved about 1 along anything.  ``T = (I + H)^{-1/2}``
    with H the sum of those matrices over the UEs with a positive budget evens the two out;
    it changes the coordinates, not the problem (every point is still checked by ``state``).
    """
    if not prob.echo_qos:
        return None
    s, clean = prob.ul_clean_terms(x.v)
    budget = s / prob.gamma_ul - clean
    ok = budget > 0
    c = (prob.echo_weights(x.v)[ok] / budget[ok, None]).sum(axis=0)  # (J,)
    ev, V = np.linalg.eigh(np.eye(prob.Q) + (prob.b.T * c) @ prob.b.conj())
    return (V * ev ** -0.5) @ V.conj().T


def slsqp(prob: SlotProblem, x: VectorBeams, max_iter: int = 200, scaled: bool = False) -> VectorBeams:
    """SLSQP over [w, r] with the receivers of x fixed; the best feasible iterate (x itself if none is better).

    ``scaled``: in the coordinates of :func:`echo_scaling` where the echo QoS applies.
    """
    memo = {}
    T = echo_scaling(prob, x) if scaled else None

    def beams(z):
        y = _unpack(z, x)
        if T is not None:  # rows are beams: x_n = T y_n
            y.w, y.r = y.w @ T.T, y.r @ T.T
        return y

    def st(z):
        key = z.tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = prob.state(beams(z))
        return memo[key]

    st0 = prob.state(x)
    scale = max(abs(st0.objective_nats), 1.0)
    best = [st0.objective_nats if st0.feasible else -np.inf, x]

    def keep(z):  # the best iterate that meets every constraint (SLSQP's last one may not)
        s = st(z)
        if s.feasible and s.objective_nats > best[0]:
            best[:] = [s.objective_nats, beams(z.copy())]

    z0 = x.copy()
    if T is not None:
        Ti = np.linalg.inv(T)
        z0.w, z0.r = x.w @ Ti.T, x.r @ Ti.T
    res = minimize(lambda z: -st(z).objective_nats / scale, _pack(z0), method="SLSQP", callback=keep,
                   # a margin, so that SLSQP's answer (feasible to its own tolerance) passes evaluate's check
                   constraints=[{"type": "ineq", "fun": lambda z: st(z).slack - 1e-6}],
                   options={"maxiter": max_iter, "ftol": 1e-10})
    keep(res.x)
    return best[1]


START_NAMES = ("fast", "mrt", "mrt+sensing")
START_TEXT = {"fast": "fast's point", "mrt": "maximum-ratio beams on the users",
              "mrt+sensing": "maximum-ratio beams with a quarter of the power on sensing beams"}


def starts(prob: SlotProblem, fast_x, names=START_NAMES):
    """fast's point, maximum-ratio beams on the users, and the same with a quarter of the power sensing."""
    out = [] if fast_x is None else [("fast", fast_x)]
    mrt = prob.hd / np.linalg.norm(prob.hd, axis=1, keepdims=True)
    b = prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True)
    v = prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True)
    zero_r = np.zeros((prob.J, prob.Q), complex)
    out.append(("mrt", VectorBeams(w=mrt / np.sqrt(prob.K), v=v, r=zero_r, u=b.copy())))
    out.append(("mrt+sensing", VectorBeams(w=mrt * np.sqrt(0.75 / prob.K), v=v, r=b * np.sqrt(0.25 / prob.J),
                                           u=b.copy())))
    return [(name, update_receivers(prob, x)) for name, x in out if name in names]


def checked_throughput(sc, q, prob: SlotProblem, x: VectorBeams):
    """Throughput by :func:`aisac_teach.evaluate` if x meets every constraint there, else None."""
    m = at.evaluate(sc, q, prob.to_beams(x), prob.psi)
    return float(m.throughput) if m.feasible else None


def audit(s: dict, rounds: int, names=START_NAMES, scaled: bool = False) -> dict:
    sc, q = scenario(s)
    prob = SlotProblem.at(sc, q, 1)
    t0 = time.perf_counter()
    out = solve_fast(prob)
    t_fast = time.perf_counter() - t0
    fast_thr = None if out.x is None else checked_throughput(sc, q, prob, out.x)
    best, best_from = None, None
    t0 = time.perf_counter()
    for name, x in starts(prob, out.x, names):
        for _ in range(rounds):
            x = update_receivers(prob, slsqp(prob, x, scaled=scaled))
        thr = checked_throughput(sc, q, prob, x)
        if thr is not None and (best is None or thr > best):
            best, best_from = thr, name
    return {**s, "fast": fast_thr, "fast_s": t_fast, "slsqp": best, "slsqp_from": best_from,
            "slsqp_s": time.perf_counter() - t0,
            "ratio": None if fast_thr is None or best is None else best / fast_thr}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=24)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--starts", default=",".join(START_NAMES), help="SLSQP starts, of " + ", ".join(START_NAMES))
    ap.add_argument("--scaled", action="store_true",
                    help="SLSQP in echo-scaled coordinates where ul_qos='echo' (echo_scaling)")
    ap.add_argument("--ul-qos", default="both", choices=("both", "clean", "echo"), help="keep only these slots of the draw")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "audit_fast.md"))
    a = ap.parse_args()
    rows = []
    for s in make_slots(a.slots, a.seed):
        if a.ul_qos != "both" and s["ul_qos"] != a.ul_qos:
            continue
        r = audit(s, a.rounds, tuple(a.starts.split(",")), a.scaled)
        rows.append(r)
        print(f"{s['sensing_model']:5s} {s['ul_qos']:5s} h={s['altitude_m']:.0f} cell={s['cell']}: fast {fmt(r['fast'])}, "
              f"SLSQP {fmt(r['slsqp'])} (from {r['slsqp_from']}), ratio {fmt(r['ratio'])}", flush=True)
    ratios = [r["ratio"] for r in rows if r["ratio"] is not None]
    beaten = [r for r in rows if r["ratio"] is not None and r["ratio"] > 1.02]
    rescued = [r for r in rows if r["fast"] is None and r["slsqp"] is not None]
    lines = ["# Can a generic NLP solver beat `method=\"fast\"`? (psi = 1)", "",
             f"`python benchmarks/audit_fast.py --slots {a.slots} --seed {a.seed} --rounds {a.rounds} --starts {a.starts}"
             f"{' --scaled' if a.scaled else ''}{'' if a.ul_qos == 'both' else ' --ul-qos ' + a.ul_qos}` on "
             f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}. SLSQP on all beams "
             + ("in the echo-scaled coordinates of `echo_scaling` where the echo QoS applies " if a.scaled else "")
             + "(receivers fixed per solve, reset in closed form between rounds) from the starts "
             + "; ".join(f"{n} ({START_TEXT[n]})" for n in a.starts.split(","))
             + "; every point re-checked by `aisac_teach.evaluate`.", "",
             f"- slots where both found a feasible point: {len(ratios)} of {len(rows)}; SLSQP / fast: "
             + (f"min {min(ratios):.4f}, median {np.median(ratios):.4f}, max {max(ratios):.4f}" if ratios else "n/a"),
             f"- SLSQP above 1.02 x fast: {len(beaten)} slot(s); fast found no point where SLSQP did: {len(rescued)}",
             f"- fast found a point and SLSQP none: {sum(r['fast'] is not None and r['slsqp'] is None for r in rows)}; "
             f"neither: {sum(r['fast'] is None and r['slsqp'] is None for r in rows)}",
             f"- median time per slot: fast {np.median([r['fast_s'] for r in rows]):.3f} s, "
             f"SLSQP (all starts and rounds) {np.median([r['slsqp_s'] for r in rows]):.1f} s", "",
             "| sensing_model | ul_qos | altitude m | cell | fast bit/s/Hz | SLSQP bit/s/Hz | from | SLSQP / fast |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['sensing_model']} | {r['ul_qos']} | {r['altitude_m']:.0f} | {tuple(r['cell'])} | "
                     f"{fmt(r['fast'])} | {fmt(r['slsqp'])} | {r['slsqp_from'] or '-'} | "
                     f"{'-' if r['ratio'] is None else format(r['ratio'], '.4f')} |")
    print("\n".join(lines[:8]))
    write_report(a.out, lines, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
