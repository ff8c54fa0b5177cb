"""The previous DL dual search (SLSQP from each start in turn), kept as the reference of tests and benchmarks.

:func:`aisac_teach.beamforming.dual.search_dual` (one batched interior-point ascent over all
starts) replaced it; tests check that the new search is never below this one.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .dual import _softmax, dl_powers, dual_ul_sinr
from .problem import SlotProblem

__all__ = ["search_dual_slsqp"]


def search_dual_slsqp(prob: SlotProblem, rng, n_explore: int = 256, n_local: int = 3, maxiter: int = 300):
    """The previous search (kept as the reference of tests and benchmarks): explore, then SLSQP per start.

    Maximises ``sum_k log(1 + gamma_k(lam))`` over the simplex of dual powers
    subject to ``gamma_k >= gamma_th`` (12b).  The problem is non-concave (which
    users sit at their QoS floor is a combinatorial choice), so a batch of random
    dual powers is evaluated first and the best few seed the local search.

    Returns a list of ``(value, w (K, Q))`` for every locally optimal feasible point, best first.
    """
    K, gm = prob.K, prob.gamma_dl
    # Starts: equal powers; every subset of UEs pushed to a tiny dual power (the QoS-floor
    # users of a local optimum get ~1e-5 of the budget); random log-powers.
    subsets = ((np.arange(2**K)[:, None] >> np.arange(K)[None, :]) & 1) * -12.0 if K <= 10 else np.zeros((0, K))
    T = np.concatenate([np.zeros((1, K)), subsets[1:-1], rng.normal(scale=6.0, size=(n_explore, K))])
    g, _ = dual_ul_sinr(prob, _softmax(T))
    score = np.sum(np.log1p(g), axis=1) + 1e3 * np.minimum(np.log(np.maximum(g, 1e-300) / gm), 0).sum(axis=1)
    order = np.argsort(-score)
    starts = [T[0]] + [T[i] for i in order[: n_local] if i != 0]

    cache = {}

    def terms(t):
        """Objective, constraints and their gradients in t (softmax log-powers), analytically."""
        key = t.tobytes()
        if key in cache:
            return cache[key]
        lam = _softmax(t)
        hd = prob.hd
        A = np.eye(prob.Q) + np.einsum("k,ka,kb->ab", lam, hd, hd.conj())
        X = np.linalg.solve(A, hd.T)  # columns A^{-1} hd_i
        C = hd.conj() @ X  # C[k, i] = hd_k^H A^{-1} hd_i
        q = np.diag(C).real
        lq = np.clip(lam * q, 1e-300, 1.0 - 1e-15)
        dq = -np.abs(C) ** 2  # dq_k / dlam_i
        eye = np.eye(K)
        dlq = eye * q[:, None] + lam[:, None] * dq  # d(lam_k q_k) / dlam_i
        f_grad_lam = (dlq / (1.0 - lq)[:, None]).sum(axis=0)
        c_val = np.log(lq) - np.log1p(-lq) - np.log(gm)
        c_grad_lam = dlq / lq[:, None] + dlq / (1.0 - lq)[:, None]
        J_soft = np.diag(lam) - np.outer(lam, lam)  # dlam_i / dt_j
        out = (-float(-np.sum(np.log1p(-lq))), -(f_grad_lam @ J_soft), c_val, c_grad_lam @ J_soft)
        cache.clear()
        cache[key] = out
        return out

    found = []
    for s in starts:
        res = minimize(
            lambda t: terms(t)[0],
            s,
            jac=lambda t: terms(t)[1],
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda t: terms(t)[2], "jac": lambda t: terms(t)[3]}],
            bounds=[(-30.0, 30.0)] * K,
            options={"maxiter": maxiter, "ftol": 1e-12},
        )
        gam, U = dual_ul_sinr(prob, _softmax(res.x))
        if np.all(gam >= gm * (1 - 1e-9)):
            p = dl_powers(prob, U, gam)
            if np.all(p >= -1e-12):
                p = np.clip(p, 0.0, None)
                p *= min(1.0, 1.0 / p.sum())  # guard rounding: sum p = sum lam = 1
                found.append((float(np.sum(np.log1p(gam))), np.sqrt(p)[:, None] * U, res.x))
    found.sort(key=lambda t: -t[0])
    return found
