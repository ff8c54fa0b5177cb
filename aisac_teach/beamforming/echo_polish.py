"""The beam polish in echo-scaled coordinates: SLSQP that moves along the echo QoS, where the QT ascent creeps.

With ``ul_qos="echo"`` and the combiners V fixed, UE k meets the echo QoS (12c) iff
``sum_j F_kj b_j^H S b_j <= 1`` with ``F_kj = m_kj / budget_k`` (:func:`aisac_teach.beamforming.steps._echo_weights`,
``m`` the echo weights of eq. (7)).  Under the printed alpha ``F`` reaches 1e7 at the printed echo
slots (a UE and a location at one elevation, which the vertical array cannot tell apart): the
echo QoS pins ``b_j^H S b_j`` to about 1e-11 of the power, while (P1a) keeps it above a floor
of the same order.  In the beams' own coordinates these constraints are 1e7 times more curved
along ``b_j`` than the DL rates along anything, so

* the constrained QT ascent (SOCP steps with (P1a) linearised) moves a little at each step
  along the thin shell the two constraints leave: at the slot of ``tests/test_echo_polish.py``
  (printed echo slot 9 of ``benchmarks/study_climb_length.py``) 60 steps from phase 1's point
  reach 68.03 bit/s/Hz, 1000 reach 78.90 and still rise;
* SLSQP on those coordinates (:func:`aisac_teach.beamforming.polish.beam_polish`) leaves the
  feasible set and does not come back.

The change of variables ``x_n = M^{-1/2} y_n`` with ``M = I + sum_j kappa_j bh_j bh_j^H``
(``bh_j = b_j / ||b_j||``, ``kappa_j = max_k F_kj ||b_j||^2``: the largest curvature of the echo
QoS along ``b_j``) gives every constraint a curvature of order one in y; the problem is the same
(:class:`aisac_teach.beamforming.polish._BeamModel`'s exact objective, constraints and
gradients, composed with the linear map), only SLSQP's steps and its quasi-Newton model see
it well scaled.  At that slot, from phase 1's point: 39.94 -> 86.45 bit/s/Hz in two rounds,
in about a second, where the 1000 SOCP steps took 25 s (``benchmarks/results/study_climb_length.md``).

A local method, like :func:`~aisac_teach.beamforming.polish.beam_polish`: each round keeps the
best SLSQP iterate that :meth:`SlotProblem.state` finds feasible and higher; the closed-form
receivers are reset between rounds.
"""

from __future__ import annotations

import numpy as np

from .blas import single_blas_thread
from .polish import _BeamModel, beam_polish
from .powers import power_step
from .problem import SlotProblem, VectorBeams
from .steps import update_receivers

__all__ = ["echo_metric", "echo_polish"]


def echo_metric(prob: SlotProblem, x: VectorBeams) -> np.ndarray:
    """``M = I + sum_j kappa_j bh_j bh_j^H`` (Q, Q) of x's combiners V: the curvature of the echo QoS (12c) along each b_j.

    ``kappa_j = max_k F_kj ||b_j||^2`` (``F`` of :func:`~aisac_teach.beamforming.steps._echo_weights`); where a
    UE's echo budget is <= 0 (no beams meet its (12c) with these combiners), that UE is left out.
    """
    s, clean = prob.ul_clean_terms(x.v)
    budget = s / prob.gamma_ul - clean
    F = prob.echo_weights(x.v)[budget > 0] / budget[budget > 0, None]
    nb2 = np.sum(np.abs(prob.b) ** 2, axis=1)
    kappa = F.max(axis=0) * nb2 if F.size else np.zeros(prob.J)
    bh = prob.b / np.sqrt(nb2)[:, None]
    return np.eye(prob.Q) + np.einsum("j,ja,jb->ab", kappa, bh, bh.conj())


class _ScaledBeamModel(_BeamModel):
    """:class:`~aisac_teach.beamforming.polish._BeamModel` in the coordinates ``y`` with ``a = T y``, ``T = (basis^H M basis)^{-1/2}``.

    ``a`` are the parent's coordinates of a beam in span{c} (``x_n = basis a_n``); the projections
    become ``c^H x_n = (C T^*)^* y_n`` and the squared norms ``y_n^H G y_n`` with ``G = T^H T``.
    """

    def __init__(self, prob: SlotProblem, x: VectorBeams, metric: np.ndarray):
        super().__init__(prob, x)
        ev, V = np.linalg.eigh(self.basis.conj().T @ metric @ self.basis)
        self.T = (V * ev ** -0.5) @ V.conj().T
        self.T_inv = (V * ev ** 0.5) @ V.conj().T
        self.C = self.C @ self.T.conj()
        self.G = self.T.conj().T @ self.T  # the parent's evaluate uses it for (P1d) and its gradient

    def pack(self, x: VectorBeams) -> np.ndarray:
        a = np.concatenate([x.w, x.r]) @ self.basis.conj()
        y = (a @ self.T_inv.T).ravel()
        return np.concatenate([y.real, y.imag])

    def unpack(self, z: np.ndarray) -> VectorBeams:
        n = z.size // 2
        B = ((z[:n] + 1j * z[n:]).reshape(self.N, -1) @ self.T.T) @ self.basis.T
        y = self.like.copy()
        y.w, y.r = B[:self.K].copy(), B[self.K:].copy()
        return y


#: How far from the feasible set (relative slack) an SLSQP iterate of the polish still counts towards
#: its patience: the iterates that left it by more are on their way back (:func:`_slsqp_round`).
_NEAR = 1e-4


def _slsqp_round(prob: SlotProblem, x: VectorBeams, st_x, max_iter: int, ftol: float, patience: int):
    """One SLSQP run in the echo-scaled coordinates of x's combiners: the best feasible iterate above x, or None.

    :func:`aisac_teach.beamforming.polish.beam_polish` in those coordinates, any gain kept.  It
    stops after ``patience`` iterates near the feasible set (within ``_NEAR``) without a new best,
    counted from the first new best: SLSQP's iterates first leave the feasible set, for up to 300
    iterations at the printed-model echo slots of ``bench_beamforming.py --seed 1``, and once they
    are back each new best comes within a few iterations of the last; after the last one they stay
    feasible, or within 1e-4 of it, and gain nothing (traced in :func:`echo_polish`'s docstring).
    """
    out = beam_polish(prob, x, max_iter=max_iter, tol=0.0, ftol=ftol, state=st_x, patience=patience, near=_NEAR,
                      model=_ScaledBeamModel(prob, x, echo_metric(prob, x)))
    return None if out is None else out[0]


@single_blas_thread
def echo_polish(prob: SlotProblem, x: VectorBeams, rounds: int = 2, max_iter: int = 400, tol: float = 1e-5,
                ftol: float = 1e-12, patience: int = 50):
    """x polished by SLSQP on all beams in echo-scaled coordinates (psi = 1, ``ul_qos="echo"``): ``(beams, history)``.

    Up to ``rounds`` rounds, each: the power step
    (:func:`aisac_teach.beamforming.powers.power_step`: the best K + J beam powers for x's directions,
    kept where it gains); an SLSQP run of at most ``max_iter`` iterations (V and U fixed, the metric
    of :func:`echo_metric` at the round's combiners); the closed-form receivers.  The power step
    first matters where phase 1 ends with most of the budget unused: at printed echo slot 15 of
    ``benchmarks/study_climb_length.py`` (0.1 % of P_max) SLSQP alone finds no feasible iterate
    above it in 400 iterations, and after the power step reaches 143.6 bit/s/Hz.  The rounds stop
    when one gains at most ``tol`` (relative; a round costs up to ``max_iter`` SLSQP iterations) or
    finds no feasible iterate above its start; from the starts of
    :func:`aisac_teach.beamforming.dark.echo_step` on the 28 feasible printed echo slots of
    ``benchmarks/bench_beamforming.py --seed 1``, 4 rounds instead of 2 gained at most 0.024 % for
    1.4x the time, 1 round instead of 2 lost up to 5.9 %.

    ``patience`` (50): an SLSQP round stops after that many iterates within 1e-4 of the feasible set
    without a new best, counted from its first new best (:func:`_slsqp_round`).  Traced on the echo
    slots of ``bench_beamforming.py --psi 1 --seed 1`` (58 rounds under the printed model, 77 under
    the radar model, each run to ``max_iter`` or SLSQP's own stop), the rounds went on for up to 374
    iterations after their last new best; this rule leaves out 41 % of the iterations and gives up at
    most 4e-9 of a round's final objective (relative; ``benchmarks/study_echo_patience.py``,
    ``benchmarks/results/study_echo_patience*.md``).  Counting every iterate from the first new
    best gave up 35 % of one (printed slot 4, whose iterates left the feasible set for 128
    iterations after a first small gain); counting from the start, as
    :func:`~aisac_teach.beamforming.polish.beam_polish` does, stops before any gain where they stay
    out longer than the patience (``tests/test_echo_polish.py``).  ``history``: the objective (nats) at x and after
    every kept step.  x must meet every constraint; the returned beams do too, and are x itself
    when nothing gains.
    """
    if not prob.echo_qos:
        raise ValueError("echo_polish: needs psi = 1 and ul_qos='echo' (the metric is the echo QoS's)")
    st = prob.state(x)
    if not st.feasible:
        raise ValueError("echo_polish: the start must meet every constraint (prob.state(x).feasible)")
    hist = [st.objective_nats]
    for _ in range(rounds):
        p = power_step(prob, x)
        if p is not None:
            p = update_receivers(prob, p)
            st_p = prob.state(p)
            if st_p.feasible and st_p.objective_nats > st.objective_nats:
                x, st = p, st_p
                hist.append(st.objective_nats)
        y = _slsqp_round(prob, x, st, max_iter, ftol, patience)
        if y is None:
            break
        z, st_y = update_receivers(prob, y), prob.state(y)
        st_z = prob.state(z)
        if not st_z.feasible or st_z.objective_nats < st_y.objective_nats:
            z, st_z = y, st_y  # the receivers never lower a UE's SINR; kept for safety
        small = st_z.objective_nats - st.objective_nats <= tol * max(abs(st.objective_nats), 1.0)
        x, st = z, st_z
        hist.append(st.objective_nats)
        if small:
            break
    return x, hist
