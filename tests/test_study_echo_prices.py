"""The priced dual search (aisac_teach.beamforming.priced) and its study (benchmarks/study_echo_prices.py)."""

import sys
from pathlib import Path

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming.dark import _Projected
from aisac_teach.beamforming import priced
from aisac_teach.beamforming.dual import search_dual
from aisac_teach.beamforming.problem import SlotProblem

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import study_echo_prices as sep  # noqa: E402


@pytest.fixture(scope="module")
def echo_slot():
    sc = at.Scenario.paper(seed=7, params=at.SystemParams.paper(altitude_m=60.0, ul_qos="echo"))
    q = sc.position_of(10, 16)
    return sc, q, SlotProblem.at(sc, q, 1)


def _echo_sources(prob, x):
    return np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1)


def test_zero_prices_give_the_dual_search_beams_at_full_power(echo_slot):
    _, _, prob = echo_slot
    x = priced.priced_beams(prob, np.zeros(prob.J), np.random.default_rng(0), 64, 8)
    plain = search_dual(_Projected(prob, np.eye(prob.Q)), np.random.default_rng(0), 64, 8, n_keep=1)[0][1]
    assert np.sum(np.abs(x.w) ** 2) == pytest.approx(1.0)
    if np.all(prob.state(x).slack_sens >= 0):  # no sensing beam was added: the beams are the search's
        assert np.allclose(np.abs(x.w), np.abs(plain / np.linalg.norm(plain)), atol=1e-9)


def test_prices_darken_the_priced_directions(echo_slot):
    _, _, prob = echo_slot
    g = np.ones(prob.J)
    e = [_echo_sources(prob, priced.priced_beams(prob, s * g, np.random.default_rng(0), 64, 8)) for s in (0.0, 1e2, 1e4)]
    assert e[1].sum() < e[0].sum() and e[2].sum() < e[1].sum()


def test_the_prototype_answer_meets_every_constraint_by_evaluate(echo_slot):
    sc, q, prob = echo_slot
    x, n_feasible, n_cands = sep.solve_priced(prob, np.random.default_rng(0), np.logspace(-1, 4, 6))
    assert 0 <= n_feasible <= n_cands
    if x is not None:
        m = at.evaluate(sc, q, prob.to_beams(x), 1)
        assert m.feasible and m.throughput > 0


def test_per_ue_prices_raise_the_price_of_a_location_only_through_the_ues_it_reaches(echo_slot):
    _, _, prob = echo_slot
    v_mf = prob.hu / np.linalg.norm(prob.hu, axis=1, keepdims=True)
    m = prob.echo_weights(v_mf)
    lam = np.zeros(prob.K)
    lam[0] = 1.0  # only UE 0's echo QoS is priced: each location's price is its echo weight at UE 0
    assert np.allclose(lam @ m, m[0])
    cands = priced.ue_priced_candidates(prob, np.random.default_rng(0), starts=(-1.0,), iters=3)
    assert 1 <= len(cands) <= 3


def test_finish_keeps_every_constraint_and_never_loses(echo_slot):
    sc, q, prob = echo_slot
    x, _, _ = sep.solve_priced(prob, np.random.default_rng(0), np.logspace(-1, 4, 6))
    assert x is not None  # this slot has priced points (the study's slot 3 of its draw)
    y = sep.finish(prob, x)
    before, after = at.evaluate(sc, q, prob.to_beams(x), 1), at.evaluate(sc, q, prob.to_beams(y), 1)
    assert after.feasible and after.throughput >= before.throughput * (1 - 1e-9)


def test_bad_prices_are_a_value_error_naming_them(echo_slot):
    _, _, prob = echo_slot
    for mu in (np.full(prob.J, -1.0), np.full(prob.J, np.nan), np.ones(prob.J + 1)):
        with pytest.raises(ValueError, match="mu"):
            priced.priced_beams(prob, mu, np.random.default_rng(0))


def test_priced_starts_are_feasible_best_first_and_empty_without_the_echo_qos(echo_slot):
    sc, q, prob = echo_slot
    starts = priced.priced_starts(prob, np.random.default_rng(0), n_keep=3)
    assert 1 <= len(starts) <= 3
    objs = [prob.state(x).objective_nats for x in starts]
    assert objs == sorted(objs, reverse=True) and all(prob.state(x).feasible for x in starts)
    clean = SlotProblem.at(at.Scenario.paper(seed=7, params=at.SystemParams.paper(altitude_m=60.0)), q, 1)
    assert priced.priced_starts(clean, np.random.default_rng(0)) == []


def test_fast_is_not_below_the_priced_search_on_this_echo_slot(echo_slot):
    sc, q, prob = echo_slot
    alone, _, _ = sep.solve_priced(prob, np.random.default_rng(0), np.logspace(-1, 4, 11))
    res = at.optimize_beamforming(sc, q, 1, method="fast")
    assert res.feasible
    assert res.metrics.throughput >= at.evaluate(sc, q, prob.to_beams(alone), 1).throughput * (1 - 1e-6)
