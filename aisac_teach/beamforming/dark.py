"""Starts for psi = 1 that keep chosen sensing directions dark: the echo QoS without a creeping ascent.

With ``ul_qos="echo"`` the echo of location j in UE k's UL combiner is
``m_kj b_j^H S b_j`` (eq. (5) with xi = 1, (12c)).  Under the printed alpha the echo
weights ``m_kj`` are ~1e8 times a UE's UL signal when the UE and the location share
an elevation (the vertical ULA sees elevation only, so the combiner cannot null one
without the other): the echo QoS then pins ``b_j^H S b_j`` near zero, while (P1a) needs
it above a (tiny) floor.  The DL-optimal beams of the dual search light every
direction, so they miss the echo QoS, and the constrained ascent from a phase-1 point
redistributes the DL power by quadratic-transform steps that creep (measured: 60 SOCP
steps reach 0.94-0.99 of the value 300 steps reach).

Here the DL problem is solved exactly with the dark directions taken out: for a set D
of locations, the beams live in the orthogonal complement of ``{b_j : j in D}``, which
is the psi = 0 problem with the projected channels ``P hd_k`` (``hd_k^H P w = (P hd_k)^H w``),
so the batched dual search (:func:`aisac_teach.beamforming.dual.search_dual`) finds its
best beams, DL QoS and power exact.  Each dark location then gets a dedicated sensing
beam ``r_j`` along ``b_j`` carrying just the power its (P1a) needs (with the MVDR
sensing combiners; a few fixed-point rounds because the combiners see the clutter of
the others), taken from the DL beams by a common scale.  Every candidate is then a
start of the usual polish (:func:`aisac_teach.beamforming.steps.ascend`), and kept only
if it meets every constraint.  The best polished start and phase 1's point then go through the
polish in echo-scaled coordinates
(:mod:`aisac_teach.beamforming.echo_polish`), which moves along the echo QoS where the SOCP
steps creep (:func:`echo_step`).
"""

from __future__ import annotations

import itertools

import numpy as np

from .problem import SlotProblem, VectorBeams
from .steps import update_receivers

__all__ = ["dark_sets", "dark_starts", "echo_binds", "echo_step"]


class _Projected:
    """The attributes :func:`~aisac_teach.beamforming.dual.search_dual` reads, with projected DL channels."""

    def __init__(self, prob: SlotProblem, P: np.ndarray, floor_margin: float = 1e-5):
        self.hd = prob.hd @ P.T  # rows (P hd_k)^T, P Hermitian: (P hd_k)^H w = hd_k^H P w
        # floors a little above (12b): the dark locations' sensing beams take power and add interference
        self.K, self.Q, self.gamma_dl = prob.K, prob.Q, prob.gamma_dl * (1.0 + floor_margin)


def dark_sets(J: int, max_sets: int = 15) -> list[tuple[int, ...]]:
    """Nonempty sets of locations to keep dark: all of them for J <= 4, else singles, pairs and all J."""
    if 2**J - 1 <= max_sets:
        sizes = range(1, J + 1)
    else:
        sizes = (1, 2)
    sets = [s for n in sizes for s in itertools.combinations(range(J), n)]
    if J > 4:
        sets.append(tuple(range(J)))
    return sets[:max_sets]


def _null_projector(b: np.ndarray) -> np.ndarray:
    """``I - B (B^H B)^+ B^H`` for the columns ``B = b.T`` (Q, n): the complement of their span."""
    B = b.T
    return np.eye(B.shape[0]) - B @ np.linalg.pinv(B)


def _light_dark(prob: SlotProblem, x: VectorBeams, dark, rounds: int = 4, margin: float = 1.02) -> VectorBeams:
    """Give each dark location a beam along ``b_j`` with the power its (P1a) needs, from the DL budget."""
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    rho = np.zeros(prob.J)
    w0 = x.w.copy()
    for _ in range(rounds):
        st = prob.state(x)
        sinr = st.sinr_sens
        for j in dark:
            # SINR_j is linear in b_j^H S b_j at fixed combiners and clutter: scale that term to the floor
            own = np.sum(np.abs(prob.b[j].conj() @ x.w.T) ** 2) + np.abs(prob.b[j].conj() @ x.r[j]) ** 2
            if sinr[j] >= prob.gamma_sens * margin or not np.isfinite(sinr[j]):
                continue
            need = own * prob.gamma_sens * margin / max(sinr[j], 1e-300) if own > 0 else None
            if need is None:
                # nothing reflects yet: start from the single-location bound (no clutter, matched combiner)
                need = prob.gamma_sens * margin / (prob.gp * prob.alpha_s[j] ** 2 * nb[j])
            rho[j] += max(need - own, 0.0) / nb[j]
        if rho.sum() >= 1.0:
            return x
        y = x.copy()
        y.w = w0 * np.sqrt(1.0 - rho.sum())
        y.r = np.sqrt(rho)[:, None] * prob.b / np.sqrt(nb)[:, None]
        x = update_receivers(prob, y)
    return x


def dark_starts(prob: SlotProblem, rng, n_explore: int = 128, n_local: int = 12, priced: bool = True) -> list[VectorBeams]:
    """Feasible starts for the echo QoS (psi = 1): each :func:`dark_sets` set kept dark, then the priced points.

    With ``priced`` (the default) the best feasible points of the echo QoS priced into the dual
    uplink follow (:func:`aisac_teach.beamforming.priced.priced_starts`): a dark set is the
    infinite-price limit of its locations, and finite prices, per UE where one scale for all
    fails, reach points between (on the printed echo slots of ``benchmarks/study_echo_prices.py``
    up to 22 % above the best polish of the dark starts alone).
    """
    from .dual import search_dual

    starts = []
    for dark in dark_sets(prob.J):
        P = _null_projector(prob.b[list(dark)])
        found = search_dual(_Projected(prob, P), rng, n_explore, n_local, n_keep=1)
        if not found:
            continue
        x = VectorBeams(w=found[0][1] @ P.T, v=prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True),
                        r=np.zeros((prob.J, prob.Q), complex),
                        u=prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True))
        x = _light_dark(prob, update_receivers(prob, x), dark)
        if prob.state(x).feasible:
            starts.append(x)
    if priced:
        from .priced import priced_starts  # it builds on this module's projection and sensing beams

        starts += priced_starts(prob, rng)
    return starts


def echo_binds(prob: SlotProblem, points) -> bool:
    """Whether the dual search's DL beams miss the echo QoS: some of ``points`` fails a UL floor (12c).

    ``points``: the dual search's candidates, each without sensing beams and with the receivers
    updated to it (:func:`aisac_teach.beamforming.steps.update_receivers`), as fast builds them
    (an iterable: the first miss decides).  False when there are none: then the dual search found
    no beams that meet the DL floors (12b) under the power budget, and the dark and priced starts
    search subsets of the same beams.
    """
    return any(np.any(prob.state(x).slack_ul < 0) for x in points)


def echo_step(prob: SlotProblem, rng, polish, starts: bool = True):
    """Step 4 of :func:`aisac_teach.beamforming.fast.solve_fast` with the echo QoS: the dark and priced starts, then the echo-scaled polish.

    ``polish(x) -> (x, history, blocked)`` is fast's ascent from a start.  Returns ``(point, objective, history, need_fallback)``: the best
    point found that meets every constraint (None, None, [] if none does), and whether fast's
    phase 1 and constrained climbs must still run: always, since under the radar model their
    climbs, not these points, give fast's result at the echo slots of ``tests/test_polish.py``
    (in a trial without them fast ended at 147.2 and 68.1 bit/s/Hz there, against 159.9 and 78.9).
    Nor can they go where the echo QoS binds at the point found here (some echo SINR within 1 % of
    its floor), though there they crept: skipping them there (commit 29d0d27) kept fast's
    throughput to the last digit at all 28 feasible printed echo slots of
    ``bench_beamforming.py --psi 1 --seed 1`` for 0.77x the time, but lost at 3 of 27 with
    ``--seed 2``, down to 0.970 (``benchmarks/results/echo_binding*.md``): there the SOCP climb from
    phase 1's point (started at the dual search's beams) reaches a basin this step does not, and
    ``tests/test_dark.py`` pins one such slot.

    Every start is polished, whether or not a dual-search candidate met the QoS and was left
    unblocked: at printed echo slot 18 of ``benchmarks/study_echo_prices.py`` the dual-search
    candidates polish freely to 136.6 bit/s/Hz and a priced start reaches 141.5.  Then the best
    polished start and phase 1's point each start the SLSQP polish in echo-scaled
    coordinates (:func:`aisac_teach.beamforming.echo_polish.echo_polish`), which moves along the
    echo QoS where fast's SOCP climb from phase 1 crept (``benchmarks/results/echo_polish.md``).

    ``starts=False`` skips the dark and priced starts.  fast passes False where no dual-search
    candidate meets every constraint and each meets the UL floors (12c) (:func:`echo_binds` is
    False): what they miss is then the sensing floor (P1a), which these starts, built to lower the
    echo, mend only by sensing beams taken from the DL power (:func:`_light_dark`).  At every such
    slot of ``bench_beamforming.py --psi 1`` with seeds 1 and 2 (30 of the 39 radar-model echo
    slots, none of the 37 printed-model ones) none of them met every constraint, so skipping them
    changes no result there and takes 0.26-0.38 s off the slot
    (``benchmarks/results/gate29_radar_echo.md``).  Where a candidate is feasible they stay: the
    priced starts then gave fast's result at radar-model slot 9074 of ``--seed 2`` (h = 300 m,
    175.9 bit/s/Hz, against 169.0 without them).
    """
    from .echo_polish import echo_polish
    from .feasibility import phase_one

    found, found_obj, found_hist = None, None, []
    for x in dark_starts(prob, rng) if starts else []:
        x, hist, _ = polish(x)
        st = prob.state(x)
        if st.feasible and (found_obj is None or st.objective_nats > found_obj):
            found, found_obj, found_hist = x, st.objective_nats, hist
    # fast's best dual-search candidate (``best``) is not among them: polished this way it ended
    # highest at none of the 28 feasible printed echo slots of bench_beamforming.py --seed 1
    starts = [(found, found_hist)] if found is not None else []
    x0, ok = phase_one(prob)
    if ok:
        starts.append((x0, []))
    for x, hist in starts:
        y, more = echo_polish(prob, x)
        if found_obj is None or more[-1] > found_obj:
            found, found_obj, found_hist = y, more[-1], hist + more
    return found, found_obj, found_hist, True
