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
* the sensing QoS (P1a) is a constraint, never slack hoped for: with the
  combiners U fixed it reads ``G_p a_jj s_j >= gamma (sum_{i != j} a_ji s_i + 1)``
  with ``s_i = b_i^H S b_i``, a ratio of quadratic forms in the beams.  Every SOCP
  step keeps it through its tangent (a global lower bound of the convex ``s_j``),
  so a feasible point stays feasible; dedicated sensing beams R enter the SOCP
  steps and stay zero where steering the DL beams is cheaper (they carry no data
  and add DL interference and echo);
* when no candidate meets every QoS (the DL-optimal beams under-sense with
  ``sensing_model='radar'``, or null the sensing directions to kill the echo with
  ``ul_qos='echo'``), phase 1 (:func:`phase_one`) first tests what can be
  certified (least DL power > P_max, the MVDR UL combiners below the floor, the
  sensing bound with every watt on one direction), then restores feasibility by a
  convex-concave sequence of phase-1 SOCPs (:func:`restore_feasibility`), and the
  constrained QT ascent climbs from the point it finds.  An infeasible slot says
  whether that is proven (``Log.certified``) or only "not found";
* every step is accepted only if the true objective does not decrease and all
  constraints still hold, so the objective is monotone.
"""

from __future__ import annotations

import time

import numpy as np

from .receivers import sensing_combiners, ul_combiners
from .slot import SlotProblem, VectorBeams
from .socp import get_wstep

__all__ = ["solve_fast", "phase_one", "restore_feasibility", "sensing_bound_certificate", "fp_auxiliaries",
           "closed_form_wstep"]


class Log:
    """Diagnostics collected while solving."""

    def __init__(self):
        self.statuses: list[str] = []
        self.retries = 0
        self.solver_time_s = 0.0
        self.socp_solves = 0
        self.closed_form_steps = 0
        self.notes: list[str] = []
        self.blocked = False  # the last closed-form ascent stopped at a constraint
        # set when no feasible point is returned: True = proven infeasible, False = not found
        self.certified: bool | None = None
        self.certificate = ""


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


def _sensing_data(prob: SlotProblem, x: VectorBeams, point: VectorBeams | None = None):
    """Linearised sensing constraints (12a) with x's combiners U, each row scaled by its numerator.

    With U fixed, SINR_j >= gamma is ``G_p a_jj s_j >= gamma (sum_{i != j} a_ji s_i + ||u_j||^2)``
    with ``s_i = sum_k |b_i^H w_k|^2 + |b_i^H r_i|^2`` convex quadratics: the right side is
    convex, the left is replaced by its tangent at ``point`` (default x), a global lower
    bound, so the constraint becomes convex and any point meeting it meets (12a).
    """
    point = x if point is None else point
    J, K = prob.J, prob.K
    ub = np.abs(x.u.conj() @ prob.b.T) ** 2  # |u_j^H b_i|^2
    un = np.sum(np.abs(x.u) ** 2, axis=1)
    C, Cr, N, const = [], [], [], np.zeros(J)
    for j in range(J):
        g = np.sqrt(prob.gp * ub[j, j]) * prob.alpha_s[j] * prob.b[j]
        gw = g.conj() @ point.w.T  # g^H w_k at the linearisation point
        gr = g.conj() @ point.r[j]
        num0 = float(np.sum(np.abs(gw) ** 2) + np.abs(gr) ** 2)
        sc = 1.0 / max(num0, 1.0)
        C.append(sc * gw.conj()[:, None] * g.conj()[None, :])
        Cr.append(sc * np.conj(gr) * g.conj())
        n = prob.gamma_sens * ub[j] * prob.alpha_s**2
        n[j] = 0.0
        N.append(np.sqrt(sc * n)[:, None] * prob.b.conj())
        const[j] = sc * (-num0 - prob.gamma_sens * un[j])
    return C, Cr, N, const


def socp_wstep(prob: SlotProblem, x: VectorBeams, log: Log, mode="surrogate", sensing=False, echo=None,
               point: VectorBeams | None = None):
    """One W (and R) step as an SOCP; returns ``(vectors, value)`` or None (log records the status).

    ``echo`` (default: the slot's reading) includes the echo QoS cones of (12c);
    ``point`` is where the sensing constraints are linearised (default x).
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
        kw["sensing_data"] = _sensing_data(prob, x, point)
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


def sensing_bound_certificate(prob: SlotProblem) -> list[str]:
    """Locations whose sensing SINR cannot reach the threshold with any beams: a certificate.

    For any unit combiner and transmit covariance of trace <= P_max,
    ``SINR_j <= G_p |alpha_j|^2 |u_j^H b_j|^2 b_j^H S b_j / sigma^2 <= G_p |alpha_j|^2 ||b_j||^4 P_max / sigma^2``
    (clutter only lowers it, eq. (9)).  Returns one line per location where this
    bound is below gamma_th^Sens (empty when psi = 0).
    """
    if not prob.psi:
        return []
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    bound = prob.gp * prob.alpha_s**2 * nb**2
    return [f"(P1a) sensing SINR of location {j} is at most {10 * np.log10(bound[j]):.2f} dB with every watt "
            f"on its direction, < {10 * np.log10(prob.gamma_sens):.2f} dB"
            for j in np.flatnonzero(bound < prob.gamma_sens)]


_JOINT_SDP: dict = {}


def joint_sensing_certificate(prob: SlotProblem, log: Log) -> str:
    """Certify that no beams give every location its sensing SINR at once (empty string if not proven).

    Relaxation: drop the clutter and let every combiner match its own direction, so
    ``SINR_j <= G_p |alpha_j|^2 ||b_j||^2 b_j^H S b_j / sigma^2``; drop rank and the DL
    QoS.  If no PSD ``S`` with ``tr S <= P_max`` meets all J of these linear
    constraints (an SDP), no beams meet (P1a) at this position: a certificate
    stronger than :func:`sensing_bound_certificate`, which treats each location alone.
    """
    import cvxpy as cp

    from .bf_paper import _herm, _solve

    Q, J = prob.Q, prob.J
    if (Q, J) not in _JOINT_SDP:
        S = cp.Variable((Q, Q), hermitian=True)
        Bs = [cp.Parameter((Q, Q), hermitian=True) for _ in range(J)]
        t = cp.Parameter(J, nonneg=True)
        margin = cp.Variable()
        cons = [S >> 0, cp.real(cp.trace(S)) <= 1.0]
        cons += [cp.real(cp.trace(Bs[j] @ S)) >= t[j] * (1 + margin) for j in range(J)]
        _JOINT_SDP[(Q, J)] = (cp.Problem(cp.Maximize(margin), cons + [margin <= 1.0]), Bs, t)
    problem, Bs, t = _JOINT_SDP[(Q, J)]
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    for j in range(J):
        bj = prob.b[j] / np.sqrt(nb[j])
        Bs[j].value = _herm(np.outer(bj, bj.conj()))
    # needed b_j^H S b_j / ||b_j||^2 (units of P_max): gamma / (G_p alpha_s^2 ||b_j||^4)
    t.value = prob.gamma_sens / (prob.gp * prob.alpha_s**2 * nb**2)
    if not _solve(problem, log, "sensing-certificate"):
        return ""
    if problem.value is not None and problem.value < -1e-6:
        return (f"no transmit covariance within P_max gives all {J} locations their sensing SINR even without "
                f"clutter and the DL QoS (relaxation SDP: every location at most {100 * (1 + problem.value):.1f} % "
                f"of what it needs)")
    return ""


def _sensing_point(prob: SlotProblem, x: VectorBeams) -> VectorBeams:
    """Where to linearise (12a) so that a point with too little sensing power can gain it.

    The tangent of ``s_j`` at x is flat where x sends nothing towards b_j (e.g. DL beams
    that null the sensing directions), and the linearised constraint then has no
    solution.  Each short location j gets, on top of x's r_j, a dedicated beam along
    b_j that carries the missing ``s_j`` (from its SINR deficit with x's combiners): the
    tangent is a lower bound at any point, and near the new optimum it is tight.
    """
    st = prob.state(x)
    y = x.copy()
    gap = prob.gamma_sens / np.maximum(st.sinr_sens, 1e-300)
    ub = np.abs(x.u.conj() @ prob.b.T) ** 2
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    for j in np.flatnonzero(gap > 1.0):
        s_now = float(np.sum(np.abs(prob.b[j].conj() @ x.w.T) ** 2) + np.abs(prob.b[j].conj() @ x.r[j]) ** 2)
        # s_j needed with the clutter fixed: G_p a_jj s_j = gamma (clutter + ||u||^2)
        clutter = sum(ub[j, i] * prob.alpha_s[i] ** 2 * float(np.sum(np.abs(prob.b[i].conj() @ x.w.T) ** 2)
                                                          + np.abs(prob.b[i].conj() @ x.r[i]) ** 2)
                      for i in range(prob.J) if i != j)
        need = prob.gamma_sens * (clutter + np.sum(np.abs(x.u[j]) ** 2)) / max(prob.gp * ub[j, j] * prob.alpha_s[j] ** 2, 1e-300)
        extra = max(need - s_now, 0.0) * 1.05 + 1e-12
        phase = np.exp(1j * np.angle(prob.b[j].conj() @ x.r[j])) if np.abs(x.r[j]).sum() > 0 else 1.0
        y.r[j] = x.r[j] + np.sqrt(extra) / nb[j] * prob.b[j] * phase
    return y


def _clean_combiners(prob: SlotProblem, x: VectorBeams) -> VectorBeams:
    """x with the echo-free MVDR combiners (the largest echo-free UL SINR each v_k can give)."""
    from .receivers import mvdr, ul_interference_covariances

    B_clean, _ = ul_interference_covariances(prob.params, prob.ch, prob.transmit_cov_w(x), 0)
    y = x.copy()
    y.v = mvdr(B_clean, prob.ch.h)
    return y


def restore_feasibility(prob: SlotProblem, x: VectorBeams, log: Log, max_iter: int = 12):
    """Phase 1 for psi = 1: from x (DL QoS and power met) to a point meeting every constraint.

    A convex-concave procedure: each iteration solves the ``"phase1"`` SOCP, which
    keeps the DL QoS (12b) and power (12d) exact and minimises the violation of the
    echo QoS (12c) (exact for fixed V) and of the sensing QoS (12a) linearised at
    :func:`_sensing_point` (an inner approximation for fixed U), then sets V and U by
    their closed forms.  Optimum 0 gives a feasible point.  Returns
    ``(x, feasible)``; a positive optimum proves nothing (the approximation is an
    inner one), so a failure here is "not found", never a certificate.
    """
    best_value = np.inf
    for it in range(max_iter):
        if prob.state(x).feasible:
            return x, True
        echo = prob.echo_qos
        if echo and _echo_F(prob, x) is None:
            x = _clean_combiners(prob, x)  # every UE's echo budget > 0 iff its echo-free QoS holds
        sensing = bool(np.any(prob.state(x).slack[-prob.J:] < 0))
        if not sensing and not (echo and np.any(prob.state(x).sinr_ul_echo < prob.gamma_ul)):
            # only the V choice is off: closed-form receivers already say what they can
            return x, prob.state(x).feasible
        point = _sensing_point(prob, x) if sensing else x
        res = socp_wstep(prob, x, log, mode="phase1", sensing=sensing, echo=echo, point=point)
        if res is None:
            log.notes.append(f"phase 1 (psi = 1): the SOCP failed at iteration {it}")
            return x, False
        y, value = res
        y = update_receivers(prob, y)
        x = y
        if prob.state(x).feasible:
            return x, True
        if value > best_value * (1.0 - 1e-3) and it >= 3:
            log.notes.append(f"phase 1 (psi = 1): violation stalled at {value:.3g} after {it + 1} SOCPs")
            break
        best_value = min(best_value, value)
    return x, prob.state(x).feasible


def phase_one(prob: SlotProblem, log: Log, start: VectorBeams | None = None):
    """A point meeting every QoS and the power budget: returns ``(VectorBeams or None, feasible)``.

    The least-power DL beams that meet (12b) come first (an SOCP, exact: if they need
    more than P_max, no beams meet (12b) and (12d), a certificate; dedicated sensing
    beams only add DL interference).  The UL QoS without echo depends on V alone and
    the MVDR combiners are the best any V can do (a certificate when they miss it).
    With psi = 1 the sensing bound of :func:`sensing_bound_certificate` certifies
    hopeless locations; otherwise :func:`restore_feasibility` looks for a point
    meeting the echo QoS (``ul_qos='echo'``) and the sensing QoS (12a), from
    ``start`` (if given and meeting the DL QoS) and then from the least-power point.
    ``log.certified`` / ``log.certificate`` say whether a failure is proven or only
    "not found".  When no feasible point is found, the last point is returned so
    that the caller can report which constraints fail.
    """
    x = initial_beams(prob, "mrt")
    res = socp_wstep(prob, x, log, mode="minpower", echo=False)
    if res is None:
        status = log.statuses[-1] if log.statuses else ""
        certified = "infeasible" in status
        log.certified, log.certificate = certified, (
            "the least-power SOCP of the DL QoS (12b) is infeasible" if certified
            else f"the least-power SOCP of the DL QoS (12b) failed ({status})")
        log.notes.append("phase 1: the DL QoS (12b) has no solution at any power")
        return None, False
    x = update_receivers(prob, res[0])
    power = float(np.sum(np.abs(x.w) ** 2))
    if power > 1.0 + 1e-9:
        log.notes.append(f"phase 1: the DL QoS (12b) needs {power:.4g} x P_max")
        log.certified, log.certificate = True, f"the DL QoS (12b) needs {power:.4g} x P_max (least-power SOCP)"
        return x, False
    clean = _clean_combiners(prob, x)
    miss = np.flatnonzero(prob.state(clean).sinr_ul_clean < prob.gamma_ul * (1 - 1e-9))
    if miss.size:
        log.certified, log.certificate = True, (
            f"the best UL combiners (MVDR, no echo) miss the UL QoS (12c) of UE(s) {miss.tolist()}")
        return x, False
    hopeless = sensing_bound_certificate(prob)
    if hopeless:
        log.certified, log.certificate = True, "; ".join(hopeless)
        return x, False
    if prob.state(x).feasible:
        return x, True
    if prob.psi:
        tried = []
        if start is not None and np.all(prob.state(start).sinr_dl >= prob.gamma_dl * (1 - 1e-9)) \
                and prob.state(start).power <= 1.0 + 1e-9:
            tried.append(start)
        tried.append(x)
        for x0 in tried:
            y, ok = restore_feasibility(prob, x0, log)
            if ok:
                return y, True
        x = y
        joint = joint_sensing_certificate(prob, log)
        if joint:
            log.certified, log.certificate = True, joint
            return x, False
    log.certified, log.certificate = False, ("phase 1 found no point meeting every QoS "
                                             "(its convex inner approximation of (12a) stalled)")
    return x, prob.state(x).feasible


# ----------------------------------------------------------------------------
# the ascent


def _extrapolate(prob: SlotProblem, x: VectorBeams, y: VectorBeams, factors=(8.0, 4.0, 2.0)) -> VectorBeams:
    """Longest step ``x + t (y - x)`` (t in ``factors``, else y) that meets every constraint and beats y.

    Near a binding constraint the MM steps of the constrained ascent creep (each
    SOCP step moves a little along the constraint); over-relaxing the step along
    the same direction costs one state evaluation per trial, and a trial is kept
    only if it is feasible and better, so the ascent stays monotone and feasible.
    """
    st_y = prob.state(y)
    if not st_y.feasible:
        return y
    for t in factors:
        z = y.copy()
        z.w = x.w + t * (y.w - x.w)
        z.r = x.r + t * (y.r - x.r)
        st = prob.state(z)
        if st.feasible and st.objective_nats > st_y.objective_nats:
            return z
    return y


def ascend(prob: SlotProblem, x: VectorBeams, log: Log, max_iter: int, tol: float, history: list, allow_socp=True,
           socp_tol: float | None = None):
    """Alternate closed-form receivers and QT W steps (Alg. 2's update) from a feasible x.

    Each step is the closed-form maximiser of the quadratic-transform surrogate
    when it meets every constraint; otherwise (``allow_socp``) the constrained
    surrogate step as an SOCP, else the ascent stops.  A step is kept only if the
    true objective does not decrease, so ``history`` (objective in nats) is monotone.
    The ascent stops when a step gains less than ``tol`` (relative), or less than
    ``socp_tol`` (default ``tol``) when the step needed the SOCP: each SOCP costs as
    much as hundreds of closed-form steps, and near a binding constraint the MM
    steps creep.
    """
    socp_tol = tol if socp_tol is None else socp_tol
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
        used_socp = False
        if not st_c.feasible:
            used_socp = True
            if not allow_socp:
                log.blocked = True  # stopped by a constraint, not by convergence
                break
            need_sensing = need_sensing or bool(prob.psi and np.any(st_c.slack[-prob.J:] < 0))
            res = socp_wstep(prob, x_r, log, mode="surrogate", sensing=need_sensing)
            if res is None:
                log.retries += 1
                break
            cand = _extrapolate(prob, x_r, res[0])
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
        done = new - obj <= (socp_tol if used_socp else tol) * max(abs(obj), 1.0)
        obj = new
        if done:
            break
    return x


def solve_fast(prob: SlotProblem, rng=None, n_explore: int = 2048, n_local: int = 20, polish_iter: int = 40,
               fallback_iter: int = 60, tol: float = 1e-7, socp_tol: float = 1e-5, constrained_iter: int = 20):
    """The fast optimiser: dual-uplink search, closed-form receivers, echo-aware polish, SOCP fallback.

    1. :func:`aisac_teach.dual.search_dual` finds the best DL beams of the
       echo-free problem from many starts (exact structure for psi = 0).
    2. V, U by their closed forms; with psi = 1 the quadratic-transform ascent
       (closed-form steps, which price the echo exactly) polishes each of the best
       three candidates.
    3. If no candidate meets every QoS (e.g. ``ul_qos='echo'``), a phase-1 SOCP
       finds a feasible point and the constrained ascent (SOCP steps) climbs from it.

    Returns ``(VectorBeams or None, history (objective in nats), Log, closest)``; when
    no feasible point was found, ``closest`` is the last point tried (for reporting
    which constraints fail).
    """
    from .dual import search_dual

    log = Log()
    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    base = update_receivers(prob, initial_beams(prob, "rzf"))
    found = search_dual(prob, rng, n_explore, n_local)
    best, best_hist, seen = None, [], []
    for value, w, _ in found:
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
            log.blocked = False
            x = ascend(prob, x, log, polish_iter, tol, hist, allow_socp=False)
            if log.blocked:
                # a closed-form step would break (P1a) or the echo QoS: go on along the constraint
                x = ascend(prob, x, log, constrained_iter, tol, hist, allow_socp=True, socp_tol=socp_tol)
        st = prob.state(x)
        if st.feasible and (best is None or st.objective_nats > prob.state(best).objective_nats):
            best, best_hist = x, hist
    closest = None
    if best is None:
        log.notes.append("no dual-search candidate met every QoS: phase 1 and the constrained ascent")
        start = None
        if found:
            start = base.copy()
            start.w, start.r = found[0][1], np.zeros_like(base.r)
            start = update_receivers(prob, start)
        x0, ok = phase_one(prob, log, start=start)
        if ok:
            hist = []
            best = ascend(prob, x0, log, fallback_iter, tol, hist, allow_socp=True, socp_tol=socp_tol)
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
