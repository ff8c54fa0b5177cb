"""The benchmark beamformers of Fig. 8: equal power (directions optimised under the floors), random beams, and the equal split of the optimised directions."""

from __future__ import annotations

import time

import numpy as np

from ..channels import channels
from ..geometry import Scenario
from ..metrics import Beams, evaluate_channels
from ..params import _check_psi
from .blas import single_blas_thread
from .equal_power import _beams as split_beams, equal_power_beams
from .result import BeamformingResult

__all__ = ["BASELINES", "baseline_beamforming", "equal_power", "equal_split", "random_beams"]

def equal_power(scenario: Scenario, q, psi: int, *, reference: Beams | None = None, seed: int = 0) -> Beams:
    """Equal-power beams (Fig. 8): ``P_max / K`` per UE, R = 0, directions optimised under the QoS floors.

    The paper's power-allocation benchmark of the same problem
    (:mod:`aisac_teach.beamforming.equal_power` says why the directions are searched and
    how): the slot's throughput with the power split fixed, the floors (P1a)-(P1c) still
    asked.  ``reference`` (optimised beams, optional) adds its directions to the
    candidates; ``seed`` draws the search's random starts.
    """
    ref_w = None if reference is None else _principal_vectors(reference.W)
    return equal_power_beams(scenario.params, channels(scenario, q), psi, reference_w=ref_w,
                             rng=np.random.default_rng(seed))


def _principal_vectors(W) -> np.ndarray:
    """The principal eigenvector of each W_k, scaled to its eigenvalue's square root, shape (K, Q)."""
    lam, vecs = np.linalg.eigh(W)
    return vecs[:, :, -1] * np.sqrt(np.maximum(lam[:, -1], 0.0))[:, None]


def equal_split(scenario: Scenario, q, psi: int, *, reference: Beams | None = None, seed: int = 0) -> Beams:
    """The optimised DL directions with ``P_max / K`` each, R = 0 (the literal reading of "equal power").

    ``reference`` holds the optimised beams (default ``optimize_beamforming(..., "fast")``);
    the closed-form receivers for those beams.  It keeps the directions that were chosen
    for the optimised powers, so it misses the DL floor wherever the optimum holds a UE at
    its floor with more than ``P_max / K`` (290 of the 400 cells of the default scenario
    with psi = 0).  ``seed`` is unused (one signature for every baseline).
    """
    p = scenario.params
    ch = channels(scenario, q)
    if reference is None:
        from . import optimize_beamforming  # the registry lives in the package

        reference = optimize_beamforming(scenario, q, psi, "fast", allow_infeasible=True).beams
    w = _principal_vectors(reference.W)
    return split_beams(p, ch, w / np.linalg.norm(w, axis=1, keepdims=True), psi)


def random_beams(scenario: Scenario, q, psi: int, *, reference: Beams | None = None, seed: int = 0) -> Beams:
    """Random beamformers (Fig. 8): isolates the value of beamforming.

    DL beams with i.i.d. CN(0, 1) entries normalised to ``P_max / K`` each, UL and
    sensing combiners i.i.d. CN(0, 1) normalised to unit norm
    (``numpy.random.default_rng(seed)``), no dedicated sensing beams.  ``reference`` is
    unused.
    """
    p = scenario.params
    rng = np.random.default_rng(seed)

    def unit(n):
        z = rng.standard_normal((n, p.Q)) + 1j * rng.standard_normal((n, p.Q))
        return z / np.linalg.norm(z, axis=1, keepdims=True)

    w = unit(p.K) * np.sqrt(p.pmax_w / p.K)
    v, u = unit(p.K), unit(p.J)
    return Beams.from_vectors(w, v, np.zeros((p.J, p.Q)), u)


#: Baseline beamformers of Fig. 8 by name, read by :func:`baseline_beamforming`.  Each one is
#: ``baseline(scenario, q, psi, reference=..., seed=...) -> Beams`` (keyword-only options);
#: add yours with ``BASELINES["mine"] = mine``.
BASELINES: dict = {
    "equal_power": equal_power,
    "random": random_beams,
    "equal_split": equal_split,
}


@single_blas_thread
def baseline_beamforming(scenario: Scenario, q, psi: int, kind: str, *, reference: Beams | None = None,
                         seed: int = 0) -> BeamformingResult:
    """The benchmark beamformers of Fig. 8, evaluated by the model (never raises on infeasibility: check ``.feasible``).

    ``kind`` names an entry of ``aisac_teach.beamforming.BASELINES``: ``"equal_power"``
    (``baselines.equal_power``: ``P_max / K`` each, directions optimised under the floors),
    ``"random"`` (``baselines.random_beams``), ``"equal_split"`` (``baselines.equal_split``:
    the optimised directions with ``P_max / K`` each), or one you registered.  ``reference`` (optimised beams) and ``seed`` are passed on.
    """
    psi = _check_psi(psi)
    if not isinstance(kind, str) or kind not in BASELINES:
        raise ValueError(f"kind must be one of {tuple(BASELINES)}, got {kind!r}")
    t0 = time.perf_counter()
    beams = BASELINES[kind](scenario, q, psi, reference=reference, seed=seed)
    metrics = evaluate_channels(scenario.params, channels(scenario, q), beams, psi)
    return BeamformingResult(
        method=kind, psi=psi, beams=beams, metrics=metrics, feasible=metrics.feasible,
        history=np.array([metrics.throughput]), recovery="", time_s=time.perf_counter() - t0,
    )
