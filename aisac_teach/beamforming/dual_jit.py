"""The dual-uplink search's inner loops compiled (numba): the same algorithm as :mod:`.dual`, without numpy's overhead.

:func:`aisac_teach.beamforming.dual.search_dual` spends its time in two loops over small
K x K matrices (K <= 10): the batched interior-point ascent (``dual._interior_point``) and
the repair of the explored points (``dual._repair``).  In numpy every step of them is a
few dozen calls on arrays of a few hundred numbers, so the calls' overhead, not the
arithmetic, sets the time (the two were three quarters of a psi = 0 slot under cProfile,
16 of 21 ms).  Here the same steps run as compiled loops, one start after another inside each
iteration, so that the starts still advance in lockstep and the pruning compares them
exactly as the batched version does.  The numpy functions stay in :mod:`.dual` as the
readable statement of the method and the reference of ``tests/test_dual_jit.py``, which
checks that both end at the same points.

Every formula is the one of :mod:`.dual` (see there, and the paper's (12b), (13) for the
problem): :func:`sinr_terms` is ``dual._sinr_terms`` for one point, :func:`derivatives`
is ``dual._lagrangian_derivs``, :func:`interior_point` is ``dual._interior_point`` and
:func:`repair` is ``dual._repair``.  The matrix products are written as loops (K <= 10:
no BLAS call, so no thread count can change a sum's order); the inverse of ``I + N`` comes
from a Cholesky factor written out (:func:`_inverse_factor`), the eigendecomposition of the
Newton step is LAPACK's, as in numpy.  The machine code is cached beside this file: the
first slot after an installation or a change here compiles (about 10 s), later processes
load it (a few milliseconds).  ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain
Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["interior_point", "repair", "sinr_terms"]


def _compiled(fn):
    """``numba.njit`` with the machine code cached beside this file, or in memory where nothing is writable.

    numba refuses ``cache=True`` when neither ``__pycache__`` here nor its user-wide folder can be
    written (a read-only installation, the course grader's sandbox): there each process compiles
    once, at its first slot.
    """
    try:
        return njit(cache=True)(fn)
    except RuntimeError:
        return njit(fn)

#: Trial step lengths of the line search (``dual._ALPHAS``).
ALPHAS = 0.25 ** np.arange(4)


@_compiled
def _softmax(t):
    e = np.exp(t - np.max(t))
    return e / np.sum(e)


@_compiled
def _inverse_factor(G, lam):
    """``L^{-1}`` for the Cholesky factor ``L`` of ``A = I + diag(s) G diag(s)``, ``s = sqrt(lam)``.

    ``A`` is Hermitian with every eigenvalue >= 1 (``G`` is a Gram matrix), so the
    factorisation needs no pivoting and cannot fail; ``A^{-1} = L^{-H} L^{-1}``.  By hand,
    since for K <= 10 a LAPACK call costs more than the arithmetic.
    """
    K = lam.size
    s = np.sqrt(lam)
    L = np.zeros((K, K), G.dtype)
    for j in range(K):
        d = 1.0 + (s[j] * s[j]) * G[j, j].real
        for m in range(j):
            d -= abs(L[j, m]) ** 2
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, K):
            acc = (s[i] * s[j]) * G[i, j]
            for m in range(j):
                acc -= L[i, m] * np.conj(L[j, m])
            L[i, j] = acc / d
    Li = np.zeros((K, K), G.dtype)  # forward substitution, column by column
    for j in range(K):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, K):
            acc = 0.0 * L[0, 0]
            for m in range(j, i):
                acc -= L[i, m] * Li[m, j]
            Li[i, j] = acc / L[i, i]
    return Li


@_compiled
def _terms(Ni_diag, log_gm):
    """``(u, one_u, f, c)`` from the diagonal of ``(I + N)^{-1}``, as ``dual._sinr_terms`` forms them."""
    K = Ni_diag.size
    one_u = np.empty(K)
    u = np.empty(K)
    c = np.empty(K)
    f = 0.0
    for k in range(K):
        one_u[k] = min(max(Ni_diag[k], 1e-300), 1.0)
        u[k] = max(1.0 - one_u[k], 1e-300)
        log_one_u = np.log(one_u[k])
        f -= log_one_u
        c[k] = np.log(u[k]) - log_one_u - log_gm[k]
    return u, one_u, f, c


@_compiled
def _value(G, t, log_gm):
    """``(f, c)`` at log-powers ``t``: only the diagonal of ``(I + N)^{-1}``, the column norms of ``L^{-1}``."""
    Li = _inverse_factor(G, _softmax(t))
    K = t.size
    diag = np.zeros(K)
    for k in range(K):
        for i in range(k, K):
            diag[k] += abs(Li[i, k]) ** 2
    _, _, f, c = _terms(diag, log_gm)
    return f, c


@_compiled
def sinr_terms(G, lam, log_gm):
    """``dual._sinr_terms`` at one point ``lam`` (K,): ``(Ni, u, one_u, f, c)``; ``log_gm`` (K,) = log gamma_th."""
    K = lam.size
    Li = _inverse_factor(G, lam)
    Ni = np.zeros((K, K), G.dtype)  # L^{-H} L^{-1}
    for i in range(K):
        for j in range(K):
            acc = 0.0 * Li[0, 0]
            for m in range(max(i, j), K):
                acc += np.conj(Li[m, i]) * Li[m, j]
            Ni[i, j] = acc
    diag = np.empty(K)
    for k in range(K):
        diag[k] = Ni[k, k].real
    u, one_u, f, c = _terms(diag, log_gm)
    return Ni, u, one_u, f, c


@_compiled
def derivatives(G, t, z, log_gm):
    """``dual._lagrangian_derivs`` at one point: ``(f, c, grad f, Jacobian of c, Hessian of f + z.c)`` in ``t``."""
    K = t.size
    lam = _softmax(t)
    Ni, u, one_u, f, c = sinr_terms(G, lam, log_gm)
    s = np.empty(K)
    for k in range(K):
        s[k] = max(np.sqrt(lam[k]), 1e-150)
    C = np.empty((K, K), Ni.dtype)
    P = np.empty((K, K))
    D = np.empty((K, K))  # D[k, j] = du_k / dlam_j
    Jm = np.empty((K, K))  # dlam_i / dT_j
    for k in range(K):
        for j in range(K):
            C[k, j] = ((1.0 if k == j else 0.0) - Ni[k, j]) / (s[k] * s[j])
            P[k, j] = abs(C[k, j]) ** 2
            D[k, j] = (u[k] / max(lam[k], 1e-300) if k == j else 0.0) - lam[k] * P[k, j]
            Jm[k, j] = lam[k] * ((1.0 if k == j else 0.0) - lam[j])
    w1 = 1.0 / one_u
    w2 = w1 / u
    a = w1 + z * w2
    bb = w1 ** 2 - z * (1.0 - 2.0 * u) * w2 ** 2
    al = a * lam
    H_lam = np.empty((K, K))
    for k in range(K):
        for j in range(K):
            csc = 0.0j
            for m in range(K):
                csc += C[k, m] * (al[m] * C[m, j])
            dbd = 0.0
            for m in range(K):
                dbd += D[m, k] * (bb[m] * D[m, j])
            H_lam[k, j] = -(a[k] + a[j]) * P[k, j] + 2.0 * (csc * C[j, k]).real + dbd
    gD = np.zeros(K)  # (w1 @ D)
    aD = np.zeros(K)  # (a @ D)
    for i in range(K):
        for k in range(K):
            gD[i] += w1[k] * D[k, i]
            aD[i] += a[k] * D[k, i]
    gf = np.zeros(K)
    Jc = np.zeros((K, K))
    for j in range(K):
        for i in range(K):
            gf[j] += gD[i] * Jm[i, j]
    for k in range(K):
        for j in range(K):
            acc = 0.0
            for i in range(K):
                acc += (w2[k] * D[k, i]) * Jm[i, j]
            Jc[k, j] = acc
    e = aD * lam
    se = np.sum(e)
    JH = np.zeros((K, K))  # Jm @ H_lam
    for i in range(K):
        for j in range(K):
            for m in range(K):
                JH[i, j] += Jm[i, m] * H_lam[m, j]
    H = np.zeros((K, K))
    for i in range(K):
        for j in range(K):
            acc = 0.0
            for m in range(K):
                acc += JH[i, m] * Jm[m, j]
            H[i, j] = (acc + (e[i] if i == j else 0.0) - e[i] * lam[j] - e[j] * lam[i]
                       + se * (2.0 * lam[i] * lam[j] - (lam[i] if i == j else 0.0)))
    Hs = 0.5 * (H + H.T)
    return f, c, gf, Jc, Hs


@_compiled
def _trial_ok(ft, ct, c, mu, merit0, slope, alpha):
    """``dual._trial_ok`` for one trial point: inside the fraction to the boundary and Armijo on the barrier merit."""
    tau = min(0.01, mu)
    merit = ft
    for k in range(c.size):
        if not ct[k] >= tau * c[k]:
            return False
        merit += mu * np.log(ct[k])
    return merit >= merit0 + 1e-4 * alpha * slope - 1e-13 * abs(merit0)


def interior_point(G, T0, log_gm, mu0=1.0, mu_min=1e-10, max_iter=60, tol=1e-9, prune_at=10, n_polish=6):
    """``dual._interior_point``: every row of ``T0`` (strictly feasible starts) to a KKT point; ``(T, iterations)``.

    The same primal-dual interior-point iteration, with the same safeguards, step
    lengths, barrier updates and pruning as the batched numpy version, row by row.
    ``G`` (K, K) real or complex, ``T0`` (B, K), ``log_gm`` (K,).
    """
    # positional and typed: a compiled function called with keywords takes numba's slow path (~0.4 ms)
    return _interior_point(np.ascontiguousarray(G), np.ascontiguousarray(T0, dtype=float),
                           np.ascontiguousarray(log_gm, dtype=float), float(mu0), float(mu_min), int(max_iter),
                           float(tol), int(prune_at), int(n_polish))


@_compiled
def _interior_point(G, T0, log_gm, mu0, mu_min, max_iter, tol, prune_at, n_polish):
    B, K = T0.shape
    T = T0.copy()
    mu = np.full(B, mu0)
    z = np.empty((B, K))
    for b in range(B):
        _, c0 = _value(G, T[b], log_gm)
        z[b] = mu[b] / c0
    reg = np.full(B, 1e-8)
    f_all = np.full(B, -np.inf)
    active = np.arange(B)
    it = 0
    for it in range(1, max_iter + 1):
        n = active.size
        keep = np.ones(n, np.bool_)
        errs = np.empty(n)
        f_now = np.empty(n)
        for r in range(n):
            b = active[r]
            za = z[b]
            mua = mu[b]
            f, c, gf, Jc, H = derivatives(G, T[b], za, log_gm)
            err = 0.0
            for j in range(K):
                g = gf[j]
                for k in range(K):
                    g += Jc[k, j] * za[k]
                err = max(err, abs(g))
            for k in range(K):
                err = max(err, abs(c[k] * za[k] - mua))
            small = err <= 10.0 * mua
            converged = small and mua <= mu_min * 1.0001 and err <= tol
            if small:
                mua = max(mu_min, min(0.2 * mua, mua ** 1.5))
            sig = za / c
            M = np.empty((K, K))
            rhs = np.empty(K)
            for i in range(K):
                acc = 0.0
                for k in range(K):
                    acc += Jc[k, i] * (mua / c[k])
                rhs[i] = gf[i] + acc
                for j in range(K):
                    acc = 0.0
                    for k in range(K):
                        acc += Jc[k, i] * (sig[k] * Jc[k, j])
                    M[i, j] = acc - H[i, j]
            big = np.max(np.abs(M))
            ev, V = np.linalg.eigh(M + (1.0 / K) * big)  # + max|M| 11^T / K fixes the softmax's flat direction
            shift = max(0.0, -2.0 * ev.min()) + reg[b] * np.max(np.abs(ev)) + 1e-12
            Vr = np.zeros(K)
            for m in range(K):
                for i in range(K):
                    Vr[m] += V[i, m] * rhs[i]
                Vr[m] /= ev[m] + shift
            d = np.zeros(K)
            for i in range(K):
                for m in range(K):
                    d[i] += V[i, m] * Vr[m]
            Jd = np.zeros(K)
            for k in range(K):
                for j in range(K):
                    Jd[k] += Jc[k, j] * d[j]
            dz = mua / c - za - sig * Jd
            slope = np.sum(rhs * d)
            merit0 = f + mua * np.sum(np.log(c))
            alpha = 0.0
            f_new = f
            c_new = c
            for q in range(ALPHAS.size):
                ft, ct = _value(G, T[b] + ALPHAS[q] * d, log_gm)
                if _trial_ok(ft, ct, c, mua, merit0, slope, ALPHAS[q]):
                    alpha, f_new, c_new = ALPHAS[q], ft, ct
                    break
            moved = alpha > 0.0
            reg[b] = max(reg[b] * 0.25, 1e-10) if moved else min(reg[b] * 16.0, 1e6)
            T[b] = T[b] + alpha * d
            # multipliers: fraction to the boundary, then within a factor 1e10 of mu / c (IPOPT's safeguard)
            az = np.inf
            for k in range(K):
                if dz[k] < 0:
                    az = min(az, -0.99 * za[k] / dz[k])
            step = min(alpha, min(1.0, az))
            for k in range(K):
                z[b, k] = min(max(za[k] + step * dz[k], mua / (1e10 * c_new[k])), 1e10 * mua / c_new[k])
            mu[b] = mua
            stalled = (not moved) and mua <= mu_min * 1.0001 and err <= 1e-6
            keep[r] = not (converged or stalled or reg[b] >= 1e6)
            f_now[r] = f_new
            f_all[b] = f_new
            errs[r] = err
        if it == prune_at and n > n_polish:
            top = np.argsort(-f_now)[:n_polish]
            chosen = np.zeros(n, np.bool_)
            chosen[top] = True
            keep &= chosen
        if it >= prune_at:
            # nearly converged below the best point so far: it cannot become the best
            best = np.max(f_all)
            keep &= ~((errs <= 1e-4) & (f_now < best - 1e-6 * abs(best)))
        active = active[keep]
        if active.size == 0:
            break
    return T, it


def repair(G, T, log_gm, rounds=10, margin=0.05, keep_best=None):
    """``dual._repair``: lift each UE below its floor (12b) by its shortfall, round after round; ``(T, f, c)``."""
    return _repair(np.ascontiguousarray(G), np.ascontiguousarray(T, dtype=float),
                   np.ascontiguousarray(log_gm, dtype=float), int(rounds), float(margin),
                   -1 if keep_best is None else int(keep_best))


@_compiled
def _repair(G, T, log_gm, rounds, margin, keep_best):
    """The compiled :func:`repair` (``keep_best`` < 0: no limit)."""
    T = T.copy()
    B, K = T.shape
    lam = np.empty((B, K))
    f = np.empty(B)
    c = np.empty((B, K))
    for b in range(B):
        lam[b] = _softmax(T[b])
        fb, cb = _value(G, T[b], log_gm)
        f[b] = fb
        c[b] = cb
    below = np.zeros(B, np.bool_)
    for b in range(B):
        below[b] = np.any(c[b] < margin)
    act = np.flatnonzero(below)
    for r in range(rounds):
        if act.size == 0:
            break
        still = np.zeros(act.size, np.bool_)
        for i in range(act.size):
            b = act[i]
            for k in range(K):
                if c[b, k] < margin:
                    T[b, k] += min(margin - c[b, k], 30.0) / max(1.0 - lam[b, k], 1e-3)
            lam[b] = _softmax(T[b])
            fb, cb = _value(G, T[b], log_gm)
            f[b] = fb
            c[b] = cb
            still[i] = np.any(c[b] < margin)
            if r >= 1:
                still[i] = still[i] and np.min(c[b]) > -2.0
        act = act[still]
        if keep_best >= 0 and r >= 1 and act.size > keep_best:
            act = act[np.argsort(-f[act])[:keep_best]]
    return T, f, c
