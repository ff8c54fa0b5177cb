"""Fractional programming: the Lagrangian dual transform and the quadratic transform.

Shen and Yu, "Fractional Programming for Communication Systems" (the paper's
reference [Fractional_Programming]), as the paper applies them in P3 -> P4 -> P5
(eqs. (13)-(17)).  Natural logarithms throughout, as the closed-form auxiliaries
need.

For a sum of weighted log-ratios ``f(x) = sum_k t_k log(1 + A_k(x) / B_k(x))``:

* Lagrangian dual transform (LDT, P4, eq. (14)):
  ``f_ldt(x, delta) = sum_k t_k (log(1 + delta_k) - delta_k) + t_k (1 + delta_k) A_k / (A_k + B_k)``,
  maximised over delta at ``delta_k* = A_k / B_k`` (eq. (15)), where it equals f.
* Quadratic transform (QT, P5, eq. (16)) of the ratio ``C_k / D_k`` with
  ``C_k = t_k (1 + delta_k) A_k`` and ``D_k = A_k + B_k``:
  ``2 eps_k sqrt(C_k) - eps_k^2 D_k``, maximised at ``eps_k* = sqrt(C_k) / D_k`` (eq. (17)),
  where it equals ``C_k / D_k``.

So, at the closed-form auxiliaries, the transformed objective equals the
original one; this is what makes the alternating updates of Alg. 2 monotone.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "log_ratio_objective",
    "ldt_objective",
    "ldt_optimal_delta",
    "qt_objective",
    "qt_optimal_eps",
    "ldt_qt_objective",
]


def log_ratio_objective(A, B, t=1.0) -> float:
    """``sum_k t_k log(1 + A_k / B_k)`` (P3, eq. (13), natural log)."""
    A, B, t = np.broadcast_arrays(np.asarray(A, float), np.asarray(B, float), np.asarray(t, float))
    return float(np.sum(t * np.log1p(A / B)))


def ldt_optimal_delta(A, B) -> np.ndarray:
    """``delta_k* = A_k / B_k``: the SINR (eq. (15))."""
    return np.asarray(A, float) / np.asarray(B, float)


def ldt_objective(A, B, delta, t=1.0) -> float:
    """The Lagrangian dual transform of P4 (eq. (14))."""
    A, B, delta, t = (np.asarray(x, float) for x in (A, B, delta, t))
    return float(np.sum(t * (np.log1p(delta) - delta) + t * (1 + delta) * A / (A + B)))


def qt_optimal_eps(C, D) -> np.ndarray:
    """``eps_k* = sqrt(C_k) / D_k`` (eq. (17))."""
    return np.sqrt(np.asarray(C, float)) / np.asarray(D, float)


def qt_objective(C, D, eps) -> float:
    """``sum_k 2 eps_k sqrt(C_k) - eps_k^2 D_k``: the quadratic transform of ``sum_k C_k / D_k``."""
    C, D, eps = (np.asarray(x, float) for x in (C, D, eps))
    return float(np.sum(2 * eps * np.sqrt(C) - eps**2 * D))


def ldt_qt_objective(A, B, delta, eps, t=1.0) -> float:
    """The P5 objective (eq. (16)): LDT constant part plus the QT of its ratio part."""
    A, B, delta, eps, t = (np.asarray(x, float) for x in (A, B, delta, eps, t))
    C = t * (1 + delta) * A
    D = A + B
    return float(np.sum(t * (np.log1p(delta) - delta)) + qt_objective(C, D, eps))
