"""SLSQP's reverse-communication loop without ``scipy.optimize.minimize``'s wrappers.

The beam polish (:mod:`aisac_teach.beamforming.polish`) runs SLSQP several times a slot, each run
150-400 iterations on a few hundred numbers.  Since scipy 1.16 its SLSQP is a C routine that asks
for the objective, the constraints or their gradients through a mode flag and returns; ``minimize``
wraps every request in ``ScalarFunction`` (a copy and an array comparison of x, a conversion of
the results) and every constraint in a dictionary loop.  :func:`minimize_slsqp` answers the same
requests with the same numbers, in the same order, so its iterates are ``minimize``'s bit for bit
(``tests/test_slsqp_loop.py``), and a beam polish takes 1.4-1.5x less CPU time: on the 61 beam
polishes of fast on four slots of each kind (printed-model echo, radar-model clean and echo QoS),
the ratio of totals was 1.48x, 1.44x and 1.41x, every polish ending at the same point
(``benchmarks/bench_slsqp_loop.py``, ``benchmarks/results/slsqp_loop.md``).

Where scipy's routine is not there (scipy < 1.16), ``minimize`` itself runs.
"""

from __future__ import annotations

import numpy as np

try:  # scipy >= 1.16: the C routine and its calling convention, as in scipy.optimize._slsqp_py
    from scipy.optimize._slsqplib import slsqp as _slsqp
except ImportError:  # pragma: no cover - older scipy: the public path
    _slsqp = None

__all__ = ["minimize_slsqp"]


def minimize_slsqp(fun_and_grad, x0, cons, cons_jac, *, max_iter: int, ftol: float, callback=None,
                   direct: bool | None = None) -> np.ndarray:
    """The last SLSQP iterate of ``min f(x) s.t. cons(x) >= 0`` (inequalities only, no bounds).

    ``fun_and_grad(x) -> (f, grad)``; ``cons(x) -> (m,)``, ``cons_jac(x) -> (m, n)``; ``max_iter``
    and ``ftol`` are ``minimize``'s ``maxiter`` and ``ftol``.  ``callback(x)`` after each iteration
    (a copy of the iterate) may raise ``StopIteration`` to end the run there, as with ``minimize``.
    ``direct``: None (default) the C routine's loop where scipy has it; False ``minimize``'s loop.
    """
    if direct is None:
        direct = _slsqp is not None
    elif direct and _slsqp is None:
        raise ValueError("minimize_slsqp: direct=True needs SLSQP's C routine (scipy >= 1.16, "
                         "scipy.optimize._slsqplib), which this scipy lacks; pass direct=None or False")
    if not direct:
        return _through_minimize(fun_and_grad, x0, cons, cons_jac, max_iter, ftol, callback)
    x = np.array(x0, dtype=np.float64).reshape(-1)
    n = x.size
    d = np.array(np.atleast_1d(cons(x)), dtype=np.float64)
    m = d.size
    state = {"acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0, "h4": 0.0,
             "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0, "inconsistent": 0, "reset": 0, "iter": 0,
             "itermax": int(max_iter), "line": 0, "m": m, "meq": 0, "mode": 0, "n": n}
    # the work space of scipy.optimize._slsqp_py._minimize_slsqp with no equality constraints
    size = n * (n + 1) // 2 + 3 * m * n + 9 * m + 8 * n * n + 35 * n + 28
    buffer = np.zeros(size if m else size + 2 * n * (n + 1), dtype=np.float64)
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    mult = np.zeros(max(1, m + 2 * n + 2), dtype=np.float64)
    xl = np.full(n, np.nan)  # nan: no bound
    xu = np.full(n, np.nan)
    f, g = _value(fun_and_grad, x)
    C = np.zeros((max(1, m), n), dtype=np.float64, order="F")
    C[:m] = cons_jac(x)
    it_done = 0
    while True:
        _slsqp(state, f, g, C, d, x, mult, xl, xu, buffer, indices)
        mode = state["mode"]
        if mode == 1:  # the objective and the constraints at the new x
            f = _value(fun_and_grad, x)[0]
            d[:] = cons(x)
        elif mode == -1:  # their gradients
            g = _value(fun_and_grad, x)[1]
            C[:m] = cons_jac(x)
        if state["iter"] > it_done and callback is not None:
            try:
                callback(x.copy())
            except StopIteration:
                break
        if abs(mode) != 1:
            break
        it_done = state["iter"]
    return x


def _value(fun_and_grad, x):
    f, g = fun_and_grad(x)
    return float(f), np.array(g, dtype=np.float64).reshape(-1)


def _through_minimize(fun_and_grad, x0, cons, cons_jac, max_iter, ftol, callback):
    """The same run by ``scipy.optimize.minimize`` (the reference of the direct loop)."""
    from scipy.optimize import minimize

    res = minimize(fun_and_grad, x0, jac=True, method="SLSQP", callback=callback,
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                   options={"maxiter": max_iter, "ftol": ftol})
    return res.x
