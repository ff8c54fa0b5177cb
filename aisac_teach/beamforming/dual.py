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

How the search runs (:func:`search_dual`): every quantity is K x K (the
Woodbury form of the MMSE SINRs, :func:`_sinr_terms`; real arithmetic for the
vertical ULA, :func:`_gram`); a few hundred explored dual powers, lifted to
their QoS floors (:func:`_repair`), seed two dozen starts that one primal-dual
interior-point method advances together (:func:`_interior_point`: analytic
gradients and Hessians, one batched Newton step per iteration, the scheme of
IPOPT, Waechter and Biegler 2006); when no explored point meets the floors, the
balanced max-min point (:func:`balanced_dual_powers`) does.  The repair and the interior
point are written here in batched numpy, the statement of the method; :func:`search_dual`
runs the same two loops compiled (:mod:`aisac_teach.beamforming.dual_jit`, 2.8x faster per
psi = 0 slot), which the tests check against these.  The previous
search (SLSQP from each start in turn, ~10x slower) is kept as
:func:`aisac_teach.beamforming.dual_slsqp.search_dual_slsqp`, the reference of the tests and benchmarks.

With psi = 1 the same beams serve as the starting points of the
echo-aware ascent (:mod:`aisac_teach.beamforming.fast`).
"""

from __future__ import annotations

import numpy as np

from . import dual_jit
from .problem import SlotProblem

__all__ = ["dual_ul_sinr", "dl_powers", "search_dual", "balanced_dual_powers"]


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


# ----------------------------------------------------------------------------
# the batched search: every start advanced together by a damped Newton ascent
# of a log-barrier function, all in K x K algebra (Woodbury) instead of Q x Q


def _gram(prob: SlotProblem) -> np.ndarray:
    """``G[k, i] = hd_k^H hd_i``, the only channel data the dual-uplink SINRs depend on; real when possible.

    The SINRs are invariant to a phase rotation of each UE's channel
    (``G -> Phi^H G Phi``, ``Phi`` diagonal unitary).  For the vertical ULA the
    rotation that makes row 0 real makes the whole Gram matrix real (the steering
    vectors are conjugate-symmetric about the array centre up to a phase), and
    real arithmetic halves the cost of every step of the search.  Other channels
    keep the complex matrix.
    """
    G = prob.hd.conj() @ prob.hd.T
    G = 0.5 * (G + G.conj().T)
    ph = np.exp(-1j * np.angle(G[0]))
    Gr = ph.conj()[:, None] * G * ph[None, :]
    if np.max(np.abs(Gr.imag)) <= 1e-12 * np.max(np.abs(G)):
        return 0.5 * (Gr.real + Gr.real.T)
    return G


def _sinr_terms(G, lam, gm):
    """Dual-uplink SINR terms at dual powers ``lam`` (..., K) by K x K algebra.

    With ``s = sqrt(lam)`` and ``N = diag(s) G diag(s)`` (``G`` from :func:`_gram`),
    the matrix inversion lemma gives ``1 / (1 + gamma_k) = [(I + N)^{-1}]_kk`` and
    ``C = H^H A^{-1} H = diag(s)^{-1} (I - (I + N)^{-1}) diag(s)^{-1}`` for
    ``A = I + sum_i lam_i hd_i hd_i^H``: a K x K Hermitian inverse instead of the
    Q x Q solve of :func:`dual_ul_sinr`, and ``1 - u_k`` comes out without cancellation.

    Returns ``Ni = (I + N)^{-1}``, ``u_k = lam_k q_k = gamma_k / (1 + gamma_k)``, the
    objective ``f = sum_k log(1 + gamma_k)`` and ``c_k = log(gamma_k / gamma_th)``.
    """
    K = G.shape[0]
    s = np.sqrt(lam)
    A = (s[..., :, None] * s[..., None, :]) * G
    A.reshape(A.shape[:-2] + (K * K,))[..., :: K + 1] += 1.0  # + I, in place
    Ni = np.linalg.inv(A)
    one_u = np.minimum(np.maximum(Ni.reshape(A.shape[:-2] + (K * K,))[..., :: K + 1].real, 1e-300), 1.0)
    u = np.maximum(1.0 - one_u, 1e-300)
    log_one_u = np.log(one_u)
    f = -np.sum(log_one_u, axis=-1)
    c = np.log(u) - log_one_u - np.log(gm)
    return Ni, u, one_u, f, c


def _lagrangian_derivs(G, T, z, gm):
    """Objective, QoS terms and their derivatives in the softmax log-powers ``T`` (B, K), analytically.

    With ``lam = softmax(T)``, ``C`` from :func:`_sinr_terms` and ``u_k = lam_k q_k``:
    ``dq_k/dlam_j = -|C_kj|^2`` and ``d2 q_k / dlam_j dlam_l = 2 Re(C_kl C_lj C_jk)``, so
    every derivative of ``f = -sum_k log(1 - u_k) = sum_k log(1 + gamma_k)`` (the DL
    sum rate of (13) by the duality) and of ``c_k = log(gamma_k / gamma_th)`` (12b)
    is a product of K x K matrices; the softmax chain rule maps them to ``T``.

    Returns ``f (B,), c (B, K), grad f (B, K), Jacobian of c (B, K, K)`` and the
    Hessian of the Lagrangian ``f + sum_k z_k c_k`` (B, K, K).
    """
    K = G.shape[0]
    lam = _softmax(T)
    Ni, u, one_u, f, c = _sinr_terms(G, lam, gm)
    eye = np.eye(K)
    s = np.maximum(np.sqrt(lam), 1e-150)
    C = (eye - Ni) / (s[..., :, None] * s[..., None, :])
    P = np.abs(C) ** 2
    D = (u / np.maximum(lam, 1e-300))[..., :, None] * eye - lam[..., :, None] * P  # D[k, j] = du_k / dlam_j
    w1 = 1.0 / one_u  # df / du_k
    w2 = w1 / u  # dc_k / du_k
    a = w1 + z * w2  # weight of the Hessian of u_k in the Lagrangian
    bb = w1**2 - z * (1.0 - 2.0 * u) * w2**2  # weight of grad u_k grad u_k^T
    Jm = lam[..., :, None] * (eye - lam[..., None, :])  # dlam_i / dT_j (symmetric)
    CSC = C @ ((a * lam)[..., :, None] * C)
    H_lam = (-(a[..., :, None] + a[..., None, :]) * P + 2.0 * (CSC * np.swapaxes(C, -1, -2)).real
             + np.swapaxes(D, -1, -2) @ (bb[..., :, None] * D))
    gf = ((w1[..., None, :] @ D) @ Jm)[..., 0, :]
    Jc = (w2[..., :, None] * D) @ Jm
    e = ((a[..., None, :] @ D)[..., 0, :]) * lam  # lam_i dL/dlam_i
    se = e.sum(axis=-1)[:, None, None]
    el = e[..., :, None] * lam[..., None, :]
    H = Jm @ H_lam @ Jm + e[..., :, None] * eye - el - np.swapaxes(el, -1, -2) + se * (2.0 * lam[..., :, None] * lam[..., None, :] - lam[..., :, None] * eye)
    return f, c, gf, Jc, 0.5 * (H + np.swapaxes(H, -1, -2))


def balanced_dual_powers(prob: SlotProblem, max_iter: int = 500, tol: float = 1e-12):
    """Dual powers that balance every dual-uplink SINR (the max-min SINR point under the budget).

    The normalised fixed point ``lam_k <- (1 / q_k^-) / sum_i (1 / q_i^-)`` of the
    interference functions ``lam_k / gamma_k(lam) = 1 / q_k^-(lam)`` (Schubert and
    Boche 2004) converges to the powers at which all SINRs are equal; by the
    duality that common SINR is the largest DL minimum SINR reachable with P_max.
    So the floors (12b) can be met iff it is >= gamma_th, and when it exceeds
    gamma_th the point is a strictly feasible start for the barrier ascent.

    Returns ``(lam (K,), common SINR)``.
    """
    G = _gram(prob)
    K = prob.K
    lam = np.full(K, 1.0 / K)
    for _ in range(max_iter):
        _, u, one_u, _, _ = _sinr_terms(G, lam, 1.0)
        inv = lam * one_u / u  # 1 / q_k^- = lam_k / gamma_k
        new = inv / inv.sum()
        done = np.max(np.abs(new - lam) / lam) <= tol
        lam = new
        if done:
            break
    _, u, one_u, _, _ = _sinr_terms(G, lam, 1.0)
    return lam, float(np.min(u / one_u))


_ALPHAS = 0.25 ** np.arange(4)  # trial step lengths, all evaluated in one batched call


def _interior_point(G, T0, gm, mu0=1.0, mu_min=1e-10, max_iter=60, tol=1e-9, prune_at=10, n_polish=6):
    """Advance every row of ``T0`` (strictly feasible starts) to a KKT point of the DL sum-rate problem.

    A primal-dual interior-point method (the scheme of IPOPT, Waechter and
    Biegler 2006) run on all starts at once: for ``max f(T)`` s.t. ``c(T) >= 0``
    with multipliers ``z``, each Newton step of the perturbed KKT conditions
    ``grad f + Jc^T z = 0``, ``c_k z_k = mu`` solves the condensed system
    ``(-H_L + Jc^T diag(z / c) Jc) d = grad f + Jc^T (mu / c)``; the matrix is made
    positive definite (the problem is non-concave) by an eigenvalue shift that
    grows while the line search fails; the step length is the longest of
    ``_ALPHAS`` that keeps ``c >= min(0.01, mu) c_old`` (fraction to the boundary) and raises the barrier merit
    ``f + mu sum log c`` (Armijo), all trial points evaluated in one batch; ``mu``
    falls superlinearly once a start's KKT error is below ``10 mu``.  Starts leave
    the batch when converged (KKT error <= ``tol`` at ``mu_min``); after
    ``prune_at`` iterations only the ``n_polish`` best (by the objective so far)
    continue, the others keep their (strictly feasible) current point.

    Returns the final ``T`` (B, K) and the number of iterations.
    """
    B, K = T0.shape
    T = T0.copy()
    _, _, _, _, c0 = _sinr_terms(G, _softmax(T), gm)
    mu = np.full(B, float(mu0))
    z = mu[:, None] / c0
    reg = np.full(B, 1e-8)
    f_all = np.full(B, -np.inf)
    ones = np.ones((K, K)) / K  # fixes the softmax's flat direction T + s 1
    nA = _ALPHAS.size
    active = np.arange(B)
    rows = np.arange(B)
    it = 0
    for it in range(1, max_iter + 1):
        Ta, za, mua, rega = T[active], z[active], mu[active], reg[active]
        n = active.size
        f, c, gf, Jc, H = _lagrangian_derivs(G, Ta, za, gm)
        JcT = np.swapaxes(Jc, -1, -2)
        err = np.maximum(np.abs(gf + (JcT @ za[..., None])[..., 0]).max(axis=-1),
                         np.abs(c * za - mua[:, None]).max(axis=-1))
        small = err <= 10.0 * mua
        converged = small & (mua <= mu_min * 1.0001) & (err <= tol)
        mua = np.where(small, np.maximum(mu_min, np.minimum(0.2 * mua, mua**1.5)), mua)
        sig = za / c
        M = JcT @ (sig[..., :, None] * Jc) - H
        rhs = gf + (JcT @ (mua[:, None] / c)[..., None])[..., 0]
        ev, V = np.linalg.eigh(M + ones * np.abs(M).max(axis=(-1, -2))[:, None, None])
        shift = np.maximum(0.0, -2.0 * ev.min(axis=-1)) + rega * np.abs(ev).max(axis=-1) + 1e-12
        d = (V @ ((np.swapaxes(V, -1, -2) @ rhs[..., None])[..., 0] / (ev + shift[:, None]))[..., None])[..., 0]
        dz = mua[:, None] / c - za - sig * (Jc @ d[..., None])[..., 0]
        slope = np.sum(rhs * d, axis=-1)
        merit0 = f + mua * np.sum(np.log(c), axis=-1)
        # trial points: the full step for every start, the shorter ones only where it fails
        ft = np.full((n, nA), -np.inf)
        ct = np.full((n, nA, K), -np.inf)
        ok = np.zeros((n, nA), bool)
        _, _, _, ft[:, 0], ct[:, 0] = _sinr_terms(G, _softmax(Ta + d), gm)
        ok[:, :1] = _trial_ok(ft[:, :1], ct[:, :1], c, mua, merit0, slope, _ALPHAS[:1])
        back = np.flatnonzero(~ok[:, 0])
        if back.size:
            Tt = (Ta[back, None, :] + _ALPHAS[None, 1:, None] * d[back, None, :]).reshape(-1, K)
            _, _, _, fb, cb = _sinr_terms(G, _softmax(Tt), gm)
            ft[back, 1:] = fb.reshape(back.size, nA - 1)
            ct[back, 1:] = cb.reshape(back.size, nA - 1, K)
            ok[back, 1:] = _trial_ok(ft[back, 1:], ct[back, 1:], c[back], mua[back], merit0[back], slope[back],
                                     _ALPHAS[1:])
        moved = ok.any(axis=-1)
        first = np.argmax(ok, axis=-1)
        alpha = np.where(moved, _ALPHAS[first], 0.0)
        reg[active] = np.where(moved, np.maximum(rega * 0.25, 1e-10), np.minimum(rega * 16.0, 1e6))
        T[active] = Ta + alpha[:, None] * d
        # multipliers: fraction to the boundary, then kept within a factor 1e10 of mu / c (IPOPT's safeguard)
        neg = dz < 0
        az = np.minimum(1.0, np.min(np.where(neg, -0.99 * za / np.where(neg, dz, -1.0), np.inf), axis=-1))
        c_new = np.where(moved[:, None], ct[rows[:n], first], c)
        z[active] = np.clip(za + np.minimum(alpha, az)[:, None] * dz, mua[:, None] / (1e10 * c_new),
                            1e10 * mua[:, None] / c_new)
        mu[active] = mua
        stalled = ~moved & (mua <= mu_min * 1.0001) & (err <= 1e-6)
        keep = ~(converged | stalled | (reg[active] >= 1e6))
        f_now = np.where(moved, ft.reshape(n, nA)[rows[:n], first], f)
        f_all[active] = f_now
        if it == prune_at and active.size > n_polish:
            keep &= np.isin(np.arange(n), np.argsort(-f_now)[:n_polish])
        if it >= prune_at:
            # nearly converged below the best point so far: it cannot become the best
            keep &= ~((err <= 1e-4) & (f_now < f_all.max() - 1e-6 * abs(f_all.max())))
        active = active[keep]
        if active.size == 0:
            break
    return T, it


def _trial_ok(ft, ct, c, mu, merit0, slope, alphas):
    """Which trial steps (lengths ``alphas``, values ``ft`` (n, m), ``ct`` (n, m, K)) keep ``c`` inside and pass Armijo.

    Inside: every ``c_k`` keeps at least ``min(0.01, mu)`` of its value (fraction to the
    boundary); Armijo on the barrier merit ``f + mu sum log c``.  Returns (n, m) booleans.
    """
    inside = np.all(ct >= np.minimum(0.01, mu)[:, None, None] * c[:, None, :], axis=-1)  # tau = max(0.99, 1 - mu)
    merit = ft + mu[:, None] * np.sum(np.log(np.where(inside[..., None], ct, 1.0)), axis=-1)
    return inside & (merit >= merit0[:, None] + 1e-4 * alphas[None, :] * slope[:, None] - 1e-13 * np.abs(merit0)[:, None])


def _repair(G, T, gm, rounds: int = 10, margin: float = 0.05, keep_best: int | None = None):
    """Lift the log-power of every UE below its QoS floor (12b) by its shortfall, round after round.

    ``log gamma_k`` rises by ``(1 - lam_k)`` per unit of ``T_k`` (the MMSE gain
    ``q_k^-`` does not depend on ``lam_k``), so each round nearly closes the gap; the
    others' SINRs fall a little (more interference), hence the rounds (a Yates
    power-control iteration in log form).  Only the points still below a floor
    are re-evaluated, and after two rounds only those within a factor e^2 of it
    (and, with ``keep_best``, only the ``keep_best`` of them with the largest objective:
    the search starts from a few dozen points, and the rounds creep for most of the others).
    Explored points that set users a little too low (e.g. the subset starts)
    become strictly feasible starts.  Returns ``(T, f, c)`` of the repaired points.
    """
    T = np.array(T, float)
    lam = _softmax(T)
    _, _, _, f, c = _sinr_terms(G, lam, gm)
    act = np.flatnonzero(np.any(c < margin, axis=-1))
    for r in range(rounds):
        if act.size == 0:
            break
        ca = c[act]
        T[act] += np.where(ca < margin, np.minimum(margin - ca, 30.0) / np.maximum(1.0 - lam[act], 1e-3), 0.0)
        lam[act] = _softmax(T[act])
        _, _, _, f[act], c[act] = _sinr_terms(G, lam[act], gm)
        still = np.any(c[act] < margin, axis=-1)
        if r >= 1:
            still &= np.min(c[act], axis=-1) > -2.0
        act = act[still]
        if keep_best is not None and r >= 1 and act.size > keep_best:
            act = act[np.argsort(-f[act])[:keep_best]]
    return T, f, c


def _diverse(idx, c, n: int, near: float = 1.0):
    """The first ``n`` of ``idx`` (ranked best first), taking the best of each floor pattern first.

    A local optimum is characterised by which UEs sit at their QoS floor; the
    pattern ``c_k < near`` of a start guesses it, so one start per pattern covers
    more basins than the ``n`` best values, which tend to share one.
    """
    pats = (c[idx] < near) @ (1 << np.arange(c.shape[-1]))
    _, first = np.unique(pats, return_index=True)
    lead = idx[np.sort(first)][:n]
    rest = np.setdiff1d(idx, lead, assume_unique=True)
    rest = idx[np.isin(idx, rest)]  # keep the ranking
    return np.concatenate([lead, rest[: n - lead.size]])


def _beams_of(prob: SlotProblem, lam):
    """DL beams ``w (K, Q)`` (units of P_max) and dual-uplink SINRs at dual powers ``lam``, or None."""
    gam, U = dual_ul_sinr(prob, lam)
    if not np.all(gam >= prob.gamma_dl * (1 - 1e-9)):
        return None
    p = dl_powers(prob, U, gam)
    if not np.all(p >= -1e-12):
        return None
    p = np.clip(p, 0.0, None)
    p *= min(1.0, 1.0 / p.sum())  # guard rounding: sum p = sum lam = 1
    return float(np.sum(np.log1p(gam))), np.sqrt(p)[:, None] * U


def search_dual(prob: SlotProblem, rng, n_explore: int = 512, n_local: int = 24, warm_start=None,
                max_iter: int = 30, n_keep: int = 6, flip_steps=(3.0,), repair_keep: int | None = None,
                flip_iter: int = 8):
    """Best DL beams for psi = 0 via the dual uplink: explore, then one batched Newton ascent.

    Maximises ``sum_k log(1 + gamma_k(lam))`` over the simplex of dual powers
    subject to ``gamma_k >= gamma_th`` (12b).  The problem is non-concave (which
    users sit at their QoS floor is a combinatorial choice), so a batch of dual
    powers is explored first (equal powers, every subset of UEs pushed to a tiny
    power, ``n_explore`` random log-powers) and the ``n_local`` best strictly
    feasible ones are advanced together by :func:`_interior_point`.  When none of
    them meets (12b), the balanced point of :func:`balanced_dual_powers` (and its
    mixtures with the best explored points) seeds the ascent.  ``warm_start``:
    optional dual powers (K,) or (n, K), e.g. a neighbouring cell's, added as starts.
    ``flip_steps``: from the best point, each UE at its floor is released by these
    log-power steps and the ascent runs again from there (an active-set exchange), for
    ``flip_iter`` interior-point iterations (8: at the test's cell (11, 19) the value agrees
    with 15 iterations to 1e-10; 6 loses 5e-7; ``solve_fast`` asks 15 with psi = 1, whose
    candidates depend on it).

    Returns a list of ``(value, w (K, Q), T (K,))`` for the ``n_keep`` best distinct
    local optima found, best first (``lam = softmax(T)`` are its dual powers).
    """
    K, gm = prob.K, prob.gamma_dl
    G = _gram(prob)
    subsets = ((np.arange(2**K)[:, None] >> np.arange(K)[None, :]) & 1) * -12.0 if K <= 10 else np.zeros((2, K))
    parts = [np.zeros((1, K)), subsets[1:-1], rng.normal(scale=6.0, size=(n_explore, K))]
    n_warm = 0
    if warm_start is not None:
        W = np.atleast_2d(np.asarray(warm_start, float))
        if W.shape[-1] != K or not np.all(np.isfinite(W)) or np.any(W < 0) or np.any(W.sum(axis=-1) <= 0):
            raise ValueError(f"warm_start must hold nonnegative dual powers of shape (K,) or (n, K) with K = {K}")
        n_warm = W.shape[0]
        parts.insert(0, np.log(np.maximum(W / W.sum(axis=-1, keepdims=True), 1e-300)))
    log_gm = np.log(np.asarray(gm, float) * np.ones(K))  # (K,), contiguous: the compiled kernels' argument
    T, f, c = dual_jit.repair(G, np.concatenate(parts), log_gm, 10, 0.05,
                              4 * n_local if repair_keep is None else repair_keep)
    feas = np.all(c > 0, axis=-1)
    idx = np.flatnonzero(feas[n_warm:]) + n_warm
    idx = _diverse(idx[np.argsort(-f[idx])], c, n_local)
    starts = np.concatenate([T[:n_warm][feas[:n_warm]], T[idx]])
    if starts.shape[0] == 0:
        lam_b, g_b = balanced_dual_powers(prob)
        if g_b <= gm:
            return []
        # the balanced point and its mixtures with the best explored points (all strictly feasible
        # when close enough to it: the SINRs are continuous in lam)
        score = f + 1e3 * np.minimum(c, 0).sum(axis=-1)
        top = _softmax(T[np.argsort(-score)[:n_local]])
        mixes = [lam_b[None]] + [(1 - a) * lam_b + a * top for a in (0.5, 0.25, 0.1)]
        L = np.concatenate(mixes)
        _, _, _, _, cm = _sinr_terms(G, L, gm)
        starts = np.log(np.maximum(L[np.all(cm > 0, axis=-1)], 1e-300))
    Tf, _ = dual_jit.interior_point(G, starts, log_gm, max_iter=max_iter)
    _, _, _, f, c = _sinr_terms(G, _softmax(Tf), gm)
    if flip_steps:
        # active-set exchange: release each UE at its floor in the best point by e^s in power and
        # climb again (a neighbouring local optimum with one floor fewer is often better and narrow)
        best = int(np.argmax(f))
        at_floor = np.flatnonzero(c[best] < 1e-3)
        if at_floor.size:
            S = np.repeat(Tf[best][None], at_floor.size * len(flip_steps), axis=0)
            S[np.arange(S.shape[0]), np.tile(at_floor, len(flip_steps))] += np.repeat(flip_steps, at_floor.size)
            S, _, cs = dual_jit.repair(G, S, log_gm)
            S = S[np.all(cs > 0, axis=-1)]
            if S.shape[0]:
                Ts, _ = dual_jit.interior_point(G, S, log_gm, max_iter=flip_iter, prune_at=5, n_polish=2)
                Tf = np.concatenate([Tf, Ts])
                _, _, _, f, c = _sinr_terms(G, _softmax(Tf), gm)
    lam = _softmax(Tf)
    order = np.argsort(-f)
    found, seen = [], []
    for i in order:
        if len(found) >= n_keep:
            break
        if not np.all(c[i] > -1e-9) or any(abs(f[i] - s) <= 1e-9 * abs(s) for s in seen):
            continue
        got = _beams_of(prob, lam[i])
        if got is None:
            continue
        seen.append(f[i])
        found.append((got[0], got[1], Tf[i]))
    found.sort(key=lambda t: -t[0])
    return found
