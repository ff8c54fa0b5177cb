"""What a beamforming method returns (:class:`MethodOutput`) and what the user gets (:class:`BeamformingResult`).

Every method of :data:`aisac_teach.beamforming.METHODS` has one signature,
``method(prob: SlotProblem, *, rng: numpy.random.Generator, **options) -> MethodOutput``
(scipy's ``OptimizeResult`` pattern: one result type, fields by name), and
:func:`build_result` turns its output into the checked :class:`BeamformingResult`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InfeasibleError
from ..metrics import Beams, Metrics, evaluate_channels
from .problem import SlotProblem, VectorBeams
from .steps import Log

__all__ = ["BeamformingResult", "MethodOutput", "build_result"]


def _no_ratios() -> dict:
    return {"W": [], "V": [], "R": [], "U": []}


@dataclass
class MethodOutput:
    """The output of one beamforming method on one slot, in the problem's scaled units.

    Attributes
    ----------
    x : VectorBeams or None
        The best point that meets every QoS and the power budget; None if none was found.
    history_nats : list of float
        The objective (natural log, as inside P2 to P9) after each outer iteration of ``x``.
    log : Log
        Solver statuses, retries, solver time and notes.
    closest : VectorBeams or None
        When ``x`` is None: the last point tried, so the result can say which constraints
        fail; None if not even the DL QoS has a solution at any power.
    rank_one : dict
        ``lambda_max / trace`` of every relaxed matrix, per step ``"W"``, ``"V"``, ``"R"``, ``"U"``
        (empty lists for methods that never form covariance matrices).
    recovery : str
        How rank-one vectors were obtained from relaxed matrices (or why none was needed).
    upper_bound_nats : float or None
        A certified upper bound on the slot objective (nats), for methods that prove one
        (``"global"``); None otherwise.
    certified_infeasible : bool
        ``x`` is None because no feasible point exists (proved; the certificate is the first
        note), not merely because none was found.
    """

    x: VectorBeams | None
    history_nats: list = field(default_factory=list)
    log: Log = field(default_factory=Log)
    closest: VectorBeams | None = None
    rank_one: dict = field(default_factory=_no_ratios)
    recovery: str = ""
    upper_bound_nats: float | None = None
    certified_infeasible: bool = False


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
    upper_bound, gap : float or None
        Methods that certify their result (``"global"``) only: a certified upper bound on the
        slot throughput (bit/s/Hz, like ``throughput``) and ``(upper_bound - throughput) / upper_bound``.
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
    upper_bound: float | None = None
    gap: float | None = None

    @property
    def throughput(self) -> float:
        return self.metrics.throughput


def build_result(prob: SlotProblem, method: str, out: MethodOutput, t0: float,
                 allow_infeasible: bool) -> BeamformingResult:
    """The checked :class:`BeamformingResult` of a method's output (``t0``: ``time.perf_counter()`` at the start).

    The beams are re-evaluated with the exact model (:func:`aisac_teach.metrics.evaluate_channels`),
    so a method cannot report a feasibility or a throughput its beams do not have.

    Raises
    ------
    InfeasibleError
        No feasible point and ``allow_infeasible`` is False (naming the failed constraints), or
        no point at all (the DL QoS (P1b) has no solution at any power).
    """
    if not isinstance(out, MethodOutput):
        raise ValueError(f"beamforming method {method!r} must return a MethodOutput, got {type(out).__name__}")
    log = out.log
    if out.x is None:
        if out.closest is None:
            raise InfeasibleError(["(P1b) no DL beams meet the DL QoS at any power"] + log.notes)
        if out.certified_infeasible and not allow_infeasible:
            viol = evaluate_channels(prob.params, prob.ch, prob.to_beams(out.closest), prob.psi).violations
            raise InfeasibleError([log.notes[0], *viol])
        x, history_nats = out.closest, []
    else:
        x, history_nats = out.x, out.history_nats
    beams = prob.to_beams(x)
    metrics = evaluate_channels(prob.params, prob.ch, beams, prob.psi)
    if not metrics.feasible and not allow_infeasible:
        raise InfeasibleError(metrics.violations)
    hist = np.asarray(history_nats, float) / np.log(2.0)
    upper = gap = None
    if out.upper_bound_nats is not None and out.x is not None:
        upper = max(out.upper_bound_nats / np.log(2.0), metrics.throughput)
        gap = (upper - metrics.throughput) / upper
    return BeamformingResult(
        method=method,
        psi=prob.psi,
        beams=beams,
        metrics=metrics,
        feasible=metrics.feasible,
        history=hist if hist.size else np.array([metrics.throughput]),
        rank_one=out.rank_one,
        recovery=out.recovery,
        statuses=list(log.statuses),
        retries=log.retries,
        time_s=time.perf_counter() - t0,
        solver_time_s=log.solver_time_s,
        notes=list(log.notes),
        upper_bound=upper,
        gap=gap,
    )
