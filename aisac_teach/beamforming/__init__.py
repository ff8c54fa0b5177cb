"""Per-slot beamforming (problem P1, eq. (11)): ``optimize_beamforming``, the method registry and the baselines.

Layout of this package (the algorithm layer; it imports only the model modules):

* :mod:`.problem`: one slot's problem in scaled units (:class:`SlotProblem`, :class:`VectorBeams`);
* :mod:`.steps`: the teaching steps shared by the methods (receivers, LDT/QT auxiliaries,
  W steps, the ascent);
* :mod:`.feasibility`: phase 1 (a feasible start, sensing-aware) and the infeasibility
  certificates (DL power, UL combiners, the sensing bounds);
* :mod:`.fp`, :mod:`.sdr`, :mod:`.receivers`, :mod:`.dual`, :mod:`.socp`, :mod:`.socp_direct`: the transforms,
  the SDR tools, the closed-form receivers, the uplink-downlink duality, the SOCP W step;
* :mod:`.paper` (Alg. 4 with SDPs) and :mod:`.fast` (the same problem, fastest exact means):
  the methods, each ``method(prob, *, rng, **options) -> MethodOutput``;
* :mod:`.global_opt`: the certified psi = 0 optimum (``"global"``), the exact psi = 0 QoS test;
* :mod:`.result`: :class:`MethodOutput`, :class:`BeamformingResult`, :func:`build_result`;
* :mod:`.baselines`: the benchmark beamformers of Fig. 8 (:mod:`.equal_power`: the equal-power search);
* :mod:`.blas`: one BLAS thread inside every slot optimisation (beams that do not depend on the number of cores).

Adding a method: write ``def mine(prob, *, rng, **options) -> MethodOutput`` and add
``METHODS["mine"] = mine``; :func:`optimize_beamforming`, the rate maps and the command line
read this dict, and the rate-map cache key hashes the method's source.
"""

from __future__ import annotations

import inspect
import time

import numpy as np

from ..channels import channels
from ..geometry import Scenario
from ..params import _check_psi
from .baselines import BASELINES, baseline_beamforming
from .blas import single_blas_thread
from .fast import solve_fast
from .global_opt import solve_certified
from .qos import psi0_rescue
from .paper import solve_paper
from .problem import SlotProblem, SlotState, VectorBeams
from .result import BeamformingResult, MethodOutput, build_result
from .feasibility import (echo_ceilings, joint_sensing_certificate, least_power_certificate, phase_one,
                          restore_feasibility, sensing_bound_certificate, sensing_floors)
from .steps import Log, ascend, closed_form_wstep, fp_auxiliaries, initial_beams, socp_wstep, update_receivers

__all__ = [
    "BASELINES",
    "BeamformingResult",
    "METHODS",
    "MethodOutput",
    "SlotProblem",
    "SlotState",
    "VectorBeams",
    "baseline_beamforming",
    "build_result",
    "check_method",
    "optimize_beamforming",
    # teaching steps (aisac_teach.beamforming.steps)
    "Log",
    "ascend",
    "closed_form_wstep",
    "fp_auxiliaries",
    "initial_beams",
    "socp_wstep",
    "update_receivers",
    # phase 1 and certificates (aisac_teach.beamforming.feasibility)
    "echo_ceilings",
    "joint_sensing_certificate",
    "least_power_certificate",
    "phase_one",
    "restore_feasibility",
    "sensing_bound_certificate",
    "sensing_floors",
]


def _check_options(method: str, options: dict) -> None:
    """A clear error for an option the method does not take (rather than one naming its internal function)."""
    try:
        params = inspect.signature(METHODS[method]).parameters.values()
    except (TypeError, ValueError):  # a registered callable without a signature: it checks its own options
        return
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return
    allowed = [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)][1:]  # not prob
    allowed = [n for n in allowed if n != "rng"]  # optimize_beamforming passes it (from seed)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise TypeError(f"method {method!r} has no option {unknown[0]!r}; its options are: {', '.join(allowed)}")


#: Beamforming methods: name -> ``method(prob: SlotProblem, *, rng: numpy.random.Generator, **options)
#: -> MethodOutput``.  :func:`optimize_beamforming`, :func:`aisac_teach.rate_map` and the CLI read it.
METHODS: dict = {
    "paper": solve_paper,
    "fast": solve_fast,
    "global": solve_certified,
}


def check_method(method) -> str:
    """``method`` if it names a registered method, else a ``ValueError`` listing :data:`METHODS`."""
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {tuple(METHODS)}, got {method!r}")
    return method


@single_blas_thread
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
    method : str, a key of :data:`METHODS` (``"paper"``, ``"fast"``, or one you registered)
        ``"paper"``: Alg. 4 as printed, each subproblem an SDP (Alg. 2 for W,
        QT-SDR for V, Alg. 3 for R, P10 for U) from a feasible phase-1 start,
        each step accepted only if feasible and not worse
        (:mod:`aisac_teach.beamforming.paper`).  ``"fast"``: the same problem via the
        uplink-downlink duality, closed-form receivers and SOCP steps
        (:mod:`aisac_teach.beamforming.fast`).  ``"global"`` (psi = 0 only): the certified
        optimum by branch and bound (:mod:`aisac_teach.beamforming.global_opt`), with
        ``result.upper_bound`` and ``result.gap <= tol``; options ``tol`` (1e-3),
        ``time_limit_s`` (600; when hit, ``gap`` is what was certified so far),
        ``max_boxes``.  With psi = 0 an :class:`InfeasibleError` of every method
        is certified: the QoS is decided exactly before raising.
    allow_infeasible : bool
        With False (default) a slot whose QoS cannot be met raises
        :class:`InfeasibleError` naming the failed constraints; with True it
        returns ``feasible=False`` and the best attempt.
    seed : int
        Seed of ``numpy.random.default_rng`` handed to the method as ``rng`` (the random
        starts of ``"fast"``; ``"paper"`` is deterministic).
    **options
        Passed to the method: iteration limits (``outer_iter``, ``w_iter``,
        ``r_iter`` for ``"paper"``; ``n_explore``, ``n_local`` for ``"fast"``).

    Returns
    -------
    BeamformingResult

    Raises
    ------
    ValueError
        Unknown method, invalid psi, or ``q`` not a finite point inside the area
        (:func:`aisac_teach.channels.channels`).
    InfeasibleError
        The slot is infeasible and ``allow_infeasible`` is False.  Its
        ``certified`` is True when infeasibility is proven (``certificate`` says
        how), False when the method only found no feasible point.
    """
    psi = _check_psi(psi)
    check_method(method)
    t0 = time.perf_counter()
    _check_options(method, options)
    prob = SlotProblem(scenario.params, channels(scenario, q), psi)
    out = METHODS[method](prob, rng=np.random.default_rng(seed), **options)
    if isinstance(out, MethodOutput) and out.x is None and psi == 0 and not out.certified_infeasible:
        out = psi0_rescue(prob, out)  # psi = 0 QoS is decidable: certify, or climb from the certified point
    return build_result(prob, method, out, t0, allow_infeasible)
