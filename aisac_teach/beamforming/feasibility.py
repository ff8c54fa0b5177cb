"""Phase 1 of the beamforming methods: a feasible start, or a certificate that none exists.

:func:`phase_one` first tests what can be certified (least DL power > P_max, the MVDR UL
combiners below the UL floor, the sensing bound with every watt on one direction), then,
with psi = 1, restores the echo QoS (12c) and the sensing QoS (12a) by a convex-concave
sequence of phase-1 SOCPs (:func:`restore_feasibility`, the sensing constraint linearised
where the missing sensing power would be, :func:`_sensing_point`), and before saying "not
found" tries the joint sensing certificate (:func:`joint_sensing_certificate`, an SDP
relaxation over all J locations at once).  The :class:`~aisac_teach.beamforming.steps.Log`
says whether a failure is proven (``log.certified``, ``log.certificate``) or only "not
found"; the methods copy that into their :class:`~aisac_teach.beamforming.result.MethodOutput`.
"""

from __future__ import annotations

import numpy as np

from .problem import SlotProblem, VectorBeams
from .receivers import mvdr, ul_interference_covariances
from .steps import Log, _echo_weights, initial_beams, socp_wstep, update_receivers

__all__ = ["joint_sensing_certificate", "phase_one", "restore_feasibility", "sensing_bound_certificate"]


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


def joint_sensing_certificate(prob: SlotProblem, log: Log | None = None) -> str:
    """Certify that no beams give every location its sensing SINR at once (empty string if not proven).

    Relaxation: drop the clutter and let every combiner match its own direction, so
    ``SINR_j <= G_p |alpha_j|^2 ||b_j||^2 b_j^H S b_j / sigma^2``; drop rank and the DL
    QoS.  If no PSD ``S`` with ``tr S <= P_max`` meets all J of these linear
    constraints (an SDP), no beams meet (P1a) at this position: a certificate
    stronger than :func:`sensing_bound_certificate`, which treats each location alone.
    """
    import cvxpy as cp

    from .sdp_steps import _herm, _solve  # at first use: cvxpy takes seconds to import

    log = Log() if log is None else log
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
    B_clean, _ = ul_interference_covariances(prob.params, prob.ch, prob.transmit_cov_w(x), 0)
    y = x.copy()
    y.v = mvdr(B_clean, prob.ch.h)
    return y


def restore_feasibility(prob: SlotProblem, x: VectorBeams, log: Log | None = None, max_iter: int = 12):
    """Phase 1 for psi = 1: from x (DL QoS and power met) to a point meeting every constraint.

    A convex-concave procedure: each iteration solves the ``"phase1"`` SOCP, which
    keeps the DL QoS (12b) and power (12d) exact and minimises the violation of the
    echo QoS (12c) (exact for fixed V) and of the sensing QoS (12a) linearised at
    :func:`_sensing_point` (an inner approximation for fixed U), then sets V and U by
    their closed forms.  Optimum 0 gives a feasible point.  Returns
    ``(x, feasible)``; a positive optimum proves nothing (the approximation is an
    inner one), so a failure here is "not found", never a certificate.
    """
    log = Log() if log is None else log
    best_value = np.inf
    for it in range(max_iter):
        if prob.state(x).feasible:
            return x, True
        echo = prob.echo_qos
        if echo and _echo_weights(prob, x) is None:
            x = _clean_combiners(prob, x)  # every UE's echo budget > 0 iff its echo-free QoS holds
        sensing = bool(np.any(prob.state(x).slack_sens < 0))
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


def phase_one(prob: SlotProblem, log: Log | None = None, start: VectorBeams | None = None):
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
    log = Log() if log is None else log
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
