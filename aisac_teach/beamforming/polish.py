"""The beam polish of ``method="fast"``: SLSQP on all beams with exact gradients (receivers fixed).

Where (P1a) and several DL floors bind at once (the radar model, ``sensing_model="radar"``),
the quadratic-transform ascent and the power step (:mod:`aisac_teach.beamforming.powers`)
can both stop short: the ascent creeps (its surrogate is ``SINR_k`` times more curved than
the rate along a beam's amplitude), and the power step cannot turn a direction.  With the
receivers V, U fixed, every quantity of P1 is a linear function of the projected powers

    ``P[c, n] = |c_c^H x_n|^2``,  ``c`` in ``(hd_1..hd_K, b_1..b_J)``, ``x`` in ``(w_1..w_K, r_1..r_J)``,

and of the beam norms: the DL SINR (eq. (5)) needs ``P[k, n]``; the echo in the UL (eq. (7))
``b_j^H S b_j = sum_n P[K + j, n]``; the sensing SINR (eq. (9)) the echo powers
``t_j = sum_k P[K + j, k] + P[K + j, K + j]``; (P1d) the norms.  So the objective and every
constraint of (P1a)-(P1d), in the relative form of :meth:`SlotProblem.state`, have exact
Wirtinger gradients ``d f / d x_n^* = sum_c (d f / d P[c, n]) c_c (c_c^H x_n)`` (+ the norm
term), and SciPy's SLSQP solves the smooth problem over the real and imaginary parts of the
beams' coordinates in span{c} in 0.02-0.3 s (``benchmarks/results/polish.md``).

It is a local method: it starts from fast's best point and keeps its best iterate that
:meth:`SlotProblem.state` finds feasible, only if that is higher (so the ascent stays monotone).
``benchmarks/audit_fast.py`` (SLSQP with finite differences, from fast's point and from
maximum-ratio starts) is the independent check it must not fall short of.
"""

from __future__ import annotations

import numpy as np

from .problem import SlotProblem, VectorBeams

__all__ = ["beam_polish"]

#: Constraints are tightened by this margin inside SLSQP, so its answer (feasible to its own
#: tolerance only) passes ``SlotState.feasible`` (slack >= -1e-7).
_MARGIN = 1e-8


class _BeamModel:
    """Objective and constraints of P1 in the beams ``[w; r]`` (receivers fixed), with exact gradients."""

    def __init__(self, prob: SlotProblem, x: VectorBeams):
        if not prob.psi:
            raise ValueError("beam_polish: psi must be 1 (with psi = 0 the dual search is exact in structure)")
        self.prob = prob
        K, J = prob.K, prob.J
        self.K, self.J, self.N = K, J, K + J
        C = np.vstack([prob.hd, prob.b])  # (K + J, Q): the projections of P
        # every quantity depends on a beam through c^H x_n and ||x_n||, so the optimal beams lie in
        # span{c}: x_n = basis @ a_n with an orthonormal basis (Q, r) and r <= min(K + J, Q) unknowns
        u, sv, _ = np.linalg.svd(C.T, full_matrices=False)
        self.basis = u[:, sv > sv[0] * 1e-12]
        self.C = C @ self.basis.conj()  # c^H x = (basis^H c)^H a
        self.like = x
        vu = np.abs(x.v.conj() @ prob.hu.T) ** 2
        self.s = np.diag(vu).copy()
        self.clean = vu.sum(axis=1) - self.s + np.sum(np.abs(x.v) ** 2, axis=1)
        self.m = prob.echo_weights(x.v)  # (K, J): echo of location j in UE k's combiner
        ub = np.abs(x.u.conj() @ prob.b.T) ** 2
        self.a = ub * prob.alpha_s[None, :] ** 2  # a[j, i]: location i's echo in sensing combiner j
        self.un = np.sum(np.abs(x.u) ** 2, axis=1)
        self.weights = prob.weights
        self.const = float(np.sum(prob.weights[2] * np.log1p(self.s / self.clean)))

    # ---- packing --------------------------------------------------------
    def pack(self, x: VectorBeams) -> np.ndarray:
        """The coefficients of x's projection onto span{c} (same SINRs, no more power), real form."""
        z = (np.concatenate([x.w, x.r]) @ self.basis.conj()).ravel()
        return np.concatenate([z.real, z.imag])

    def unpack(self, z: np.ndarray) -> VectorBeams:
        n = z.size // 2
        B = (z[:n] + 1j * z[n:]).reshape(self.N, -1) @ self.basis.T
        y = self.like.copy()
        y.w, y.r = B[:self.K].copy(), B[self.K:].copy()
        return y

    def _real_grad(self, B, Y, dP, dnorm):
        """Real gradient (2 Re, 2 Im of d f / d B^*) from d f / d P (N, N) and d f / d ||x_n||^2 (N,)."""
        g = (dP * Y).T @ self.C + dnorm[:, None] * B  # d f / d x_n^* = sum_c dP[c, n] Y[c, n] c_c + dnorm_n x_n
        g = g.ravel()
        return np.concatenate([2.0 * g.real, 2.0 * g.imag])

    def evaluate(self, z):
        """Objective (nats), its gradient, the constraint values (>= 0 when met) and their Jacobian."""
        K, J, N = self.K, self.J, self.N
        n = z.size // 2
        B = (z[:n] + 1j * z[n:]).reshape(N, -1)
        Y = self.C.conj() @ B.T  # Y[c, n] = c_c^H x_n
        P = np.abs(Y) ** 2
        a0, a1, _ = self.weights
        kk = np.arange(K)
        # ---- objective: DL (eq. (5)) and echo-overlapped UL (eq. (7)) rates
        T = P[:K].sum(axis=1) + 1.0
        sig = P[kk, kk]
        D = T - sig
        bSb = P[K:].sum(axis=1)  # b_j^H S b_j (J,)
        ce = self.clean + self.m @ bSb
        obj = self.const + a0 * np.sum(np.log(T) - np.log(D)) + a1 * np.sum(np.log(self.s + ce) - np.log(ce))
        dP = np.zeros((N, N))
        dP[:K] = a0 * (1.0 / T[:, None] - 1.0 / D[:, None])
        dP[kk, kk] = a0 / T
        dP[K:] = (a1 * (1.0 / (self.s + ce) - 1.0 / ce) @ self.m)[:, None]
        grad = self._real_grad(B, Y, dP, np.zeros(N))
        cons, jac = [], []
        # ---- (P1b): sig_k / (gamma D_k) - 1
        gam = self.prob.gamma_dl
        for k in range(K):
            d = np.zeros((N, N))
            d[k] = -sig[k] / (gam * D[k] ** 2)
            d[k, k] = 1.0 / (gam * D[k])
            cons.append(sig[k] / (gam * D[k]) - 1.0)
            jac.append(self._real_grad(B, Y, d, np.zeros(N)))
        # ---- (P1c) with the echo (only ul_qos="echo"; the clean UL SINR does not depend on the beams)
        if self.prob.echo_qos:
            gu = self.prob.gamma_ul
            for k in range(K):
                d = np.zeros((N, N))
                d[K:] = (-self.s[k] * self.m[k] / (gu * ce[k] ** 2))[:, None]
                cons.append(self.s[k] / (gu * ce[k]) - 1.0)
                jac.append(self._real_grad(B, Y, d, np.zeros(N)))
        # ---- (P1d)
        cons.append(1.0 - np.sum(np.abs(B) ** 2))
        jac.append(self._real_grad(B, Y, np.zeros((N, N)), -np.ones(N)))
        # ---- (P1a), eq. (9): t_i = sum_k P[K + i, k] + P[K + i, K + i]
        t = P[K:, :K].sum(axis=1) + P[K + np.arange(J), K + np.arange(J)]
        gs, gp = self.prob.gamma_sens, self.prob.gp
        for j in range(J):
            clutter = self.a[j].copy()
            clutter[j] = 0.0
            Dj = clutter @ t + self.un[j]
            num = gp * self.a[j, j] * t[j]
            dt = -num * clutter / (gs * Dj ** 2)  # d slack / d t_i
            dt[j] = gp * self.a[j, j] / (gs * Dj)
            d = np.zeros((N, N))
            d[K:, :K] = dt[:, None]
            d[K + np.arange(J), K + np.arange(J)] = dt
            cons.append(num / (gs * Dj) - 1.0)
            jac.append(self._real_grad(B, Y, d, np.zeros(N)))
        return obj, grad, np.array(cons), np.array(jac)


def beam_polish(prob: SlotProblem, x: VectorBeams, max_iter: int = 400, tol: float = 1e-7, ftol: float = 1e-10):
    """x polished by SLSQP on all beams (exact gradients, V and U fixed), or None if that gains nothing.

    Returns the best SLSQP iterate that meets every constraint of :meth:`SlotProblem.state` if its
    objective is above x's by more than ``tol`` (relative), else None (the caller keeps x).
    """
    from scipy.optimize import minimize

    model = _BeamModel(prob, x)
    st_x = prob.state(x)
    scale = max(abs(st_x.objective_nats), 1.0)
    best = [st_x.objective_nats, None]
    memo = {}

    def ev(z):
        key = z.tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = model.evaluate(z)
        return memo[key]

    def keep(z):  # SLSQP's iterates may leave the feasible set: keep the best one inside it
        y = model.unpack(z)
        st = prob.state(y)
        if st.feasible and st.objective_nats > best[0]:
            best[:] = [st.objective_nats, y]

    z0 = model.pack(x)
    res = minimize(lambda z: (-ev(z)[0] / scale, -ev(z)[1] / scale), z0, jac=True, method="SLSQP", callback=keep,
                   constraints=[{"type": "ineq", "fun": lambda z: ev(z)[2] - _MARGIN, "jac": lambda z: ev(z)[3]}],
                   options={"maxiter": max_iter, "ftol": ftol})
    keep(res.x)
    if best[1] is not None and best[0] > st_x.objective_nats + tol * scale:
        return best[1]
    return None
