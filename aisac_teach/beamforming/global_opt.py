"""``method="global"``: the certified per-slot optimum for psi = 0, and a certified bound for psi = 1.

With psi = 0 no echo overlaps the uplink, so the UL terms of problem P1 (eq. (11))
depend on the UL combiners alone: the MVDR combiners maximise every UL SINR at
once (:func:`aisac_teach.beamforming.receivers.ul_combiners`), the UL rates are fixed by the
geometry and (P1c) either holds for them or for no V at all.  What remains is the
DL weighted sum rate under the DL floors (P1b) and the sum-power budget (P1d):

    max_W  a_DL sum_k log(1 + SINR_k^DL(W))   s.t.  SINR_k^DL >= gamma_min,  sum_k tr(W_k) <= P_max.

By the uplink-downlink duality (Schubert and Boche 2004) its SINR tuples are those of
the dual uplink with powers lam on the simplex and MMSE receivers, whose SINRs
increase in the own power and decrease in every other: a *mixed monotonic* program
(Matthiesen et al. 2020), a relative of Tuy's monotonic optimisation (Tuy 2000)
and of the branch-reduce-and-bound of Bjornson, Zheng, Bengtsson and Ottersten
(2012).  :func:`solve_global` solves it by branch and bound over boxes of dual
powers with closed-form bounds.  The QoS feasibility is decided exactly
(:func:`dl_min_power`, :func:`dl_qos_feasible`):

* for fixed SINR targets gamma, the least DL sum power equals that of the dual
  uplink with MMSE receivers (Schubert and Boche 2004).  Its power vector is the
  least fixed point of the standard interference function
  ``T_k(lam) = gamma_k / (h_k^H (I + sum_{i != k} lam_i h_i h_i^H)^{-1} h_k)``
  (Yates 1995; Rashid-Farrokhi, Liu and Tassiulas 1998), in units where the noise
  is 1 and P_max is 1 (:class:`aisac_teach.beamforming.SlotProblem`);
* *infeasible* is certified by any ``lam >= 0`` with ``lam <= T(lam)`` and
  ``sum lam > 1``: then ``lam`` is feasible for the Lagrange dual of the (tight)
  SDP relaxation of the min-power problem, so ``P_min(gamma) >= sum lam > P_max``;
* *feasible* is certified by beams: MMSE directions and the DL powers from the
  K x K linear system (:func:`aisac_teach.beamforming.dual.dl_powers`) that meet every target
  with total power <= P_max.

The optimum's upper bound is the largest objective over the boxes still open,
so ``upper_bound - throughput`` is a certificate, not an estimate.

References
----------
H. Tuy, "Monotonic optimization: problems and solution approaches", SIAM J. Optim. 11 (2000).
H. Tuy, F. Al-Khayyal, P. Thach, "Monotonic optimization: branch and cut methods", in
  Essays and Surveys in Global Optimization, Springer, 2005.
E. Bjornson, G. Zheng, M. Bengtsson, B. Ottersten, "Robust monotonic optimization framework
  for multicell MISO systems", IEEE Trans. Signal Process. 60(5), 2012.
M. Schubert, H. Boche, "Solution of the multiuser downlink beamforming problem with
  individual SINR constraints", IEEE Trans. Veh. Technol. 53(1), 2004.
R. D. Yates, "A framework for uplink power control in cellular radio systems", IEEE JSAC 13(7), 1995.
B. Matthiesen, C. Hellings, E. A. Jorswieck, W. Utschick, "Mixed monotonic programming for fast
  global optimization", IEEE Trans. Signal Process. 68, 2020.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .problem import SlotProblem, VectorBeams
from .qos import (  # noqa: F401  (MinPower, dl_min_power, dl_qos_feasible: re-exported for readers of this module)
    MinPower, _assemble, _dl_powers_batched, _ul_part, dl_min_power, dl_qos_feasible,
)
from .result import MethodOutput
from .steps import Log, initial_beams

__all__ = [
    "MinPower",
    "dl_min_power",
    "dl_qos_feasible",
    "GlobalResult",
    "solve_global",
    "psi1_upper_bound",
    "check_options",
    "MAX_K",
]

#: Largest K accepted by ``method="global"`` (BRB's box count grows exponentially in K).
MAX_K = 6



# ----------------------------------------------------------------------------
# branch-reduce-and-bound over the DL rate region


@dataclass
class GlobalResult:
    """Outcome of :func:`solve_global` in the scaled units of :class:`SlotProblem` (nats)."""

    x: VectorBeams | None
    lower_nats: float  # objective of x (DL weighted sum rate + fixed UL part)
    upper_nats: float  # certified bound on the slot objective
    boxes: int  # boxes branched
    tests: int  # boxes bounded (two children per branched box)
    converged: bool
    notes: list = field(default_factory=list)
    ul_feasible: bool = True
    dl_feasible: bool = True


def _dual_gains(hd, lam):
    """``s_k(lam_{-k}) = h_k^H (I + sum_{i != k} lam_i h_i h_i^H)^{-1} h_k`` for rows of lam (B, K).

    By the push-through identity ``H^* (I + H^T Lam H^*)^{-1} H^T = (I + G Lam)^{-1} G`` with the
    K x K Gram matrix ``G = H^* H^T``, so a K x K solve replaces a Q x Q one; then
    ``s_k = q_k / (1 - lam_k q_k)`` (matrix inversion lemma) with ``q_k = [(I + G Lam)^{-1} G]_kk``.
    """
    G = hd.conj() @ hd.T
    K = G.shape[0]
    M = np.eye(K) + G[None] * lam[:, None, :]
    q = np.einsum("bkk->bk", np.linalg.solve(M, np.broadcast_to(G, M.shape))).real
    return q / np.clip(1.0 - lam * q, 1e-300, None)


def check_options(prob: SlotProblem, tol, time_limit_s, max_boxes) -> None:
    """ValueError naming the field for a slot or an option that :func:`solve_global` cannot take."""
    if prob.psi != 0:
        raise ValueError(f"solve_global certifies psi = 0 slots only, got psi = {prob.psi}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ValueError(f"tol must be a relative gap in (0, 1), got {tol!r}")
    if prob.K > MAX_K:
        raise ValueError(f"method='global' supports K <= {MAX_K} UEs, got K = {prob.K}")
    if isinstance(time_limit_s, bool) or not isinstance(time_limit_s, (int, float)) or not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be > 0 seconds, got {time_limit_s!r}")
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, (int, np.integer)) or max_boxes < 1:
        raise ValueError(f"max_boxes must be an integer >= 1, got {max_boxes!r}")


def solve_global(prob: SlotProblem, tol: float = 1e-3, max_boxes: int = 3_000_000, time_limit_s: float = 600.0,
                 batch: int = 1024, seed_w=None) -> GlobalResult:
    """Certified optimum of one psi = 0 slot by mixed-monotonic branch and bound over the dual-uplink powers.

    By the uplink-downlink duality (Schubert and Boche 2004) the DL SINR tuples
    reachable with sum power <= P_max are those of the dual uplink with powers lam on
    the simplex and MMSE receivers, ``gamma_k(lam) = lam_k s_k(lam_{-k})``,
    ``s_k = h_k^H (I + sum_{i != k} lam_i h_i h_i^H)^{-1} h_k``.  So the DL problem is

        max_lam  a_DL sum_k log(1 + gamma_k(lam))  s.t.  gamma_k(lam) >= gamma_min (P1b),  sum lam <= 1 (P1d),

    and ``gamma_k`` is increasing in ``lam_k`` and decreasing in every other
    ``lam_i``: a *mixed monotonic* program (Matthiesen, Hellings, Jorswieck and
    Utschick 2020; Tuy's monotonic optimisation).  Over a box ``[l, u]`` of powers,

        gamma_k(lam) <= min(u_k, 1 - sum_{i != k} l_i) s_k(l_{-k}),

    which bounds the objective from above and proves a box infeasible when a floor
    fails at that bound, in closed form (one 12 x 12 solve per box).  Branch and bound
    over boxes in ``log lam`` (``lam_k >= gamma_min / ||hd_k||^2`` is necessary):
    each round halves the ``batch`` boxes of largest bound along their widest edge,
    bounds the children, evaluates each child's centre (scaled onto the simplex:
    more power never lowers an SINR) as a candidate, and drops every box whose bound
    cannot beat the incumbent or that touches no point of the simplex.  The largest
    open bound is a certified upper bound on the optimum.

    Stops when ``(upper - lower) / upper <= tol`` on the *slot* objective (DL plus
    the fixed UL part), or at ``max_boxes`` / ``time_limit_s`` (``converged=False``,
    with the certified gap reached so far).

    Parameters
    ----------
    prob : SlotProblem with psi = 0 and K <= MAX_K.
    tol : relative gap on the slot throughput, in (0, 1).
    seed_w : optional (K, Q) DL beams (scaled units); if they meet (P1b) and (P1d) their
        value starts the incumbent (e.g. the ``"fast"`` method's beams).

    References
    ----------
    B. Matthiesen, C. Hellings, E. A. Jorswieck, W. Utschick, "Mixed monotonic programming
    for fast global optimization", IEEE Trans. Signal Process. 68, 2020.
    """
    check_options(prob, tol, time_limit_s, max_boxes)
    t0 = time.perf_counter()
    K, hd, gm = prob.K, prob.hd, prob.gamma_dl
    c = float(prob.weights[0])  # a_DL: weight of each DL log (nats)
    v, sinr_ul, ul_nats = _ul_part(prob)
    notes: list[str] = []
    ul_ok = bool(np.all(sinr_ul >= prob.gamma_ul * (1 - 1e-9)))
    if not ul_ok:
        notes.append("(P1c) the MVDR combiners maximise every UL SINR and miss the UL floor: infeasible (certified)")
    ok, cert = dl_qos_feasible(prob)
    if not ok:
        notes.append(f"(P1b) the DL floors need more than P_max: certified by dual-uplink powers summing to "
                     f"{np.sum(cert):.6g} x P_max (Yates' test)")
        return GlobalResult(None, -np.inf, -np.inf, 0, 1, True, notes, ul_ok, False)

    best = {"val": -np.inf, "lam": None, "w": None}

    def value(lam):
        g = lam * _dual_gains(hd, lam)
        feas = np.all(g >= gm * (1 + 1e-9), axis=1)
        return np.where(feas, c * np.sum(np.log1p(g), axis=1), -np.inf)

    def offer_lam(lam):
        vals = value(lam)
        i = int(np.argmax(vals))
        if vals[i] > best["val"]:
            best.update(val=float(vals[i]), lam=lam[i].copy(), w=None)

    # incumbents: the seed, else the certified floor point (every UE at its floor)
    w_floor = cert
    if seed_w is not None:
        x_seed = _assemble(prob, np.asarray(seed_w, complex), v)
        st = prob.state(x_seed)
        if np.all(st.sinr_dl >= gm * (1 - 1e-9)) and st.power <= 1 + 1e-9:
            best.update(val=c * float(np.sum(np.log1p(st.sinr_dl))) * (1 - 1e-12), lam=None, w=x_seed.w)
    if best["w"] is None:
        best.update(val=c * K * float(np.log1p(gm)), lam=None, w=w_floor)

    hn = np.sum(np.abs(hd) ** 2, axis=1)
    lo0 = np.log(gm / hn)  # lam_k >= gamma_min / ||hd_k||^2
    L = lo0[None].copy()
    U = np.zeros((1, K))

    def bound(Lb, Ub):
        el, eu = np.exp(Lb), np.exp(Ub)
        # the optimum uses the whole budget (more power raises every gamma_k), so only points of
        # the box on the simplex matter: there lam_k = 1 - sum_{i != k} lam_i >= 1 - sum_{i != k} u_i
        el = np.maximum(el, 1.0 - (eu.sum(axis=1, keepdims=True) - eu))
        cap = np.minimum(eu, 1.0 - (el.sum(axis=1, keepdims=True) - el))
        # 1e-7: a margin far above the rounding of the K x K solves (~1e-9 relative at SNRs of 1e6)
        s = _dual_gains(hd, el) * (1 + 1e-7)
        g_up = np.where(cap > 0, cap, 0.0) * s
        infeasible = np.any(g_up < gm * (1 - 1e-9), axis=1) | (el.sum(axis=1) > 1.0) | (eu.sum(axis=1) < 1.0)
        return np.where(infeasible, -np.inf, c * np.sum(np.log1p(g_up), axis=1))

    ub = bound(L, U)
    branched = 0
    converged = False
    total = lambda dl: dl + ul_nats  # noqa: E731
    while True:
        keep = ub > best["val"]
        L, U, ub = L[keep], U[keep], ub[keep]
        top = float(ub.max()) if ub.size else best["val"]
        top = max(top, best["val"])
        if ub.size == 0 or total(top) - total(best["val"]) <= tol * abs(total(top)):
            converged = True
            break
        if branched >= max_boxes or time.perf_counter() - t0 > time_limit_s:
            notes.append(f"stopped after {branched} boxes, {time.perf_counter() - t0:.0f} s, before the gap reached tol")
            break
        m = min(batch, ub.size)
        sel = np.argpartition(-ub, m - 1)[:m] if ub.size > m else np.arange(ub.size)
        rest = np.ones(ub.size, bool)
        rest[sel] = False
        Ls, Us = L[sel], U[sel]
        k = np.argmax(Us - Ls, axis=1)
        mid = 0.5 * (Ls[np.arange(m), k] + Us[np.arange(m), k])
        L1, U1 = Ls.copy(), Us.copy()
        U1[np.arange(m), k] = mid
        L2, U2 = Ls.copy(), Us.copy()
        L2[np.arange(m), k] = mid
        CL, CU = np.concatenate([L1, L2]), np.concatenate([U1, U2])
        cub = bound(CL, CU)
        live = np.isfinite(cub)
        if np.any(live):
            centre = np.exp(0.5 * (CL[live] + CU[live]))
            offer_lam(centre / centre.sum(axis=1, keepdims=True))
        branched += m
        L = np.concatenate([L[rest], CL[live]])
        U = np.concatenate([U[rest], CU[live]])
        ub = np.concatenate([ub[rest], cub[live]])
    if best["lam"] is not None:
        lam = best["lam"]
        g, Ud = _interference_dirs(hd, lam)
        p = _dl_powers_batched(hd, Ud[None], g[None])[0][0]
        w = np.sqrt(np.clip(p, 0, None))[:, None] * Ud
        w = w * min(1.0, 1.0 / np.sqrt(max(float(np.sum(np.abs(w) ** 2)), 1e-300)))
    else:
        w = best["w"]
    x = _assemble(prob, w, v)
    lower = prob.state(x).objective_nats
    upper = max(total(top), lower)
    return GlobalResult(x, lower, upper, branched, branched * 2, converged, notes, ul_ok, True)


def _interference_dirs(hd, lam):
    """Dual-uplink SINRs and unit MMSE directions for one power vector ``lam`` (K,)."""
    Q = hd.shape[1]
    A = np.eye(Q) + np.einsum("k,ka,kc->ac", lam, hd, hd.conj())
    X = np.linalg.solve(A, hd.T)
    q = np.einsum("ka,ak->k", hd.conj(), X).real
    lq = np.clip(lam * q, 0, 1 - 1e-16)
    return lq / (1 - lq), (X / np.linalg.norm(X, axis=0, keepdims=True)).T


def psi1_upper_bound(prob1: SlotProblem, global0: GlobalResult | None = None, tol: float = 1e-3) -> float:
    """A certified upper bound (nats) on the psi = 1 slot objective.

    With psi = 1 the DL beams share the budget with R (P1d) and suffer R's
    interference, so the DL SINR tuples of psi = 1 form a subset of those of
    psi = 0 under the same floors; and each UL SINR, echo-overlapped or not, is at
    most the echo-free MVDR SINR.  Hence

        objective_1 <= a_DL max_W sum_k log(1 + SINR_k^DL) + (a_UL1 + a_UL2) sum_k log(1 + SINR_k^MVDR),

    the first term certified from above by the psi = 0 BRB (its upper bound on the DL
    part).  The bound ignores the echo and the sensing QoS, so it is loose exactly by
    what sensing costs the uplink.
    """
    prob0 = SlotProblem(prob1.params, prob1.ch, 0)
    g = solve_global(prob0, tol=tol) if global0 is None else global0
    _, sinr_ul, ul0_nats = _ul_part(prob0)
    dl_ub = g.upper_nats - ul0_nats  # the DL part of the psi = 0 bound
    a0_1, a1_1, a2_1 = prob1.weights
    a0_0 = prob0.weights[0]
    return float(dl_ub * a0_1 / a0_0 + np.sum((a1_1 + a2_1) * np.log1p(sinr_ul)))


# ----------------------------------------------------------------------------
# the registered methods' glue: METHODS["global"] and the exact psi = 0 rescue


def solve_certified(prob: SlotProblem, *, rng=None, tol: float = 1e-3, time_limit_s: float = 600.0,
                    max_boxes: int = 3_000_000) -> MethodOutput:
    """``method="global"`` (psi = 0): the fast method's beams seed :func:`solve_global`.

    Returns a :class:`MethodOutput` whose ``upper_bound_nats`` is the certified bound, so
    :func:`aisac_teach.optimize_beamforming` reports ``upper_bound`` and ``gap``.  When ``time_limit_s``
    or ``max_boxes`` stops the search first, ``gap`` is what was certified so far and a note says so.
    """
    from .fast import solve_fast

    if prob.psi != 0:
        raise ValueError("method='global' certifies psi = 0 slots only (psi = 1: see global_opt.psi1_upper_bound)")
    check_options(prob, tol, time_limit_s, max_boxes)
    fast = solve_fast(prob, rng=np.random.default_rng(0) if rng is None else rng)
    g = solve_global(prob, tol=tol, time_limit_s=time_limit_s, max_boxes=max_boxes,
                     seed_w=None if fast.x is None else fast.x.w)
    log = Log()
    log.notes.extend(g.notes)
    log.notes.append(f"branch and bound: {g.boxes} boxes branched, converged={g.converged}")
    recovery = "none needed: beams from the dual-uplink powers (duality)"
    if g.x is None or not g.ul_feasible:
        closest = g.x if g.x is not None else initial_beams(prob, "rzf")
        failed = [n for n in g.notes if n.startswith("(P1")] or ["(P1b) infeasible"]
        log.notes[:0] = failed
        return MethodOutput(x=None, log=log, closest=closest, recovery=recovery, certified_infeasible=True)
    return MethodOutput(x=g.x, history_nats=[g.lower_nats], log=log, recovery=recovery,
                        upper_bound_nats=g.upper_nats)
