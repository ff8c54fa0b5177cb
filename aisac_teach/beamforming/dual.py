"""The DL transmit beams by uplink-downlink duality: a K-dimensional search instead of 2KQ.

With psi = 0 the W-subproblem of P1 is the classic DL sum-rate problem under
per-UE SINR floors (12b) and a sum-power budget (12d).  Its achievable SINR
region equals that of a *dual uplink* with the same total power and MMSE
receivers (Schubert and Boche 2004; Viswanath and Tse 2003): every DL SINR
tuple is reached by the MMSE directions of some dual powers lam (K numbers on a
simplex), with DL powers from a K x K linear system.  So the 2KQ real
variables reduce to K - 1, and the search can afford many starts: the problem
is non-concave (which UEs sit at their QoS floor is a combinatorial choice) and
the local ascents of Alg. 2 stop at very different values from different starts.

With psi = 1 the same beams serve as the starting points of the
echo-aware ascent (:mod:`aisac_teach.beamforming.fast`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .problem import SlotProblem, VectorBeams

__all__ = ["dual_ul_sinr", "dl_powers", "search_dual"]


# ----------------------------------------------------------------------------
# psi = 0: the exact uplink-downlink duality


def dual_ul_sinr(prob: SlotProblem, lam):
    """SINRs of the dual uplink with powers ``lam`` (sum 1 = P_max) and MMSE receivers.

    ``gamma_k = lam_k hd_k^H A_{-k}^{-1} hd_k = lam_k q_k / (1 - lam_k q_k)`` with
    ``A = I + sum_i lam_i hd_i hd_i^H`` and ``q_k = hd_k^H A^{-1} hd_k`` (matrix inversion
    lemma).  Broadcasts over leading axes of ``lam`` (..., K).  Returns (gamma, unit
    MMSE directions (..., K, Q)).
    """
    hd = prob.hd
    lam = np.asarray(lam, float)
    A = np.eye(prob.Q) + np.einsum("...k,ka,kb->...ab", lam, hd, hd.conj())
    X = np.linalg.solve(A, np.broadcast_to(hd.T, A.shape[:-2] + hd.T.shape))  # (..., Q, K)
    X = np.swapaxes(X, -1, -2)
    q = np.einsum("ka,...ka->...k", hd.conj(), X).real
    lq = np.clip(lam * q, 0.0, 1.0 - 1e-15)
    return lq / (1.0 - lq), X / np.linalg.norm(X, axis=-1, keepdims=True)


def dl_powers(prob: SlotProblem, U, gamma) -> np.ndarray:
    """DL powers that give SINRs ``gamma`` with unit beams U: solve ``(D - diag(gamma) Psi) p = gamma``.

    For the dual-uplink MMSE directions the solution is nonnegative and sums to
    the dual uplink's total power (Schubert and Boche's duality).
    """
    G = np.abs(prob.hd.conj() @ U.T) ** 2
    D = np.diag(G)
    Psi = G - np.diag(D)
    return np.linalg.solve(np.diag(D) - gamma[:, None] * Psi, gamma)


def _softmax(t):
    e = np.exp(t - np.max(t, axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def search_dual(prob: SlotProblem, rng, n_explore: int = 256, n_local: int = 3, maxiter: int = 300):
    """Best DL beams for psi = 0 via the dual uplink: explore, then SLSQP from the best starts.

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
