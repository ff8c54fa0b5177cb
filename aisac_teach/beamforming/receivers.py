"""Closed-form receive beamformers: the exact solutions of the V and U subproblems.

The paper solves the UL receive beamforming (P6, eq. (18)) by the quadratic
transform and SDR, and the sensing receive beamforming (P10, eq. (26)) as an
SDP feasibility problem.  Both have closed forms, because every SINR a
receiver affects is a ratio of quadratic forms in that receiver alone with a
rank-one numerator:

* sensing: ``G_j S G_j^H = |alpha_j|^2 (b_j^H S b_j) b_j b_j^H``, so
  ``u_j ~ C_j^{-1} b_j`` (MVDR) maximises SINR_j exactly;
* UL with psi = 0: ``v_k ~ C_k^{-1} h_k`` maximises the only UL SINR of UE k;
* UL with psi = 1: UE k's rate ``w1 log(1 + SINR_echo) + w2 log(1 + SINR_clean)``
  depends on two quadratic forms ``v^H B_echo v`` and ``v^H B_clean v`` at
  ``v^H h_k = 1``.  Minimising two convex quadratics under one linear constraint,
  every Pareto-optimal v is ``(lam B_echo + (1 - lam) B_clean)^{-1} h_k`` for some
  lam in [0, 1]; a search over lam finds the optimum (and the best v that meets
  the UL QoS).
"""

from __future__ import annotations

import numpy as np

from ..channels import Channels
from ..params import _check_psi
from . import closed_forms_jit

__all__ = [
    "echo_covariance",
    "echo_factor",
    "ul_interference_covariances",
    "sensing_interference_covariances",
    "ul_combiners",
    "sensing_combiners",
    "mvdr",
    "pareto_combiners",
    "pareto_lambda",
]

#: Grid over the Pareto weight lam for psi = 1, then _LAM_FINE points over one step either side of the best.
_LAM_GRID = np.linspace(0.0, 1.0, 33)
_LAM_FINE = 17


def mvdr(C, a) -> np.ndarray:
    """Unit-norm MVDR directions ``C^{-1} a / ||C^{-1} a||`` for stacks C (n, Q, Q), a (n, Q)."""
    x = np.linalg.solve(C, a[..., None])[..., 0]
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def echo_covariance(ch: Channels, S) -> np.ndarray:
    """``E = sum_j G_j S G_j^H``: the echo seen by a UL combiner, v^H E v (Phi^UL with xi = 1).

    ``tr(G_j^H V G_j S) = v^H G_j S G_j^H v`` for V = v v^H.
    """
    # G S G^H by matrix products: einsum's contraction path costs 8x more at these sizes
    return np.sum(ch.G @ S @ np.swapaxes(ch.G, -1, -2).conj(), axis=0)


def ul_interference_covariances(params, ch: Channels, S, psi: int):
    """Interference-plus-noise matrices of each UE's UL combiner.

    Returns ``(B_clean, B_echo)``, each (K, Q, Q):
    ``B_clean[k] = sum_{i != k} p_i h_i h_i^H + sigma^2 I`` and ``B_echo[k] = B_clean[k] + psi E``
    with ``S = sum_k W_k + sum_j R_j`` the DL transmit covariance.
    """
    h, pk, Q = ch.h, params.ue_power_w, params.Q
    Hs = pk * h[:, :, None] * h[:, None, :].conj()
    total = Hs.sum(axis=0) + params.noise_w * np.eye(Q)
    B_clean = total[None] - Hs
    B_echo = B_clean + (echo_covariance(ch, S)[None] if psi else 0.0)
    return B_clean, B_echo


def sensing_interference_covariances(params, ch: Channels, W_sum, R, psi: int) -> np.ndarray:
    """``C_j = sum_{i != j} G_i (psi R_i + sum_k W_k) G_i^H + sigma^2 I`` for each j, shape (J, Q, Q)."""
    T = W_sum[None] + psi * R
    GTG = ch.G @ T @ np.swapaxes(ch.G, -1, -2).conj()
    return GTG.sum(axis=0)[None] - GTG + params.noise_w * np.eye(params.Q)[None]


def sensing_combiners(params, ch: Channels, W_sum, R, psi: int = 1) -> np.ndarray:
    """MVDR sensing combiners ``u_j ~ C_j^{-1} b_j`` (unit norm), shape (J, Q).

    Each maximises its own sensing SINR (eq. (9), P2 form) exactly, and U appears
    nowhere else in P2, so this solves P10 whenever P10 is feasible.
    """
    return mvdr(sensing_interference_covariances(params, ch, W_sum, R, psi), ch.b)


def ul_combiners(params, ch: Channels, S, psi: int, qos: str | None = None) -> np.ndarray:
    """UL combiners v_k (unit norm, shape (K, Q)) that maximise each UE's UL rate.

    Parameters
    ----------
    S : (Q, Q) DL transmit covariance ``sum_k W_k + psi sum_j R_j`` (the echo source).
    psi : sensing indicator.
    qos : ``"echo"`` or ``"clean"``: with psi = 1, which UL SINR must meet
        ``params.sinr_ul_min`` (default ``params.ul_qos``).  Where no combiner on
        the Pareto front meets it, the one closest to it is returned (the caller's
        :func:`~aisac_teach.metrics.evaluate` reports the violation).

    Notes
    -----
    psi = 0: the exact MVDR ``C_k^{-1} h_k``.  psi = 1: UE k's rate is
    ``w1 log2(1 + p/(v^H B_echo v)) + w2 log2(1 + p/(v^H B_clean v))`` with
    ``v^H h_k = 1``; the maximiser lies on the Pareto front
    ``v(lam) ~ (lam B_echo + (1 - lam) B_clean)^{-1} h_k``, searched over lam.
    """
    psi = _check_psi(psi)
    B_clean, _ = ul_interference_covariances(params, ch, S, 0)
    h = ch.h
    if not psi:
        return mvdr(B_clean, h)
    qos = params.ul_qos if qos is None else qos
    w_dl, w1, w2 = params.rate_weights(psi)
    pk, th = params.ue_power_w, params.sinr_ul_min
    # the compiled twin of pareto_combiners (closed_forms_jit: in numpy the calls' overhead was most of the time)
    return closed_forms_jit.pareto_combiners(B_clean, echo_factor(ch, S), h, pk, th, w1, w2, qos == "echo",
                                             _LAM_GRID, _LAM_FINE)


def pareto_combiners(B_clean, F, h, pk, th, w1, w2, constrain_echo) -> np.ndarray:
    """The psi = 1 combiners of :func:`ul_combiners` (K, Q), unit norm, from ``B_clean``, the echo factor F and h.

    The numpy statement: the pencil on J + 1 directions (:func:`_pareto_basis`), each UE's
    weight on its Pareto front (:func:`pareto_lambda`), and the combiner of that weight.
    :func:`ul_combiners` runs its compiled twin, :func:`aisac_teach.beamforming.closed_forms_jit.pareto_combiners`.
    """
    L_clean, e, mu, c, h_perp = _pareto_basis(B_clean, F, h)
    c2 = np.concatenate([np.abs(c) ** 2, np.sum(np.abs(h_perp) ** 2, axis=1, keepdims=True)], axis=1)
    best_lam = pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo)
    d = 1.0 / (1.0 + best_lam[:, None] * (mu[:, :-1] - 1.0))
    # whitened: e diag(d) c + h_perp (d = 1 off the echo span), then back through L^-H
    white = np.einsum("kai,ki->ka", e, d * c) + h_perp
    best = np.linalg.solve(np.swapaxes(L_clean, -1, -2).conj(), white[..., None])[..., 0]
    return best / np.linalg.norm(best, axis=1, keepdims=True)


def pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo, grid=_LAM_GRID, n_fine=_LAM_FINE) -> np.ndarray:
    """Each UE's weight lam (K,) on the Pareto front of :func:`ul_combiners`, by a grid, then a finer one.

    ``mu``, ``c2`` (K, J + 1) from :func:`_pareto_basis`: ``v(lam) = sum_i d_i x_i x_i^H h`` with
    ``d_i = 1 / (1 + lam (mu_i - 1))``, so every quadratic form is a weighted sum of
    ``c2_i = |x_i^H h|^2`` (no Q x Q solve per lam).  The best rate among the lam that meet the UL
    QoS (the echo SINR if ``constrain_echo``, else the clean one), else the largest constrained SINR.
    The numpy statement of the search; :func:`ul_combiners` runs its compiled twin,
    :func:`aisac_teach.beamforming.closed_forms_jit.pareto_lambda`.
    """
    K = mu.shape[0]
    lam = np.broadcast_to(grid, (K, grid.size))
    best_lam = None
    for _ in range(2):  # coarse grid, then a finer grid around the best lam per UE
        if best_lam is not None:
            step = grid[1] - grid[0]
            lam = np.clip(best_lam[:, None] + np.linspace(-step, step, n_fine)[None, :], 0.0, 1.0)
        d = 1.0 / (1.0 + lam[:, :, None] * (mu[:, None, :] - 1.0))  # (K, n_lam, J + 1)
        g = np.sum(d * c2[:, None, :], axis=-1) ** 2  # |v^H h|^2
        q_clean = np.sum(d**2 * c2[:, None, :], axis=-1)
        q_echo = np.sum(mu[:, None, :] * d**2 * c2[:, None, :], axis=-1)
        s_echo = pk * g / q_echo
        s_clean = pk * g / q_clean
        rate = w1 * np.log2(1 + s_echo) + w2 * np.log2(1 + s_clean)
        constrained = s_echo if constrain_echo else s_clean
        ok = constrained >= th
        # Feasible candidates first; otherwise the one with the largest constrained SINR.
        score = np.where(ok, rate, -np.inf)
        idx = np.where(ok.any(axis=1), score.argmax(axis=1), constrained.argmax(axis=1))
        best_lam = lam[np.arange(K), idx]
    return best_lam


def echo_factor(ch: Channels, S) -> np.ndarray:
    """F (Q, J) with ``F F^H = E``, the echo covariance of :func:`echo_covariance`.

    Each ``G_j = c_j b_j b_j^H`` (eq. (7): one steering vector out and back) is rank one, so
    ``G_j S G_j^H = |alpha_j|^2 (b_j^H S b_j) b_j b_j^H`` and column j of F is
    ``|alpha_j| sqrt(b_j^H S b_j) b_j``.
    """
    bSb = np.einsum("ja,ab,jb->j", ch.b.conj(), S, ch.b).real.clip(min=0.0)
    return (ch.b * (np.abs(ch.alpha) * np.sqrt(bSb))[:, None]).T


def _pareto_basis(B_clean, F, h):
    """The pencil ``(B_clean + F F^H, B_clean)`` per UE, on the J + 1 directions that h_k reaches.

    Whitened by ``B_clean = L L^H``, the echo is ``Ft Ft^H`` with ``Ft = L^{-1} F`` (rank <= J):
    orthonormal eigenvectors ``e_i`` (i < J, eigenvalues ``lam_i``: the SVD of ``Ft``) and, for
    ``ht = L^{-1} h_k``, ``h_perp = ht - sum_i e_i c_i`` (``c_i = e_i^H ht``) off their span,
    where every ``lam B_echo + (1 - lam) B_clean`` acts as the identity.  So the generalised
    eigenvectors ``x_i = L^{-H} e_i`` (``mu_i = 1 + lam_i``) and ``L^{-H} h_perp / ||h_perp||``
    (``mu = 1``) carry all of h_k: every combiner on the Pareto front and every quadratic form
    of it, from a J x J eigenproblem per UE instead of a Q x Q one.

    Returns ``L`` (K, Q, Q), ``e`` (K, Q, J), ``mu`` (K, J + 1; the last is 1), ``c`` (K, J)
    and ``h_perp`` (K, Q), all whitened.
    """
    L = np.linalg.cholesky(B_clean)
    K, Q = h.shape
    rhs = np.concatenate([h[:, :, None], np.broadcast_to(F, (K,) + F.shape)], axis=2)
    Z = np.linalg.solve(L, rhs)
    ht, Ft = Z[:, :, 0], Z[:, :, 1:]
    e, sv, _ = np.linalg.svd(Ft, full_matrices=False)  # Ft Ft^H = e diag(sv^2) e^H
    lam = sv**2
    c = np.einsum("kai,ka->ki", e.conj(), ht)
    h_perp = ht - np.einsum("kai,ki->ka", e, c)
    mu = np.concatenate([1.0 + lam, np.ones((K, 1))], axis=1)
    return L, e, mu, c, h_perp
