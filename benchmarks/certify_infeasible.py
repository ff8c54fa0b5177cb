"""Are the psi = 1 slots that fast leaves "not found" infeasible?  A certificate that can say so.

Usage::

    python benchmarks/certify_infeasible.py [AUDIT.json ...] [--out benchmarks/results/certify_infeasible.md]

Issue 10, item 5 asks that an infeasible psi = 1 slot say whether that is proven or only "not
found".  ``benchmarks/audit_infeasible.py`` left 10 of 40 hard radar-model slots (and 1 of 24
printed-model slots) "not found": fast found no feasible point, SLSQP on all beams found none
either, and fast's certificates (least DL power, the MVDR UL combiners, the sensing bound of one
location, the joint sensing SDP without the DL QoS) proved nothing.  This script runs a tighter
relaxation on every slot of those audits (by default both committed JSON files), independent of
fast's code:

1. **Sensing floors with the clutter** (:func:`sensing_floors`).  With the best combiner u_j
   (MVDR), the sensing SINR of location j (eq. (9)) is at most
   ``G_p |alpha_j|^2 s_j b_j^H C_j^{-1} b_j`` with ``s_i = b_i^H (sum_k W_k + R_i) b_i`` and
   ``C_j = I + sum_{i != j} |alpha_i|^2 s_i b_i b_i^H`` (scaled units).  ``b^H C_j^{-1} b`` falls
   as any ``s_i`` grows, so lower bounds ``t_i <= s_i`` give a lower bound on ``s_j``:
   ``s_j >= gamma_sens / (G_p |alpha_j|^2 b_j^H C_j(t)^{-1} b_j)``.  From ``t = 0`` (no clutter,
   the bound fast's joint certificate uses) the iteration only rises, and every iterate is a
   valid floor.  Alone they already bound the power: ``b_j^H S b_j <= ||b_j||^2 tr S``, so
   ``tr S >= max_j t_j / ||b_j||^2`` (the report's "floors alone" column).
2. **The least power of the DL QoS and those floors** (:func:`least_power_bound`): the SDP
   relaxation (W_k, R_j PSD, rank dropped) of "DL SINR >= gamma_dl for every UE (12b), and
   ``s_j >= t_j`` for every location" (with the echo QoS also ``b_j^H S b_j <= E_j``, step 3), minimising ``sum tr W_k + sum tr R_j`` (units of P_max).
   The DL SINR with dedicated sensing beams is that of ``SlotProblem.state``: every r_j
   interferes with every UE.  The UL QoS is left out (with ``ul_qos="clean"`` it does not depend
   on the transmit beams; with ``"echo"`` leaving it out keeps this a relaxation).
3. **The echo QoS** (``ul_qos="echo"`` only): UE k's UL SINR with the echo and its best combiner
   is ``g_k(e) = hu_k^H (B_k + sum_j |alpha_j|^2 e_j b_j b_j^H)^{-1} hu_k`` (``B_k``: the other UEs
   and the noise; ``e_j = b_j^H S b_j >= s_j >= t_j`` with S the whole transmit covariance), which
   falls as any ``e_j`` grows.  So ``g_k(t)`` bounds it from above (:func:`echo_shortfall`: below
   the UL floor for some UE, the sensing floors alone make the echo QoS unreachable), and with the
   other locations at their floors, ``g_k >= gamma_ul`` caps each ``e_j`` (:func:`echo_ceilings`,
   closed form by Sherman-Morrison): these caps enter the SDP of step 2 as ``b_j^H S b_j <= E_j``,
   so the power that sensing needs and the echo it makes are weighed together.
4. **A verified bound.**  The dual of that SDP is solved (cvxpy, Clarabel), and its answer is
   not trusted: the multipliers are clipped to >= 0 and scaled until every dual LMI holds by
   the eigenvalues computed here (:func:`verified_bound`), so the bound is a weak-duality
   bound whatever the solver's accuracy.  If it exceeds 1 (P_max), no beams meet (12b),
   (P1a) and (P1d) together: **certified infeasible**.

Controls: on every slot fast solved the bound must be <= 1 (a point meeting every constraint
exists); a bound above 1 there would be a bug in this script (the report counts them), and on
every slot fast certified, whether this bound certifies it too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from audit_infeasible import _thresholds, scenario  # noqa: E402  (the audits' slots, rebuilt the same way)
from bench_beamforming import cpu_model, write_report  # noqa: E402

from aisac_teach.beamforming.problem import SlotProblem  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
AUDITS = (ROOT / "benchmarks" / "results" / "audit_infeasible_radar.json",
          ROOT / "benchmarks" / "results" / "audit_infeasible_paper.json")


def sensing_floors(prob: SlotProblem, max_rounds: int = 500, rtol: float = 1e-12) -> np.ndarray:
    """Lower bounds ``t_j`` on ``s_j = b_j^H (sum_k w_k w_k^H + r_j r_j^H) b_j`` (units of P_max) implied by (P1a).

    Step 1 of the module docstring, iterated from ``t = 0`` until it settles (each iterate is a
    valid floor, so stopping early only weakens it).  Returns ``inf`` entries when the floors grow
    without bound (no finite sensing power reaches the threshold).
    """
    b, a2, J, Q = prob.b, prob.alpha_s**2, prob.J, prob.Q
    outer = b[:, :, None] * b[:, None, :].conj()  # b_i b_i^H
    t = np.zeros(J)
    for _ in range(max_rounds):
        new = np.empty(J)
        for j in range(J):
            others = [i for i in range(J) if i != j]
            C = np.eye(Q) + np.tensordot(a2[others] * t[others], outer[others], axes=1)
            gain = float(np.real(b[j].conj() @ np.linalg.solve(C, b[j])))
            new[j] = prob.gamma_sens / (prob.gp * a2[j] * gain)
        settled = np.all(np.abs(new - t) <= rtol * np.abs(new))
        t = new
        if settled:
            break
        if np.any(t > 1e12):
            return np.full(J, np.inf)
    return t


def echo_shortfall(prob: SlotProblem, t: np.ndarray) -> float:
    """The smallest ratio over UEs of the upper bound on the UL SINR with the echo (step 3) to the UL floor.

    Below 1: some UE cannot meet the echo QoS (``ul_qos="echo"``) at sensing powers that meet
    the floors ``t``.  ``inf`` when the echo QoS is not the UL constraint (``ul_qos="clean"``).
    """
    if not prob.echo_qos:
        return np.inf
    if not np.all(np.isfinite(t)):
        return 0.0
    hu, b, a2 = prob.hu, prob.b, prob.alpha_s**2
    echo = np.tensordot(a2 * t, b[:, :, None] * b[:, None, :].conj(), axes=1)
    worst = np.inf
    for k in range(prob.K):
        others = [i for i in range(prob.K) if i != k]
        B = np.eye(prob.Q) + hu[others].T @ hu[others].conj() + echo
        worst = min(worst, float(np.real(hu[k].conj() @ np.linalg.solve(B, hu[k]))) / prob.gamma_ul)
    return worst


def echo_ceilings(prob: SlotProblem, t: np.ndarray) -> np.ndarray:
    """Upper bounds ``E_j`` on ``e_j = b_j^H S b_j`` (units of P_max) from the echo QoS, the other locations at their floors.

    For UE k and location j, with ``M = B_k + sum_{i != j} |alpha_i|^2 t_i b_i b_i^H``,
    ``A = hu^H M^{-1} hu``, ``c = |hu^H M^{-1} b_j|^2``, ``d = b_j^H M^{-1} b_j`` and ``x = |alpha_j|^2 e_j``:
    ``g_k = A - x c / (1 + x d) >= gamma_ul`` iff ``x (c - (A - gamma_ul) d) <= A - gamma_ul``.  ``E_j`` is the
    smallest such cap over the UEs (``inf`` without the echo QoS or where ``g_k`` never falls to the
    floor; ``-inf`` where it is below the floor at ``e_j = 0`` already).
    """
    J = prob.J
    if not prob.echo_qos:
        return np.full(J, np.inf)
    if not np.all(np.isfinite(t)):
        return np.full(J, -np.inf)
    hu, b, a2, gam = prob.hu, prob.b, prob.alpha_s**2, prob.gamma_ul
    caps = np.full(J, np.inf)
    for k in range(prob.K):
        others_k = [i for i in range(prob.K) if i != k]
        B = np.eye(prob.Q) + hu[others_k].T @ hu[others_k].conj()
        for j in range(J):
            M = B + sum(a2[i] * t[i] * np.outer(b[i], b[i].conj()) for i in range(J) if i != j)
            Mh, Mb = np.linalg.solve(M, hu[k]), np.linalg.solve(M, b[j])
            A = float(np.real(hu[k].conj() @ Mh))
            c = float(np.abs(b[j].conj() @ Mh) ** 2)
            d = float(np.real(b[j].conj() @ Mb))
            room = A - gam
            if room < 0:
                caps[j] = -np.inf
            elif c - room * d > 0:
                caps[j] = min(caps[j], room / (c - room * d) / a2[j])
    return caps


def _constraints(prob: SlotProblem, t: np.ndarray, caps=None):
    """The SDP's constraints ``<F_m, X> >= f_m`` by block: ``(F[m][block] (Q, Q) or None, f (M,))``.

    Blocks ``0..K-1`` are the W_k, ``K..K+J-1`` the R_j.  Rows: K DL constraints (12b), each divided
    by ``||hd_k||^2`` (the data span many decades), then J sensing floors, divided by ``||b_j||^2``,
    then one row ``-b_j^H S b_j >= -E_j`` per finite cap of ``caps`` (:func:`echo_ceilings`).
    """
    K, J = prob.K, prob.J
    caps = np.full(J, np.inf) if caps is None else np.asarray(caps, float)
    A = np.array([np.outer(h, h.conj()) / np.vdot(h, h).real for h in prob.hd])  # unit-trace hd_k hd_k^H
    Bn = np.array([np.outer(bj, bj.conj()) / np.vdot(bj, bj).real for bj in prob.b])
    F = [[None] * (K + J) for _ in range(K + J)]
    f = np.empty(K + J)
    for k in range(K):
        for blk in range(K + J):
            F[k][blk] = A[k] / prob.gamma_dl if blk == k else -A[k]
        f[k] = 1.0 / np.vdot(prob.hd[k], prob.hd[k]).real
    for j in range(J):
        for k in range(K):
            F[K + j][k] = Bn[j]
        F[K + j][K + j] = Bn[j]
        f[K + j] = t[j] / np.vdot(prob.b[j], prob.b[j]).real
    for j in np.flatnonzero(np.isfinite(caps)):
        F.append([-Bn[j]] * (K + J))
        f = np.append(f, -caps[j] / np.vdot(prob.b[j], prob.b[j]).real)
    return F, f


def _block_sums(F, lam, n_blocks: int, Q: int) -> list[np.ndarray]:
    """``L_b = sum_m lam_m F_m^(b)`` for every block b."""
    out = []
    for blk in range(n_blocks):
        L = np.zeros((Q, Q), complex)
        for m, row in enumerate(F):
            if row[blk] is not None:
                L = L + lam[m] * row[blk]
        out.append(L)
    return out


def verified_bound(prob: SlotProblem, t: np.ndarray, lam, caps=None) -> float:
    """A weak-duality lower bound on the least power (units of P_max) from any multipliers ``lam`` (one per row).

    With ``lam >= 0`` and ``sum_m lam_m F_m^(b) <= I`` in every block, every feasible X has
    ``sum tr X_b >= sum_m lam_m <F_m, X> >= sum_m lam_m f_m``.  ``lam`` is clipped at 0 and scaled
    by ``s = min(1, 1 / max_b lambda_max(L_b))`` (times ``1 - 1e-9`` for the eigenvalues' rounding),
    which makes it dual feasible, so the bound holds whatever solver produced ``lam``.
    """
    F, f = _constraints(prob, t, caps)
    lam = np.maximum(np.asarray(lam, float), 0.0)
    top = max(np.linalg.eigvalsh(0.5 * (L + L.conj().T))[-1] for L in _block_sums(F, lam, prob.K + prob.J, prob.Q))
    s = min(1.0, 1.0 / top) if top > 0 else 1.0
    return float(s * (1.0 - 1e-9) * (f @ lam))


def least_power_bound(prob: SlotProblem, t: np.ndarray, caps=None, cap: float = 10.0) -> tuple[float, str]:
    """Steps 2 and 4: the verified lower bound on the least power that meets (12b) and ``s_j >= t_j``, and the solver status.

    The dual SDP ``max f^T lam`` s.t. ``lam >= 0``, ``sum_m lam_m F_m^(b) <= I`` per block, is
    solved with its objective capped at ``cap`` (a bound above 1 is all a certificate needs, and
    the cap keeps an infeasible primal from making the dual unbounded).
    """
    import cvxpy as cp

    if not np.all(np.isfinite(t)):
        return np.inf, "sensing floors unbounded"
    if caps is not None and np.any(np.asarray(caps) < np.asarray(t)):
        return np.inf, "the echo QoS caps some b_j^H S b_j below its sensing floor"  # t_j <= s_j <= e_j <= E_j fails
    F, f = _constraints(prob, t, caps)
    K, J, Q = prob.K, prob.J, prob.Q
    lam = cp.Variable(len(F), nonneg=True)
    cons = [f @ lam <= cap]
    for blk in range(K + J):
        L = sum(lam[m] * row[blk] for m, row in enumerate(F) if row[blk] is not None)
        cons.append(np.eye(Q) - L >> 0)
    problem = cp.Problem(cp.Maximize(f @ lam), cons)
    try:
        with warnings.catch_warnings():  # "solution may be inaccurate": verified_bound does not trust it anyway
            warnings.simplefilter("ignore")
            problem.solve(solver=cp.CLARABEL)
    except cp.SolverError as err:
        return 0.0, f"solver error: {err}"
    if lam.value is None:
        return 0.0, str(problem.status)
    return verified_bound(prob, t, lam.value, caps), str(problem.status)


def certify(prob: SlotProblem) -> dict:
    """Steps 1-4 on one psi = 1 slot.

    Returns ``{"bound": least power / P_max (verified), "floors": the least power the sensing floors
    alone imply (``max_j t_j / ||b_j||^2``), "echo": echo_shortfall, "certified": bound > 1
    or echo < 1, "status": the dual SDP's status, "clutter_factor": the largest t_j over its
    no-clutter value, "certify_s": seconds}``.
    """
    if not prob.psi:
        raise ValueError("certify: psi must be 1 (with psi = 0 the DL least-power SOCP decides exactly)")
    t0 = time.perf_counter()
    t = sensing_floors(prob)
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    no_clutter = prob.gamma_sens / (prob.gp * prob.alpha_s**2 * nb)  # the floors with t = 0 (one round)
    echo = echo_shortfall(prob, t)
    # the floors alone: b_j^H S b_j <= ||b_j||^2 tr S, so tr S >= t_j / ||b_j||^2 (no SDP needed)
    floors = float(np.max(t / nb))
    bound, status = least_power_bound(prob, t, echo_ceilings(prob, t))
    return {"bound": bound, "floors": floors, "echo": echo, "certified": bool(bound > 1.0 or echo < 1.0), "status": status,
            "clutter_factor": float(np.max(t / no_clutter)), "certify_s": time.perf_counter() - t0}


def verdict(row: dict) -> str:
    return "solved" if row["fast"] is not None else "certified" if row["certified"] else "not found"


def run(paths) -> list[dict]:
    rows = []
    for path in paths:
        for r in json.loads(Path(path).read_text()):
            sc, q = scenario(r)
            out = certify(SlotProblem.at(sc, q, 1))
            rows.append({**r, "audit": Path(path).name, "fast_verdict": verdict(r),
                         **{f"relax_{k}": v for k, v in out.items()}})
            print(f"{Path(path).name} slot {r['index']}: fast {verdict(r)}, least power >= {out['bound']:.4f} P_max, "
                  f"UL echo bound / floor {out['echo']:.4f}",
                  flush=True)
    return rows


def report(rows: list[dict], argv_shown: str, seconds: float) -> list[str]:
    lines = ["# Certifying the \"not found\" psi = 1 slots: DL QoS, sensing floors with clutter, least power", "",
             f"`python benchmarks/certify_infeasible.py{argv_shown}` on {platform.machine()}, {cpu_model()}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {seconds:.0f} s.  The bound is a verified "
             "weak-duality lower bound on the least power (units of P_max) that meets every DL QoS floor (12b) and "
             "every location's sensing floor with the clutter of the others (module docstring); above 1, no beams "
             "meet (12b), (P1a) and (P1d) together (10.0000 is the SDP's cap: at least that).  The floors alone need "
             "``max_j t_j / ||b_j||^2`` (x P_max): ``b_j^H S b_j <= ||b_j||^2 tr S``, so above 1 they prove it without the SDP.  With `ul_qos=\"echo\"` the UL column bounds each UE's UL "
             "SINR with the echo at the sensing floors, over its floor (the smallest over UEs); below 1, the echo QoS "
             "cannot be met where (P1a) is.", ""]
    for audit in dict.fromkeys(r["audit"] for r in rows):
        sub = [r for r in rows if r["audit"] == audit]
        by = {v: [r for r in sub if r["fast_verdict"] == v] for v in ("solved", "certified", "not found")}
        lines += [f"## {audit}", "",
                  f"- slots fast solved (the control: the bound must be <= 1): {len(by['solved'])}; bound above 1 "
                  f"on {sum(r['relax_certified'] for r in by['solved'])} (each would be a bug)",
                  f"- slots fast certified infeasible: {len(by['certified'])}; this bound certifies "
                  f"{sum(r['relax_certified'] for r in by['certified'])} of them",
                  f"- slots fast left \"not found\": {len(by['not found'])}; this bound certifies "
                  f"{sum(r['relax_certified'] for r in by['not found'])} of them", "",
                  "| slot | ul_qos | thresholds dB | altitude m | fast | SLSQP best margin | largest clutter factor "
                  "| floors alone need (x P_max) | least power >= (x P_max) | best UL SINR with echo / floor <= | certified |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in sub:
            th = _thresholds(r)
            margin = "-" if r["slsqp_margin"] is None else f"{r['slsqp_margin']:.4f}"
            lines.append(f"| {r['index']} | {r['ul_qos']} | {th} | {r['altitude_m']:.0f} | {r['fast_verdict']} | {margin} | "
                         f"{r['relax_clutter_factor']:.3f} | {r['relax_floors']:.4f} | {r['relax_bound']:.4f} | "
                         f"{'-' if not np.isfinite(r['relax_echo']) else format(r['relax_echo'], '.4f')} | "
                         f"{'yes' if r['relax_certified'] else 'no'} |")
        lines.append("")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("audits", nargs="*", help="audit JSON files of audit_infeasible.py (default: both committed ones)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "certify_infeasible.md"))
    a = ap.parse_args(argv)
    paths = [Path(p) for p in a.audits] or list(AUDITS)
    t0 = time.perf_counter()
    rows = run(paths)
    shown = "".join(f" {p}" for p in a.audits) + ("" if a.out == ap.get_default("out") else f" --out {a.out}")
    write_report(Path(a.out), report(rows, shown, time.perf_counter() - t0), rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
