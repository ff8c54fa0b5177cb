"""The equal-power benchmark of Fig. 8 as a benchmark of the *same* problem: powers fixed, directions optimised.

The paper's "OptTx-equal power" schemes adopt "the equal power allocation instead of the
optimized power" (Section IV-C).  Read as "the optimised directions with P_max / K each"
(kept as the baseline ``"equal_split"``), the benchmark misses the DL QoS floor (12b) at
290 of the 400 cells of the default scenario with psi = 0 (83 of 100 on the quick preset's
grid): the optimised beams hold the weakest UE at its floor with more than P_max / K, and
an equal split leaves it below.  No trajectory from q_I to q_F avoids all those cells, so
no equal-power curve exists and Fig. 8's comparison cannot be made (claims C7, C8 were
unjudged on every drop).  So the powers are fixed at ``P_max / K`` per UE (no dedicated
sensing beams, R = 0) and the *directions* are chosen to maximise the slot throughput
under the floors: the same problem with the power allocation taken away, which is what
the benchmark is meant to isolate.  Every one of those 400 cells then meets the floors.

The directions are searched in the family that carries every Pareto-optimal DL beam of
the power-optimised problem (Bjoernson and Jorswieck 2013, the MMSE / regularised
channel-inversion directions ``u_k ~ (I + sum_i lam_i hd_i hd_i^H)^{-1} hd_k``, lam >= 0):
from maximum-ratio (lam -> 0) to zero forcing (lam -> infinity) with every trade-off
between.  With fixed powers the optimum need not lie in this family, and within it the
problem is non-concave with many local optima (which UEs sit at their floor), so this is
a multi-start local search over K numbers, like ``method="fast"``, not a certified optimum:
3000 points ``t = log(lam ||hd||^2)`` explored in one batch by K x K algebra
(:func:`_split_terms`), the 8 best of distinct floor patterns advanced together by a
barrier quasi-Newton ascent with analytic gradients (:func:`_ascend`), SLSQP from the
least infeasible points when none meets the floors.  On 72 quick-preset cells (six UE
drops, Q = 4 to 12) it reaches on average 0.984 of the best of a 7x larger search
(10th percentile 0.935, worst 0.846), in about 20-27 ms a slot.  The optimised beams' own
directions (``reference``) are one more candidate, so the benchmark is never below the
equal split of the optimised directions where that split meets the floors.

With psi = 1 the candidates are ranked by their DL rates and the model decides: in that
order, the first whose beams, with their closed-form receivers, meet every floor of
(P1a)-(P1c) wins.  When none does, the slot is infeasible for this benchmark ("not
found", not certified).  The directions serve the UEs only, so under the radar sensing
model the equal split often misses (P1a) where ``"fast"``, which steers power to the
sensing locations, meets it (the chapter "Does the paper's conclusion hold?" counts the
equal-power trajectories of Fig. 8 under both models).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ..channels import Channels
from ..metrics import Beams, evaluate_channels
from ..params import SystemParams
from .dual import _diverse, _gram
from .problem import SlotProblem
from .receivers import sensing_combiners, ul_combiners

__all__ = ["equal_power_directions", "equal_power_beams", "equal_split_sinr"]

#: ``t_k = log(lam_k ||hd_k||^2)`` of the explored starts: maximum ratio (-8) to zero forcing (+14).
_T_GRID = np.linspace(-8.0, 14.0, 23)
#: The searched range: MRT at -10 to ZF at +14 (beyond it the directions no longer change, and
#: with Q < K both the Q x Q and the K x K forms lose accuracy: 1e-7 relative at 14, 1e-4 at 18).
_T_BOUNDS = (-10.0, 14.0)


def equal_split_sinr(prob: SlotProblem, U) -> np.ndarray:
    """DL SINRs (12b) of unit directions ``U`` (..., K, Q) with ``P_max / K`` each and R = 0 (scaled units)."""
    g = np.abs(np.einsum("ka,...ia->...ki", prob.hd.conj(), U)) ** 2 / prob.K  # g[k, i] = |hd_k^H u_i|^2 / K
    sig = np.diagonal(g, axis1=-2, axis2=-1)
    return sig / (g.sum(axis=-1) - sig + 1.0)


def _split_terms(G, t, jacobian: bool = False):
    """:func:`equal_split_sinr` of the MMSE directions at ``t`` (..., K) by K x K algebra, and its Jacobian.

    With ``H = [hd_1 .. hd_K]``, ``G = H^H H``, ``lam_k = exp(t_k) / G_kk``, ``s = sqrt(lam)``
    and ``Ni = (I + diag(s) G diag(s))^{-1}`` (eigenvalues in (0, 1]: well conditioned from
    maximum ratio to zero forcing, also for Q < K), the matrix inversion lemma gives
    ``A^{-1} H = H diag(s) Ni diag(s)^{-1}``; the column scaling cancels in unit directions,
    so with ``M = diag(s) Ni`` and ``P = G M``: ``hd_j^H x_k ~ P_jk``, ``||x_k||^2 ~ n_k =
    (M^H G M)_kk`` and ``g_ki = |hd_k^H u_i|^2 / K = |P_ki|^2 / (K n_i)``.

    The Jacobian (``jacobian=True``) follows from ``dM / dlam_j = -M e_j (G M)_j``:
    ``dg_ki / dt_j = -2 s_j Re(conj(P_ki) P_kj P_ji) / (K n_i) + 2 g_ki s_j Re(conj(P_ji) N_ji) / n_i``
    with ``N = M^H G M``.  Returns ``sinr`` (..., K) and, if asked, ``d sinr_k / d t_j`` (..., K, K).
    """
    K = G.shape[-1]
    s = np.sqrt(np.exp(np.clip(t, *_T_BOUNDS)) / np.real(np.diagonal(G)))
    Ni = np.linalg.inv(np.eye(K) + s[..., :, None] * G * s[..., None, :])
    M = s[..., :, None] * Ni
    P = G @ M
    n = np.sum((M.conj() * P).real, axis=-2)  # ||x_k||^2, up to the cancelled scaling
    g = np.abs(P) ** 2 / (K * n[..., None, :])  # g[k, i] = |hd_k^H u_i|^2 / K
    sig = np.diagonal(g, axis1=-2, axis2=-1)
    D = g.sum(axis=-1) - sig + 1.0
    sinr = sig / D
    if not jacobian:
        return sinr
    N = np.swapaxes(M.conj(), -1, -2) @ P
    Pjs = P * s[..., :, None]  # Pjs[j, i] = P_ji s_j
    t1 = -2.0 * np.real(P.conj()[..., :, :, None] * P[..., :, None, :] * np.swapaxes(Pjs, -1, -2)[..., None, :, :])
    t1 /= K * n[..., None, :, None]
    dlogn = -2.0 * np.swapaxes(s[..., :, None] * np.real(P.conj() * N), -1, -2) / n[..., :, None]  # [i, j]
    dg = t1 - g[..., :, :, None] * dlogn[..., None, :, :]  # dg[k, i, j]
    dsig = np.einsum("...kkj->...kj", dg)
    dsinr = (dsig - sinr[..., :, None] * (dg.sum(axis=-2) - dsig)) / D[..., :, None]
    return sinr, dsinr


_ALPHAS = np.array([1.0, 0.5, 0.25, 0.1, 0.03, 0.01])


def _barrier(G, T, gamma, mu, jacobian=True):
    """Barrier merit ``sum log(1 + sinr) + mu sum log(sinr / gamma - 1)`` (-inf outside the floors), and its gradient."""
    out = _split_terms(G, T, jacobian)
    sinr, J = out if jacobian else (out, None)
    c = sinr / gamma - 1.0
    inside = np.all(c > 0, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(inside, np.sum(np.log1p(sinr), axis=-1) + mu * np.sum(np.log(np.where(c > 0, c, 1.0)), axis=-1),
                       -np.inf)
        if not jacobian:
            return phi, sinr
        w = 1.0 / (1.0 + sinr) + mu / (gamma * np.where(c > 0, c, np.inf))
    return phi, sinr, np.einsum("...k,...kj->...j", w, J)


def _ascend(G, T0, gamma, iters: int = 20, mu0: float = 1e-2, mu_min: float = 1e-7, max_step: float = 4.0):
    """Advance every strictly feasible start (rows of ``T0``) by a batched barrier quasi-Newton ascent.

    All starts move together: the BFGS direction of the barrier merit of :func:`_barrier`
    (analytic gradients of :func:`_split_terms`), every trial step of ``_ALPHAS`` evaluated
    in one batch, the longest that stays inside the floors and passes Armijo taken; ``mu``
    falls tenfold every 10 iterations to ``mu_min``.  Returns the final points (B, K).
    """
    lo, hi = _T_BOUNDS
    width = hi - lo

    def to_t(Z):
        return lo + width / (1.0 + np.exp(-Z))

    def merit(Z, jac=True):
        # the bounds by a smooth change of variables: BFGS stays unconstrained
        t = to_t(Z)
        if not jac:
            return _barrier(G, t, gamma, mu, jacobian=False)
        phi, sinr, gt = _barrier(G, t, gamma, mu)
        return phi, sinr, gt * (t - lo) * (hi - t) / width

    u = np.clip((np.asarray(T0, float) - lo) / width, 1e-6, 1 - 1e-6)
    T = np.log(u / (1.0 - u))
    B, K = T.shape
    mu = mu0
    phi, _, g = merit(T)
    Hinv = np.repeat(np.eye(K)[None], B, axis=0)
    fresh = np.ones(B, bool)
    active = np.ones(B, bool)
    for it in range(iters):
        if it and it % 10 == 0 and mu > mu_min:
            mu = max(mu_min, 0.1 * mu)
            phi, _, g = merit(T)
        d = np.einsum("bij,bj->bi", Hinv, g)
        slope = np.sum(d * g, axis=-1)
        bad = slope <= 0  # not an ascent direction: back to the gradient
        if bad.any():
            Hinv[bad] = np.eye(K)
            d[bad] = g[bad]
            slope[bad] = np.sum(g[bad] ** 2, axis=-1)
        scale = np.minimum(1.0, max_step / np.maximum(np.max(np.abs(d), axis=-1), 1e-300))
        d *= scale[:, None]
        slope *= scale
        trial = T[:, None, :] + _ALPHAS[None, :, None] * d[:, None, :]
        phi_t, _ = merit(trial, jac=False)
        ok = phi_t >= phi[:, None] + 1e-4 * _ALPHAS[None, :] * slope[:, None]
        ok &= active[:, None]
        moved = ok.any(axis=-1)
        Hinv[~moved] = np.eye(K)  # a failed quasi-Newton step: start the curvature model again
        fresh[~moved] = True
        if not moved.any():
            if mu <= mu_min:
                break
            continue
        first = np.argmax(ok, axis=-1)
        rows = np.flatnonzero(moved)
        T_new = T.copy()
        T_new[rows] = trial[rows, first[rows]]
        phi_new, _, g_new = merit(T_new)
        sv = T_new - T
        yv = g - g_new  # gradient change of the minimised -phi
        sy = np.sum(sv * yv, axis=-1)
        upd = moved & (sy > 1e-12 * np.sum(sv * sv, axis=-1))
        if upd.any():
            first_upd = upd & fresh
            if first_upd.any():  # Shanno-Phua scaling of the initial model
                Hinv[first_upd] *= (sy[first_upd] / np.sum(yv[first_upd] ** 2, axis=-1))[:, None, None]
                fresh[first_upd] = False
            r = 1.0 / sy[upd]
            Is = np.eye(K)[None] - r[:, None, None] * sv[upd, :, None] * yv[upd, None, :]
            Hinv[upd] = Is @ Hinv[upd] @ np.swapaxes(Is, -1, -2) + r[:, None, None] * sv[upd, :, None] * sv[upd, None, :]
        # a start whose step no longer changes anything has converged at this mu
        active = np.where(moved, np.max(np.abs(sv), axis=-1) > 1e-9, mu > mu_min)
        T, phi, g = T_new, np.where(moved, phi_new, phi), np.where(moved[:, None], g_new, g)
    return to_t(T)


def _directions(prob: SlotProblem, t) -> np.ndarray:
    """Unit MMSE directions (..., K, Q) for ``lam_k = exp(t_k) / ||hd_k||^2``."""
    hd = prob.hd
    lam = np.exp(np.clip(t, *_T_BOUNDS)) / np.sum(np.abs(hd) ** 2, axis=1)
    A = np.eye(prob.Q) + np.einsum("...k,ka,kb->...ab", lam, hd, hd.conj())
    X = np.swapaxes(np.linalg.solve(A, np.broadcast_to(hd.T, A.shape[:-2] + hd.T.shape)), -1, -2)
    return X / np.linalg.norm(X, axis=-1, keepdims=True)


def _dl_value(prob: SlotProblem, sinr) -> np.ndarray:
    """The DL part of the slot objective (natural logs): ``a0 sum_k log(1 + SINR_k)``."""
    return prob.weights[0] * np.sum(np.log1p(sinr), axis=-1)


def _starts(prob: SlotProblem, rng, n_random: int) -> np.ndarray:
    """Explored points: equal ``t`` on a grid (MRT ... ZF), and random perturbations of it."""
    K = prob.K
    common = np.repeat(_T_GRID[:, None], K, axis=1)
    base = rng.choice(_T_GRID, size=n_random)
    noisy = np.clip(base[:, None] + rng.normal(0.0, 3.0, size=(n_random, K)), *_T_BOUNDS)
    return np.vstack([common, noisy])


class _Exact:
    """Objective, floors and their exact Jacobians at ``t`` (:func:`_split_terms` with ``jacobian=True``), shared.

    SLSQP asks for the value, the gradient, the constraints and their Jacobian at the same
    point: one evaluation serves all four.
    """

    def __init__(self, prob: SlotProblem, G):
        self.prob, self.G, self._t = prob, G, None

    def _at(self, t):
        t = np.asarray(t, float)
        if self._t is None or not np.array_equal(t, self._t):
            sinr, dsinr = _split_terms(self.G, t, jacobian=True)  # dsinr[k, j] = d sinr_k / d t_j
            a0, gamma = self.prob.weights[0], self.prob.gamma_dl
            self._t = t.copy()
            self._vals = (float(-_dl_value(self.prob, sinr)), -a0 * (1.0 / (1.0 + sinr)) @ dsinr,
                          sinr / gamma - 1.0, dsinr / gamma)
        return self._vals

    def fun(self, t):
        return self._at(t)[0]

    def jac(self, t):
        return self._at(t)[1]

    def floors(self, t):
        return self._at(t)[2]

    def floors_jac(self, t):
        return self._at(t)[3]


def _refine(prob: SlotProblem, G, t0, maxiter: int):
    """SLSQP from ``t0``: maximise the DL rate of the equal split under the DL floors (12b)."""
    ev = _Exact(prob, G)
    res = minimize(ev.fun, t0, jac=ev.jac, method="SLSQP", bounds=[_T_BOUNDS] * prob.K,
                   constraints=[{"type": "ineq", "fun": ev.floors, "jac": ev.floors_jac}],
                   options={"maxiter": maxiter, "ftol": 1e-7})
    return np.asarray(res.x, float)


def equal_power_directions(prob: SlotProblem, *, reference_w=None, rng=None, n_random: int = 3000,
                           n_local: int = 8, n_rescue: int = 6, maxiter: int = 60):
    """Candidate unit DL directions for the equal split, best first by DL rate among those meeting (12b).

    Parameters
    ----------
    prob : SlotProblem
        The slot.
    reference_w : array (K, Q), optional
        Beams whose directions join the candidates (e.g. the optimised ones).
    rng : numpy.random.Generator, optional
        Draws the random starts (default ``default_rng(0)``: one fixed answer per slot).
    n_random, n_local, n_rescue, maxiter : int
        Random explored points beside the 23-point grid; starts of the batched ascent
        (the best explored points of distinct floor patterns); when no explored point meets
        the floors, SLSQP from the ``n_rescue`` least infeasible ones, ``maxiter`` iterations.

    Returns
    -------
    list of (K, Q) arrays
        Unit directions, candidates meeting every DL floor first (by DL rate, best
        first), then the rest by their worst floor ratio.
    """
    return _search(prob, reference_w, rng, n_random, n_local, n_rescue, maxiter, 0)[0]


def _search(prob, reference_w=None, rng=None, n_random=3000, n_local=8, n_rescue=6, maxiter=60, n_spread=0):
    """:func:`equal_power_directions`, and up to ``n_spread`` explored points meeting (12b) spread over their DL ranking."""
    rng = np.random.default_rng(0) if rng is None else rng
    G = _gram(prob)  # real for the vertical ULA: half the arithmetic
    T = _starts(prob, rng, n_random)
    sinr = _split_terms(G, T)
    ratio = np.min(sinr / prob.gamma_dl, axis=1)
    value = np.where(ratio > 1.0, _dl_value(prob, sinr), -np.inf)  # strictly inside: barrier starts
    feasible = np.argsort(-value)[: int(np.isfinite(value).sum())]  # best first
    # advance the best strictly feasible explored points, or rescue the least infeasible ones
    if feasible.size:
        starts = _diverse(feasible, np.log(sinr / prob.gamma_dl), n_local)
        cands = list(T[starts]) + list(_ascend(G, T[starts], prob.gamma_dl))
    else:
        starts = np.argsort(-ratio)[:n_rescue]
        cands = [T[i] for i in starts] + [_refine(prob, G, T[i], maxiter) for i in starts]
    C = _directions(prob, np.stack(cands))
    if reference_w is not None:
        norms = np.linalg.norm(reference_w, axis=1, keepdims=True)
        if np.all(norms > 0):
            C = np.concatenate([C, (np.asarray(reference_w) / norms)[None]])
    s = equal_split_sinr(prob, C)
    r = np.min(s / prob.gamma_dl, axis=1)
    v = _dl_value(prob, s)
    ok = r >= 1.0 - 1e-7  # evaluate() accepts 1e-6 (FEASIBILITY_RTOL)
    ranked = sorted(range(len(C)), key=lambda i: (not ok[i], -v[i] if ok[i] else -r[i]))
    spread = []
    if n_spread and feasible.size:
        pick = feasible[np.unique(np.linspace(0, feasible.size - 1, min(n_spread, feasible.size)).astype(int))]
        spread = list(_directions(prob, T[pick]))
    return [C[i] for i in ranked], spread


def _beams(params: SystemParams, ch: Channels, u, psi: int) -> Beams:
    """The equal split along unit directions ``u`` with the closed-form receivers for those beams (R = 0)."""
    w = u * np.sqrt(params.pmax_w / params.K)
    S = np.einsum("ka,kb->ab", w, w.conj())
    v = ul_combiners(params, ch, S, psi)
    us = sensing_combiners(params, ch, S, np.zeros((params.J, params.Q, params.Q)), 1)
    return Beams.from_vectors(w, v, np.zeros((params.J, params.Q)), us)


def equal_power_beams(params: SystemParams, ch: Channels, psi: int, *, reference_w=None, rng=None,
                      n_check: int = 4, n_spread: int = 48) -> Beams:
    """Equal-power beams of one slot: ``P_max / K`` per UE, R = 0, directions optimised under the floors.

    The first of the first ``n_check`` candidates of :func:`equal_power_directions` (best DL
    rate first) whose beams, with their closed-form receivers, meet every QoS floor of
    (P1a)-(P1c) as :func:`aisac_teach.evaluate` checks them (with psi = 0 the UL does not
    depend on the DL beams, and the first candidate meeting (12b) is the answer).  With
    psi = 1, when none of them does (the sensing QoS (P1a) or the echo QoS, which the DL
    ranking ignores), the best by throughput of ``n_spread`` explored points spread over the
    DL ranking that meet every floor; when none does either, the first candidate (the slot is
    then infeasible for the benchmark: not found, not certified).  ``reference_w``: any beams
    (K, Q) whose directions join the candidates (only their directions are used).
    """
    prob = SlotProblem(params, ch, psi)
    cands, spread = _search(prob, reference_w, rng, n_spread=n_spread if psi else 0)
    for u in cands[:n_check]:
        beams = _beams(params, ch, u, psi)
        if evaluate_channels(params, ch, beams, psi).feasible:
            return beams
    best, best_value = None, -np.inf
    for u in spread:
        beams = _beams(params, ch, u, psi)
        m = evaluate_channels(params, ch, beams, psi)
        if m.feasible and m.throughput > best_value:
            best, best_value = beams, float(m.throughput)
    return best if best is not None else _beams(params, ch, cands[0], psi)
