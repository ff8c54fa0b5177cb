"""The SDP subproblems of Alg. 4 as printed (``method="paper"``), one function per step.

* :func:`w_step`: Alg. 2 for W: Lagrangian dual transform (delta, eq. (15)), quadratic
  transform (eps, eq. (17)), then the relaxed P5 (eq. (16)) as an SDP;
* :func:`v_step`: the quadratic transform of P6 (eq. (18)) as an SDP, with the erratum that V
  also drives Omega^UL,2 (so both UL terms are in its objective);
* :func:`r_step`: Alg. 3 for R: auxiliaries chi, the convex upper-bound approximation
  (23)-(24) with Theta updates (erratum: (24) multiplies chi^2 by Theta^UL), P9 (eq. (25));
* :func:`u_step`: the feasibility SDP P10 (eq. (26)).

Every SDP is solved in the scaled units of :mod:`aisac_teach.beamforming.problem` (noise 1,
power in units of P_max) with Clarabel, each problem compiled once with cvxpy Parameters.
Each step returns the relaxed matrices' answer (recovered vectors and the rank-one ratios
``lambda_max / tr``) or None; :mod:`aisac_teach.beamforming.paper` decides whether to accept it.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from .problem import SlotProblem, VectorBeams
from .sdr import matched_vector, principal_vector, rank_one_ratio
from .steps import Log

__all__ = ["CLARABEL_SETTINGS", "r_step", "u_step", "v_step", "w_step"]

_CACHE: dict = {}


def _outer(x):
    return x[:, :, None] * x[:, None, :].conj()


def _compiled(key, build):
    """The cvxpy problem for one structure, built once per process and re-solved with new parameters."""
    if key not in _CACHE:
        _CACHE[key] = build()
    return _CACHE[key]


def _herm(A):
    """Exactly Hermitian copy (cvxpy checks Hermitian parameters strictly)."""
    A = np.asarray(A)
    return 0.5 * (A + np.conj(np.swapaxes(A, -1, -2)))


#: Clarabel settings for these SDPs: the data keep a wide dynamic range even after
#: scaling (SINRs from -5 to +60 dB), and the default 1e-8 tolerances end in
#: InsufficientProgress; 1e-6 gaps with light static regularisation converge, and
#: every step is re-checked by the exact model before it is accepted.
CLARABEL_SETTINGS = dict(tol_gap_abs=1e-6, tol_gap_rel=1e-6, tol_feas=1e-7, static_regularization_constant=1e-7)


def _solve(problem: cp.Problem, log: Log, name: str) -> bool:
    """Solve with Clarabel; on a solver error retry once with SCS (and say so)."""
    with warnings.catch_warnings():  # inaccuracy is recorded in log.statuses instead
        warnings.simplefilter("ignore", UserWarning)
        # cvxpy evaluates sqrt(sig) at the returned point, where an inaccurate solve may leave sig < 0
        warnings.simplefilter("ignore", RuntimeWarning)
        return _solve_quiet(problem, log, name)


def _solve_quiet(problem: cp.Problem, log: Log, name: str) -> bool:
    try:
        problem.solve(solver=cp.CLARABEL, warm_start=False, **CLARABEL_SETTINGS)  # no history: see socp.py
    except cp.error.SolverError as exc:
        log.retries += 1
        log.notes.append(f"{name}: Clarabel failed ({str(exc)[:60]}); retried with SCS")
        try:
            problem.solve(solver=cp.SCS, eps=1e-6, max_iters=4000, warm_start=False)
        except cp.error.SolverError:
            log.statuses.append(f"{name}:solver_error")
            return False
    stats = problem.solver_stats
    if stats is not None and stats.solve_time is not None:
        log.solver_time_s += float(stats.solve_time)
    log.statuses.append(f"{name}:{problem.status}")
    return problem.status in ("optimal", "optimal_inaccurate")


def _subspace(prob: SlotProblem) -> np.ndarray:
    """Orthonormal basis B (Q, d) of span{hd_k} (and span{b_j} when psi = 1).

    Every term of P5 sees W only through ``hd_k^H W hd_i``, ``b_j^H W b_i`` and
    ``tr W``, and ``B B^H W B B^H`` keeps the former and lowers the latter, so an
    optimal W_k of the relaxation lies in this subspace: ``W_k = B X_k B^H`` with a
    d x d PSD ``X_k`` (d = K, or K + J) is exact and makes each SDP block smaller.
    """
    cols = [prob.hd.T / np.linalg.norm(prob.hd, axis=1)]
    if prob.psi:
        cols.append(prob.b.T / np.linalg.norm(prob.b, axis=1))
    U, s, _ = np.linalg.svd(np.concatenate(cols, axis=1), full_matrices=False)
    return U[:, s > 1e-9 * s[0]]


class _WStep:
    """Relaxed P5 over W (eq. (16)) with (12a)-(12d), in the subspace of :func:`_subspace`.

    The QT surrogate of UE k, ``2 eps_k sqrt(C_k(W)) - eps_k^2 D_k(W)`` at the
    closed-form auxiliaries (15), (17), equals
    ``a0 delta_k [2 sqrt(s_k / s_k0) - D_k / D_k0]`` (s the signal, D = s + Phi^DL,
    0 the current point); it is written in that form and divided by
    ``sum_k a0 delta_k`` so the solver sees O(1) numbers.
    """

    def __init__(self, K, d, J, psi, echo):
        self.X = [cp.Variable((d, d), hermitian=True, name=f"X{k}") for k in range(K)]
        self.Hd = [cp.Parameter((d, d), hermitian=True, name=f"Hd{k}") for k in range(K)]  # / ||hd_k||^2
        self.c_sig = cp.Parameter(K, nonneg=True, name="c_sig")
        self.c_tot = cp.Parameter(K, nonneg=True, name="c_tot")
        self.gamma = cp.Parameter(nonneg=True)
        self.noise_dl = cp.Parameter(K, nonneg=True)  # (1 + psi sum_j |hd_k^H r_j|^2) / ||hd_k||^2
        self.power_left = cp.Parameter(nonneg=True)  # 1 - psi sum ||r_j||^2
        S = sum(self.X)
        cons = [Xk >> 0 for Xk in self.X]
        cons.append(cp.real(sum(cp.trace(Xk) for Xk in self.X)) <= self.power_left)  # (12d)
        obj = 0
        for k in range(K):
            sig = cp.real(cp.trace(self.Hd[k] @ self.X[k]))
            tot = cp.real(cp.trace(self.Hd[k] @ S)) + self.noise_dl[k]
            cons.append(sig >= self.gamma * (tot - sig))  # (12b)
            obj = obj + self.c_sig[k] * cp.sqrt(sig) - self.c_tot[k] * tot
        if psi:
            # echo in UE k's combiner, tr(M_k S) with M_k = sum_j G_j^H V_k G_j (scaled by its budget)
            self.M = [cp.Parameter((d, d), hermitian=True, name=f"M{k}") for k in range(K)]
            self.c_echo = cp.Parameter(K, nonneg=True)
            self.echo_fixed = cp.Parameter(K, nonneg=True)
            for k in range(K):
                echo_k = cp.real(cp.trace(self.M[k] @ S)) + self.echo_fixed[k]
                obj = obj - self.c_echo[k] * echo_k
                if echo:
                    cons.append(echo_k <= 1.0)  # (12c) with xi = 1, M_k scaled by the echo budget
            # (12a) with U (and R) fixed: tr(A_j S) >= c_j
            self.A = [cp.Parameter((d, d), hermitian=True, name=f"A{j}") for j in range(J)]
            self.c_sens = cp.Parameter(J)
            for j in range(J):
                cons.append(cp.real(cp.trace(self.A[j] @ S)) >= self.c_sens[j])
        self.problem = cp.Problem(cp.Maximize(obj), cons)


def w_step(prob: SlotProblem, x: VectorBeams, log: Log):
    """One iteration of Alg. 2: delta (15), eps (17), then the P5 SDP.

    Returns ``(W (K, Q, Q) in scaled units, rank-one ratios)`` or ``(None, None)``.
    """
    K, J, psi = prob.K, prob.J, prob.psi
    B = _subspace(prob)
    d = B.shape[1]
    P = _compiled(("W", K, d, J, psi, prob.echo_qos), lambda: _WStep(K, d, J, psi, prob.echo_qos))
    a0, a1, _ = prob.weights
    st = prob.state(x)
    hd = prob.hd
    nrm = np.sum(np.abs(hd) ** 2, axis=1)
    Rv = x.r if psi else np.zeros_like(x.r)
    g = np.abs(hd.conj() @ x.w.T) ** 2
    s0 = np.diag(g)
    fixed = 1.0 + (np.sum(np.abs(hd.conj() @ Rv.T) ** 2, axis=1) if psi else 0.0)
    D0 = g.sum(axis=1) + fixed
    delta = st.sinr_dl  # (15)
    Z = float(np.sum(a0 * delta)) + 1e-300
    hB = hd.conj() @ B  # rows hd_k^H B
    for k in range(K):
        P.Hd[k].value = _herm(np.outer(hB[k].conj(), hB[k]) / nrm[k])
    P.c_sig.value = 2 * a0 * delta / np.sqrt(np.maximum(s0 / nrm, 1e-300)) / Z
    P.c_tot.value = a0 * delta / (D0 / nrm) / Z
    P.gamma.value = prob.gamma_dl
    P.noise_dl.value = fixed / nrm
    P.power_left.value = max(1.0 - psi * float(np.sum(np.abs(Rv) ** 2)), 0.0)
    if psi:
        m = prob.echo_weights(x.v)  # (K, J)
        bB = prob.b.conj() @ B  # rows b_j^H B
        Bb = np.einsum("ja,jb->jab", bB.conj(), bB)  # B^H b_j b_j^H B
        vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), prob.hu)) ** 2
        s_ul = np.diag(vu)
        clean = vu.sum(axis=1) - s_ul + 1.0
        bRb = np.abs(prob.b.conj() @ Rv.T) ** 2  # |b_j^H r_l|^2
        bSb = np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1) + bRb.sum(axis=1)
        echo0 = m @ bSb
        budget = (s_ul / prob.gamma_ul - clean) if prob.echo_qos else np.maximum(echo0, 1.0)
        budget = np.maximum(budget, 1e-300)
        for k in range(K):
            P.M[k].value = _herm(np.einsum("j,jab->ab", m[k], Bb) / budget[k])
        P.echo_fixed.value = (m @ bRb.sum(axis=1)) / budget
        # QT of the UL ratio with constant numerator: eps_u^2 = a1 (1 + delta_u) s / (s + clean + echo)^2
        delta_u = s_ul / (clean + echo0)
        c_echo = a1 * (1 + delta_u) * s_ul / (s_ul + clean + echo0) ** 2 * budget
        P.c_echo.value = c_echo / Z
        ub = np.abs(x.u.conj() @ prob.b.T) ** 2  # |u_j^H b_i|^2
        cs = np.zeros(J)
        for j in range(J):
            coeff = -prob.gamma_sens * ub[j] * prob.alpha_s**2
            coeff[j] = prob.gp * ub[j, j] * prob.alpha_s[j] ** 2
            A = np.einsum("i,iab->ab", coeff, Bb)
            r_part = prob.gp * ub[j, j] * prob.alpha_s[j] ** 2 * bRb[j, j] - prob.gamma_sens * sum(
                ub[j, i] * prob.alpha_s[i] ** 2 * bRb[i, i] for i in range(J) if i != j
            )
            sc = 1.0 / max(np.abs(A).max(), 1e-300)
            P.A[j].value = _herm(A * sc)
            cs[j] = sc * (prob.gamma_sens * np.sum(np.abs(x.u[j]) ** 2) - r_part)
        P.c_sens.value = cs
    if not _solve(P.problem, log, "P5"):
        return None, None
    X = np.stack([0.5 * (Xk.value + Xk.value.conj().T) for Xk in P.X])
    W = B @ X @ B.conj().T
    return W, rank_one_ratio(X)


class _VStep:
    """Relaxed P6 over V (eq. (18)) with both UL terms (erratum) and (12c)."""

    def __init__(self, K, Q, psi, qos_echo):
        self.V = [cp.Variable((Q, Q), hermitian=True, name=f"V{k}") for k in range(K)]
        self.Hs = [cp.Parameter((Q, Q), hermitian=True, name=f"Hs{k}") for k in range(K)]  # own signal
        self.Bc = [cp.Parameter((Q, Q), hermitian=True, name=f"Bc{k}") for k in range(K)]  # clean interference + noise
        self.Be = [cp.Parameter((Q, Q), hermitian=True, name=f"Be{k}") for k in range(K)]  # echo
        n_terms = 2 if psi else 1
        self.c = cp.Parameter((K, n_terms), nonneg=True)
        self.e2 = cp.Parameter((K, n_terms), nonneg=True)
        self.gamma = cp.Parameter(nonneg=True)
        cons, obj = [], 0
        for k in range(K):
            V = self.V[k]
            cons += [V >> 0, cp.real(cp.trace(V)) == 1]
            s = cp.real(cp.trace(self.Hs[k] @ V))
            clean = cp.real(cp.trace(self.Bc[k] @ V))
            echo = cp.real(cp.trace(self.Be[k] @ V)) if psi else 0
            # terms: (UL2 = clean) and, when psi = 1, (UL1 = with echo)
            obj = obj + self.c[k, 0] * cp.sqrt(s) - self.e2[k, 0] * (s + clean)
            if psi:
                obj = obj + self.c[k, 1] * cp.sqrt(s) - self.e2[k, 1] * (s + clean + echo)
            constrained = clean + (echo if (psi and qos_echo) else 0)
            cons.append(s >= self.gamma * constrained)  # (12c)
        self.problem = cp.Problem(cp.Maximize(obj), cons)


def v_step(prob: SlotProblem, x: VectorBeams, log: Log):
    """QT + SDP for V (P6); returns (unit v (K, Q) or None, ratios)."""
    K, Q, psi = prob.K, prob.Q, prob.psi
    P = _compiled(("V", K, Q, psi, prob.echo_qos), lambda: _VStep(K, Q, psi, prob.echo_qos))
    _, a1, a2 = prob.weights
    st = prob.state(x)
    hu = prob.hu
    Hu = _outer(hu)
    vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), hu)) ** 2
    s = np.diag(vu)
    scale = np.sum(np.abs(hu) ** 2, axis=1)
    E = None
    if psi:
        S = prob.transmit_cov(x.w, x.r)
        bSb = np.einsum("ja,ab,jb->j", prob.b.conj(), S, prob.b).real
        E = np.einsum("j,jab->ab", prob.alpha_s**2 * bSb, _outer(prob.b))
    c = np.zeros((K, 2 if psi else 1))
    e2 = np.zeros_like(c)
    for k in range(K):
        P.Hs[k].value = _herm(Hu[k] / scale[k])
        P.Bc[k].value = _herm((Hu.sum(axis=0) - Hu[k] + np.eye(Q)) / scale[k])
        if psi:
            P.Be[k].value = _herm(E / scale[k])
        terms = [(a2, st.sinr_ul_clean[k])] + ([(a1, st.sinr_ul_echo[k])] if psi else [])
        for t, (a, gam) in enumerate(terms):
            C = a * (1 + gam) * s[k]
            D = s[k] + s[k] / max(gam, 1e-300)
            eps = np.sqrt(C) / D
            c[k, t] = 2 * eps * np.sqrt(a * (1 + gam) * scale[k])
            e2[k, t] = eps**2 * scale[k]
    P.c.value, P.e2.value, P.gamma.value = c, e2, prob.gamma_ul
    if not _solve(P.problem, log, "P6"):
        return None, None
    V = np.stack([0.5 * (Vk.value + Vk.value.conj().T) for Vk in P.V])
    ratios = rank_one_ratio(V)
    v = matched_vector(V, hu)
    norm = np.linalg.norm(v, axis=1)
    # a V_k orthogonal to h_k (possible only in an inaccurate solve) has no matched vector: use its principal one
    bad = ~(norm > 1e-12)
    if np.any(bad):
        v[bad] = principal_vector(V[bad])
        norm = np.linalg.norm(v, axis=1)
    return v / norm[:, None], ratios


class _RStep:
    """Relaxed P9 over (R, chi) (eq. (25)) with (23)-(24) and (12a)-(12d)."""

    def __init__(self, K, Q, J, echo):
        self.R = [cp.Variable((Q, Q), hermitian=True, name=f"R{j}") for j in range(J)]
        self.chi_dl = cp.Variable(K, nonneg=True)
        self.chi_ul = cp.Variable(K, nonneg=True)
        self.Hd = [cp.Parameter((Q, Q), hermitian=True, name=f"Hd{k}") for k in range(K)]  # row-scaled
        self.phi0_dl = cp.Parameter(K, nonneg=True)  # W part of Phi_dl + noise (scaled)
        self.sig_dl = cp.Parameter(K, nonneg=True)  # tr(Hd_k W_k) (scaled)
        self.inv2th_dl = cp.Parameter(K, nonneg=True)  # 1 / (2 Theta)
        self.th2_dl = cp.Parameter(K, nonneg=True)  # Theta / 2
        self.M = [cp.Parameter((Q, Q), hermitian=True, name=f"M{k}") for k in range(K)]  # echo (scaled by s_k)
        self.phi0_ul = cp.Parameter(K, nonneg=True)
        self.sig_ul = cp.Parameter(K, nonneg=True)
        self.ul_cap = cp.Parameter(nonneg=True)  # 1 / gamma_ul
        self.inv2th_ul = cp.Parameter(K, nonneg=True)
        self.th2_ul = cp.Parameter(K, nonneg=True)
        self.w = cp.Parameter((K, 2), nonneg=True)  # (a0, a1)
        self.power_left = cp.Parameter(nonneg=True)
        self.gamma_dl = cp.Parameter(nonneg=True)
        self.A = [cp.Parameter((Q, Q), hermitian=True, name=f"A{j}") for j in range(J)]  # sensing, own R_j
        self.Bn = [cp.Parameter((Q, Q), hermitian=True, name=f"Bn{j}_{i}") for j in range(J) for i in range(J)]
        self.c_sens = cp.Parameter(J)
        SR = sum(self.R)
        cons = [Rj >> 0 for Rj in self.R]
        cons.append(cp.real(sum(cp.trace(Rj) for Rj in self.R)) <= self.power_left)  # (12d)
        obj = 0
        for k in range(K):
            phi_dl = cp.real(cp.trace(self.Hd[k] @ SR)) + self.phi0_dl[k]
            cons.append(self.sig_dl[k] >= self.gamma_dl * phi_dl)  # (12b)
            cons.append(self.sig_dl[k] >= cp.square(phi_dl) * self.inv2th_dl[k]
                        + self.th2_dl[k] * cp.square(self.chi_dl[k]))  # (23)
            phi_ul = cp.real(cp.trace(self.M[k] @ SR)) + self.phi0_ul[k]
            cons.append(self.sig_ul[k] >= cp.square(phi_ul) * self.inv2th_ul[k]
                        + self.th2_ul[k] * cp.square(self.chi_ul[k]))  # (24), Theta^UL (erratum)
            if echo:
                cons.append(phi_ul <= self.ul_cap)  # (12c) with xi = 1
            obj = obj + self.w[k, 0] * cp.log(1 + self.chi_dl[k]) + self.w[k, 1] * cp.log(1 + self.chi_ul[k])
        for j in range(J):
            lhs = cp.real(cp.trace(self.A[j] @ self.R[j]))
            clutter = sum(cp.real(cp.trace(self.Bn[j * J + i] @ self.R[i])) for i in range(J) if i != j)
            cons.append(lhs - clutter >= self.c_sens[j])  # (12a)
        self.echo = echo
        self.problem = cp.Problem(cp.Maximize(obj), cons)


def r_step(prob: SlotProblem, x: VectorBeams, log: Log, chi_prev, phi_prev):
    """One iteration of Alg. 3: Theta from the previous (Phi, chi), then P9; returns (r, ratios, chi) or None."""
    K, Q, J = prob.K, prob.Q, prob.J
    P = _compiled(("R", K, Q, J, prob.echo_qos), lambda: _RStep(K, Q, J, prob.echo_qos))
    a0, a1, _ = prob.weights
    hd = prob.hd
    nrm = np.sum(np.abs(hd) ** 2, axis=1)
    Hd = _outer(hd)
    g = np.abs(hd.conj() @ x.w.T) ** 2
    sig = np.diag(g)
    phi0 = g.sum(axis=1) - sig + 1.0
    for k in range(K):
        P.Hd[k].value = _herm(Hd[k] / nrm[k])
    P.sig_dl.value = sig / nrm
    P.phi0_dl.value = phi0 / nrm
    (chi_dl, chi_ul), (phi_dl, phi_ul) = chi_prev, phi_prev
    # Theta = Phi / chi at the previous point; (23) divided by nrm:
    # sig/nrm >= (Phi/nrm)^2 nrm/(2 Theta) + Theta chi^2 / (2 nrm)
    th_raw = phi_dl / np.maximum(chi_dl, 1e-12)
    P.inv2th_dl.value = nrm / (2 * th_raw)
    P.th2_dl.value = th_raw / (2 * nrm)
    m = prob.echo_weights(x.v)
    vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), prob.hu)) ** 2
    s = np.diag(vu)
    clean = vu.sum(axis=1) - s + 1.0
    bWb = np.einsum("ja,ab,jb->j", prob.b.conj(), prob.transmit_cov(x.w, np.zeros_like(x.r)), prob.b).real
    Bb = _outer(prob.b)
    # UL rows divided by the UE's signal s_k: (24) reads 1 >= (Phi/s)^2 s/(2 Theta) + Theta chi^2/(2 s),
    # and (12c) with the echo reading Phi/s <= 1/gamma
    for k in range(K):
        P.M[k].value = _herm(np.einsum("j,jab->ab", m[k], Bb) / s[k])
    P.phi0_ul.value = (clean + m @ bWb) / s
    P.sig_ul.value = np.ones(K)
    thu_raw = phi_ul / np.maximum(chi_ul, 1e-12)
    P.inv2th_ul.value = s / (2 * thu_raw)
    P.th2_ul.value = thu_raw / (2 * s)
    P.ul_cap.value = 1.0 / prob.gamma_ul
    P.w.value = np.stack([np.full(K, a0), np.full(K, a1)], axis=1)
    P.power_left.value = max(1.0 - float(np.sum(np.abs(x.w) ** 2)), 0.0)
    P.gamma_dl.value = prob.gamma_dl
    ub = np.abs(x.u.conj() @ prob.b.T) ** 2
    bw = np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1)  # sum_k |b_i^H w_k|^2
    cs = np.zeros(J)
    for j in range(J):
        own = prob.gp * ub[j, j] * prob.alpha_s[j] ** 2
        sc = 1.0 / max(own * prob.Q**2, prob.gamma_sens * np.max(ub[j] * prob.alpha_s**2) * prob.Q**2, 1e-300)
        P.A[j].value = _herm(own * Bb[j] * sc)
        for i in range(J):
            P.Bn[j * J + i].value = _herm(prob.gamma_sens * ub[j, i] * prob.alpha_s[i] ** 2 * Bb[i] * sc)
        clutter_w = prob.gamma_sens * sum(ub[j, i] * prob.alpha_s[i] ** 2 * bw[i] for i in range(J) if i != j)
        cs[j] = sc * (prob.gamma_sens * np.sum(np.abs(x.u[j]) ** 2) + clutter_w - own * bw[j])
    P.c_sens.value = cs
    if not _solve(P.problem, log, "P9"):
        return None
    R = np.stack([0.5 * (Rj.value + Rj.value.conj().T) for Rj in P.R])
    ratios = rank_one_ratio(R)
    r = matched_vector(R, prob.b)  # keeps b_j^H R_j b_j (the sensing signal), shrinks every other term
    chi = (np.asarray(P.chi_dl.value), np.asarray(P.chi_ul.value))
    return r, ratios, chi


class _UStep:
    """P10 (eq. (26)): find U_j >= 0, tr U_j = 1 meeting (12a)."""

    def __init__(self, J, Q):
        self.U = [cp.Variable((Q, Q), hermitian=True, name=f"U{j}") for j in range(J)]
        self.A = [cp.Parameter((Q, Q), hermitian=True, name=f"Au{j}") for j in range(J)]
        cons = []
        for j in range(J):
            cons += [self.U[j] >> 0, cp.real(cp.trace(self.U[j])) == 1, cp.real(cp.trace(self.A[j] @ self.U[j])) >= 0]
        self.problem = cp.Problem(cp.Minimize(0), cons)


def u_step(prob: SlotProblem, x: VectorBeams, log: Log):
    """P10 as printed (a pure feasibility SDP); returns (u (J, Q) or None, ratios)."""
    J, Q = prob.J, prob.Q
    P = _compiled(("U", J, Q), lambda: _UStep(J, Q))
    Bb = _outer(prob.b)
    bw = np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1)
    br = np.abs(np.einsum("ia,ia->i", prob.b.conj(), x.r)) ** 2
    load = prob.alpha_s**2 * (bw + br)  # |alpha_i|^2 b_i^H (R_i + sum W) b_i
    for j in range(J):
        # G_p load_j b_j b_j^H - gamma_s (sum_{i != j} load_i b_i b_i^H + I)
        A = prob.gp * load[j] * Bb[j] - prob.gamma_sens * (
            sum(load[i] * Bb[i] for i in range(J) if i != j) + np.eye(Q)
        )
        P.A[j].value = _herm(A / max(np.abs(A).max(), 1e-300))
    if not _solve(P.problem, log, "P10"):
        return None, None
    U = np.stack([0.5 * (Uj.value + Uj.value.conj().T) for Uj in P.U])
    ratios = rank_one_ratio(U)
    u = matched_vector(U, prob.b)
    return u / np.linalg.norm(u, axis=1, keepdims=True), ratios
