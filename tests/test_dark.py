"""Dark-direction starts for ul_qos="echo" (beamforming/dark.py): what they promise, and what they add to fast."""

from unittest import mock

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import SlotProblem
from aisac_teach.beamforming import dark as dark_module
from aisac_teach.beamforming.dark import _null_projector, dark_sets, dark_starts
from aisac_teach.beamforming.fast import solve_fast

# Echo slots of benchmarks/bench_beamforming.make_slots(30, 1) where the phase-1 ascent alone
# stopped well below the dark starts (printed alpha, calibrated thresholds).
ECHO_SLOTS = [(200.0, 5118, (15, 19)), (60.0, 9038, (4, 10))]


def _slot(altitude_m, seed, cell, model="paper"):
    sc = at.Scenario.paper(seed=seed, params=at.SystemParams.paper(altitude_m=altitude_m, ul_qos="echo",
                                                                    sensing_model=model))
    q = sc.position_of(*cell)
    return sc, q, SlotProblem(sc.params, at.channels(sc, q), 1)


def test_dark_sets():
    assert dark_sets(1) == [(0,)]
    assert len(dark_sets(3)) == 7 and set(dark_sets(3)[-1]) == {0, 1, 2}
    sets = dark_sets(6)
    assert len(sets) <= 15 and all(len(s) >= 1 for s in sets) and len(set(sets)) == len(sets)


def test_null_projector_is_the_complement_of_the_span():
    rng = np.random.default_rng(0)
    b = rng.normal(size=(2, 8)) + 1j * rng.normal(size=(2, 8))
    P = _null_projector(b)
    assert np.allclose(P @ P, P) and np.allclose(P, P.conj().T)
    assert np.allclose(P @ b.T, 0, atol=1e-12)
    assert np.trace(P).real == pytest.approx(6)


@pytest.mark.parametrize("altitude_m,seed,cell", ECHO_SLOTS)
def test_dark_starts_are_feasible_and_keep_their_directions_dark(altitude_m, seed, cell):
    _, _, prob = _slot(altitude_m, seed, cell)
    starts = dark_starts(prob, np.random.default_rng(0), priced=False)  # the dark sets alone (priced: test_study_echo_prices)
    assert starts, "some dark set gives a feasible start at this slot"
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    for x in starts:
        assert prob.state(x).feasible
        # a dark direction carries only its own sensing beam's (tiny) power
        lit = np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1) / nb
        dark = np.flatnonzero(lit < 1e-12)
        assert dark.size >= 1
        assert np.all(np.sum(np.abs(x.r[dark]) ** 2, axis=1) < 1e-3)


@pytest.mark.parametrize("altitude_m,seed,cell", ECHO_SLOTS)
def test_fast_with_dark_starts_is_never_worse_and_evaluate_agrees(altitude_m, seed, cell):
    sc, q, prob = _slot(altitude_m, seed, cell)
    without = solve_fast(prob, dark=False)
    with_dark = solve_fast(prob)
    assert with_dark.x is not None
    v0 = prob.state(without.x).objective_nats if without.x is not None else -np.inf
    v1 = prob.state(with_dark.x).objective_nats
    assert v1 >= v0 - 1e-9 * abs(v0)
    res = at.optimize_beamforming(sc, q, 1, "fast")
    m = at.evaluate(sc, q, res.beams, 1)  # the model module re-checks every constraint
    assert m.feasible, m.violations
    assert np.all(m.sinr_ul_echo >= sc.params.sinr_ul_min * (1 - 1e-6))
    assert np.all(m.sinr_sens >= sc.params.sinr_sens_min * (1 - 1e-6))
    assert m.throughput == pytest.approx(res.throughput, rel=1e-6)


def test_step_3_still_runs_where_the_echo_qos_binds_and_there_it_can_win():
    """Printed alpha, h = 60 m, UE seed 5056, cell (2, 16) (bench_beamforming.py --seed 2, slot 25).

    The echo QoS binds at echo_step's point (a UE 2.4e-5 above its floor), and yet fast's SOCP
    climb from phase 1 ends 3 % above it: skipping step 3 where the echo QoS binds lost this.
    """
    _, _, prob = _slot(60.0, 5056, (2, 16))
    echo_step, seen = dark_module.echo_step, []

    def spy(*args, **kwargs):
        seen.append(echo_step(*args, **kwargs))
        return seen[-1]

    with mock.patch.object(dark_module, "echo_step", spy):
        res = solve_fast(prob)
    point, obj, _, need_fallback = seen[0]
    assert prob.state(point).slack_ul.min() <= 1e-2 and need_fallback
    assert "no dual-search candidate met every QoS: phase 1 and the constrained ascent" in res.log.notes
    assert prob.state(res.x).feasible and prob.state(res.x).objective_nats >= 1.02 * obj


@pytest.mark.parametrize("model,altitude_m,seed,cell", [("paper", 200.0, 5118, (15, 19)), ("radar", 200.0, 5118, (15, 19)),
                                                        ("radar", 60.0, 9038, (4, 10))])
def test_dark_and_priced_starts_are_skipped_only_where_they_cannot_mend_what_the_dual_search_misses(
        model, altitude_m, seed, cell):
    """Where no dual-search candidate meets every QoS and none misses the UL one, the misses are (P1a)'s: fast skips the starts.

    h = 200 m, UE seed 5118, cell (15, 19): no candidate is feasible; the printed model's miss the
    echo QoS, the radar model's meet it and miss (P1a), and there no dark or priced start meets
    every constraint.  h = 60 m, UE seed 9038, cell (4, 10), radar model: a candidate is feasible,
    and the starts run (three priced ones meet every constraint).
    """
    _, _, prob = _slot(altitude_m, seed, cell, model)
    binds, calls = [], []
    real_binds, real_starts = dark_module.echo_binds, dark_module.dark_starts

    def spy_binds(*args):
        binds.append(real_binds(*args))
        return binds[-1]

    def spy_starts(*args, **kwargs):
        calls.append(real_starts(*args, **kwargs))
        return calls[-1]

    with mock.patch.object(dark_module, "echo_binds", spy_binds), \
            mock.patch.object(dark_module, "dark_starts", spy_starts):
        res = solve_fast(prob)
    assert res.x is not None and prob.state(res.x).feasible
    skipped = model == "radar" and seed == 5118
    assert binds == ([] if seed == 9038 else [not skipped])  # a feasible candidate decides without it
    assert len(calls) == (0 if skipped else 1)
    if skipped:
        assert dark_starts(prob, np.random.default_rng(0)) == []
    else:
        assert calls[0], "some dark or priced start meets every constraint here"
    assert not real_binds(prob, [])
