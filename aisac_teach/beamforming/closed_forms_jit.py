"""Small kernels of ``method="fast"`` compiled (numba): the same arithmetic as their numpy statements.

In numpy each of these is a few dozen calls on arrays of a few hundred numbers, so the calls'
overhead, not the arithmetic, sets the time (measured on a 12-antenna, 6-UE slot of
``benchmarks/bench_beamforming.py``):

* :func:`pareto_lambda` is :func:`aisac_teach.beamforming.receivers.pareto_lambda`: each UE's
  Pareto weight of the psi = 1 UL combiner (P6, eq. (18)), by the coarse and the refined grid
  (0.34 of the 0.50 ms of a call of ``ul_combiners``; about 15 calls a slot);
* :func:`pareto_combiners` is :func:`aisac_teach.beamforming.receivers.pareto_combiners`: the
  whole psi = 1 combiner per UE (the pencil on J + 1 directions, :func:`pareto_lambda`, the
  combiner of the weight found), with the triangular solves written out;
* :func:`budget_multiplier` is :func:`aisac_teach.beamforming.steps.budget_multiplier`: the
  least ``mu >= 0`` of the W step's KKT condition (the quadratic transform's subproblem, eq. (17)
  with the power budget (12d)), by bisection (0.5 of the 0.55 ms of a closed-form W step);
* :func:`beam_model_evaluate` is ``polish._BeamModel.evaluate_numpy``: the objective, every
  constraint of (P1a)-(P1d) and their exact gradients in the beams, which SLSQP calls thousands
  of times a slot where the beam polish runs (0.24 ms a call in numpy, 0.02 ms compiled).

The numpy functions stay where they are as the readable statement of each and the reference of
the tests (``tests/test_closed_forms_jit.py``, ``tests/test_polish.py``).  Each sum here runs from
its first term, where numpy sums 8 or more terms pairwise and matrix products go to BLAS, so the
two agree to rounding, not always to the last bit (and a local method such as SLSQP can then end
at another KKT point: README, Measurements).  The machine code is cached as in :mod:`.dual_jit`;
``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python.
"""

from __future__ import annotations

import math

import numpy as np

from .dual_jit import _compiled

__all__ = ["beam_model_evaluate", "budget_multiplier", "pareto_combiners", "pareto_lambda"]


@_compiled
def _best_on_grid(lam_k, mu_k, c2_k, pk, th, w1, w2, constrain_echo):
    """The weight of ``lam_k`` that ``receivers.pareto_lambda`` picks for one UE: the best rate that
    meets the UL QoS, else the largest constrained SINR (the first of equals, as numpy's argmax)."""
    best_rate, best_lam = -np.inf, -1.0
    best_con, best_con_lam = -np.inf, lam_k[0]
    for a in range(lam_k.size):
        lam = lam_k[a]
        sd = 0.0
        q_clean = 0.0
        q_echo = 0.0
        for i in range(mu_k.size):
            d = 1.0 / (1.0 + lam * (mu_k[i] - 1.0))
            sd += d * c2_k[i]
            q_clean += d * d * c2_k[i]
            q_echo += mu_k[i] * (d * d) * c2_k[i]
        g = sd * sd
        s_echo = pk * g / q_echo
        s_clean = pk * g / q_clean
        con = s_echo if constrain_echo else s_clean
        if con >= th:
            rate = w1 * math.log2(1.0 + s_echo) + w2 * math.log2(1.0 + s_clean)
            if rate > best_rate:
                best_rate, best_lam = rate, lam
        if con > best_con:
            best_con, best_con_lam = con, lam
    return best_lam if best_rate > -np.inf else best_con_lam


@_compiled
def pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo, grid, n_fine):
    """Each UE's Pareto weight (K,): :func:`aisac_teach.beamforming.receivers.pareto_lambda`.

    ``mu``, ``c2`` (K, J + 1): the pencil's eigenvalues and h's weights on its eigenvectors;
    ``grid`` the coarse grid over [0, 1], then ``n_fine`` points over one coarse step either side.
    """
    K = mu.shape[0]
    out = np.empty(K)
    step = grid[1] - grid[0]
    offsets = np.linspace(-step, step, n_fine)
    fine = np.empty(n_fine)
    for k in range(K):
        lam0 = _best_on_grid(grid, mu[k], c2[k], pk, th, w1, w2, constrain_echo)
        for a in range(n_fine):
            fine[a] = min(max(lam0 + offsets[a], 0.0), 1.0)
        out[k] = _best_on_grid(fine, mu[k], c2[k], pk, th, w1, w2, constrain_echo)
    return out


@_compiled
def _power_at(lam, zz, mu):
    """``sum_i zz_i / (lam_i + mu)^2``; inf where a zero denominator meets a nonzero zz, NaN where 0 / 0 (numpy's)."""
    p = 0.0
    for i in range(lam.size):
        den = lam[i] + mu
        if den == 0.0:
            if zz[i] == 0.0:
                return np.nan
            p = np.inf
        else:
            p += zz[i] / (den * den)
    return p


@_compiled
def budget_multiplier(lam, zz, power):
    """The least ``mu >= 0`` with ``sum_i zz_i / (lam_i + mu)^2 <= power``: :func:`aisac_teach.beamforming.steps.budget_multiplier`."""
    lam_max = max(np.max(lam), 0.0)
    tiny = 1e-12 * max(lam_max, 1e-300)
    if np.min(lam) > tiny and _power_at(lam, zz, 0.0) <= power:
        return 0.0
    lo, hi = 0.0, max(math.sqrt(np.sum(zz) / power), 1e-300)
    while _power_at(lam, zz, hi) > power:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _power_at(lam, zz, mid) > power:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return hi


@_compiled
def beam_model_evaluate(z, C, G, s, clean, m, a, un, const, a0, a1, gam_dl, gam_ul, gam_s, gp, echo):
    """``_BeamModel.evaluate_numpy`` compiled: objective (nats), gradient, constraints, Jacobian at ``z``.

    ``z`` the real coordinates ``[Re B, Im B]`` of the beams ``B`` (N = K + J rows, r columns),
    ``C`` (K + J, r) the projections (``Y = C^* B^T``), ``G`` (r, r) the metric of the norms,
    ``s``, ``clean``, ``m`` the UL terms and ``a``, ``un`` the sensing terms of the fixed
    receivers: see :class:`aisac_teach.beamforming.polish._BeamModel` for every formula.
    """
    K, J = s.size, a.shape[0]
    N, r = K + J, C.shape[1]
    n = z.size // 2
    B = np.empty((N, r), np.complex128)
    for i in range(N):
        for t in range(r):
            B[i, t] = z[i * r + t] + 1j * z[n + i * r + t]
    Y = np.zeros((N, N), np.complex128)  # Y[c, n] = c_c^H x_n
    for c in range(N):
        for i in range(N):
            acc = 0.0j
            for t in range(r):
                acc += np.conj(C[c, t]) * B[i, t]
            Y[c, i] = acc
    P = np.empty((N, N))
    for c in range(N):
        for i in range(N):
            P[c, i] = Y[c, i].real ** 2 + Y[c, i].imag ** 2
    T = np.empty(K)
    D = np.empty(K)
    sig = np.empty(K)
    for k in range(K):
        T[k] = 1.0
        for i in range(N):
            T[k] += P[k, i]
        sig[k] = P[k, k]
        D[k] = T[k] - sig[k]
    bSb = np.zeros(J)
    for j in range(J):
        for i in range(N):
            bSb[j] += P[K + j, i]
    ce = np.empty(K)
    obj = const
    for k in range(K):
        ce[k] = clean[k]
        for j in range(J):
            ce[k] += m[k, j] * bSb[j]
        obj += a0 * (np.log(T[k]) - np.log(D[k])) + a1 * (np.log(s[k] + ce[k]) - np.log(ce[k]))
    M = K + (K if echo else 0) + 1 + J
    dP = np.zeros((M + 1, N, N))  # row M: the objective
    dnorm = np.zeros((M + 1, N))
    cons = np.empty(M)
    for k in range(K):  # the objective's DL part, and (P1b): sig_k / (gamma D_k) - 1
        for i in range(N):
            dP[M, k, i] = a0 * (1.0 / T[k] - 1.0 / D[k])
            dP[k, k, i] = -sig[k] / (gam_dl * D[k] ** 2)
        dP[M, k, k] = a0 / T[k]
        dP[k, k, k] = 1.0 / (gam_dl * D[k])
        cons[k] = sig[k] / (gam_dl * D[k]) - 1.0
    for j in range(J):  # the objective's UL part: through the echo b_j^H S b_j
        acc = 0.0
        for k in range(K):
            acc += a1 * (1.0 / (s[k] + ce[k]) - 1.0 / ce[k]) * m[k, j]
        for i in range(N):
            dP[M, K + j, i] = acc
    row = K
    if echo:  # (P1c) with the echo: s_k / (gamma_ul ce_k) - 1
        for k in range(K):
            for j in range(J):
                v = -s[k] * m[k, j] / (gam_ul * ce[k] ** 2)
                for i in range(N):
                    dP[row + k, K + j, i] = v
            cons[row + k] = s[k] / (gam_ul * ce[k]) - 1.0
        row += K
    power = 0.0  # (P1d): 1 - sum_n x_n^H G x_n
    for i in range(N):
        dnorm[row, i] = -1.0
        for t in range(r):
            for u in range(r):
                power += (np.conj(B[i, t]) * G[t, u] * B[i, u]).real
    cons[row] = 1.0 - power
    row += 1
    tt = np.empty(J)  # (P1a), eq. (9): t_i = sum_k P[K + i, k] + P[K + i, K + i]
    for i in range(J):
        tt[i] = P[K + i, K + i]
        for k in range(K):
            tt[i] += P[K + i, k]
    for j in range(J):
        Dj = un[j]
        for i in range(J):
            if i != j:
                Dj += a[j, i] * tt[i]
        num = gp * a[j, j] * tt[j]
        for i in range(J):
            dt = gp * a[j, j] / (gam_s * Dj) if i == j else -num * a[j, i] / (gam_s * Dj ** 2)
            for k in range(K):
                dP[row + j, K + i, k] = dt
            dP[row + j, K + i, K + i] = dt
        cons[row + j] = num / (gam_s * Dj) - 1.0
    BG = np.zeros((N, r), np.complex128)  # (B G^T)[n, a] = sum_b B[n, b] G[a, b]
    for i in range(N):
        for t in range(r):
            for u in range(r):
                BG[i, t] += B[i, u] * G[t, u]
    grads = np.empty((M + 1, 2 * n))
    for f in range(M + 1):  # d f / d x_n^* = sum_c dP[c, n] Y[c, n] c_c + dnorm_n (G x)_n
        for i in range(N):
            for t in range(r):
                g = dnorm[f, i] * BG[i, t]
                for c in range(N):
                    if dP[f, c, i] != 0.0:
                        g += dP[f, c, i] * Y[c, i] * C[c, t]
                grads[f, i * r + t] = 2.0 * g.real
                grads[f, n + i * r + t] = 2.0 * g.imag
    return obj, grads[M].copy(), cons, grads[:M].copy()


@_compiled
def _forward(L, b):
    """``L^{-1} b`` for a lower-triangular L (Q, Q) and b (Q, n)."""
    Q, n = b.shape
    x = np.empty((Q, n), np.complex128)
    for c in range(n):
        for i in range(Q):
            acc = b[i, c]
            for t in range(i):
                acc -= L[i, t] * x[t, c]
            x[i, c] = acc / L[i, i]
    return x


@_compiled
def _backward_conj(L, b):
    """``L^{-H} b`` for a lower-triangular L (Q, Q) and a vector b (Q,)."""
    Q = b.size
    x = np.empty(Q, np.complex128)
    for i in range(Q - 1, -1, -1):
        acc = b[i]
        for t in range(i + 1, Q):
            acc -= np.conj(L[t, i]) * x[t]
        x[i] = acc / np.conj(L[i, i])
    return x


@_compiled
def pareto_combiners(B_clean, F, h, pk, th, w1, w2, constrain_echo, grid, n_fine):
    """The psi = 1 UL combiners (K, Q), unit norm: :func:`aisac_teach.beamforming.receivers.pareto_combiners`.

    Per UE: the Cholesky factor of ``B_clean[k]``, the SVD of ``L^{-1} F`` (LAPACK's, as numpy's),
    the Pareto weight of :func:`pareto_lambda`, then ``L^{-H}`` of the whitened combiner; the
    triangular solves are written out (numpy's ``solve`` factors L again).
    """
    K, Q = h.shape
    J = F.shape[1]
    out = np.empty((K, Q), np.complex128)
    mu = np.ones((1, J + 1))
    c2 = np.empty((1, J + 1))
    rhs = np.empty((Q, J + 1), np.complex128)
    for k in range(K):
        L = np.linalg.cholesky(B_clean[k])
        for i in range(Q):
            rhs[i, 0] = h[k, i]
            for j in range(J):
                rhs[i, j + 1] = F[i, j]
        Z = _forward(L, rhs)
        ht = Z[:, 0].copy()
        e, sv, _ = np.linalg.svd(np.ascontiguousarray(Z[:, 1:]), full_matrices=False)
        c = np.zeros(J, np.complex128)  # c = e^H ht, h_perp = ht - e c: ht's part off the echo span
        h_perp = ht.copy()
        for j in range(J):
            for i in range(Q):
                c[j] += np.conj(e[i, j]) * ht[i]
            for i in range(Q):
                h_perp[i] -= e[i, j] * c[j]
        for j in range(J):
            mu[0, j] = 1.0 + sv[j] ** 2
            c2[0, j] = abs(c[j]) ** 2
        c2[0, J] = np.sum(np.abs(h_perp) ** 2)
        lam = pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo, grid, n_fine)[0]
        white = h_perp.copy()
        for j in range(J):
            white += e[:, j] * (c[j] / (1.0 + lam * (mu[0, j] - 1.0)))
        v = _backward_conj(L, white)
        out[k] = v / np.sqrt(np.sum(np.abs(v) ** 2))
    return out
