"""Steps 5 and 6 of ``method="fast"``: the power rounds and the beam rounds that finish a feasible point (psi = 1).

:func:`aisac_teach.beamforming.fast.solve_fast` finds its best feasible point by the dual search,
the echo QoS's starts and phase 1 with its climbs (steps 1-4); this module takes that point further
where the quadratic-transform ascent stops short:

* the power rounds (:func:`_power_rounds`): the best K + J beam powers for the point's directions
  and receivers (:mod:`aisac_teach.beamforming.powers`), then the constrained ascent again;
* the beam rounds (:func:`beam_polish_rounds`): SLSQP on all beams with exact gradients
  (:mod:`aisac_teach.beamforming.polish`), where (P1a), the echo QoS or (after fast's step 3) a DL
  floor is near binding.

Each round is kept only if it gains, so a point leaves feasible and not lower.
"""

from __future__ import annotations

from .powers import power_step
from .problem import SlotProblem
from .steps import ascend, update_receivers

__all__ = ["finish_point", "beam_polish_rounds"]


def finish_point(prob: SlotProblem, x, hist, log, *, constrained: str = "both", power_rounds: int = 3,
                 constrained_iter: int = 20, beam_rounds: int = 2, tol: float = 1e-7, socp_tol: float = 1e-5,
                 dl_floors: bool = False):
    """Steps 5 and 6 from a feasible x (psi = 1): the power rounds, then the beam rounds where (P1a) or the echo QoS is near binding.

    ``dl_floors``: the beam rounds also where a DL floor is near binding (fast: where its step 3
    ran).  Returns ``(x, history)``; each round is kept only if it gains, so x ends feasible and
    not lower.  Defaults: :func:`aisac_teach.beamforming.fast.solve_fast`'s.
    """
    if prob.psi and power_rounds and constrained != "polish":
        x, hist = _power_rounds(prob, x, hist, log, power_rounds, constrained_iter, tol, socp_tol)
    if prob.psi and beam_rounds:
        st = prob.state(x)
        if _sensing_side_tight(prob, st) or (dl_floors and st.slack_dl.min() < _TIGHT_SLACK):
            x, hist = beam_polish_rounds(prob, x, st, hist, log, beam_rounds, tol)
    return x, hist


def _power_rounds(prob: SlotProblem, x, hist, log, rounds, max_iter, tol, socp_tol):
    """Alternate the power step (:mod:`aisac_teach.beamforming.powers`) and the constrained QT ascent from x.

    The QT ascent creeps along the beams' amplitudes where the SINRs are high (its surrogate is
    SINR times more curved there than the rate): with the directions fixed, the best powers are a
    (K + J)-dimensional problem under linear constraints, solved in milliseconds, after which the
    ascent goes on with the new amplitudes.  A round happens only if the power step gains (the
    ascent after it is monotone).
    """
    for _ in range(rounds):
        y = power_step(prob, x)
        if y is None:
            break
        log.power_steps += 1
        x, more = ascend(prob, update_receivers(prob, y), log, max_iter, tol, allow_socp=True, socp_tol=socp_tol)
        hist = hist + more
    return x, hist


#: The beam polish runs when (P1a), or the echo QoS of ``ul_qos="echo"``, is within this relative slack
#: (SINR below twice its floor): on 60 random psi = 1 slots every gain of the polish above 0.5 % was at
#: such a point (slack <= 0.35), and with the printed sensing channel and ``ul_qos="clean"`` (the
#: sensing SINR ~1e7 times its floor) it gained nothing at 16 of 16.
_TIGHT_SLACK = 1.0


def _sensing_side_tight(prob: SlotProblem, st) -> bool:
    """Whether a constraint that ties the beams to the sensing directions is near binding (``st``: the point's state)."""
    tight = st.slack_sens.min() < _TIGHT_SLACK  # (P1a)
    if prob.echo_qos:
        tight |= st.slack_ul.min() < _TIGHT_SLACK  # (P1c) with the echo
    return bool(tight)


def beam_polish_rounds(prob: SlotProblem, x, st, hist, log, rounds, tol):
    """Up to ``rounds`` beam polishes (:mod:`aisac_teach.beamforming.polish`) from x (state ``st``), the receivers reset between them.

    Where (P1a) and DL floors bind together, neither the QT ascent nor the power step turns the
    directions far enough: SLSQP on all beams (exact gradients) does (on 30 random radar-model
    slots more than 2 % higher at 14, up to 60 %: ``benchmarks/bench_polish.py``).  Each round is
    kept only if it gains.
    """
    from .polish import beam_polish

    for _ in range(rounds):
        out = beam_polish(prob, x, tol=tol, state=st)
        if out is None:
            break
        log.beam_polishes += 1
        x, obj = out  # feasible and higher (beam_polish checks)
        hist = hist + [obj]
        y = update_receivers(prob, x)
        st = prob.state(y)
        if not (st.feasible and st.objective_nats > obj):
            break  # the closed-form receivers gained nothing: x is a fixed point
        x, hist = y, hist + [st.objective_nats]
    return x, hist
