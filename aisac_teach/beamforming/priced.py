"""Starts for the echo QoS by pricing it into the dual uplink (psi = 1, ``ul_qos="echo"``).

With ``ul_qos="echo"`` the UL QoS of UE k is, at fixed combiners, a linear cap on the echo
sources ``e_j = b_j^H S b_j`` (eq. (7), (12c)): ``sum_j m_kj e_j <= s_k / gamma_ul - clean_k``,
``m_kj = |alpha_j|^2 |v_k^H b_j|^2`` (:meth:`SlotProblem.echo_weights`).  Priced by Lagrange
multipliers ``mu_j >= 0`` beside the power budget, the DL part of the slot is a sum-rate problem
under the weighted power ``sum_k w_k^H (I + sum_j mu_j b_j b_j^H) w_k``.  Uplink-downlink duality
holds for such general linear constraints (W. Yu and T. Lan, "Transmitter optimization for the
multi-antenna downlink with per-antenna power constraints", IEEE Trans. Signal Process. 55(6),
2007): the dual uplink's noise covariance is ``N = I + sum_j mu_j b_j b_j^H``, and in the whitened
channels ``N^{-1/2} hd_k`` the problem is the psi = 0 one that the dual search
(:func:`aisac_teach.beamforming.dual.search_dual`) solves.  For each price vector
:func:`priced_beams` runs it, maps the beams back, ``w_k = sqrt(P) N^{-1/2} u_k``, and rescales
``P`` so that the true power is P_max; where (P1a) then fails, each location gets the sensing beam
along ``b_j`` its floor needs (:func:`aisac_teach.beamforming.dark._light_dark`).

The prices come two ways (:func:`priced_starts`):

* one common scale, ``mu_j = s g_j`` for ``s`` on a log grid, ``g_j = max_k gamma_ul m_kj / s_k``
  (location j's echo weight against the UL signal it must not drown, at the combiners of the
  regularised zero-forcing start);
* per UE (:func:`ue_priced_candidates`): ``mu_j = sum_k lam_k m_kj`` with the multiplier
  ``lam_k`` of UE k's cap updated multiplicatively from its violation, so a UE whose QoS fails
  raises the prices of the locations that reach its combiner and no other.  One scale for all
  fails where one UE's QoS stays violated while the DL floors break first (printed slots 8, 9
  and 15 of ``benchmarks/study_echo_prices.py``).

The limit ``mu_j -> infinity`` of a set of locations is :func:`aisac_teach.beamforming.dark.dark_starts`'
projection; ``dark_starts`` adds the best feasible priced points to its starts, which
:func:`aisac_teach.beamforming.fast.solve_fast` polishes like every other.  On the 30 printed-model
echo slots of the study the priced search ended above fast by more than 2 % at 12 of 26 (up to
22 %), below 0.98 of it at 2; so fast takes both (``benchmarks/results/study_echo_prices.md``).
No SOCP is solved here.
"""

from __future__ import annotations

import numpy as np

from .dark import _light_dark, _Projected
from .dual import search_dual
from .problem import SlotProblem, VectorBeams
from .steps import initial_beams, update_receivers

__all__ = ["priced_beams", "priced_starts", "ue_priced_candidates", "echo_scale"]

#: The common price scales of :func:`priced_starts`: 10^-1 to 10^4 on a log grid.
SCALES = tuple(np.logspace(-1.0, 4.0, 11))


def echo_scale(prob: SlotProblem, x: VectorBeams) -> np.ndarray:
    """``g_j = max_k gamma_ul m_kj / s_k`` (J,): location j's echo weight against the UL signals, at x's combiners."""
    s, _ = prob.ul_clean_terms(x.v)
    return (prob.echo_weights(x.v) * prob.gamma_ul / s[:, None]).max(axis=0)


def _inverse_sqrt(N: np.ndarray) -> np.ndarray:
    ev, U = np.linalg.eigh(N)
    return (U / np.sqrt(ev)[None, :]) @ U.conj().T


def priced_beams(prob: SlotProblem, mu: np.ndarray, rng, n_explore: int = 64, n_local: int = 8, rounds: int = 3):
    """The DL-optimal beams under echo prices ``mu`` (J,), receivers set, sensing beams where (P1a) needs them.

    None when the dual search finds no beams that meet the DL floors (the prices leave too little
    of a UE's channel).  ``rounds`` rescalings of the weighted budget make the true power P_max.
    """
    mu = np.asarray(mu, dtype=float)
    if mu.shape != (prob.J,) or not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ValueError(f"mu must be {prob.J} finite prices >= 0, got {mu!r}")
    N_mhalf = _inverse_sqrt(np.eye(prob.Q) + (prob.b.T * mu[None, :]) @ prob.b.conj())  # I + sum_j mu_j b_j b_j^H
    P, w = 1.0, None
    for _ in range(rounds):
        # hd_k^H w_k = (sqrt(P) N^{-1/2} hd_k)^H u_k: dark's projected channels with the Hermitian
        # sqrt(P) N^{-1/2} for the projector (and its floors a little above (12b) for the sensing beams)
        found = search_dual(_Projected(prob, np.sqrt(P) * N_mhalf), rng, n_explore, n_local, n_keep=1)
        if not found:
            return None
        w = np.sqrt(P) * found[0][1] @ N_mhalf.T
        P /= float(np.sum(np.abs(w) ** 2))  # the weighted budget that spends exactly P_max
    w = w / np.sqrt(np.sum(np.abs(w) ** 2))
    x = VectorBeams(w=w, v=prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True),
                    r=np.zeros((prob.J, prob.Q), complex), u=prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True))
    x = update_receivers(prob, x)
    if np.any(prob.state(x).slack_sens < 0):
        x = _light_dark(prob, x, range(prob.J))
    return x


def ue_priced_candidates(prob: SlotProblem, rng, starts=(-1.0, 2.0), iters: int = 8, n_explore: int = 64,
                         n_local: int = 8) -> list[VectorBeams]:
    """Points of prices driven per UE: ``mu_j = sum_k lam_k m_kj`` with multiplicative updates of ``lam``.

    The echo weights are taken at the matched-filter combiners ``hu_k / |hu_k|``: at the MVDR
    ones (which already null a lit location) a location looks harmless and is lit further, until
    nulling it costs the combiner the UE's SINR (printed slot 8 of the study: UE 0 failed with every
    common scale).  After each search ``lam_k`` is multiplied by ``(gamma_ul / SINR_k)^2`` where
    UE k fails, by ``(gamma_ul / SINR_k)^(1/2)`` where it has room (clipped to [1e-2, 1e4] a round);
    where the search finds no DL-feasible beams, ``lam`` goes back halfway (geometric mean) to the
    last prices that gave some.  ``lam`` starts at ``10^c gamma_ul / s_k`` for each ``c`` in
    ``starts``.  Every point found is returned, feasible or not.
    """
    v_mf = prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True)
    m_mf = prob.echo_weights(v_mf)
    s_mf, _ = prob.ul_clean_terms(v_mf)
    points = []
    for c in starts:
        lam = 10.0**c * prob.gamma_ul / s_mf
        prev = lam
        for _ in range(iters):
            x = priced_beams(prob, lam @ m_mf, rng, n_explore, n_local)
            if x is None:
                lam = np.sqrt(lam * prev)
                continue
            points.append(x)
            slack = prob.state(x).slack_ul
            prev = lam
            lam = lam * np.clip((1.0 / np.maximum(1.0 + slack, 1e-12)) ** np.where(slack < 0, 2.0, 0.5), 1e-2, 1e4)
    return points


def priced_candidates(prob: SlotProblem, rng, scales=SCALES, per_ue: bool = True, n_explore: int = 64,
                      n_local: int = 8) -> list[VectorBeams]:
    """Every point of the common scales ``scales`` and (``per_ue``) of :func:`ue_priced_candidates`, feasible or not."""
    g = echo_scale(prob, update_receivers(prob, initial_beams(prob, "rzf")))
    points = [x for x in (priced_beams(prob, s * g, rng, n_explore, n_local) for s in scales) if x is not None]
    if per_ue:
        points += ue_priced_candidates(prob, rng, n_explore=n_explore, n_local=n_local)
    return points


def priced_starts(prob: SlotProblem, rng, n_keep: int = 3, **options) -> list[VectorBeams]:
    """The ``n_keep`` feasible points of :func:`priced_candidates` with the highest objectives (best first)."""
    if not prob.echo_qos:
        return []  # without the echo QoS there is nothing to price: the dual search's optimum is the DL one
    ranked = []
    for x in priced_candidates(prob, rng, **options):
        st = prob.state(x)
        if st.feasible:
            ranked.append((st.objective_nats, len(ranked), x))
    ranked.sort(key=lambda t: (-t[0], t[1]))
    return [x for _, _, x in ranked[:n_keep]]
