"""Feasibility of a slot, feasibility maps, and the calibration of the parameters the paper omits.

The paper does not print the altitude H_c, the UE drop, nor how to read its
thresholds ("0.3 dB") and the UL QoS (P1c) when the echo overlaps the UL.
At the literal reading the UL QoS fails at most cells (a vertical array cannot
separate UEs at similar horizontal distance), which contradicts the paper's
account of Fig. 5.  :func:`calibrate_defaults` searches those choices and keeps
the one that makes the start and end cells feasible for psi in {0, 1} with the
largest feasible share of cells; the result is what ``SystemParams.paper()``
uses, and the assumptions chapter shows the search.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..channels import channels
from ..geometry import Scenario
from ..params import SystemParams, _check_psi
from ..beamforming.problem import SlotProblem

__all__ = ["slot_feasibility", "feasibility_map", "calibrate_defaults", "CalibrationRow", "THRESHOLD_READINGS"]

#: The two readings of the printed communication thresholds "0.3 dB".
THRESHOLD_READINGS = {"0.3 dB": 0.3, "0.3 linear": 10 * math.log10(0.3)}


def slot_feasibility(scenario: Scenario, q, psi: int):
    """Whether any beamformers meet every QoS of the slot: returns ``(feasible, violations)``.

    Exact for the UL QoS with psi = 0 or ``ul_qos='clean'`` (the closed-form
    combiner maximises each UL SINR whatever W is) and for the DL QoS (an SOCP
    finds the least power meeting (12b)); with ``ul_qos='echo'`` and psi = 1 the
    coupled echo constraint is checked by the phase-1 procedure of the fast
    optimiser (a feasible point found proves feasibility; failure to find one
    is reported as infeasible).
    """
    from ..beamforming import Log, initial_beams, phase_one, update_receivers

    psi = _check_psi(psi)
    prob = SlotProblem(scenario.params, channels(scenario, q), psi)
    x = update_receivers(prob, initial_beams(prob, "rzf"))
    st = prob.state(x)
    if st.feasible:
        return True, ()
    from ..metrics import evaluate_channels

    # The echo-free UL SINR of the closed-form combiner is the best possible: if it misses, nothing helps.
    if not prob.echo_qos and np.any(st.sinr_ul_clean < prob.gamma_ul * (1 - 1e-6)):
        m = evaluate_channels(prob.params, prob.ch, prob.to_beams(x), psi)
        return False, tuple(v for v in m.violations if v.startswith("(P1c)"))
    y, ok = phase_one(prob, Log())
    if ok:
        return True, ()
    if y is None:
        return False, ("(P1b) no DL beams meet the DL QoS at any power",)
    m = evaluate_channels(prob.params, prob.ch, prob.to_beams(y), psi)
    return False, m.violations


def feasibility_map(scenario: Scenario, psi: int, step: int = 1) -> np.ndarray:
    """Feasibility of every ``step``-th cell (both axes): bool array of shape (ceil(n/step), ceil(n/step))."""
    n = scenario.params.grid_n
    idx = range(0, n, step)
    return np.array([[slot_feasibility(scenario, scenario.position_of(ix, iy), psi)[0] for iy in idx] for ix in idx])


@dataclass(frozen=True)
class CalibrationRow:
    """One candidate of the calibration search."""

    reading: str
    ul_qos: str
    altitude_m: float
    seed: int
    ends_feasible: bool
    share_psi0: float
    share_psi1: float

    @property
    def share(self) -> float:
        return min(self.share_psi0, self.share_psi1)


def calibrate_defaults(
    base: SystemParams | None = None,
    altitudes_m=(100.0, 150.0, 200.0, 250.0, 300.0),
    seeds=range(10),
    readings=tuple(THRESHOLD_READINGS),
    ul_qos=("clean", "echo"),
    step: int = 4,
    progress=None,
):
    """Search altitude, UE seed, threshold reading and ``ul_qos``; return (best, rows).

    A candidate qualifies when the start and end cells are feasible for psi = 0
    and psi = 1; among those the largest ``min(share_psi0, share_psi1)`` of
    feasible cells (on every ``step``-th cell) wins.  Ties go, in this order, to
    the threshold reading closest to the print (0.3 dB before 0.3 linear), to
    ``ul_qos='clean'`` before ``'echo'`` (both are feasible almost everywhere once the
    thresholds are read linearly, but 'echo' is met only by cutting the transmit
    power until the echo fits under the UL noise, which costs 60-80 % of the psi = 1
    throughput; the UL QoS is then carried by the echo-free UL stage), to the lower
    altitude and to the smaller seed.

    Returns
    -------
    best : CalibrationRow or None
    rows : list of CalibrationRow (every candidate, in search order)
    """
    base = SystemParams.paper() if base is None else base
    rows = []
    for reading in readings:
        th = THRESHOLD_READINGS[reading]
        for qos in ul_qos:
            for h in altitudes_m:
                p = dataclasses.replace(base, altitude_m=float(h), sinr_dl_min_db=th, sinr_ul_min_db=th, ul_qos=qos)
                for seed in seeds:
                    sc = Scenario.paper(seed=seed, params=p)
                    ends = all(
                        slot_feasibility(sc, pt, psi)[0] for pt in (p.q_start, p.q_end) for psi in (0, 1)
                    )
                    s0 = s1 = float("nan")
                    if ends:
                        s0 = float(feasibility_map(sc, 0, step).mean())
                        s1 = float(feasibility_map(sc, 1, step).mean())
                    rows.append(CalibrationRow(reading, qos, float(h), int(seed), ends, s0, s1))
                    if progress is not None:
                        progress(rows[-1])
    order = {r: i for i, r in enumerate(readings)}
    qorder = {q: i for i, q in enumerate(ul_qos)}
    good = [r for r in rows if r.ends_feasible]
    if not good:
        return None, rows
    best = min(good, key=lambda r: (-round(r.share, 6), order[r.reading], qorder[r.ul_qos], r.altitude_m, r.seed))
    return best, rows
