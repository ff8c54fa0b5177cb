"""The teaching steps of the beamforming methods, public so that chapters, ``paper`` and ``fast`` share them.

Each step is one update of Alg. 4 in the scaled units of :mod:`aisac_teach.beamforming.problem`
(noise 1, power in units of P_max), on beamforming vectors (:class:`VectorBeams`):

* :func:`update_receivers`: the closed-form V (and U when psi = 1), the exact
  solutions of P6 and P10 (MVDR combiners, :mod:`aisac_teach.beamforming.receivers`);
* :func:`fp_auxiliaries`: the Lagrangian dual transform (eq. (15)) and quadratic
  transform (eq. (17)) auxiliaries at a point, as the data ``beta``, ``Phi`` of a
  concave surrogate of the W-dependent objective;
* :func:`closed_form_wstep`: the maximiser of that surrogate under the power budget;
* :func:`socp_wstep`: the same step with the QoS constraints, as an SOCP;
* :func:`initial_beams`: simple starts (the feasible start, phase 1, is in
  :mod:`aisac_teach.beamforming.feasibility`);
* :func:`ascend`: the alternation of receivers and QT W steps (Alg. 2's update),
  returning the point and its objective history.

The sensing QoS (P1a) is a constraint of every SOCP step, never slack hoped for: with the
combiners U fixed it reads ``G_p a_jj s_j >= gamma (sum_{i != j} a_ji s_i + ||u_j||^2)`` with
``s_i = b_i^H S b_i``, a ratio of quadratic forms in the beams; each SOCP step keeps it through
its tangent (a global lower bound of the convex ``s_j``), so a feasible point stays feasible.

Steps return values; the optional :class:`Log` only collects diagnostics (solver
statuses, retries, notes) that a result reports.
"""

from __future__ import annotations

import numpy as np

from . import closed_forms_jit
from .problem import SlotProblem, VectorBeams
from .receivers import sensing_combiners, ul_combiners

__all__ = [
    "Log",
    "ascend",
    "closed_form_wstep",
    "fp_auxiliaries",
    "initial_beams",
    "socp_wstep",
    "update_receivers",
]


class Log:
    """Diagnostics collected while solving (statuses, retries, solver time, notes); results copy them.

    Every step takes ``log=None`` (a fresh, discarded log) or a shared one to collect
    the diagnostics of a whole solve.
    """

    def __init__(self):
        self.wall_time_s = 0.0
        self.statuses: list[str] = []
        self.retries = 0
        self.solver_time_s = 0.0
        self.socp_solves = 0
        self.closed_form_steps = 0
        self.power_steps = 0  # accepted power steps (fast.py, powers.py)
        self.beam_polishes = 0  # accepted beam polishes (fast.py, polish.py)
        self.notes: list[str] = []
        self.blocked = False  # the last closed-form ascent stopped at (P1a) or the echo QoS
        # set by phase 1 when it returns no feasible point: True = proven infeasible, False = not found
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
        W_sum = prob.params.pmax_w * (x.w.T @ x.w.conj())
        R = prob.params.pmax_w * x.r[:, :, None] * x.r[:, None, :].conj()
        y.u = sensing_combiners(prob.params, prob.ch, W_sum, R, 1)
    # only the UL SINRs change with V (one shared echo source b^H S b; the rest of the state is not needed)
    (e_old, c0), (e_new, c1) = prob.ul_sinrs(x), prob.ul_sinrs(x, v_new)
    # UE k's UL terms depend on v_k only: choose per UE (feasible first, then rate).
    a0, a1, a2 = prob.weights
    rate_old = a1 * np.log1p(e_old) + a2 * np.log1p(c0)
    rate_new = a1 * np.log1p(e_new) + a2 * np.log1p(c1)
    c_old = e_old if prob.echo_qos else c0
    c_new = e_new if prob.echo_qos else c1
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
    hd = prob.hd
    # DL: delta = SINR, y = sqrt(a0 (1 + delta)) hd^H w_k / D_k
    hw = np.einsum("ka,ka->k", hd.conj(), x.w)
    g = np.abs(hd.conj() @ x.w.T) ** 2
    gr = np.sum(np.abs(hd.conj() @ x.r.T) ** 2, axis=1) if prob.psi else 0.0
    sig = np.diag(g)
    delta = sig / (g.sum(axis=1) - sig + gr + 1.0)  # the DL SINR, as SlotProblem.state computes it
    D = g.sum(axis=1) + 1.0 + gr
    c = np.sqrt(a0 * (1.0 + delta))
    y = c * hw / D
    beta = (c * y)[:, None] * hd
    Phi = np.einsum("k,ka,kb->ab", np.abs(y) ** 2, hd, hd.conj())
    if prob.psi and a1 > 0:
        # UL with echo: ratio s / (s + c + e(S)); QT with constant numerator
        s, clean = prob.ul_clean_terms(x.v)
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
    (KKT of a concave quadratic over a ball): ``steps.budget_multiplier`` in Phi's eigenbasis,
    run compiled (``closed_forms_jit.budget_multiplier``).
    """
    lam, U = np.linalg.eigh(Phi)
    lam = lam.clip(min=0.0)
    z = U.conj().T @ beta.T  # (Q, K)
    zz = np.sum(np.abs(z) ** 2, axis=1)
    mu = closed_forms_jit.budget_multiplier(lam, zz, float(power))
    w = (U @ (z / (lam + mu)[:, None])).T
    return w


def budget_multiplier(lam, zz, power) -> float:
    """The least ``mu >= 0`` with ``p(mu) = sum_i zz_i / (lam_i + mu)^2 <= power``, by bisection.

    ``lam >= 0`` are Phi's eigenvalues and ``zz_i = sum_k |u_i^H beta_k|^2``, so ``p(mu)`` is the
    power of ``(Phi + mu I)^{-1} beta``, decreasing in mu.  The numpy statement of the search;
    :func:`closed_form_wstep` runs its compiled twin.
    """

    def p_of(mu):
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.sum(zz / (lam + mu) ** 2))

    tiny = 1e-12 * max(lam.max(initial=0.0), 1e-300)
    if lam.min() > tiny and p_of(0.0) <= power:
        return 0.0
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
    return hi


def _echo_weights(prob: SlotProblem, x: VectorBeams):
    """``m_kj / budget_k`` (K, J) of the echo QoS (12c) with x's combiners, or None if a budget is <= 0.

    With V fixed, UE k meets (12c) iff ``sum_j m_kj b_j^H S b_j <= budget_k``.
    """
    s, clean = prob.ul_clean_terms(x.v)
    budget = s / prob.gamma_ul - clean
    if np.any(budget <= 0):
        return None
    return prob.echo_weights(x.v) / budget[:, None]


def _sensing_data(prob: SlotProblem, x: VectorBeams, point: VectorBeams | None = None):
    """Linearised sensing constraints (12a) with x's combiners U, each row scaled by its numerator.

    Returns ``C, Cr, N, const, N2``: ``N[j]`` the rows ``sqrt(n_ji) b_i^H`` of the clutter term
    (for cvxpy) and ``N2[j]`` the weights ``n_ji`` themselves (for the direct form).

    With U fixed, SINR_j >= gamma is ``G_p a_jj s_j >= gamma (sum_{i != j} a_ji s_i + ||u_j||^2)``
    with ``s_i = sum_k |b_i^H w_k|^2 + |b_i^H r_i|^2`` convex quadratics: the right side is
    convex, the left is replaced by its tangent at ``point`` (default x), a global lower
    bound, so the constraint becomes convex and any point meeting it meets (12a).
    """
    point = x if point is None else point
    J = prob.J
    ub = np.abs(x.u.conj() @ prob.b.T) ** 2  # |u_j^H b_i|^2
    un = np.sum(np.abs(x.u) ** 2, axis=1)
    C, Cr, N, N2, const = [], [], [], [], np.zeros(J)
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
        N2.append(sc * n)
        const[j] = sc * (-num0 - prob.gamma_sens * un[j])
    return C, Cr, N, const, N2


#: The surrogate SOCP step includes at first the DL cones (12b) of the UEs whose relative DL slack at
#: the point is below this (SINR within 10 % of its floor); the rest join where its optimum breaks them
#: (:func:`aisac_teach.beamforming.socp_direct.solve_surrogate_step`), which takes a second solve.  A
#: step moves a UE's SINR little, so a UE far above its floor at the point stays above it at the
#: step's optimum: a median printed-model echo slot took 1.16x less CPU than with every cone
#: (``benchmarks/results/dl_cones31_echo.md``).
_DL_CONES_FIRST = 0.1


def socp_wstep(prob: SlotProblem, x: VectorBeams, log: Log | None = None, mode="surrogate", sensing=False,
               echo=None, point: VectorBeams | None = None):
    """One W (and R) step as an SOCP; returns ``(vectors, value)`` or None (log records the status).

    ``mode``: ``"surrogate"``, ``"minpower"``, ``"minecho"`` or ``"phase1"`` (see
    :class:`aisac_teach.beamforming.socp.WStepSOCP`).  ``echo`` (default: the slot's reading)
    includes the echo QoS cones of (12c); ``point`` is where the sensing constraints are
    linearised (default x).
    """
    log = Log() if log is None else log
    echo = prob.echo_qos if echo is None else echo
    Fw = _echo_weights(prob, x) if echo else None
    if echo and Fw is None:
        log.notes.append("echo QoS budget <= 0: no transmit beam can meet (P1c) with these combiners")
        return None
    sens = _sensing_data(prob, x, point) if sensing else None
    if mode == "surrogate":
        # the step of every ascent: the compact real form, straight to Clarabel (socp_direct)
        from .socp_direct import solve_surrogate_step

        beta, Phi = fp_auxiliaries(prob, x)
        # the DL cones of the UEs near their floor first; the others only where the step breaks them
        near = np.flatnonzero(prob.state(x).slack_dl < _DL_CONES_FIRST)
        w, r, status, value, t = solve_surrogate_step(prob, beta, Phi, Fw, sens, dl_first=near)
        if w is None and "Infeasible" not in status:
            # a numerical stall of the compact form: the same step through cvxpy's (larger) form
            log.statuses.append(f"{mode}:{status}")
            ev, Ub = np.linalg.eigh(Phi)
            w, r, status, value, t2 = _cvxpy_wstep(prob, mode, echo, sensing, Fw, sens, beta=beta,
                                                   L=Ub * np.sqrt(ev.clip(min=0))[None, :])
            t += t2
    else:
        w, r, status, value, t = _cvxpy_wstep(prob, mode, echo, sensing, Fw, sens)
    log.socp_solves += 1
    log.solver_time_s += t
    log.statuses.append(f"{mode}:{status}")
    if w is None:
        return None
    y = x.copy()
    y.w, y.r = w, r
    return y, value


def _cvxpy_wstep(prob: SlotProblem, mode, echo, sensing, Fw, sens, **data):
    """The W (and R) step through cvxpy's form (:class:`aisac_teach.beamforming.socp.WStepSOCP`).

    ``Fw``: the echo weights of :func:`_echo_weights` (None without the echo QoS); ``sens``: the
    linearised sensing data of :func:`_sensing_data` (None without (P1a)); ``data``: the
    surrogate's ``beta`` and ``L`` when ``mode="surrogate"``.  Returns the solver's
    ``(w, r, status, value, time_s)``.
    """
    from .socp import get_wstep  # at first use: cvxpy takes seconds to import

    F = None if Fw is None else [np.sqrt(Fw[k])[:, None] * prob.b.conj() for k in range(prob.K)]
    solver = get_wstep(prob.K, prob.Q, prob.J, prob.psi, mode, echo, sensing)
    return solver.solve(prob, F=F, sensing_data=None if sens is None else sens[:4], **data)


# ----------------------------------------------------------------------------
# starts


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


def ascend(prob: SlotProblem, x: VectorBeams, log: Log | None = None, max_iter: int = 40, tol: float = 1e-7,
           allow_socp: bool = True, socp_tol: float | None = None) -> tuple[VectorBeams, list]:
    """Alternate closed-form receivers and QT W steps (Alg. 2's update) from a feasible x.

    Each step is the closed-form maximiser of the quadratic-transform surrogate
    when it meets every constraint; otherwise (``allow_socp``) the constrained
    surrogate step as an SOCP (over-relaxed along its direction when that stays
    feasible and better), else the ascent stops, setting ``log.blocked`` when the
    constraint it stopped at is the sensing QoS (P1a) or the echo QoS (12c).  A step is kept only if the true objective
    does not decrease, so the history is monotone.  Stops after ``max_iter`` steps or
    when a step gains at most ``tol`` (relative), or at most ``socp_tol`` (default
    ``tol``) when the step needed the SOCP: each SOCP costs as much as hundreds of
    closed-form steps, and near a binding constraint the MM steps creep.

    Returns
    -------
    x : VectorBeams
        The last accepted point.
    history : list of float
        The objective (nats) at the start and after every accepted step.
    """
    log = Log() if log is None else log
    socp_tol = tol if socp_tol is None else socp_tol
    history = []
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
                # stopped by a constraint, not by convergence; ``blocked`` (what makes ``solve_fast`` go on
                # with constrained SOCP steps) only for (P1a) and the echo QoS: at a DL or UL floor the SOCP
                # steps of the polish gain nothing measurable (cell (10, 10): 3 SOCPs, +0 nats)
                log.blocked = bool(prob.psi and np.any(st_c.slack_sens < -1e-7)) or \
                    bool(prob.echo_qos and np.any(st_c.slack_ul < -1e-7))
                break
            need_sensing = need_sensing or bool(prob.psi and np.any(st_c.slack_sens < 0))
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
    return x, history
