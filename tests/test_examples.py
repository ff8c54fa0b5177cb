"""Tests of the book's teaching examples (aisac_teach.examples)."""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach import beamforming as bf
from aisac_teach.beamforming import fp
from aisac_teach import examples as ex
from aisac_teach.beamforming.sdr import rank_one_ratio
from aisac_teach.beamforming import SlotProblem


@pytest.fixture(scope="module")
def scenario():
    return at.Scenario.paper(params=at.SystemParams.paper())


@pytest.mark.parametrize("psi", [0, 1])
def test_qt_surrogate_touches_and_minorises(scenario, psi):
    prob = SlotProblem.at(scenario, scenario.position_of(8, 10), psi)
    x0, ok = bf.phase_one(prob, bf.Log())
    assert ok
    f0 = prob.state(x0).objective_nats
    assert ex.qt_surrogate(prob, x0, x0.w) == pytest.approx(f0, rel=1e-12)
    rng = np.random.default_rng(0)
    scale = np.abs(x0.w).max()
    for step in (0.01, 0.1, 1.0):
        for _ in range(20):
            x = x0.copy()
            x.w = x0.w + step * scale * (rng.standard_normal(x0.w.shape) + 1j * rng.standard_normal(x0.w.shape))
            assert ex.qt_surrogate(prob, x0, x.w) <= prob.state(x).objective_nats + 1e-9 * abs(f0)


def test_qt_surrogate_maximiser_does_not_lower_objective(scenario):
    prob = SlotProblem.at(scenario, scenario.position_of(8, 10), 0)
    x0 = bf.update_receivers(prob, bf.initial_beams(prob, "rzf"))
    beta, Phi = bf.fp_auxiliaries(prob, x0)
    w1 = bf.closed_form_wstep(beta, Phi, 1.0)
    x1 = x0.copy()
    x1.w = w1
    f0 = prob.state(x0).objective_nats
    assert ex.qt_surrogate(prob, x0, w1) >= f0 - 1e-9
    assert prob.state(x1).objective_nats >= ex.qt_surrogate(prob, x0, w1) - 1e-9


def test_power_split_toy_transforms():
    x = np.linspace(0.05, 0.95, 7)
    A, B = ex.power_split_toy(x)
    assert A.shape == B.shape == (7, 2)
    for a, b in zip(A, B):
        f = fp.log_ratio_objective(a, b)
        d = fp.ldt_optimal_delta(a, b)
        assert fp.ldt_objective(a, b, d) == pytest.approx(f, rel=1e-12)
        assert fp.ldt_objective(a, b, 1.3 * d) < f
        C, D = (1 + d) * a, a + b
        e = fp.qt_optimal_eps(C, D)
        assert fp.ldt_qt_objective(a, b, d, e) == pytest.approx(f, rel=1e-12)
        assert fp.ldt_qt_objective(a, b, d, 0.7 * e) < f


def _instance(seed, K=8, Q=4):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((K, Q)) + 1j * rng.standard_normal((K, Q))) / np.sqrt(2)


@pytest.mark.parametrize("seed", [0, 1])
def test_multicast_sdr_bound_and_randomisation(seed):
    h = _instance(seed)
    sol = ex.multicast_sdr(h, 2.0)
    assert sol.status.startswith("optimal")
    assert np.trace(sol.X).real <= 2.0 * (1 + 1e-6)
    assert np.linalg.eigvalsh(sol.X).min() >= -1e-7
    w, running, guess = ex.multicast_randomization(h, sol.X, 2.0, 300, np.random.default_rng(seed))
    assert np.linalg.norm(w) ** 2 == pytest.approx(2.0)
    assert np.all(np.diff(running) >= 0)
    assert running[-1] == pytest.approx(ex.multicast_value(h, w))
    # the SDP value bounds every beam with ||w||^2 <= P, and both recoveries respect it
    assert running[-1] <= sol.bound * (1 + 1e-6) and guess <= sol.bound * (1 + 1e-6)
    assert running[-1] > 0.3 * sol.bound


def test_multicast_sdr_is_tight_for_one_user():
    h = _instance(3, K=1)
    sol = ex.multicast_sdr(h, 1.0)
    # one constraint: the SDP optimum is MRT, rank one, value P ||h||^2
    assert sol.bound == pytest.approx(np.linalg.norm(h) ** 2, rel=1e-5)
    assert rank_one_ratio(sol.X) == pytest.approx(1.0, abs=1e-4)
    assert ex.multicast_value(h, np.ones(4)) == pytest.approx(np.abs(h.conj() @ np.ones(4)).item() ** 2)
