"""The benchmark beamformers of Fig. 8: equal power along the optimised directions, and random beams."""

from __future__ import annotations

import time

import numpy as np

from ..channels import channels
from ..geometry import Scenario
from ..metrics import Beams, evaluate_channels
from ..params import _check_psi
from .receivers import sensing_combiners, ul_combiners
from .result import BeamformingResult

__all__ = ["BASELINES", "baseline_beamforming"]

#: Kinds of :func:`baseline_beamforming`.
BASELINES = ("equal_power", "random")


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
    if kind == "equal_power":
        if reference is None:
            from . import optimize_beamforming  # the registry lives in the package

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
