"""The W/R step of the fast optimiser as a second-order cone program (compiled once, DPP).

In beamforming vectors, the quadratic-transform step of P5 is a concave
quadratic objective ``sum_k 2 Re(beta_k^H w_k) - ||L^H [w, r]||_F^2`` under

* (P1b)/(12b) DL QoS as second-order cones: ``sqrt(gamma) ||[hd_k^H w_i (i != k), hd_k^H r_j, 1]|| <= Re(hd_k^H w_k)``
  (a common phase per beam is free, so ``hd_k^H w_k`` may be taken real);
* (P1d)/(12d) power as a norm bound ``||[w, r]||_F <= 1``;
* (P1c)/(12c) with ``ul_qos='echo'``: the echo in each UL combiner as a norm bound;
* (P1a)/(12a) sensing SINR, a reverse-convex quadratic constraint, replaced by its
  convex inner approximation at the current point (linearised numerator), so a
  feasible current point stays feasible.

All problem data are :class:`cvxpy.Parameter` objects, so each structure is
compiled once per process and re-solved with new numbers.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

__all__ = ["WStepSOCP", "get_wstep"]

_CACHE: dict = {}


def get_wstep(K, Q, J, psi, mode, echo, sensing) -> "WStepSOCP":
    """The compiled problem for one structure (cached per process)."""
    key = (K, Q, J, psi, mode, echo, sensing)
    if key not in _CACHE:
        _CACHE[key] = WStepSOCP(*key)
    return _CACHE[key]


class WStepSOCP:
    """One W (and R) step.

    ``mode`` is ``"surrogate"`` (maximise the QT surrogate), ``"minpower"``
    (phase 1: least power meeting the QoS constraints), ``"minecho"``
    (phase 1 with ``ul_qos='echo'``: least worst-case echo-to-budget ratio) or
    ``"phase1"`` (psi = 1: least total violation of the echo QoS (12c) and the
    linearised sensing QoS (12a), DL QoS and power held exactly; optimum 0 means
    a point meeting every constraint).
    """

    def __init__(self, K, Q, J, psi, mode, echo, sensing):
        self.K, self.Q, self.J, self.psi, self.mode = K, Q, J, psi, mode
        self.echo, self.sensing = echo, sensing
        w = cp.Variable((Q, K), complex=True, name="w")
        r = cp.Variable((Q, J), complex=True, name="r") if psi else None
        X = cp.hstack([w, r]) if psi else w
        self.w, self.r = w, r
        self.HdH = cp.Parameter((K, Q), complex=True, name="HdH")
        self.sqrt_gamma_dl = cp.Parameter(nonneg=True, name="sqrt_gamma_dl")
        # sqrt(gamma) enters as its own parameters (a product of two parameters is not DPP)
        self.HdH_g = cp.Parameter((K, Q), complex=True, name="HdH_g")
        cons = []
        E = self.HdH @ w  # E[k, i] = hd_k^H w_i
        Eg = self.HdH_g @ w
        Erg = self.HdH_g @ r if psi else None
        for k in range(K):
            parts = [Eg[k, i] for i in range(K) if i != k]
            if psi:
                parts += [Erg[k, j] for j in range(J)]
            parts.append(cp.reshape(self.sqrt_gamma_dl, (1,), order="F"))
            cons.append(cp.norm(cp.hstack(parts), 2) <= cp.real(E[k, k]))  # (12b)
        slack = None
        self.slack_e = self.slack_s = None
        if mode == "phase1":
            self.slack_e = cp.Variable(nonneg=True, name="slack_e") if echo else None
            self.slack_s = cp.Variable(J, nonneg=True, name="slack_s") if sensing else None
        if mode == "minpower":
            objective = cp.Minimize(cp.sum_squares(X))
        else:
            cons.append(cp.norm(cp.vec(X, order="F"), 2) <= 1.0)  # (12d)
        if echo:
            # ||F_k [w r]||_F <= 1 with F_k = diag(sqrt(m_kj)) b^H / sqrt(budget_k)   (12c), xi = 1
            self.F = [cp.Parameter((J, Q), complex=True, name=f"F{k}") for k in range(K)]
            if mode == "minecho":
                slack = cp.Variable(nonneg=True, name="s")
                cons += [cp.norm(F @ X, "fro") <= slack for F in self.F]
            elif mode == "phase1":
                cons += [cp.norm(F @ X, "fro") <= 1.0 + self.slack_e for F in self.F]
            else:
                cons += [cp.norm(F @ X, "fro") <= 1.0 for F in self.F]
        if mode == "minecho":
            objective = cp.Minimize(slack)
        if sensing:
            # linearised (12a): sum_k 2Re(c_jk^H w_k) + 2Re(cr_j^H r_j) + const_j >= ||N_j w||^2 + ||diag(N_j r)||^2 + gamma_s
            self.C = [cp.Parameter((K, Q), complex=True, name=f"C{j}") for j in range(J)]
            self.Cr = [cp.Parameter((1, Q), complex=True, name=f"Cr{j}") for j in range(J)]
            self.N = [cp.Parameter((J, Q), complex=True, name=f"N{j}") for j in range(J)]
            self.const = cp.Parameter(J, name="const")
            for j in range(J):
                lhs = 2 * cp.real(cp.trace(self.C[j] @ w)) + self.const[j]
                rhs = cp.sum_squares(self.N[j] @ w)
                if psi:
                    lhs = lhs + 2 * cp.real(self.Cr[j] @ r[:, j])
                    rhs = rhs + cp.sum_squares(cp.diag(self.N[j] @ r))
                if mode == "phase1":
                    lhs = lhs + self.slack_s[j]
                cons.append(rhs <= lhs)
        if mode == "phase1":
            # both violations are relative (echo per unit budget, sensing per unit numerator)
            objective = cp.Minimize(sum(v if v.ndim == 0 else cp.sum(v) for v in (self.slack_e, self.slack_s)
                                        if v is not None))
        if mode == "surrogate":
            self.LH = cp.Parameter((Q, Q), complex=True, name="LH")
            self.Bc = cp.Parameter((K, Q), complex=True, name="Bc")
            gain = 2 * cp.real(cp.trace(self.Bc @ w))
            objective = cp.Maximize(gain - cp.sum_squares(self.LH @ X))
        self.slack = slack
        self.problem = cp.Problem(objective, cons)
        assert self.problem.is_dpp()

    def solve(self, prob, *, beta=None, L=None, F=None, sensing_data=None):
        """Set the parameters from a :class:`~aisac_teach.beamforming.problem.SlotProblem` and solve.

        Returns ``(w (K, Q), r (J, Q), status, value, solve_time_s)``; ``w`` is None when
        the solver found no solution.
        """
        self.HdH.value = prob.hd.conj()
        self.HdH_g.value = np.sqrt(prob.gamma_dl) * prob.hd.conj()
        self.sqrt_gamma_dl.value = np.sqrt(prob.gamma_dl)
        if self.mode == "surrogate":
            self.LH.value = L.conj().T
            self.Bc.value = beta.conj()
        if self.echo:
            for param, value in zip(self.F, F):
                param.value = value
        if self.sensing:
            C, Cr, N, const = sensing_data
            for j in range(self.J):
                self.C[j].value = C[j]
                self.Cr[j].value = Cr[j][None, :]
                self.N[j].value = N[j]
            self.const.value = const
        try:
            with warnings.catch_warnings():  # the status is recorded instead ("optimal_inaccurate")
                warnings.simplefilter("ignore", UserWarning)
                # no warm start: cvxpy would update the previous Clarabel solver in place, and the
                # answer would then depend on which slot this process solved before (rate maps
                # differed between runs and job counts by up to 0.1 % under the radar model)
                self.problem.solve(solver=cp.CLARABEL, warm_start=False)
            status = self.problem.status
        except cp.error.SolverError as exc:  # e.g. Clarabel InsufficientProgress
            status = f"solver_error: {exc}"[:80]
        stats = self.problem.solver_stats
        t = float(stats.solve_time) if stats is not None and stats.solve_time is not None else 0.0
        if self.w.value is None or status not in ("optimal", "optimal_inaccurate"):
            return None, None, status, None, t
        w = np.asarray(self.w.value).T.copy()
        r = np.asarray(self.r.value).T.copy() if self.psi else np.zeros((self.J, self.Q), complex)
        return w, r, status, self.problem.value, t
