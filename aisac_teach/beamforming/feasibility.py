"""Phase 1 of the beamforming methods: a feasible start, or a certificate that none exists.

:func:`phase_one` first tests what can be certified (least DL power > P_max, the MVDR UL
combiners below the UL floor, the sensing bound with every watt on one direction), then,
with psi = 1, restores the echo QoS (12c) and the sensing QoS (12a) by a convex-concave
sequence of phase-1 SOCPs (:func:`restore_feasibility`, the sensing constraint linearised
where the missing sensing power would be, :func:`_sensing_point`), and before saying "not
found" tries the joint sensing certificate (:func:`joint_sensing_certificate`, an SDP
relaxation over all J locations at once) and then the least-power certificate
(:func:`least_power_certificate`: the DL QoS, the sensing floors with clutter and the echo caps
together, a verified dual bound).  The :class:`~aisac_teach.beamforming.steps.Log`
says whether a failure is proven (``log.certified``, ``log.certificate``) or only "not
found"; the methods copy that into their :class:`~aisac_teach.beamforming.result.MethodOutput`.
"""

from __future__ import annotations

import numpy as np

from .problem import SlotProblem, VectorBeams
from .receivers import mvdr, ul_interference_covariances
from .steps import Log, _echo_weights, initial_beams, socp_wstep, update_receivers

__all__ = ["echo_ceilings", "joint_sensing_certificate", "least_power_bound", "least_power_certificate", "phase_one",
           "restore_feasibility", "sensing_bound_certificate", "sensing_floors"]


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


def sensing_floors(prob: SlotProblem, max_rounds: int = 500, rtol: float = 1e-12) -> np.ndarray:
    """Lower bounds ``t_j`` on ``s_j = b_j^H (sum_k w_k w_k^H + r_j r_j^H) b_j`` (units of P_max) that (P1a) implies.

    With its best (MVDR) combiner, location j's sensing SINR (eq. (9)) is
    ``G_p |alpha_j|^2 s_j b_j^H C_j^{-1} b_j`` with ``C_j = I + sum_{i != j} |alpha_i|^2 s_i b_i b_i^H``
    (scaled units).  ``b_j^H C_j^{-1} b_j`` falls as any ``s_i`` grows, so floors ``t_i <= s_i`` give
    ``s_j >= gamma_sens / (G_p |alpha_j|^2 b_j^H C_j(t)^{-1} b_j)``: from ``t = 0`` (no clutter) the
    iteration only rises and every iterate is a valid floor.  ``inf`` entries when the floors grow
    without bound.  Empty when psi = 0.
    """
    if not prob.psi:
        return np.zeros(0)
    b, a2, J, Q = prob.b, prob.alpha_s**2, prob.J, prob.Q
    outer = b[:, :, None] * b[:, None, :].conj()
    t = np.zeros(J)
    for _ in range(max_rounds):
        new = np.empty(J)
        for j in range(J):
            others = [i for i in range(J) if i != j]
            C = np.eye(Q) + np.tensordot(a2[others] * t[others], outer[others], axes=1)
            new[j] = prob.gamma_sens / (prob.gp * a2[j] * float(np.real(b[j].conj() @ np.linalg.solve(C, b[j]))))
        settled = np.all(np.abs(new - t) <= rtol * np.abs(new))
        t = new
        if settled:
            break
        if np.any(t > 1e12):
            return np.full(J, np.inf)
    return t


def echo_ceilings(prob: SlotProblem, t: np.ndarray) -> np.ndarray:
    """Upper bounds ``E_j`` on ``e_j = b_j^H S b_j`` (units of P_max, S the whole transmit covariance) from the echo QoS.

    UE k's UL SINR with the echo and its best combiner, ``g_k(e) = hu_k^H (B_k + sum_j |alpha_j|^2 e_j
    b_j b_j^H)^{-1} hu_k``, falls as any ``e_j`` grows; with the other locations at their floors
    ``t`` (``e_i >= s_i >= t_i``) and, by Sherman-Morrison, ``M = B_k + sum_{i != j} |alpha_i|^2 t_i b_i b_i^H``,
    ``A = hu_k^H M^{-1} hu_k``, ``c = |b_j^H M^{-1} hu_k|^2``, ``d = b_j^H M^{-1} b_j``, ``x = |alpha_j|^2 e_j``:
    ``g_k >= gamma_ul`` iff ``x (c - (A - gamma_ul) d) <= A - gamma_ul``.  ``E_j`` is the smallest cap over
    the UEs: ``inf`` without the echo QoS (``ul_qos="clean"``) or where ``g_k`` never falls below the floor,
    ``-inf`` where it misses the floor at ``e_j = 0``.
    """
    J = prob.J
    if not prob.echo_qos:
        return np.full(J, np.inf)
    if not np.all(np.isfinite(t)):
        return np.full(J, -np.inf)
    hu, b, a2, gam = prob.hu, prob.b, prob.alpha_s**2, prob.gamma_ul
    caps = np.full(J, np.inf)
    for k in range(prob.K):
        others = [i for i in range(prob.K) if i != k]
        B = np.eye(prob.Q) + hu[others].T @ hu[others].conj()
        for j in range(J):
            wts = a2 * t
            wts[j] = 0.0  # the other locations at their floors
            M = B + (b.T * wts) @ b.conj()
            Mh, Mb = np.linalg.solve(M, hu[k]), np.linalg.solve(M, b[j])
            room = float(np.real(hu[k].conj() @ Mh)) - gam
            c, d = float(np.abs(b[j].conj() @ Mh) ** 2), float(np.real(b[j].conj() @ Mb))
            if room < 0:
                caps[j] = -np.inf
            elif c - room * d > 0:
                caps[j] = min(caps[j], room / (c - room * d) / a2[j])
    return caps


def _least_power_rows(prob: SlotProblem, t: np.ndarray, caps: np.ndarray, basis: np.ndarray):
    """The least-power SDP's constraints ``<F_m, X> >= f_m`` in the subspace ``basis`` (Q, d), by block.

    Blocks ``0..K-1`` are the W_k, ``K..K+J-1`` the R_j.  Rows: the K DL floors (12b)
    ``hd_k^H W_k hd_k / gamma_dl - sum_{i != k} hd_k^H W_i hd_k - sum_j hd_k^H R_j hd_k >= 1`` divided by
    ``||hd_k||^2``; the J sensing floors ``b_j^H (sum W + R_j) b_j >= t_j`` and the J caps
    ``b_j^H S b_j <= caps_j``, divided by ``||b_j||^2``.  Returns ``(A, Ag, Bn, f)``: the projected unit
    directions ``A_k`` (K, d, d), ``A_k / gamma_dl``, ``B_j`` (J, d, d) and ``f`` (K + 2J,).
    """
    def unit(v):
        x = basis.conj().T @ v
        return np.outer(x, x.conj()) / np.vdot(v, v).real

    A = np.array([unit(h) for h in prob.hd])
    Bn = np.array([unit(bj) for bj in prob.b])
    nh, nb = np.sum(np.abs(prob.hd) ** 2, axis=1), np.sum(np.abs(prob.b) ** 2, axis=1)
    return A, A / prob.gamma_dl, Bn, np.concatenate([1.0 / nh, t / nb, -caps / nb])


def _least_power_lhs(A, Ag, Bn, lam) -> list:
    """``L_b = sum_m lam_m F_m^(b)`` of every block for multipliers ``lam`` (numbers or cvxpy variables)."""
    K, J = len(A), len(Bn)
    y, z, nu = lam[:K], lam[K:K + J], lam[K + J:]
    out = []
    for blk in range(K + J):
        L = -sum(y[k] * A[k] for k in range(K) if k != blk) - sum(nu[j] * Bn[j] for j in range(J))
        if blk < K:
            L = L + y[blk] * Ag[blk] + sum(z[j] * Bn[j] for j in range(J))
        else:
            L = L + z[blk - K] * Bn[blk - K]
        out.append(L)
    return out


_LEAST_POWER_SDP: dict = {}


def least_power_bound(prob: SlotProblem, log: Log | None = None, cap: float = 10.0) -> tuple[float, str]:
    """A verified lower bound on the least power (units of P_max) that meets (12b), (P1a) and the echo QoS, and how.

    The relaxation: W_k, R_j PSD (rank dropped), every DL floor (12b) exact, each location's
    sensing power above its floor with the clutter of the others (:func:`sensing_floors`), the
    echo the UL floors allow (:func:`echo_ceilings`, with ``ul_qos="echo"``) and
    ``b_j^H S b_j <= ||b_j||^2`` (implied by ``tr S <= P_max``), minimising ``sum tr W_k + sum tr R_j``.
    First the floors alone: ``tr S >= b_j^H S b_j / ||b_j||^2 >= t_j / ||b_j||^2`` (``how = "floors"``),
    and an echo cap below a floor (``inf``, ``"echo caps"``).  Otherwise the SDP's dual
    (``max f^T lam``, ``lam >= 0``, ``L_b(lam) <= I`` per block, objective capped at ``cap``) is
    solved by Clarabel and not trusted: the multipliers are clipped at 0 and scaled until every
    ``L_b <= I`` holds by the eigenvalues computed here, which makes ``f^T lam`` a weak-duality
    lower bound whatever the solver's accuracy (``"sdp"``; ``0.0, "solver failed"`` if it gave nothing).
    Returns ``(0.0, "psi = 0")`` when psi = 0.
    """
    import cvxpy as cp

    from .sdp_steps import _herm, _solve, _subspace  # at first use: cvxpy takes seconds to import

    log = Log() if log is None else log
    if not prob.psi:
        return 0.0, "psi = 0"
    t = sensing_floors(prob)
    if not np.all(np.isfinite(t)):
        return np.inf, "floors"
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    floors = float(np.max(t / nb))
    if floors > 1.0:
        return floors, "floors"
    echo_caps = echo_ceilings(prob, t)
    if np.any(echo_caps < t):
        return np.inf, "echo caps"
    basis = _subspace(prob)
    K, J, d = prob.K, prob.J, basis.shape[1]
    A, Ag, Bn, f = _least_power_rows(prob, t, np.minimum(echo_caps, nb), basis)
    if (K, J, d) not in _LEAST_POWER_SDP:
        lam = cp.Variable(K + 2 * J, nonneg=True)
        pa = [cp.Parameter((d, d), hermitian=True) for _ in range(K)]
        pg = [cp.Parameter((d, d), hermitian=True) for _ in range(K)]
        pb = [cp.Parameter((d, d), hermitian=True) for _ in range(J)]
        pf = cp.Parameter(K + 2 * J)
        cons = [pf @ lam <= cap] + [np.eye(d) - L >> 0 for L in _least_power_lhs(pa, pg, pb, lam)]
        _LEAST_POWER_SDP[(K, J, d)] = (cp.Problem(cp.Maximize(pf @ lam), cons), lam, pa, pg, pb, pf)
    problem, lam, pa, pg, pb, pf = _LEAST_POWER_SDP[(K, J, d)]
    for par, val in zip(pa + pg + pb, list(A) + list(Ag) + list(Bn)):
        par.value = _herm(val)
    pf.value = f
    if not _solve(problem, log, "least-power-certificate") or lam.value is None:
        return 0.0, "solver failed"
    return max(floors, _verified_bound(A, Ag, Bn, f, lam.value)), "sdp"


def least_power_certificate(prob: SlotProblem, log: Log | None = None) -> str:
    """Certify that no beams within P_max meet the DL QoS (12b) and the sensing QoS (P1a) (and the echo QoS): or "".

    ``feasibility.least_power_bound`` above 1.  On the 40 hard radar-model slots of
    ``benchmarks/audit_infeasible.py`` it proves 9 of the 10 where no feasible point was found (8 by
    the sensing floors with clutter alone), and it exceeds 1 on none of the 24 that fast solved
    (``benchmarks/results/certify_infeasible.md``).  Stronger than :func:`joint_sensing_certificate`,
    which drops the DL QoS and the clutter.
    """
    bound, how = least_power_bound(prob, log)
    if not bound > 1.0 + 1e-6:
        return ""
    if how == "echo caps":
        return ("the echo QoS (12c) caps the power towards a sensing location below what its sensing QoS (P1a) "
                "needs with the clutter of the other locations")
    if how == "floors":
        return (f"(P1a): with the clutter of the other locations, a sensing location needs {bound:.4g} x P_max "
                "on its direction")
    return (f"no beams within P_max meet the DL QoS (12b) and the sensing QoS (P1a)"
            f"{' and the echo QoS (12c)' if prob.echo_qos else ''} together: their SDP relaxation, with the "
            f"clutter of the other locations, needs at least {bound:.4g} x P_max (a verified dual bound)")


def _verified_bound(A, Ag, Bn, f, lam) -> float:
    """``f^T lam`` after clipping ``lam`` at 0 and scaling it until ``L_b(lam) <= I`` in every block (weak duality)."""
    lam = np.maximum(np.asarray(lam, float), 0.0)
    top = max(np.linalg.eigvalsh(0.5 * (L + L.conj().T))[-1] for L in _least_power_lhs(A, Ag, Bn, lam))
    scale = min(1.0, 1.0 / top) if top > 0 else 1.0
    return float(scale * (1.0 - 1e-9) * (f @ lam))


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
    ``start`` (if given and meeting the DL QoS) and then from the least-power point; when it
    finds none, :func:`joint_sensing_certificate` and :func:`least_power_certificate` may prove that
    none exists.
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
        joint = joint_sensing_certificate(prob, log) or least_power_certificate(prob, log)
        if joint:
            log.certified, log.certificate = True, joint
            return x, False
    log.certified, log.certificate = False, ("phase 1 found no point meeting every QoS "
                                             "(its convex inner approximation of (12a) stalled)")
    return x, prob.state(x).feasible
