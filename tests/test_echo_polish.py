"""The beam polish in echo-scaled coordinates (beamforming/echo_polish.py): the same model, well scaled, and what it adds to fast.

The scaled model's objective, constraints and gradients are checked with the unscaled one's in
tests/test_polish.py (fixture ``any_beam_model``).
"""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming.echo_polish import _ScaledBeamModel, echo_metric, echo_polish
from aisac_teach.beamforming.feasibility import phase_one
from aisac_teach.beamforming import polish as polish_module
from aisac_teach.beamforming.polish import _BeamModel, beam_polish

from test_powers import beams_with_sensing, slot


@pytest.fixture(params=["radar", "paper"])
def scaled_model(request):
    """An echo-QoS psi = 1 slot under both sensing models, RZF beams with a fifth of the power sensing."""
    _, _, prob = slot(sensing_model=request.param, ul_qos="echo")
    x = beams_with_sensing(prob)
    return prob, x, _ScaledBeamModel(prob, x, echo_metric(prob, x))


def _creeping_slot():
    """The printed-model echo slot (a strict xfail until echo_polish) where fast's SOCP climb from phase 1 crept (benchmarks/results/study_climb_length.md)."""
    sc = at.Scenario.paper(seed=6174, params=at.SystemParams.paper(altitude_m=350.0, ul_qos="echo"))
    q = sc.position_of(5, 18)
    return sc, q, at.beamforming.SlotProblem.at(sc, q, 1)


def test_echo_metric_carries_the_largest_echo_curvature_along_each_location():
    _, _, prob = _creeping_slot()
    x, _ = phase_one(prob)
    M = echo_metric(prob, x)
    assert np.allclose(M, M.conj().T) and np.linalg.eigvalsh(M).min() >= 1.0 - 1e-9
    s, clean = prob.ul_clean_terms(x.v)
    budget = s / prob.gamma_ul - clean
    F = prob.echo_weights(x.v)[budget > 0] / budget[budget > 0, None]
    nb2 = np.sum(np.abs(prob.b) ** 2, axis=1)
    # b_j^H M b_j / ||b_j||^2 is at least 1 + kappa_j (the other locations only add)
    seen = np.einsum("ja,ab,jb->j", prob.b.conj(), M, prob.b).real / nb2
    assert np.all(seen >= 1.0 + F.max(axis=0) * nb2 - 1e-6 * seen)
    assert F.max() > 1e3  # the printed alpha: far from the identity here (a UE and a location at one elevation)


def test_the_scaled_coordinates_are_the_same_beams(scaled_model):
    prob, x, model = scaled_model
    plain = _BeamModel(prob, x)
    y = model.unpack(model.pack(x))
    np.testing.assert_allclose(np.concatenate([y.w, y.r]), np.concatenate([plain.unpack(plain.pack(x)).w,
                                                                           plain.unpack(plain.pack(x)).r]),
                               atol=1e-10 * np.abs(x.w).max())
    assert model.evaluate(model.pack(x))[0] == pytest.approx(plain.evaluate(plain.pack(x))[0], rel=1e-12)


def test_polish_from_phase_one_is_feasible_monotone_and_beyond_a_long_socp_climb():
    """At this slot phase 1's point climbs to 47.15 nats by 60 SOCP steps, 54.69 by 1000 (still rising)."""
    sc, q, prob = _creeping_slot()
    x0, ok = phase_one(prob)
    assert ok
    y, hist = echo_polish(prob, x0)
    assert np.all(np.diff(hist) > 0) and hist[0] == pytest.approx(prob.state(x0).objective_nats)
    st = prob.state(y)
    assert st.feasible and st.objective_nats == pytest.approx(hist[-1])
    assert hist[-1] > 54.69
    m = at.evaluate(sc, q, prob.to_beams(y), 1)  # the independent model agrees
    assert m.feasible and m.throughput == pytest.approx(hist[-1] / np.log(2), rel=1e-9)


def test_the_patience_counts_from_the_first_gain_and_only_near_the_feasible_set(monkeypatch):
    """At this slot SLSQP's iterates from phase 1's point stay out of the feasible set for more than 50 iterations.

    Counted from the start, a patience of 50 stops them before they come back (nothing gained);
    counted as echo_polish counts it, the run ends at the point of a run without patience, in
    fewer than half its iterations, and so does the whole polish.
    """
    _, _, prob = _creeping_slot()
    x0, _ = phase_one(prob)
    st = prob.state(x0)
    iterations = []
    real = polish_module.minimize_slsqp

    def counting(*args, callback, **kwargs):
        n = [0]

        def each(z):
            n[0] += 1
            callback(z)
        try:
            return real(*args, callback=each, **kwargs)
        finally:
            iterations.append(n[0])

    monkeypatch.setattr(polish_module, "minimize_slsqp", counting)

    def run(**patience):
        iterations.clear()
        trace = []
        out = beam_polish(prob, x0, max_iter=400, tol=0.0, ftol=1e-12, state=st, trace=trace,
                          model=_ScaledBeamModel(prob, x0, echo_metric(prob, x0)), **patience)
        assert len(trace) == iterations[0]  # one entry per iterate: (new best?, least slack, best so far)
        # SLSQP's last iterate is checked once more after the loop (it may gain in the last digits)
        assert trace[-1][2] == pytest.approx(st.objective_nats if out is None else out[1], rel=1e-12)
        assert all(t[0] == (t[2] > u[2]) for u, t in zip([(False, 0.0, st.objective_nats)] + trace, trace))
        return (None if out is None else out[1]), iterations[0]

    assert run(patience=50) == (None, 50)
    full, n_full = run(patience=401)
    near, n_near = run(patience=50, near=1e-4)
    assert n_full == 400 and n_near < n_full / 2 and near == pytest.approx(full, rel=1e-12)
    assert near > st.objective_nats + 20.0
    iterations.clear()
    _, hist = echo_polish(prob, x0)
    n_default = sum(iterations)
    iterations.clear()
    _, hist_full = echo_polish(prob, x0, patience=401)
    assert sum(iterations) == 800 and n_default < 400
    assert hist[-1] == pytest.approx(hist_full[-1], rel=1e-8)


def test_fast_is_within_2_percent_of_its_own_climb_run_longer_on_an_echo_slot():
    """Was a strict xfail of tests/test_known_issues.py: fast 68.03, its SOCP climb run to 1000 steps 78.90."""
    sc, q, _ = _creeping_slot()
    res = at.optimize_beamforming(sc, q, 1, method="fast")
    assert res.feasible and res.metrics.throughput >= 0.98 * 78.90


def test_bad_problems_and_starts_are_refused():
    _, _, clean = slot(sensing_model="paper", ul_qos="clean")
    with pytest.raises(ValueError, match="ul_qos='echo'"):
        echo_polish(clean, beams_with_sensing(clean))
    _, _, prob = slot(sensing_model="paper", ul_qos="echo")
    x = beams_with_sensing(prob)
    x.w = 2.0 * x.w  # over the power budget
    with pytest.raises(ValueError, match="must meet every constraint"):
        echo_polish(prob, x)
