"""Small teaching examples that the book's chapters call (not part of the paper's algorithms).

* :func:`qt_surrogate` evaluates the quadratic-transform surrogate of the W step
  (P5, eq. (16)) *including its constants*, so a chapter can show that it equals
  the true objective at the point where its auxiliaries were computed and lies
  below it elsewhere (the minorisation that makes Alg. 2 monotone).
* :func:`power_split_toy` is a scalar sum-of-log-ratios problem (two users sharing
  one power budget) for checking the Lagrangian dual and quadratic transforms by hand.
* :func:`multicast_sdr`, :func:`multicast_value`, :func:`multicast_randomization`:
  single-group max-min fair multicast beamforming, the classic problem where the
  semidefinite relaxation is *not* tight and Gaussian randomisation is needed
  (Sidiropoulos, Davidson, Luo, "Transmit beamforming for physical-layer
  multicasting", IEEE TSP 2006; Luo et al., "Semidefinite relaxation of quadratic
  optimization problems", IEEE SPM 2010).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .beamforming import fp
from .beamforming.sdr import gaussian_randomization, principal_vector
from .beamforming.problem import SlotProblem, VectorBeams

__all__ = [
    "qt_surrogate",
    "power_split_toy",
    "MulticastSDR",
    "multicast_sdr",
    "multicast_value",
    "multicast_randomization",
]


# ----------------------------------------------------------------------------
# fractional programming


def qt_surrogate(prob: SlotProblem, x0: VectorBeams, w, r=None) -> float:
    """The LDT + QT surrogate of the slot objective (nats) built at ``x0``, evaluated at DL beams ``w``.

    The auxiliaries are those of :func:`aisac_teach.beamforming.fp_auxiliaries` at ``x0``
    (delta* of eq. (15), eps* of eq. (17) for the DL ratios; with psi = 1 also the
    echo-overlapped UL ratio, whose numerator does not depend on W).  The
    receivers V, U of ``x0`` are kept; the terms that do not depend on W (the
    echo-free UL rates) are added unchanged, so ``qt_surrogate(prob, x0, x0.w, x0.r)``
    equals ``prob.state(x0).objective_nats`` and, for any other ``w``,
    the surrogate is at most the true objective of ``w`` with the same receivers.

    Parameters
    ----------
    prob : SlotProblem
    x0 : VectorBeams
        The point where the auxiliaries are computed.
    w : (K, Q) complex
        DL beams (scaled units: power in units of P_max).
    r : (J, Q) complex, optional
        Sensing beams (psi = 1); default: those of ``x0``.
    """
    from .beamforming import fp_auxiliaries

    r = x0.r if r is None else r
    a0, a1, a2 = prob.weights
    st0 = prob.state(x0)
    beta, Phi = fp_auxiliaries(prob, x0)
    hd = prob.hd
    # constants of the DL part: sum_k a0 (log(1 + delta_k) - delta_k) - sum_k |y_k|^2 (noise and fixed terms)
    delta = st0.sinr_dl
    hw = np.einsum("ka,ka->k", hd.conj(), x0.w)
    D0 = np.sum(np.abs(hd.conj() @ x0.w.T) ** 2, axis=1) + 1.0
    if prob.psi:
        D0 = D0 + np.sum(np.abs(hd.conj() @ x0.r.T) ** 2, axis=1)
    y = np.sqrt(a0 * (1.0 + delta)) * hw / D0
    value = float(np.sum(a0 * (np.log1p(delta) - delta)) - np.sum(np.abs(y) ** 2))
    w = np.asarray(w, complex)
    value += float(np.sum(2 * np.einsum("ka,ka->k", beta.conj(), w).real) - np.einsum("ka,ab,kb->", w.conj(), Phi, w).real)
    if prob.psi:
        r = np.asarray(r, complex)
        value -= float(np.einsum("ja,ab,jb->", r.conj(), Phi, r).real)
        # The DL ratios' denominators also contain psi sum_j |hd_k^H r_j|^2: Phi covers it above.
        if a1 > 0:
            vu = np.abs(np.einsum("ka,ia->ki", x0.v.conj(), prob.hu)) ** 2
            s = np.diag(vu)
            clean = vu.sum(axis=1) - s + np.sum(np.abs(x0.v) ** 2, axis=1)
            bSb = np.einsum("ja,ab,jb->j", prob.b.conj(), prob.transmit_cov(x0.w, x0.r), prob.b).real
            echo = prob.echo_weights(x0.v) @ bSb
            du = s / (clean + echo)
            C = a1 * (1 + du) * s
            yu = np.sqrt(C) / (s + clean + echo)
            value += float(np.sum(a1 * (np.log1p(du) - du) + 2 * yu * np.sqrt(C) - yu**2 * (s + clean)))
    # the echo-free UL rates do not depend on W
    value += float(np.sum(a2 * np.log1p(st0.sinr_ul_clean)))
    return value


def power_split_toy(x, g=(4.0, 1.0), c=(0.5, 0.2), noise=0.1):
    """A scalar sum-of-log-ratios: two users share a unit budget, user 1 gets ``x``, user 2 ``1 - x``.

    ``A_1 = g_1 x``, ``B_1 = c_1 g_1 (1 - x) + noise`` (user 2's signal leaks into user 1),
    and symmetrically for user 2.  Returns ``(A, B)`` with shape ``x.shape + (2,)`` so that
    ``fp.log_ratio_objective(A, B)`` is ``log(1 + A_1/B_1) + log(1 + A_2/B_2)``.
    """
    x = np.asarray(x, float)
    g1, g2 = g
    c1, c2 = c
    A = np.stack([g1 * x, g2 * (1 - x)], axis=-1)
    B = np.stack([c1 * g1 * (1 - x) + noise, c2 * g2 * x + noise], axis=-1)
    return A, B


# ----------------------------------------------------------------------------
# max-min fair multicast: where SDR is not tight


@dataclass(frozen=True)
class MulticastSDR:
    """Solution of the relaxed max-min multicast problem.

    Attributes
    ----------
    X : (Q, Q) complex
        The relaxed transmit covariance.
    bound : float
        ``min_k h_k^H X h_k`` at the SDP optimum: an upper bound on ``min_k |h_k^H w|^2``
        for every ``w`` with ``||w||^2 <= P``.
    status : str
        cvxpy status.
    """

    X: np.ndarray
    bound: float
    status: str


def multicast_value(h, w) -> np.ndarray:
    """``min_k |h_k^H w|^2`` for beams w of shape (Q,) or (n, Q); h is (K, Q)."""
    h = np.asarray(h)
    w = np.asarray(w)
    g = np.abs(np.tensordot(w, h.conj(), axes=([-1], [1]))) ** 2  # (..., K)
    return g.min(axis=-1)


def multicast_sdr(h, P: float = 1.0) -> MulticastSDR:
    """Relaxed single-group multicast: ``max_X min_k tr(h_k h_k^H X)`` s.t. ``tr X <= P``, ``X >= 0``.

    The original problem ``max_w min_k |h_k^H w|^2`` s.t. ``||w||^2 <= P`` is NP-hard
    (Sidiropoulos et al. 2006); dropping ``rank X = 1`` gives this SDP (solved with Clarabel).
    """
    import cvxpy as cp

    h = np.asarray(h, complex)
    K, Q = h.shape
    X = cp.Variable((Q, Q), hermitian=True)
    t = cp.Variable()
    cons = [X >> 0, cp.real(cp.trace(X)) <= P]
    cons += [cp.real(h[k].conj() @ X @ h[k]) >= t for k in range(K)]
    prob = cp.Problem(cp.Maximize(t), cons)
    with warnings.catch_warnings():  # "may be inaccurate" is reported in .status instead
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            prob.solve(solver=cp.SCS, eps=1e-8, max_iters=20000)
    Xv = 0.5 * (X.value + X.value.conj().T)
    bound = float(np.min(np.einsum("ka,ab,kb->k", h.conj(), Xv, h).real))
    return MulticastSDR(Xv, bound, prob.status)


def multicast_randomization(h, X, P: float, n_samples: int, rng):
    """Gaussian randomisation for the multicast SDR.

    Draws ``n_samples`` vectors ``xi ~ CN(0, X)`` (:func:`aisac_teach.beamforming.sdr.gaussian_randomization`),
    scales each to the full budget (``w = sqrt(P) xi / ||xi||``) and keeps the best.

    Returns
    -------
    best_w : (Q,) complex
    running_best : (n_samples,) float
        ``max`` of ``min_k |h_k^H w|^2`` over the first 1, 2, ..., n samples.
    guess_value : float
        The value of the principal-eigenvector guess ``sqrt(P) x_max``, for comparison.
    """
    X = np.asarray(X)
    xi = gaussian_randomization(X, n_samples, rng)  # (n, Q)
    w = np.sqrt(P) * xi / np.linalg.norm(xi, axis=1, keepdims=True)
    vals = multicast_value(h, w)
    v = principal_vector(X)
    guess = np.sqrt(P) * v / np.linalg.norm(v)
    return w[int(np.argmax(vals))], np.maximum.accumulate(vals), float(multicast_value(h, guess))
