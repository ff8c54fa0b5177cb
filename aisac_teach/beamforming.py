"""Per-slot beamforming (problem P1, eq. (11)): ``optimize_beamforming`` and the baselines of Fig. 8."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .channels import channels
from .errors import InfeasibleError
from .geometry import Scenario
from .metrics import Beams, Metrics, evaluate_channels
from .params import _check_psi
from .receivers import sensing_combiners, ul_combiners
from .sdr import rank_one_ratio
from .slot import SlotProblem, VectorBeams

__all__ = ["BeamformingResult", "optimize_beamforming", "baseline_beamforming", "METHODS", "BASELINES"]

METHODS = ("paper", "fast")

#: Bump whenever a change alters what an optimiser returns (defaults, starts, tolerances):
#: it is part of every rate-map cache key, so stale caches miss instead of serving old rates.
RESULTS_REVISION = "2026-12-15.1"
BASELINES = ("equal_power", "random")


@dataclass(frozen=True)
class BeamformingResult:
    """Outcome of one slot's beamforming (scipy ``OptimizeResult`` in spirit).

    Attributes
    ----------
    beams : Beams
        Rank-one covariances in watts (recovered vectors when SDR was used).
    metrics : Metrics
        :func:`aisac_teach.evaluate` of ``beams``: SINRs, rates, throughput, power.
    feasible : bool
        Every QoS and the power budget hold (re-checked by ``evaluate``).
    history : ndarray
        Slot throughput (bit/s/Hz) after each outer iteration; monotone non-decreasing.
    rank_one : dict
        ``lambda_max / trace`` of every SDP matrix before recovery, per step:
        ``{"W": [(K,) ...], "V": [...], "R": [...], "U": [...]}`` (empty lists for ``"fast"``,
        which never forms covariance matrices).
    recovery : str
        How rank-one vectors were obtained from the relaxed matrices.
    statuses : list of str
        Solver status of every conic solve (``"step:status"``).
    retries : int
        Solver failures that were retried or worked around.
    time_s, solver_time_s : float
        Wall time of the call and the time reported by the conic solver.
    notes : list of str
        What happened that a reader should know (fallbacks, rejected steps).
    dual_powers : ndarray or None
        ``"fast"`` only: the dual-uplink powers (K,) (sum 1) of the DL beams it kept;
        pass them as ``warm_start=`` to a neighbouring cell's call.
    """

    method: str
    psi: int
    beams: Beams
    metrics: Metrics
    feasible: bool
    history: np.ndarray
    rank_one: dict = field(default_factory=dict)
    recovery: str = ""
    statuses: list = field(default_factory=list)
    retries: int = 0
    time_s: float = 0.0
    solver_time_s: float = 0.0
    notes: list = field(default_factory=list)
    dual_powers: np.ndarray | None = None

    @property
    def throughput(self) -> float:
        return self.metrics.throughput


def _result(prob, method, x, history_nats, log, ratios, recovery, t0, allow_infeasible):
    beams = prob.to_beams(x)
    metrics = evaluate_channels(prob.params, prob.ch, beams, prob.psi)
    if not metrics.feasible and not allow_infeasible:
        raise InfeasibleError(metrics.violations)
    hist = np.asarray(history_nats, float) / np.log(2.0)
    return BeamformingResult(
        method=method,
        psi=prob.psi,
        beams=beams,
        metrics=metrics,
        feasible=metrics.feasible,
        history=hist if hist.size else np.array([metrics.throughput]),
        rank_one=ratios,
        recovery=recovery,
        statuses=list(log.statuses),
        retries=log.retries,
        time_s=time.perf_counter() - t0,
        solver_time_s=log.solver_time_s,
        notes=list(log.notes),
        dual_powers=getattr(log, "dual_powers", None),
    )


def optimize_beamforming(
    scenario: Scenario,
    q,
    psi: int,
    method: str = "fast",
    *,
    allow_infeasible: bool = False,
    seed: int = 0,
    **options,
) -> BeamformingResult:
    """Optimise W, V, R, U for one slot with the UAV at ``q`` (problem P1, Alg. 4).

    Parameters
    ----------
    scenario : Scenario
    q : (2,) UAV horizontal position, metres.
    psi : 0 or 1
        Sensing indicator of the slot.
    method : ``"paper"`` or ``"fast"``
        ``"paper"``: Alg. 4 as printed, each subproblem an SDP (Alg. 2 for W,
        QT-SDR for V, Alg. 3 for R, P10 for U) from a feasible phase-1 start,
        each step accepted only if feasible and not worse
        (:mod:`aisac_teach.bf_paper`).  ``"fast"``: the same problem via the
        uplink-downlink duality, closed-form receivers and SOCP steps
        (:mod:`aisac_teach.bf_fast`).
    allow_infeasible : bool
        With False (default) a slot whose QoS cannot be met raises
        :class:`InfeasibleError` naming the failed constraints; with True it
        returns ``feasible=False`` and the best attempt.
    seed : int
        Seed of the random starts of ``"fast"``.
    **options
        Iteration limits passed to the solver (``outer_iter``, ``w_iter``,
        ``r_iter`` for ``"paper"``; ``n_explore``, ``n_local`` and the opt-in
        ``warm_start`` (dual powers, e.g. a neighbouring cell's ``result.dual_powers``)
        for ``"fast"``).

    Returns
    -------
    BeamformingResult

    Raises
    ------
    ValueError
        Unknown method or invalid psi.
    InfeasibleError
        The slot is infeasible and ``allow_infeasible`` is False.
    """
    psi = _check_psi(psi)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    t0 = time.perf_counter()
    prob = SlotProblem(scenario.params, channels(scenario, q), psi)
    if method == "fast":
        from .bf_fast import solve_fast

        x, hist, log, closest = solve_fast(prob, rng=np.random.default_rng(seed), **options)
        ratios, recovery = {"W": [], "V": [], "R": [], "U": []}, "none needed: beams are optimised as vectors"
    else:
        from .bf_paper import solve_paper

        x, hist, log, ratios, closest = solve_paper(prob, **options)
        recovery = "matched vectors: w_k = W_k h_k / sqrt(h_k^H W_k h_k), v_k likewise with h_k, r_j and u_j with b_j"
    if x is None:
        if closest is None:
            raise InfeasibleError(["(P1b) no DL beams meet the DL QoS at any power"] + log.notes)
        return _result(prob, method, closest, [], log, ratios, recovery, t0, allow_infeasible)
    return _result(prob, method, x, hist, log, ratios, recovery, t0, allow_infeasible)


def baseline_beamforming(scenario: Scenario, q, psi: int, kind: str, *, reference: Beams | None = None,
                         seed: int = 0) -> BeamformingResult:
    """The benchmark beamformers of Fig. 8 (never raises on infeasibility: check ``.feasible``).

    ``kind="equal_power"``: the directions of the optimised DL beams
    (``reference``, by default ``optimize_beamforming(..., "fast")``) with the
    power split equally, ``P_max / K`` per UE, no dedicated sensing beams, and the
    closed-form receivers for those beams.  This isolates the value of power
    optimisation.

    ``kind="random"``: every beamformer random: DL beams with i.i.d. CN(0, 1)
    entries normalised to ``P_max / K`` each, UL and sensing combiners i.i.d.
    CN(0, 1) normalised to unit norm (``numpy.random.default_rng(seed)``), no
    dedicated sensing beams.  This isolates the value of beamforming.
    """
    psi = _check_psi(psi)
    if kind not in BASELINES:
        raise ValueError(f"kind must be one of {BASELINES}, got {kind!r}")
    t0 = time.perf_counter()
    p = scenario.params
    ch = channels(scenario, q)
    prob = SlotProblem(p, ch, psi)
    if kind == "equal_power":
        if reference is None:
            reference = optimize_beamforming(scenario, q, psi, "fast", allow_infeasible=True).beams
        lam, vecs = np.linalg.eigh(reference.W)
        w = vecs[:, :, -1] * np.sqrt(p.pmax_w / p.K)
        S = np.einsum("ka,kb->ab", w, w.conj())
        v = ul_combiners(p, ch, S, psi)
        u = sensing_combiners(p, ch, S, np.zeros((p.J, p.Q, p.Q)), 1)
    else:
        rng = np.random.default_rng(seed)

        def unit(n):
            z = rng.standard_normal((n, p.Q)) + 1j * rng.standard_normal((n, p.Q))
            return z / np.linalg.norm(z, axis=1, keepdims=True)

        w = unit(p.K) * np.sqrt(p.pmax_w / p.K)
        v, u = unit(p.K), unit(p.J)
    beams = Beams.from_vectors(w, v, np.zeros((p.J, p.Q)), u)
    metrics = evaluate_channels(p, ch, beams, psi)
    return BeamformingResult(
        method=kind, psi=psi, beams=beams, metrics=metrics, feasible=metrics.feasible,
        history=np.array([metrics.throughput]), recovery="", time_s=time.perf_counter() - t0,
    )
