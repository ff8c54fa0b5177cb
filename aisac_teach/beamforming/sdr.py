"""Semidefinite relaxation tools: rank-one checks, rank-one recovery, Gaussian randomisation.

The paper drops the rank-one constraints of P5, P6, P9 and P10 and argues from
the KKT conditions that an optimal rank-one solution exists.  Existence is not
what an interior-point solver returns: a solver may land anywhere on a face of
optimal solutions.  These helpers measure and repair that.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rank_one_ratio",
    "principal_vector",
    "matched_vector",
    "gaussian_randomization",
    "psd_project",
]


def rank_one_ratio(M) -> np.ndarray:
    """``lambda_max / trace`` of each Hermitian PSD matrix in a stack (1.0 means rank one).

    Zero matrices give 1.0 (trivially rank <= 1).
    """
    M = np.asarray(M)
    ev = np.linalg.eigvalsh(M)
    tr = ev.clip(min=0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tr > 0, ev[..., -1].clip(min=0) / np.where(tr > 0, tr, 1.0), 1.0)


def psd_project(M) -> np.ndarray:
    """Nearest PSD matrices (Frobenius) of a stack of Hermitian matrices: clip negative eigenvalues."""
    M = 0.5 * (M + np.conj(np.swapaxes(M, -1, -2)))
    ev, U = np.linalg.eigh(M)
    return (U * ev.clip(min=0)[..., None, :]) @ np.conj(np.swapaxes(U, -1, -2))


def principal_vector(M) -> np.ndarray:
    """``sqrt(lambda_max) x_max`` of each matrix: the best rank-one approximation's vector."""
    ev, U = np.linalg.eigh(np.asarray(M))
    return U[..., :, -1] * np.sqrt(ev[..., -1].clip(min=0))[..., None]


def matched_vector(W, h) -> np.ndarray:
    """Rank-one recovery that keeps user k's signal: ``w_k = W_k h_k / sqrt(h_k^H W_k h_k)``.

    For PSD ``W_k``, ``w_k w_k^H <= W_k`` in the PSD order (Cauchy-Schwarz), so
    ``h_k^H w_k w_k^H h_k = h_k^H W_k h_k`` while every other term
    ``tr(X w_k w_k^H)`` with PSD X (interference caused, echo, power) can only
    shrink.  Terms that reward power (the sensing SINR numerator) may shrink
    too, so feasibility must be re-checked.

    Parameters
    ----------
    W : (K, Q, Q) PSD, h : (K, Q)
    """
    Wh = np.einsum("kab,kb->ka", W, h)
    gain = np.einsum("ka,ka->k", h.conj(), Wh).real
    with np.errstate(invalid="ignore", divide="ignore"):
        w = Wh / np.sqrt(np.where(gain > 0, gain, 1.0))[:, None]
    return np.where((gain > 0)[:, None], w, 0.0)


def gaussian_randomization(M, n_samples: int, rng) -> np.ndarray:
    """Draw vectors ``x ~ CN(0, M)`` for each matrix of a stack (Sidiropoulos et al.; Luo et al. 2010).

    Returns shape ``(n_samples,) + M.shape[:-1]``: each sample has
    ``E[x x^H] = M``.  The caller scales the samples to feasibility and keeps the best.
    """
    M = np.asarray(M)
    ev, U = np.linalg.eigh(M)
    root = U * np.sqrt(ev.clip(min=0))[..., None, :]
    shape = (n_samples,) + M.shape[:-1]
    z = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2.0)
    return np.einsum("...ab,s...b->s...a", root, z)
