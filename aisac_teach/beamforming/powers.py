"""The power step of ``method="fast"``: the best powers for fixed beam directions and receivers.

The quadratic-transform (QT) ascent of the fast method creeps where the SINRs are high: its
surrogate of ``log(1 + SINR_k)`` is ``SINR_k`` times more curved along the amplitude of UE k's
own signal than the rate itself (the surrogate's curvature ``~ a / (I_k + 1)`` against the rate's
``~ a / S_k``), so once a constraint binds, moving power between the beams takes hundreds of
small steps.  With the directions of the beams and the receivers V, U fixed, every quantity of P1
is a function of the K + J beam powers ``p = (||w_k||^2, ||r_j||^2)`` only, and every constraint
is linear in them:

* (P1b) DL QoS: ``p_k G_kk >= gamma_dl (sum_{i != k} p_i G_ki + sum_j p_r,j Gr_kj + 1)`` with
  ``G_ki = |hd_k^H d_i|^2`` (eq. (5) with ``W_i = p_i d_i d_i^H``);
* (P1c) UL QoS with the echo: ``s_k >= gamma_ul (c_k + sum_j m_kj bSb_j)``, ``bSb_j = b_j^H S b_j``
  linear in p (eq. (7));
* (P1a) sensing QoS with U fixed: ``G_p a_jj t_j >= gamma_s (sum_{i != j} a_ji t_i + ||u_j||^2)``,
  ``t_i = sum_k p_k |b_i^H d_k|^2 + p_r,i |b_i^H e_i|^2`` (eq. (9));
* (P1d) ``sum p <= 1`` (scaled units of :mod:`aisac_teach.beamforming.problem`).

The objective ``sum_k a0 log(1 + SINR_k^DL) + a1 log(1 + SINR_k^UL,echo) + a2 log(1 + SINR_k^UL)``
is then a difference of logarithms of affine functions of p, smooth with an exact gradient, so
SLSQP solves the K + J-dimensional problem in a few milliseconds.  A sensing beam that is zero
gets the direction ``b_j`` (the sensing location's steering vector), so the step can also switch
dedicated sensing beams on.  The step is kept only if it meets every constraint of
:meth:`SlotProblem.state` and raises the objective (the ascent stays monotone and feasible).
"""

from __future__ import annotations

import numpy as np

from .problem import SlotProblem, VectorBeams

__all__ = ["power_step"]

#: Each linear constraint is tightened by this relative margin, so SLSQP's solution (which meets
#: the constraints to its own tolerance only) passes ``SlotState.feasible`` (slack >= -1e-7).
_MARGIN = 1e-9


def _directions(prob: SlotProblem, x: VectorBeams):
    """Unit directions of the DL beams (K, Q) and sensing beams (J, Q; ``b_j`` where ``r_j = 0``), and the powers."""
    pw = np.sum(np.abs(x.w) ** 2, axis=1)
    d = x.w / np.sqrt(np.maximum(pw, 1e-300))[:, None]
    if not prob.psi:
        return d, np.zeros((0, prob.Q), complex), pw, np.zeros(0)
    pr = np.sum(np.abs(x.r) ** 2, axis=1)
    steer = prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True)
    e = np.where((pr > 1e-24)[:, None], x.r / np.sqrt(np.maximum(pr, 1e-300))[:, None], steer)
    return d, e, pw, pr


class _PowerModel:
    """Objective, gradient and linear constraints of P1 in the beam powers (fixed directions and receivers)."""

    def __init__(self, prob: SlotProblem, x: VectorBeams):
        self.prob = prob
        K, J = prob.K, prob.J
        self.d, self.e, pw, pr = _directions(prob, x)
        self.p0 = np.concatenate([pw, pr])
        self.nw = K
        G = np.abs(prob.hd.conj() @ self.d.T) ** 2  # G[k, i] = |hd_k^H d_i|^2
        Gr = prob.psi * np.abs(prob.hd.conj() @ self.e.T) ** 2  # (K, J or 0)
        self.H = np.hstack([G, Gr])  # received power at UE k per unit of each beam's power
        self.sig = np.zeros_like(self.H)
        self.sig[np.arange(K), np.arange(K)] = np.diag(G)
        a0, a1, a2 = prob.weights
        self.a0, self.a1 = a0, a1
        self.s, self.clean = prob.ul_clean_terms(x.v)
        rows = []  # constraints A p <= c, each row divided by its scale
        cons_c = []
        gam = prob.gamma_dl
        for k in range(K):  # (P1b): gamma (H_k p - sig_k p + 1) - sig_k p <= 0
            row = gam * (self.H[k] - self.sig[k]) - self.sig[k]
            scale = gam * 1.0 + self.sig[k] @ np.maximum(self.p0, 1e-12)
            rows.append(row / scale)
            cons_c.append(-gam / scale)
        rows.append(np.ones(K + self.e.shape[0]))  # (P1d)
        cons_c.append(1.0)
        self.E = None
        if prob.psi:
            BW = np.abs(prob.b.conj() @ self.d.T) ** 2  # |b_j^H d_k|^2 (J, K)
            BR = np.abs(prob.b.conj() @ self.e.T) ** 2  # |b_j^H e_l|^2 (J, J)
            m = prob.echo_weights(x.v)  # (K, J)
            self.E = m @ np.hstack([BW, BR])  # echo in UE k's combiner per unit power (K, K + J)
            if prob.echo_qos:  # (P1c) with the echo: gamma (c_k + E_k p) - s_k <= 0
                for k in range(K):
                    scale = max(self.s[k], 1e-300)
                    rows.append(prob.gamma_ul * self.E[k] / scale)
                    cons_c.append((self.s[k] - prob.gamma_ul * self.clean[k]) / scale)
            # (P1a): t_i = BW_i p_w + BR_ii p_r,i; gamma_s (sum_{i != j} a_ji t_i + un_j) - gp a_jj t_j <= 0
            T = np.hstack([BW, np.diag(np.diag(BR))])  # (J, K + J)
            ub = np.abs(x.u.conj() @ prob.b.T) ** 2
            a = ub * prob.alpha_s[None, :] ** 2  # a[j, i] = |u_j^H b_i|^2 |alpha_s_i|^2
            un = np.sum(np.abs(x.u) ** 2, axis=1)
            for j in range(J):
                clutter = a[j].copy()
                clutter[j] = 0.0
                row = prob.gamma_sens * clutter @ T - prob.gp * a[j, j] * T[j]
                scale = max(prob.gp * a[j, j] * T[j] @ np.maximum(self.p0, 1e-12), 1e-300)
                rows.append(row / scale)
                cons_c.append(-prob.gamma_sens * un[j] / scale)
        self.A = np.array(rows)
        self.c = np.array(cons_c) - _MARGIN

    def value_and_grad(self, p):
        """The p-dependent objective (nats) and its gradient."""
        tot = self.H @ p + 1.0  # signal + interference + noise
        den = tot - self.sig @ p
        val = self.a0 * np.sum(np.log(tot) - np.log(den))
        grad = self.a0 * (self.H.T @ (1.0 / tot) - (self.H - self.sig).T @ (1.0 / den))
        if self.E is not None and self.a1 > 0:
            ce = self.clean + self.E @ p
            val += self.a1 * np.sum(np.log(self.s + ce) - np.log(ce))
            grad += self.a1 * self.E.T @ (1.0 / (self.s + ce) - 1.0 / ce)
        return val, grad

    def beams(self, x: VectorBeams, p) -> VectorBeams:
        y = x.copy()
        p = np.maximum(p, 0.0)
        y.w = self.d * np.sqrt(p[:self.nw])[:, None]
        if self.prob.psi:
            y.r = self.e * np.sqrt(p[self.nw:])[:, None]
        return y


def power_step(prob: SlotProblem, x: VectorBeams, max_iter: int = 100, tol: float = 1e-7):
    """x with the best beam powers for its directions and receivers (SLSQP, exact gradients), or None.

    Returns a point that meets every constraint of :meth:`SlotProblem.state` and whose
    objective is above x's by more than ``tol`` (relative), else None (x is then kept by the caller).
    """
    from scipy.optimize import minimize

    model = _PowerModel(prob, x)
    v0, _ = model.value_and_grad(model.p0)
    scale = max(abs(v0), 1.0)

    def fun(p):
        v, g = model.value_and_grad(p)
        return -v / scale, -g / scale

    res = minimize(fun, model.p0, jac=True, method="SLSQP", bounds=[(0.0, 1.0)] * model.p0.size,
                   constraints=[{"type": "ineq", "fun": lambda p: model.c - model.A @ p, "jac": lambda p: -model.A}],
                   options={"maxiter": max_iter, "ftol": 1e-12})
    y = model.beams(x, res.x)
    st_y, st_x = prob.state(y), prob.state(x)
    if st_y.feasible and st_y.objective_nats > st_x.objective_nats + tol * max(abs(st_x.objective_nats), 1.0):
        return y
    return None
