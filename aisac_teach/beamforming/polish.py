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

from . import closed_forms_jit
from .blas import single_blas_thread
from .problem import SlotProblem, VectorBeams
from .slsqp_loop import minimize_slsqp
from .socp_direct import _span_basis

__all__ = ["beam_polish"]

#: Constraints are tightened by this margin inside SLSQP, so its answer (feasible to its own
#: tolerance only) passes ``SlotState.feasible`` (slack >= -1e-7).
_MARGIN = 1e-8

#: An iterate whose model objective is below the best kept by more than this (relative) is not
#: checked by :meth:`SlotProblem.state`: the two objectives agree to 1e-12 at random points
#: (``tests/test_polish.py``) and to 3e-12 over the iterates of six printed-echo and radar slots.
_SKIP = 1e-9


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
        # span{c}: x_n = basis @ a_n with an orthonormal basis (Q, r) and r <= min(K + J, Q) unknowns,
        # the basis of the constrained QT step
        self.basis = _span_basis(prob.hd, prob.b)
        self.C = C @ self.basis.conj()  # c^H x = (basis^H c)^H a
        # the metric of the norms, ||x_n||^2 = a_n^H G a_n; complex, as the echo-scaled model's (one compiled evaluate)
        self.G = np.eye(self.basis.shape[1], dtype=complex)
        self.like = x
        self.s, self.clean = prob.ul_clean_terms(x.v)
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

    def _real_grads(self, B, Y, dP, dnorm):
        """Real gradients (2 Re, 2 Im of d f_m / d B^*), one row per function m, from d f_m / d P (M, N, N) and d f_m / d ||x_n||^2 (M, N)."""
        # d f / d x_n^* = sum_c dP[c, n] Y[c, n] c_c + dnorm_n (G a)_n
        g = np.swapaxes(dP * Y[None], 1, 2) @ self.C + dnorm[:, :, None] * (B @ self.G.T)[None]
        g = g.reshape(g.shape[0], -1)
        return np.hstack([2.0 * g.real, 2.0 * g.imag])

    def evaluate(self, z):
        """Objective (nats), its gradient, the constraint values (>= 0 when met) and their Jacobian.

        The constraints, in order: (P1b) per UE, (P1c) per UE with the echo (``ul_qos="echo"``),
        (P1d), (P1a) per sensing location; each as ``SlotProblem.state``'s relative slack.
        :meth:`evaluate_numpy` compiled (SLSQP calls this thousands of times a slot, and in numpy
        the calls' overhead on these few hundred numbers was 0.24 ms of each):
        :func:`aisac_teach.beamforming.closed_forms_jit.beam_model_evaluate`.
        """
        p = self.prob
        a0, a1, _ = self.weights
        return closed_forms_jit.beam_model_evaluate(
            np.ascontiguousarray(z, dtype=float), self.C, self.G, self.s, self.clean, self.m, self.a, self.un,
            self.const, float(a0), float(a1), p.gamma_dl, p.gamma_ul, p.gamma_sens, p.gp, p.echo_qos)

    def evaluate_numpy(self, z):
        """:meth:`evaluate` in numpy: the statement of every formula, and the compiled one's reference."""
        K, J, N = self.K, self.J, self.N
        n = z.size // 2
        B = (z[:n] + 1j * z[n:]).reshape(N, -1)
        Y = self.C.conj() @ B.T  # Y[c, n] = c_c^H x_n
        P = np.abs(Y) ** 2
        a0, a1, _ = self.weights
        kk, jj = np.arange(K), np.arange(J)
        # ---- objective: DL (eq. (5)) and echo-overlapped UL (eq. (7)) rates
        T = P[:K].sum(axis=1) + 1.0
        sig = P[kk, kk]
        D = T - sig
        bSb = P[K:].sum(axis=1)  # b_j^H S b_j (J,)
        ce = self.clean + self.m @ bSb
        obj = self.const + a0 * np.sum(np.log(T) - np.log(D)) + a1 * np.sum(np.log(self.s + ce) - np.log(ce))
        echo = self.prob.echo_qos  # (P1c) depends on the beams only through the echo
        M = K + (K if echo else 0) + 1 + J
        dP = np.zeros((M + 1, N, N))  # row M: the objective
        dnorm = np.zeros((M + 1, N))
        dP[M, :K] = a0 * (1.0 / T[:, None] - 1.0 / D[:, None])
        dP[M, kk, kk] = a0 / T
        dP[M, K:] = (a1 * (1.0 / (self.s + ce) - 1.0 / ce) @ self.m)[:, None]
        # ---- (P1b): sig_k / (gamma D_k) - 1
        gam = self.prob.gamma_dl
        dP[kk, kk, :] = (-sig / (gam * D ** 2))[:, None]
        dP[kk, kk, kk] = 1.0 / (gam * D)
        cons = [sig / (gam * D) - 1.0]
        row = K
        # ---- (P1c) with the echo: s_k / (gamma_ul ce_k) - 1
        if echo:
            gu = self.prob.gamma_ul
            dP[row + kk, K:, :] = (-self.s[:, None] * self.m / (gu * ce[:, None] ** 2))[:, :, None]
            cons.append(self.s / (gu * ce) - 1.0)
            row += K
        # ---- (P1d)
        dnorm[row] = -1.0
        cons.append([1.0 - float(np.real(np.einsum("na,ab,nb->", B.conj(), self.G, B)))])
        row += 1
        # ---- (P1a), eq. (9): t_i = sum_k P[K + i, k] + P[K + i, K + i]
        t = P[K:, :K].sum(axis=1) + P[K + jj, K + jj]
        gs, gp = self.prob.gamma_sens, self.prob.gp
        clutter = self.a.copy()
        clutter[jj, jj] = 0.0
        Dj = clutter @ t + self.un
        num = gp * self.a[jj, jj] * t
        dt = -num[:, None] * clutter / (gs * Dj[:, None] ** 2)  # dt[j, i] = d slack_j / d t_i
        dt[jj, jj] = gp * self.a[jj, jj] / (gs * Dj)
        dP[row + jj, K:, :K] = dt[:, :, None]
        dP[row + jj[:, None], K + jj[None, :], K + jj[None, :]] = dt
        cons.append(num / (gs * Dj) - 1.0)
        grads = self._real_grads(B, Y, dP, dnorm)
        return obj, grads[M], np.concatenate(cons), grads[:M]


@single_blas_thread
def beam_polish(prob: SlotProblem, x: VectorBeams, max_iter: int = 400, tol: float = 1e-7, ftol: float = 1e-10,
                state=None, patience: int = 150, model=None, near: float | None = None, trace: list | None = None):
    """x polished by SLSQP on all beams (exact gradients, V and U fixed): ``(beams, objective_nats)``, or None.

    Returns the best SLSQP iterate that meets every constraint of :meth:`SlotProblem.state` and its
    objective, if that is above x's by more than ``tol`` (relative), else None (the caller keeps x).
    ``state``: x's :class:`SlotState`, if the caller has it.  ``model``: the coordinates SLSQP
    works in, a :class:`_BeamModel` of x (default) or one composed with a change of variables
    (:class:`aisac_teach.beamforming.echo_polish._ScaledBeamModel`).  SLSQP stops after ``max_iter``
    iterations, or after ``patience`` iterations without a new best feasible point: from a feasible
    start its iterates leave the feasible set and, where they gain, come back to it within 22-101
    iterations and then improve at almost every iteration (at most 83 iterations between two
    improvements), on the 50 polished slots of ``benchmarks/audit_fast.py --seed 11`` and
    ``bench_beamforming.py --seed 0``; where they never come back (printed sensing channel,
    ``ul_qos="echo"``) the other 250 iterations of the limit gained nothing and cost 1-3 s.
    ``near`` (None: the rule above): the patience starts at the first new best and counts only the
    iterates within ``near`` of the feasible set (every relative slack >= -``near``), so that
    SLSQP's way back from an excursion does not count (the echo-scaled polish,
    :func:`aisac_teach.beamforming.echo_polish.echo_polish`).  ``trace``: a list to which each
    iterate's ``(new best?, least relative slack, best objective so far)`` is appended
    (``benchmarks/study_echo_patience.py``).
    """
    model = _BeamModel(prob, x) if model is None else model
    st_x = prob.state(x) if state is None else state
    scale = max(abs(st_x.objective_nats), 1.0)
    best = [st_x.objective_nats, None]
    since = 0  # the iterations since the last new best that count towards the patience
    memo = {}

    def ev(z):
        key = z.tobytes()
        if key not in memo:
            memo.clear()
            memo[key] = model.evaluate(z)
        return memo[key]

    def keep(z) -> bool:  # SLSQP's iterates may leave the feasible set: keep the best one inside it
        # the model's objective is state's (the receivers are the same), so an iterate it puts
        # below the best by more than _SKIP cannot be kept: state (0.3 ms with the unpacking) is
        # skipped at 57-70 % of the iterates (two printed-echo and four radar-model clean slots)
        if ev(z)[0] < best[0] - _SKIP * scale:
            return False
        y = model.unpack(z)
        st = prob.state(y)
        if st.feasible and st.objective_nats > best[0]:
            best[:] = [st.objective_nats, y]
            return True
        return False

    def each_iterate(z):
        nonlocal since
        kept = keep(z)
        if trace is not None:
            trace.append((kept, float(ev(z)[2].min()), best[0]))
        if kept:
            since = 0
        elif near is None or (best[1] is not None and ev(z)[2].min() >= -near):
            since += 1
        if since >= patience:
            raise StopIteration  # SLSQP ends with its current iterate

    z = minimize_slsqp(lambda z: (-ev(z)[0] / scale, -ev(z)[1] / scale), model.pack(x),
                       lambda z: ev(z)[2] - _MARGIN, lambda z: ev(z)[3], max_iter=max_iter, ftol=ftol,
                       callback=each_iterate)
    keep(z)
    if best[1] is not None and best[0] > st_x.objective_nats + tol * scale:
        return best[1], best[0]
    return None
