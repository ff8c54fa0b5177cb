"""``method="fast"``: the beamforming problem P1 of one slot by the fastest exact means found.

The same problem as the paper's Alg. 4, computed differently:

* the DL beams come from the uplink-downlink duality (:mod:`aisac_teach.dual`):
  a search over K dual powers, started from many points, replaces the SDPs of
  Alg. 2 and finds better local optima than the quadratic-transform ascent;
* V and U are set by their closed forms (:mod:`aisac_teach.receivers`), which
  solve P6 and P10 exactly instead of by SDR;
* with psi = 1 the quadratic transform of P5 in beamforming vectors polishes
  the beams, pricing the echo exactly: without binding QoS constraints its
  maximiser is closed form, ``w_k = (Phi + mu I)^{-1} beta_k`` with ``mu`` set by
  bisection on the power budget; when a QoS constraint binds, the same step is
  an SOCP compiled once (:mod:`aisac_teach.socp`);
* dedicated sensing beams R stay zero unless the sensing QoS needs them: they
  add DL interference and echo and carry no data, so with the sensing
  constraint slack the optimum has R = 0;
* when no candidate meets every QoS (e.g. ``ul_qos='echo'``), a phase-1 SOCP
  finds a feasible point and the constrained QT ascent climbs from it;
* every step is accepted only if the true objective does not decrease and all
  constraints still hold, so the objective is monotone.
"""

from __future__ import annotations

import time

import numpy as np

from .receivers import sensing_combiners, ul_combiners
from .slot import SlotProblem, VectorBeams
from .socp import get_wstep

__all__ = ["solve_fast", "phase_one", "fp_auxiliaries", "closed_form_wstep"]


class Log:
    """Diagnostics collected while solving."""

    def __init__(self):
        self.statuses: list[str] = []
        self.retries = 0
        self.solver_time_s = 0.0
        self.socp_solves = 0
        self.closed_form_steps = 0
        self.notes: list[str] = []


# ----------------------------------------------------------------------------
# receivers


def update_receivers(prob: SlotProblem, x: VectorBeams) -> VectorBeams:
    """Closed-form V (and U when psi = 1), keeping each UE's old combiner if it was better."""
    S_w = prob.transmit_cov_w(x)
    v_new = ul_combiners(prob.params, prob.ch, S_w, prob.psi)
    y = x.copy()
    y.v = v_new
    if prob.psi:
        W_sum = prob.params.pmax_w * np.einsum("ka,kb->ab", x.w, x.w.conj())
        R = prob.params.pmax_w * x.r[:, :, None] * x.r[:, None, :].conj()
        y.u = sensing_combiners(prob.params, prob.ch, W_sum, R, 1)
    old, new = prob.state(x), prob.state(y)
    # UE k's UL terms depend on v_k only: choose per UE (feasible first, then rate).
    a0, a1, a2 = prob.weights
    rate_old = a1 * np.log1p(old.sinr_ul_echo) + a2 * np.log1p(old.sinr_ul_clean)
    rate_new = a1 * np.log1p(new.sinr_ul_echo) + a2 * np.log1p(new.sinr_ul_clean)
    c_old = old.sinr_ul_echo if prob.echo_qos else old.sinr_ul_clean
    c_new = new.sinr_ul_echo if prob.echo_qos else new.sinr_ul_clean
    ok_old, ok_new = c_old >= prob.gamma_ul, c_new >= prob.gamma_ul
    take_new = np.where(ok_new == ok_old, np.where(ok_new, rate_new >= rate_old, c_new >= c_old), ok_new)
    y.v = np.where(take_new[:, None], v_new, x.v)
    return y


# ----------------------------------------------------------------------------
# the quadratic-transform W step


def fp_auxiliaries(prob: SlotProblem, x: VectorBeams):
    """LDT and QT auxiliaries at x (eqs. (15), (17)) and the resulting W-step data.

    Returns ``beta (K, Q)`` and ``Phi (Q, Q)`` of the surrogate
    ``sum_k 2 Re(beta_k^H w_k) - sum_k w_k^H Phi w_k - psi sum_j r_j^H Phi r_j``,
    which equals the W-dependent part of the objective at x and lies below it elsewhere.
    """
    a0, a1, _ = prob.weights
    st = prob.state(x)
    hd = prob.hd
    # DL: delta = SINR, y = sqrt(a0 (1 + delta)) hd^H w_k / D_k
    delta = st.sinr_dl
    hw = np.einsum("ka,ka->k", hd.conj(), x.w)
    g = np.abs(hd.conj() @ x.w.T) ** 2
    D = g.sum(axis=1) + 1.0
    if prob.psi:
        D = D + np.sum(np.abs(hd.conj() @ x.r.T) ** 2, axis=1)
    c = np.sqrt(a0 * (1.0 + delta))
    y = c * hw / D
    beta = (c * y)[:, None] * hd
    Phi = np.einsum("k,ka,kb->ab", np.abs(y) ** 2, hd, hd.conj())
    if prob.psi and a1 > 0:
        # UL with echo: ratio s / (s + c + e(S)); QT with constant numerator
        vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), prob.hu)) ** 2
        s = np.diag(vu)
        clean = vu.sum(axis=1) - s + np.sum(np.abs(x.v) ** 2, axis=1)
        m = prob.echo_weights(x.v)  # (K, J)
        bSb = np.einsum("ja,ab,jb->j", prob.b.conj(), prob.transmit_cov(x.w, x.r), prob.b).real
        echo = m @ bSb
        delta_u = s / (clean + echo)
        yu = np.sqrt(a1 * (1 + delta_u) * s) / (s + clean + echo)
        coeff = (yu**2) @ m  # weight of b_j b_j^H in Phi
        Phi = Phi + np.einsum("j,ja,jb->ab", coeff, prob.b, prob.b.conj())
    return beta, 0.5 * (Phi + Phi.conj().T)


def closed_form_wstep(beta, Phi, power=1.0):
    """Maximiser of ``sum_k 2 Re(beta_k^H w_k) - w_k^H Phi w_k`` under ``sum ||w_k||^2 <= power``.

    ``w_k = (Phi + mu I)^{-1} beta_k`` with the least ``mu >= 0`` that meets the budget
    (KKT of a concave quadratic over a ball; bisection on the monotone power(mu)).
    """
    lam, U = np.linalg.eigh(Phi)
    lam = lam.clip(min=0.0)
    z = U.conj().T @ beta.T  # (Q, K)
    zz = np.sum(np.abs(z) ** 2, axis=1)

    def p_of(mu):
        with np.errstate(divide="ignore"):
            return float(np.sum(zz / (lam + mu) ** 2))

    tiny = 1e-12 * max(lam.max(initial=0.0), 1e-300)
    if lam.min() > tiny and p_of(0.0) <= power:
        mu = 0.0
    else:
        lo, hi = 0.0, max(np.sqrt(zz.sum() / power), 1e-300)
        while p_of(hi) > power:
            hi *= 2.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if p_of(mid) > power:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-13 * hi:
                break
        mu = hi
    w = (U @ (z / (lam + mu)[:, None])).T
    return w


def _echo_F(prob: SlotProblem, x: VectorBeams):
    """F_k = diag(sqrt(m_kj)) b^H / sqrt(budget_k) for the echo QoS cones, or None if a budget is <= 0."""
    vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), prob.hu)) ** 2
    s = np.diag(vu)
    clean = vu.sum(axis=1) - s + np.sum(np.abs(x.v) ** 2, axis=1)
    budget = s / prob.gamma_ul - clean
    if np.any(budget <= 0):
        return None
    m = prob.echo_weights(x.v)
    return [np.sqrt(m[k] / budget[k])[:, None] * prob.b.conj() for k in range(prob.K)]


def _sensing_data(prob: SlotProblem, x: VectorBeams):
    """Linearised sensing constraints (12a) at x, each row scaled by its current numerator."""
    J, K = prob.J, prob.K
    ub = np.abs(x.u.conj() @ prob.b.T) ** 2  # |u_j^H b_i|^2
    C, Cr, N, const = [], [], [], np.zeros(J)
    for j in range(J):
        g = np.sqrt(prob.gp * ub[j, j]) * prob.alpha_s[j] * prob.b[j]
        gw = g.conj() @ x.w.T  # g^H w_k
        gr = g.conj() @ x.r[j]
        num0 = float(np.sum(np.abs(gw) ** 2) + np.abs(gr) ** 2)
        sc = 1.0 / max(num0, 1.0)
        C.append(sc * gw.conj()[:, None] * g.conj()[None, :])
        Cr.append(sc * np.conj(gr) * g.conj())
        n = prob.gamma_sens * ub[j] * prob.alpha_s**2
        n[j] = 0.0
        N.append(np.sqrt(sc * n)[:, None] * prob.b.conj())
        const[j] = sc * (-num0 - prob.gamma_sens)
    return C, Cr, N, const


def socp_wstep(prob: SlotProblem, x: VectorBeams, log: Log, mode="surrogate", sensing=False, echo=None):
    """One W (and R) step as an SOCP; returns ``(vectors, value)`` or None (log records the status).

    ``echo`` (default: the slot's reading) includes the echo QoS cones of (12c).
    """
    echo = prob.echo_qos if echo is None else echo
    F = _echo_F(prob, x) if echo else None
    if echo and F is None:
        log.notes.append("echo QoS budget <= 0: no transmit beam can meet (P1c) with these combiners")
        return None
    kw = {}
    if mode == "surrogate":
        beta, Phi = fp_auxiliaries(prob, x)
        ev, U = np.linalg.eigh(Phi)
        kw = dict(beta=beta, L=U * np.sqrt(ev.clip(min=0))[None, :])
    if sensing:
        kw["sensing_data"] = _sensing_data(prob, x)
    solver = get_wstep(prob.K, prob.Q, prob.J, prob.psi, mode, echo, sensing)
    w, r, status, value, t = solver.solve(prob, F=F, **kw)
    log.socp_solves += 1
    log.solver_time_s += t
    log.statuses.append(f"{mode}:{status}")
    if w is None:
        return None
    y = x.copy()
    y.w, y.r = w, r
    return y, value


# ----------------------------------------------------------------------------
# phase 1: a feasible start


def initial_beams(prob: SlotProblem, kind: str) -> VectorBeams:
    """Simple full-power starts: ``"rzf"`` (regularised zero forcing) or ``"mrt"``, equal power per UE."""
    hd = prob.hd
    if kind == "rzf":
        # columns of (H^H H + K I)^{-1} H^H, H with rows hd_k^H: MMSE regularisation K / (P / sigma^2), P = 1
        H = hd.conj()
        dirs = np.linalg.solve(H.conj().T @ H + prob.K * np.eye(prob.Q), H.conj().T).T
    else:
        dirs = hd.copy()
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    w = dirs * np.sqrt(1.0 / prob.K)
    v = prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True)
    u = prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True)
    x = VectorBeams(w=w, v=v, r=np.zeros((prob.J, prob.Q), complex), u=u)
    return x


def phase_one(prob: SlotProblem, log: Log):
    """A point meeting every QoS and the power budget: returns ``(VectorBeams or None, feasible)``.

    The least-power DL beams that meet (12b) come first (an SOCP); with
    psi = 0 or ``ul_qos='clean'`` the UL QoS depends on V alone and the closed-form
    combiners are the best any V can do.  ``ul_qos='echo'`` with psi = 1:
    alternate the least worst echo-to-budget ratio (an SOCP) with the closed-form
    combiners.  Sensing (psi = 1): the MVDR combiners give each location its best
    SINR; if (12a) still fails, a few linearised-sensing steps are tried (best
    effort: in this model the reflected DL beams alone exceed the sensing
    threshold by tens of dB).  When no feasible point is found, the last point
    is returned so that the caller can report which constraints fail.
    """
    x = initial_beams(prob, "mrt")
    res = socp_wstep(prob, x, log, mode="minpower", echo=False)
    if res is None:
        log.notes.append("phase 1: the DL QoS (12b) has no solution at any power")
        return None, False
    x = update_receivers(prob, res[0])
    power = float(np.sum(np.abs(x.w) ** 2))
    if power > 1.0 + 1e-9:
        log.notes.append(f"phase 1: the DL QoS (12b) needs {power:.4g} x P_max")
        return x, False
    if prob.echo_qos:
        for _ in range(8):
            if prob.state(x).feasible:
                break
            res = socp_wstep(prob, x, log, mode="minecho")
            if res is None:
                break
            x = update_receivers(prob, res[0])
    if prob.psi:
        for _ in range(5):
            if np.all(prob.state(x).slack[-prob.J:] >= -1e-7):
                break
            res = socp_wstep(prob, x, log, mode="surrogate", sensing=True)
            if res is None:
                break
            x = update_receivers(prob, res[0])
    return x, prob.state(x).feasible


# ----------------------------------------------------------------------------
# the ascent


def ascend(prob: SlotProblem, x: VectorBeams, log: Log, max_iter: int, tol: float, history: list, allow_socp=True):
    """Alternate closed-form receivers and QT W steps (Alg. 2's update) from a feasible x.

    Each step is the closed-form maximiser of the quadratic-transform surrogate
    when it meets every constraint; otherwise (``allow_socp``) the constrained
    surrogate step as an SOCP, else the ascent stops.  A step is kept only if the
    true objective does not decrease, so ``history`` (objective in nats) is monotone.
    """
    st = prob.state(x)
    obj = st.objective_nats
    history.append(obj)
    need_sensing = False
    for _ in range(max_iter):
        x_r = update_receivers(prob, x)
        beta, Phi = fp_auxiliaries(prob, x_r)
        cand = x_r.copy()
        cand.w = closed_form_wstep(beta, Phi, 1.0)
        cand.r = np.zeros_like(x_r.r)
        log.closed_form_steps += 1
        st_c = prob.state(cand)
        if not st_c.feasible:
            if not allow_socp:
                break
            need_sensing = need_sensing or bool(prob.psi and np.any(st_c.slack[-prob.J:] < 0))
            res = socp_wstep(prob, x_r, log, mode="surrogate", sensing=need_sensing)
            if res is None:
                log.retries += 1
                break
            cand = res[0]
            st_c = prob.state(cand)
        st_r = prob.state(x_r)
        base = st_r.objective_nats if st_r.feasible else obj
        if st_c.feasible and st_c.objective_nats >= base - 1e-12 * abs(base):
            x, new = cand, st_c.objective_nats
        elif st_r.feasible:
            x, new = x_r, st_r.objective_nats
        else:
            break
        history.append(new)
        done = new - obj <= tol * max(abs(obj), 1.0)
        obj = new
        if done:
            break
    return x


def solve_fast(prob: SlotProblem, rng=None, n_explore: int = 512, n_local: int = 24, polish_iter: int = 40,
               fallback_iter: int = 60, tol: float = 1e-7, warm_start=None):
    """The fast optimiser: dual-uplink search, closed-form receivers, echo-aware polish, SOCP fallback.

    1. :func:`aisac_teach.dual.search_dual` finds the best DL beams of the
       echo-free problem from many starts (exact structure for psi = 0).
    2. V, U by their closed forms; with psi = 1 the quadratic-transform ascent
       (closed-form steps, which price the echo exactly) polishes each of the best
       three candidates.
    3. If no candidate meets every QoS (e.g. ``ul_qos='echo'``), a phase-1 SOCP
       finds a feasible point and the constrained ascent (SOCP steps) climbs from it.

    ``warm_start`` (opt-in): dual powers (K,) or (n, K), e.g. ``result.dual_powers`` of a
    neighbouring cell, added to the starts of the dual search (the cold starts stay).

    Returns ``(VectorBeams or None, history (objective in nats), Log, closest)``; when
    no feasible point was found, ``closest`` is the last point tried (for reporting
    which constraints fail).
    """
    from .dual import search_dual

    log = Log()
    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    base = update_receivers(prob, initial_beams(prob, "rzf"))
    found = search_dual(prob, rng, n_explore, n_local, warm_start=warm_start)
    best, best_hist, seen = None, [], []
    log.dual_powers = None
    for value, w, t_dual in found:
        if any(abs(value - s) <= 1e-6 * abs(value) for s in seen):
            continue
        seen.append(value)
        if len(seen) > (3 if prob.psi else 1):
            break
        x = base.copy()
        x.w, x.r = w, np.zeros_like(base.r)
        x = update_receivers(prob, x)
        hist = [prob.state(x).objective_nats]
        if prob.psi and prob.state(x).feasible:
            hist = []
            x = ascend(prob, x, log, polish_iter, tol, hist, allow_socp=False)
        st = prob.state(x)
        if st.feasible and (best is None or st.objective_nats > prob.state(best).objective_nats):
            best, best_hist = x, hist
            log.dual_powers = np.exp(t_dual - t_dual.max()) / np.exp(t_dual - t_dual.max()).sum()
    if log.dual_powers is None and found:  # no feasible candidate: still the DL optimum's dual powers
        t_dual = found[0][2]
        log.dual_powers = np.exp(t_dual - t_dual.max()) / np.exp(t_dual - t_dual.max()).sum()
    closest = None
    if best is None and not prob.psi and found:
        # psi = 0: the candidates meet (12b) and the budget, so (P1c) failed; the echo-free UL SINR
        # depends on the combiners alone and the MVDR ones maximise it for every UE: no beams can
        # meet it, and phase 1 (SOCPs) would only spend time finding that out.
        log.notes.append("psi = 0: the UL QoS (P1c) fails with the MVDR combiners, which maximise every "
                         "UL SINR: no beams meet it")
        closest = base.copy()
        closest.w = found[0][1]
        closest = update_receivers(prob, closest)
    elif best is None:
        log.notes.append("no dual-search candidate met every QoS: phase 1 and the constrained ascent")
        x0, ok = phase_one(prob, log)
        if ok:
            hist = []
            best = ascend(prob, x0, log, fallback_iter, tol, hist, allow_socp=True)
            best_hist = hist
        else:
            closest = x0
            if closest is None and found:
                closest = base.copy()
                closest.w = found[0][1]
                closest = update_receivers(prob, closest)
            elif closest is None:
                closest = base
    log.wall_time_s = time.perf_counter() - t0
    return best, best_hist, log, closest
