"""benchmarks/study_echo_prices.py: the priced dual search reduces to the plain one without prices, darkens with them."""

import sys
from pathlib import Path

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming.dark import _Projected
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
    x = sep.priced_beams(prob, np.zeros(prob.J), np.random.default_rng(0), 64, 8)
    plain = search_dual(_Projected(prob, np.eye(prob.Q)), np.random.default_rng(0), 64, 8, n_keep=1)[0][1]
    assert np.sum(np.abs(x.w) ** 2) == pytest.approx(1.0)
    if np.all(prob.state(x).slack_sens >= 0):  # no sensing beam was added: the beams are the search's
        assert np.allclose(np.abs(x.w), np.abs(plain / np.linalg.norm(plain)), atol=1e-9)


def test_prices_darken_the_priced_directions(echo_slot):
    _, _, prob = echo_slot
    g = np.ones(prob.J)
    e = [_echo_sources(prob, sep.priced_beams(prob, s * g, np.random.default_rng(0), 64, 8)) for s in (0.0, 1e2, 1e4)]
    assert e[1].sum() < e[0].sum() and e[2].sum() < e[1].sum()


def test_the_prototype_answer_meets_every_constraint_by_evaluate(echo_slot):
    sc, q, prob = echo_slot
    x, n_feasible, n_cands = sep.solve_priced(prob, np.random.default_rng(0), np.logspace(-1, 4, 6))
    assert 0 <= n_feasible <= n_cands
    if x is not None:
        m = at.evaluate(sc, q, prob.to_beams(x), 1)
        assert m.feasible and m.throughput > 0
