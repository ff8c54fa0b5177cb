"""``method="fast"``: the beamforming problem P1 of one slot by the fastest exact means found.

The same problem as the paper's Alg. 4, computed differently:

* the DL beams come from the uplink-downlink duality (:mod:`aisac_teach.beamforming.dual`):
  a search over K dual powers, started from many points, replaces the SDPs of
  Alg. 2 and finds better local optima than the quadratic-transform ascent;
* V and U are set by their closed forms (:mod:`aisac_teach.beamforming.receivers`), which
  solve P6 and P10 exactly instead of by SDR;
* with psi = 1 the quadratic transform of P5 in beamforming vectors polishes
  the beams, pricing the echo exactly: without binding QoS constraints its
  maximiser is closed form, ``w_k = (Phi + mu I)^{-1} beta_k`` with ``mu`` set by
  bisection on the power budget; when a QoS constraint binds, the same step is
  an SOCP in a compact real form handed to Clarabel directly
  (:mod:`aisac_teach.beamforming.socp_direct`, in the span of the channels' directions: 1.7-2.5x
  faster than its previous form, which was 3-5x faster than cvxpy's; the DL cones (12b) of UEs more
  than 10 % above their floor join only where the step's optimum breaks them, 1.4-2.1x less time a step);
* the sensing QoS (P1a) is a constraint, never slack hoped for: every SOCP step
  keeps it through its tangent (:func:`aisac_teach.beamforming.steps.socp_wstep`), so a
  feasible point stays feasible; dedicated sensing beams R enter the SOCP steps and stay
  zero where steering the DL beams is cheaper (they carry no data and add DL
  interference and echo); when a closed-form polish step would break (P1a) or the echo
  QoS, up to ``constrained_iter`` constrained SOCP steps continue along the constraint;
* with ``ul_qos="echo"`` the echo QoS pins some ``b_j^H S b_j`` near zero: the DL optimum with
  those sensing directions kept dark, by the same dual search on projected channels
  (:mod:`aisac_teach.beamforming.dark`), starts a polish of its own, and so do the best points of
  the echo QoS priced into the dual uplink (:mod:`aisac_teach.beamforming.priced`: finite prices
  between lit and dark, per UE where one scale fails); the best of these and phase 1's point
  are then polished by SLSQP in coordinates scaled by the echo
  QoS's curvature (:mod:`aisac_teach.beamforming.echo_polish`), which follows the thin set the
  echo QoS and (P1a) leave where the SOCP steps creep;
* when no candidate meets every QoS (the DL-optimal beams under-sense with
  ``sensing_model='radar'``, or null the sensing directions to kill the echo with
  ``ul_qos='echo'``), phase 1 (:mod:`aisac_teach.beamforming.feasibility`) first tests
  what can be certified (least DL power > P_max, the MVDR UL combiners below the floor,
  the sensing bound), then restores feasibility by a convex-concave sequence of phase-1
  SOCPs, and the constrained QT ascent climbs from the point it finds, and from the
  equal-power beams when they meet every QoS (their power is spread over all directions,
  so they often sense with room to spare where the DL optimum does not).  An infeasible
  slot says whether that is proven (``MethodOutput.certified_infeasible``) or only
  "not found" (``MethodOutput.certificate`` says why);
* with psi = 1 the best point then alternates with the power step
  (:mod:`aisac_teach.beamforming.powers`): the best K + J beam powers for its directions and
  receivers, where the QT ascent creeps (its surrogate is SINR times more curved than the rate
  along a beam's amplitude); at a radar-model cell where four DL floors, the budget and (P1a)
  bind, 48.06 -> 49.38 nats, where SLSQP on all beams reaches 50.25 (``benchmarks/audit_fast.py``);
* where (P1a), or the echo QoS of ``ul_qos="echo"``, is near binding (SINR below twice its floor),
  the beam polish (:mod:`aisac_teach.beamforming.polish`) turns the directions too: SLSQP on all
  beams with exact gradients, the receivers fixed, in the span of the channels; on 30 random
  radar-model psi = 1 slots it lifts fast by more than 2 % at 14, by up to 60 %
  (``benchmarks/results/polish.md``), the QT ascent and the power step having stopped where the
  sensing floor and DL floors bind together;
* every step is accepted only if the true objective does not decrease and all
  constraints still hold, so the objective is monotone.
"""

from __future__ import annotations

import time

import numpy as np

from .blas import single_blas_thread
from .problem import SlotProblem
from .result import MethodOutput, certification
from .feasibility import phase_one
from .rounds import beam_polish_rounds, finish_point
from .steps import Log, ascend, initial_beams, update_receivers

__all__ = ["solve_fast", "polish_start", "finish_point"]

#: How ``"fast"`` obtains vectors (it never relaxes to matrices).
RECOVERY = "none needed: beams are optimised as vectors"


@single_blas_thread
def solve_fast(prob: SlotProblem, *, rng=None, n_explore: int = 512, n_local: int = 24, polish_iter: int = 40,
               fallback_iter: int = 60, tol: float = 1e-7, socp_tol: float = 1e-5,
               constrained_iter: int = 20, warm_start=None, n_polish: int = 6, dark: bool = True,
               equal_start: bool = True, power_rounds: int = 3, beam_rounds: int = 2,
               constrained: str = "both", handover_iter: int = 15) -> MethodOutput:
    """The fast optimiser: dual-uplink search, closed-form receivers, echo-aware polish, SOCP fallback.

    1. :func:`aisac_teach.beamforming.dual.search_dual` finds the best DL beams of the
       echo-free problem from many starts (exact structure for psi = 0).
    2. V, U by their closed forms; with psi = 1 the quadratic-transform ascent
       (closed-form steps, which price the echo exactly) polishes each of the best
       ``n_polish`` (6) distinct candidates (three missed the best polish at 3 of 400 default
       cells, by up to 2.7 %); when it stops at (P1a) or the echo QoS (not at convergence),
       up to ``constrained_iter`` constrained SOCP steps follow (stopping at a relative
       gain of ``socp_tol``).
    3. If no candidate meets every QoS, phase 1
       (:func:`aisac_teach.beamforming.feasibility.phase_one`, from the best dual-search
       beams and from the least-power point) finds a feasible point and the constrained
       ascent (``fallback_iter`` (60) SOCP steps; with the echo QoS ``handover_iter`` (15) of them,
       then the echo-scaled polish: :func:`_socp_climb`) climbs from it, or certifies that none
       exists; with
       ``equal_start`` the equal-power beams of :mod:`aisac_teach.beamforming.equal_power`
       (directions under the DL floors, ``P_max / K`` each), when they meet every QoS, start a
       second constrained ascent (under the radar model it ends well above the ascent from
       phase 1 at some cells: ``tests/test_equal_power.py`` pins one).
    4. With ``ul_qos="echo"`` (``dark=True``), before step 3,
       :func:`aisac_teach.beamforming.dark.echo_step`: the starts of
       :func:`aisac_teach.beamforming.dark.dark_starts` (the DL optimum with chosen sensing
       directions kept dark, then the best 3 feasible points of the priced dual search of
       :mod:`aisac_teach.beamforming.priced`) are polished too (the dark starts: at 3 of 8 echo
       slots of the benchmark 12-17 % above step 3 alone; the priced ones:
       ``benchmarks/results/study_echo_prices.md``); then the best of them and phase 1's point
       each start the echo-scaled polish
       (:func:`aisac_teach.beamforming.echo_polish.echo_polish`: power steps and SLSQP on all beams),
       and the best feasible point goes on (at the slot of ``tests/test_echo_polish.py`` step 3's
       SOCP climb reached 68.03 bit/s/Hz in 60 steps and 78.90 in 1000, the echo-scaled polish
       86.45: ``benchmarks/results/study_climb_length.md``, ``benchmarks/results/echo_polish.md``).
       Step 3 still runs wherever no candidate of step 2 meets every QoS: under the radar model its
       climbs, not step 4's points, give fast's result at the echo slots of ``tests/test_polish.py``.
       When a point of step 4 wins, the point without it is finished by steps 5 and 6 as well and
       returned if it ends higher, so ``dark=True`` never ends below ``dark=False``.

    5. With psi = 1, up to ``power_rounds`` (3) rounds of the power step and the constrained
       ascent from the best point (:func:`aisac_teach.beamforming.rounds.finish_point`), each kept
       only if it gains.
    6. With psi = 1, where (P1a) or the echo QoS is near binding (and, where step 3 ran, a DL
       floor), up to ``beam_rounds`` (2) beam polishes
       (:func:`~aisac_teach.beamforming.rounds.beam_polish_rounds`), the receivers reset between
       them, each kept only if it gains.  The DL floors count only after step 3:
       there, at a radar-model echo slot of ``benchmarks/audit_fast.py --seed 31`` (h = 100 m, UE
       seed 4243, cell (13, 2)) the ascent stopped 1.04 % below SLSQP's point with only DL floors
       binding, and the rounds close that gap (4.86 s against 4.62 s there; on the 30 echo slots
       of ``bench_beamforming.py --seed 1`` under either sensing model they changed nothing);
       counted at every slot they cost 3.3x the median clean psi = 1 slot (104.8 against 31.6 ms)
       for 4e-5 at one slot of 30.
       ``power_rounds=0, beam_rounds=0, constrained="socp"`` give the result of steps 1-4 without
       any beam polish.

    ``constrained`` (one of ``"both"``, the default, ``"socp"``, ``"polish"``): how step 3 climbs
    from phase 1's point and the equal-power start, and (``"polish"``) step 2's continuation at a
    constraint (:func:`_climb`).  ``"both"`` is ``"socp"`` plus, from each start of step 3, the
    closed-form ascent with beam polishes, whose point replaces the final one (after steps 5 and
    6) where it is higher: never below ``"socp"`` by construction, and 31 % above it at a
    printed-model echo slot (h = 100 m, UE seed 4856, cell (15, 13): 62.09 -> 81.15 bit/s/Hz,
    echo slack traded for DL rate) and 58 % at a radar-model cell of the quick preset (drop 0,
    cell (9, 4): 22.99 -> 36.40), for one more climb wherever step 3 runs; ``"polish"`` alone
    lost up to 40 %.

    ``handover_iter`` (15): with the echo QoS, how many SOCP steps of step 3's climbs run before the
    echo-scaled polish takes over (:func:`_socp_climb`); at most ``fallback_iter``.

    ``rng`` (a ``numpy.random.Generator``; default ``default_rng(0)``) draws the
    dual search's random starts.  ``warm_start`` (opt-in): dual powers (K,) or (n, K), e.g.
    ``result.dual_powers`` of a neighbouring cell, added to the starts of the dual search
    (the cold starts stay).

    Returns
    -------
    MethodOutput
        ``x`` None when no feasible point was found; ``closest`` is then the last
        point tried (for reporting which constraints fail), ``certified_infeasible``
        whether phase 1 proved that none exists and ``certificate`` how (or why it stopped).
    """
    from .dual import search_dual

    if constrained not in _CLIMBS:
        raise ValueError(f"constrained must be one of {_CLIMBS}, got {constrained!r}")
    _check_options(n_explore=n_explore, n_local=n_local, polish_iter=polish_iter, fallback_iter=fallback_iter,
                   constrained_iter=constrained_iter, n_polish=n_polish, power_rounds=power_rounds,
                   beam_rounds=beam_rounds, handover_iter=handover_iter, tol=tol, socp_tol=socp_tol)
    log = Log()
    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    base = update_receivers(prob, initial_beams(prob, "rzf"))
    # psi = 1 polishes several candidates, and which ones depends on the active-set exchange's
    # optimum being converged: 8 iterations of it lost 2.2-2.7 % at 2 of 400 default psi = 1 cells
    found = search_dual(prob, rng, n_explore, n_local, warm_start=warm_start, flip_iter=15 if prob.psi else 8)
    best, best_obj, best_hist, seen, dual_powers = None, None, [], [], None
    alternates = []  # constrained="both": the polished climbs of step 3, compared at the end
    fell_back = False  # whether step 3 (phase 1 and the constrained climbs) ran

    def polish(x):
        return polish_start(prob, x, log, constrained=constrained, polish_iter=polish_iter,
                            constrained_iter=constrained_iter, beam_rounds=beam_rounds, tol=tol, socp_tol=socp_tol)

    points = {}  # candidate i's point: built once, for step 2, echo_binds and phase 1's start

    def point(i):
        if i not in points:
            points[i] = _dual_point(prob, base, found[i][1])
        return points[i]

    for i, (value, _, t_dual) in enumerate(found):
        if any(abs(value - s) <= 1e-6 * abs(value) for s in seen):
            continue
        seen.append(value)
        if len(seen) > (n_polish if prob.psi else 1):
            break
        x, hist, _ = polish(point(i))
        ok, obj = _better(prob, x, best_obj)
        if ok:
            best, best_obj, best_hist, dual_powers = x, obj, hist, _simplex(t_dual)
    dark_best, dark_obj, dark_hist, need_fallback = None, None, [], True
    if dark and prob.echo_qos:
        # the echo QoS: its starts, and whether phase 1 and the climbs below must still run, are
        # dark.echo_step's; only the echo QoS runs dark.py (cachekey.CONDITIONAL_MODULES), so a
        # change there keeps the keys of every result with the clean UL QoS
        from .dark import echo_binds, echo_step

        # the dark and priced starts trade DL rate for a smaller echo; where no candidate meets every
        # QoS and none misses the UL one, they miss (P1a), which those starts mended at no slot
        # measured (dark.echo_step)
        starts = best is not None or echo_binds(prob, (point(i) for i in range(len(found))))
        dark_best, dark_obj, dark_hist, need_fallback = echo_step(prob, rng, polish, starts=starts)
    if dual_powers is None and found:  # no feasible candidate: still the DL optimum's dual powers
        dual_powers = _simplex(found[0][2])
    closest = None
    if best is None and not prob.psi and found:
        # psi = 0: the candidates meet (12b) and the budget, so (P1c) failed; the echo-free UL SINR
        # depends on the combiners alone and the MVDR ones maximise it for every UE: no beams can
        # meet it, and phase 1 (SOCPs) would only spend time finding that out.
        log.notes.append("psi = 0: the UL QoS (P1c) fails with the MVDR combiners, which maximise every "
                         "UL SINR: no beams meet it")
        closest = _dual_point(prob, base, found[0][1], base.r)
    elif best is None and need_fallback:
        fell_back = True
        log.notes.append("no dual-search candidate met every QoS: phase 1 and the constrained ascent")
        x0, ok = phase_one(prob, log, start=point(0) if found else None)
        if ok:
            best, best_hist, alt = _climb(prob, x0, log, constrained, fallback_iter, handover_iter, polish_iter,
                                          beam_rounds, tol, socp_tol)
            best_obj = best_hist[-1]  # the objective of the point returned
            alternates += alt
        eq = _equal_power_start(prob) if equal_start and not log.certified else None
        if eq is not None:
            # phase 1 stops at the boundary of the floors it restores; the equal split along
            # directions chosen under the DL floors is often far inside the sensing floor (P1a)
            # when the DL optimum under-senses: a second start, sometimes a better basin
            log.notes.append("the equal-power beams (directions under the DL floors) meet every QoS: a second start")
            x, hist, alt = _climb(prob, eq, log, constrained, fallback_iter, handover_iter, polish_iter, beam_rounds,
                                  tol, socp_tol)
            alternates += alt
            better, obj = _better(prob, x, best_obj)
            if better:
                best, best_obj, best_hist, ok = x, obj, hist, True
        if not ok:
            closest = x0
            if closest is None and found:
                closest = _dual_point(prob, base, found[0][1], base.r)
            elif closest is None:
                closest = base
    runner_up = None
    if dark_best is not None and (best is None or dark_obj > best_obj):  # dark_best is feasible
        # the point without dark starts is finished too (steps 5 and 6 below) and kept if it ends higher:
        # the rounds can take it further than the dark start, so comparing before them could end below
        # dark=False (48.66 against 45.68 nats at the echo slot of tests/test_dark.py, h = 200 m)
        runner_up = None if best is None else (best, best_hist)
        best, best_hist, closest = dark_best, dark_hist, None

    def finish(x, hist):
        return finish_point(prob, x, hist, log, constrained=constrained, power_rounds=power_rounds,
                            constrained_iter=constrained_iter, beam_rounds=beam_rounds, tol=tol, socp_tol=socp_tol,
                            dl_floors=fell_back)

    if best is not None:
        best, best_hist = finish(best, best_hist)
    if runner_up is not None:
        z, z_hist = finish(*runner_up)
        better, _ = _better(prob, z, prob.state(best).objective_nats)
        if better:
            best, best_hist = z, z_hist
            log.notes.append("the point without dark starts ended higher after the power and beam rounds")
    final_obj = None if best is None or not alternates else prob.state(best).objective_nats
    for z, z_hist in alternates:
        # after steps 5 and 6, so "both" never ends below "socp" (comparing right after step 3 lost
        # up to 9.5 % at radar-model cells of the quick preset, where the SOCP climb's point went
        # further in the power and beam rounds)
        better, obj = _better(prob, z, final_obj)
        if better:
            best, best_hist, closest, final_obj = z, z_hist, None, obj
            log.notes.append("the closed-form climb with beam polishes from a phase-1 or equal-power start ended higher")
    log.wall_time_s = time.perf_counter() - t0
    return MethodOutput(x=best, history_nats=best_hist, log=log, closest=closest, recovery=RECOVERY,
                        dual_powers=dual_powers, **certification(prob, log, best))



def polish_start(prob: SlotProblem, x, log, *, constrained: str = "both", polish_iter: int = 40,
                 constrained_iter: int = 20, beam_rounds: int = 2, tol: float = 1e-7, socp_tol: float = 1e-5):
    """Step 2's polish of a start x (psi = 1): ``(x, history, whether a constraint stopped a closed-form step)``.

    The closed-form QT ascent (``polish_iter`` steps); where a step would break (P1a) or the
    echo QoS, it goes on along the constraint: ``constrained_iter`` SOCP steps, or
    (``constrained="polish"``) the beam polishes.  With psi = 0, or an infeasible x, x is
    returned as it is.  Defaults: :func:`solve_fast`'s.
    """
    st = prob.state(x)
    hist = [st.objective_nats]
    blocked = False
    if prob.psi and st.feasible:
        log.blocked = False
        x, hist = ascend(prob, x, log, polish_iter, tol, allow_socp=False)
        blocked = log.blocked
        if blocked:
            if constrained == "polish":
                x, hist = beam_polish_rounds(prob, x, prob.state(x), hist, log, beam_rounds, tol)
            else:
                x, more = ascend(prob, x, log, constrained_iter, tol, allow_socp=True, socp_tol=socp_tol)
                hist = hist + more
    return x, hist, blocked


#: The smallest value of each whole-number option of :func:`solve_fast`.
_INT_OPTIONS = {"n_explore": 0, "n_local": 1, "polish_iter": 0, "fallback_iter": 0, "constrained_iter": 0,
                "n_polish": 1, "power_rounds": 0, "beam_rounds": 0, "handover_iter": 0}


def _check_options(**options) -> None:
    """A ValueError naming the first option of :func:`solve_fast` outside its range (whole numbers, positive tolerances)."""
    for name, value in options.items():
        if name in _INT_OPTIONS:
            lo = _INT_OPTIONS[name]
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
                raise ValueError(f"{name} must be a whole number >= {lo}, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not 0 < value < np.inf:
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


#: How the constrained ascent climbs from phase 1's point (``solve_fast(constrained=...)``).
_CLIMBS = ("socp", "both", "polish")


def _climb(prob: SlotProblem, x, log, constrained, fallback_iter, handover_iter, polish_iter, beam_rounds, tol,
           socp_tol):
    """The constrained ascent from a feasible x: ``(point, history, alternates)``.

    ``"socp"``: QT steps with SOCPs where a closed-form step breaks a constraint (``fallback_iter``;
    with the echo QoS ``handover_iter``, then the echo-scaled polish: :func:`_socp_climb`);
    ``"polish"``: closed-form QT steps, then beam polishes; ``"both"``: the SOCP climb's point, and
    the polish climb's as the one alternate (``[(point, history)]``), which :func:`solve_fast`
    compares with its final point, after the power and beam rounds that follow the SOCP climb.
    """
    if constrained == "polish":
        z, hist = _polish_climb(prob, x, log, polish_iter, beam_rounds, tol)
        return z, hist, []
    y, hist_y = _socp_climb(prob, x, log, fallback_iter, handover_iter, tol, socp_tol)
    alternates = [_polish_climb(prob, x, log, polish_iter, beam_rounds, tol)] if constrained == "both" else []
    return y, hist_y, alternates


def _socp_climb(prob: SlotProblem, x, log, fallback_iter, handover_iter, tol, socp_tol):
    """The SOCP climb of step 3 from a feasible x: ``(point, history)``.

    Up to ``fallback_iter`` constrained QT steps (:func:`aisac_teach.beamforming.steps.ascend`).  With
    the echo QoS, at most ``handover_iter`` of them, then the echo-scaled polish
    (:func:`aisac_teach.beamforming.echo_polish.echo_polish`) from their point: there the SOCP steps
    make their gain in the first few and then creep along the echo QoS (on the 10 printed-model echo
    slots of ``bench_beamforming.py --psi 1 --seed 1`` all 60 steps ran at every slot, and after the
    15th each gained at most 0.35 %), where the polish in echo-scaled coordinates does not.  Against
    60 SOCP steps without that polish, by the median over ``benchmarks/stability.py``'s nanometre
    positions (``benchmarks/results/stability_climb15_*.md``): printed-model echo slots 0 lower and
    4 higher of 10 (``--seed 1``, up to +1.5 %), 1 lower (by 5e-6) and 5 higher of 27 (``--seed 2``,
    up to +0.3 %); radar-model echo slots the same at 20 of 20 (``--seed 1``), 1 lower (by 2e-4) and
    1 higher of 18 (``--seed 2``).  Without the echo QoS no such polish follows in step 3, and 15
    steps there moved the quick preset's radar-model cells by -0.4 % to +1.0 % (45 lower, 29 higher
    of its rate-map values), so the cap stays ``fallback_iter``.
    """
    if not prob.echo_qos:
        return ascend(prob, x, log, fallback_iter, tol, allow_socp=True, socp_tol=socp_tol)
    from .echo_polish import echo_polish

    y, hist = ascend(prob, x, log, min(fallback_iter, handover_iter), tol, allow_socp=True, socp_tol=socp_tol)
    y, more = echo_polish(prob, y)
    return y, hist + more[1:]


def _polish_climb(prob: SlotProblem, x, log, polish_iter, beam_rounds, tol):
    """Closed-form QT steps from x (they stop where one would break a constraint), then beam polishes."""
    z, hist = ascend(prob, x, log, polish_iter, tol, allow_socp=False)
    return beam_polish_rounds(prob, z, prob.state(z), hist, log, max(beam_rounds, 1), tol)


def _equal_power_start(prob: SlotProblem):
    """The equal-power beams of :mod:`aisac_teach.beamforming.equal_power` as a start, if they meet every QoS, else None."""
    from .equal_power import equal_power_directions, equal_split_sinr

    for u in equal_power_directions(prob)[:4]:
        if np.min(equal_split_sinr(prob, u) / prob.gamma_dl) < 1.0 - 1e-7:
            break  # the rest rank below: none meets (12b)
        x = initial_beams(prob, "mrt")
        x.w, x.r = u / np.sqrt(prob.K), np.zeros_like(x.r)
        x = update_receivers(prob, x)
        if prob.state(x).feasible:
            return x
    return None


def _dual_point(prob: SlotProblem, base, w, r=None):
    """The point with DL beams ``w`` (K, Q), sensing beams ``r`` (default none) and ``base``'s receivers updated to them."""
    x = base.copy()
    x.w, x.r = w, np.zeros_like(base.r) if r is None else r
    return update_receivers(prob, x)


def _better(prob: SlotProblem, x, incumbent_obj):
    """Whether x meets every constraint and beats the incumbent's objective (None: any feasible x does), and x's objective."""
    st = prob.state(x)
    return st.feasible and (incumbent_obj is None or st.objective_nats > incumbent_obj), st.objective_nats


def _simplex(t):
    """Dual powers on the simplex from the search's log-powers ``t`` (softmax)."""
    e = np.exp(t - t.max())
    return e / e.sum()
