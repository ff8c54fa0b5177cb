import dataclasses
import functools
from unittest import mock

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach import beamforming as bf
from aisac_teach.beamforming import dark as dark_module
from aisac_teach.beamforming import echo_polish as echo_polish_module
from aisac_teach.beamforming import dual
from aisac_teach.beamforming import SlotProblem

CELLS = [(0, 10), (10, 10), (19, 10), (6, 3), (14, 16)]


@pytest.fixture(scope="module")
def sc():
    return at.Scenario.paper()


@pytest.mark.parametrize("psi", [0, 1])
@pytest.mark.parametrize("cell", CELLS)
def test_fast_returns_feasible_beams_checked_by_evaluate(sc, cell, psi):
    q = sc.position_of(*cell)
    res = at.optimize_beamforming(sc, q, psi, "fast")
    m = at.evaluate(sc, q, res.beams, psi)  # independent re-check
    assert res.feasible and m.feasible
    assert m.throughput == pytest.approx(res.throughput, rel=1e-9)
    assert m.power_w <= sc.params.pmax_w * (1 + 1e-6)
    assert np.all(np.diff(res.history) >= -1e-9 * abs(res.history[0]))
    np.testing.assert_allclose(at.beamforming.sdr.rank_one_ratio(res.beams.W), 1.0, atol=1e-9)  # vectors: rank one


def test_fast_beats_equal_power_random_beams_and_the_qt_ascent(sc):
    """Equal power is the same problem with the power split fixed: never above the optimum."""
    for cell in CELLS[:3]:
        q = sc.position_of(*cell)
        res = at.optimize_beamforming(sc, q, 0, "fast")
        eq = at.baseline_beamforming(sc, q, 0, "equal_power", reference=res.beams)
        rnd = at.baseline_beamforming(sc, q, 0, "random", seed=1)
        assert eq.feasible and res.throughput >= eq.throughput > rnd.throughput
        # the paper's W update (QT steps, SOCP when QoS binds) from the phase-1 point
        prob = SlotProblem.at(sc, q, 0)
        log = bf.Log()
        x0, ok = bf.phase_one(prob, log)
        assert ok
        x1, hist = bf.ascend(prob, x0, log, 30, 1e-9)
        assert prob.state(x1).feasible and hist[-1] == prob.state(x1).objective_nats  # returns its last point
        assert np.all(np.diff(hist) >= -1e-9 * abs(hist[0]))  # monotone (Alg. 2)
        assert res.throughput >= hist[-1] / np.log(2) - 1e-6


def test_single_user_optimum_is_full_power_mrt():
    p = at.SystemParams.paper(K=1, Q=6, sensing_locations=((500.0, 500.0),))
    sc = at.Scenario(p, [[300.0, 700.0]])
    q = (450.0, 450.0)
    res = at.optimize_beamforming(sc, q, 0, "fast")
    h = at.channels(sc, q).h[0]
    assert res.metrics.sinr_dl[0] == pytest.approx(p.pmax_w * np.linalg.norm(h) ** 2 / p.noise_w, rel=1e-6)


def test_more_power_never_lowers_the_optimum(sc):
    hi = at.Scenario(dataclasses.replace(sc.params, pmax_dbm=sc.params.pmax_dbm + 3.0), sc.ue_positions)
    for cell in CELLS[:3]:
        for psi in (0, 1):
            q = sc.position_of(*cell)
            assert at.optimize_beamforming(hi, q, psi).throughput >= at.optimize_beamforming(sc, q, psi).throughput - 1e-6


def test_dual_uplink_powers_reproduce_the_dual_sinrs(sc):
    """Schubert-Boche duality: DL powers from the linear system give the dual-UL SINRs with the same total power."""
    prob = SlotProblem.at(sc, sc.position_of(8, 12), 0)
    lam = np.random.default_rng(0).dirichlet(np.ones(prob.K))
    gam, U = dual.dual_ul_sinr(prob, lam)
    p = dual.dl_powers(prob, U, gam)
    assert np.all(p >= 0) and p.sum() == pytest.approx(1.0, rel=1e-8)
    x = bf.initial_beams(prob, "mrt")
    x.w = np.sqrt(p)[:, None] * U
    np.testing.assert_allclose(prob.state(x).sinr_dl, gam, rtol=1e-8)


def test_closed_form_wstep_solves_the_qt_surrogate():
    """w = (Phi + mu I)^{-1} beta maximises the concave QT surrogate under the power ball."""
    rng = np.random.default_rng(3)
    Q, K = 5, 3
    A = rng.normal(size=(Q, Q)) + 1j * rng.normal(size=(Q, Q))
    Phi = A @ A.conj().T * 0.01
    beta = rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q))

    def f(w):
        return float(2 * np.real(np.sum(beta.conj() * w)) - np.real(np.einsum("ka,ab,kb->", w.conj(), Phi, w)))

    w = bf.closed_form_wstep(beta, Phi, 1.0)
    assert np.sum(np.abs(w) ** 2) <= 1.0 + 1e-9
    for _ in range(200):
        z = rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q))
        z /= max(1.0, np.linalg.norm(z))
        assert f(z) <= f(w) + 1e-9


def test_socp_step_equals_closed_form_when_no_qos_binds(sc):
    p = dataclasses.replace(sc.params, sinr_dl_min_db=-80.0)
    s = at.Scenario(p, sc.ue_positions)
    prob = SlotProblem.at(s, s.position_of(10, 10), 0)
    x = bf.update_receivers(prob, bf.initial_beams(prob, "rzf"))
    beta, Phi = bf.fp_auxiliaries(prob, x)
    w_cf = bf.closed_form_wstep(beta, Phi, 1.0)
    y, _ = bf.socp_wstep(prob, x, bf.Log(), mode="surrogate")
    xc = x.copy()
    xc.w = w_cf
    assert prob.state(y.copy()).objective_nats == pytest.approx(prob.state(xc).objective_nats, rel=1e-5)


def test_paper_method_is_monotone_feasible_and_reports_rank_one(sc):
    q = sc.position_of(10, 10)
    res = at.optimize_beamforming(sc, q, 1, "paper", outer_iter=1, w_iter=1, r_iter=1)
    assert res.feasible and at.evaluate(sc, q, res.beams, 1).feasible
    assert np.all(np.diff(res.history) >= -1e-9 * abs(res.history[0]))
    assert set(res.rank_one) == {"W", "V", "R", "U"}
    for key in ("W", "V", "R", "U"):
        assert len(res.rank_one[key]) >= 1
        r = np.concatenate(res.rank_one[key])
        assert np.all((r > 0) & (r <= 1 + 1e-9))
    np.testing.assert_allclose(at.beamforming.sdr.rank_one_ratio(res.beams.W), 1.0, atol=1e-9)  # after recovery
    assert res.statuses and "matched" in res.recovery
    fast = at.optimize_beamforming(sc, q, 1, "fast")
    assert fast.throughput >= res.throughput - 1e-6


def test_infeasible_slot_is_reported():
    p = at.SystemParams.literal()
    sc = at.Scenario.paper(seed=0, params=p)
    q = sc.position_of(*sc.start_cell)
    with pytest.raises(at.InfeasibleError, match=r"\(P1c\)") as err:
        at.optimize_beamforming(sc, q, 0)
    assert err.value.violations
    res = at.optimize_beamforming(sc, q, 0, allow_infeasible=True)
    assert not res.feasible and any(v.startswith("(P1c)") for v in res.metrics.violations)


def test_bad_arguments():
    sc = at.Scenario.paper()
    with pytest.raises(ValueError, match="method"):
        at.optimize_beamforming(sc, (500, 500), 0, method="cvx")
    with pytest.raises(ValueError, match="psi"):
        at.optimize_beamforming(sc, (500, 500), 3)
    with pytest.raises(ValueError, match="kind"):
        at.baseline_beamforming(sc, (500, 500), 0, "zf")


def _undersensed(sc, q, beams):
    """Do these DL beams (R = 0) miss (P1a) even with the best (MVDR) sensing combiners?"""
    from aisac_teach.beamforming.receivers import sensing_combiners

    p = sc.params
    R0 = np.zeros((p.J, p.Q, p.Q))
    u = sensing_combiners(p, at.channels(sc, q), beams.W.sum(axis=0), R0, 1)
    m = at.evaluate(sc, q, at.Beams(W=beams.W, V=beams.V, R=R0, U=u[:, :, None] * u[:, None, :].conj()), 1)
    return bool(np.any(m.sinr_sens < p.sinr_sens_min * (1 - 1e-6)))


@pytest.fixture(scope="module")
def radar_sc():
    return at.Scenario.paper(params=at.SystemParams.paper(sensing_model="radar"))


def test_paper_method_delivers_binding_sensing_qos_under_radar(radar_sc):
    """Alg. 4 with Alg. 3 from the sensing-aware phase 1: (P1a) holds where it binds, re-checked by evaluate."""
    q = radar_sc.position_of(0, 10)
    res = at.optimize_beamforming(radar_sc, q, 1, "paper", outer_iter=1, w_iter=1, r_iter=1)
    m = at.evaluate(radar_sc, q, res.beams, 1)
    assert res.feasible and m.feasible
    assert np.all(m.sinr_sens >= radar_sc.params.sinr_sens_min * (1 - 1e-6))
    # the DL-optimal psi = 0 beams do not sense enough here: (P1a) is what shaped these beams
    r0 = at.optimize_beamforming(radar_sc, q, 0, "fast")
    assert _undersensed(radar_sc, q, r0.beams)
    fast = at.optimize_beamforming(radar_sc, q, 1, "fast")
    assert fast.throughput >= 0.98 * res.throughput


@pytest.mark.parametrize("model", ["paper", "radar"])
def test_fast_with_echo_qos_at_300_m_is_feasible_and_near_the_paper_method(model):
    """ul_qos="echo", altitude 300 m: fast once nulled the sensing directions and raised InfeasibleError."""
    p = at.SystemParams.paper(altitude_m=300.0, ul_qos="echo", sensing_model=model)
    sc = at.Scenario.paper(params=p)
    q = sc.position_of(0, 10)
    fast = at.optimize_beamforming(sc, q, 1, "fast")
    m = at.evaluate(sc, q, fast.beams, 1)
    assert fast.feasible and m.feasible and np.all(m.sinr_sens > 0)
    paper = at.optimize_beamforming(sc, q, 1, "paper", outer_iter=2, w_iter=2, r_iter=1)
    assert fast.throughput >= 0.98 * paper.throughput


def _quick_radar_drop0():
    from aisac_teach.reproduce.settings import Settings, scenario_for

    return scenario_for(Settings.quick(model={"sensing_model": "radar"}), 0)


@pytest.mark.parametrize("case, gain", [
    ("printed echo", 1.2),  # h = 100 m, UE seed 4856, cell (15, 13): 62.1 -> 81.2 bit/s/Hz
    ("radar (9, 4)", 1.2),  # the quick preset's drop 0: 23.0 -> 36.4
    ("radar (4, 4)", 1.0),  # no gain; comparing right after step 3 once ended 9.5 % below "socp" here
])
def test_the_default_climb_is_never_below_the_socp_climb_and_gains_where_the_polish_climb_wins(case, gain):
    """Where no dual-search candidate meets every QoS, "both" (the default) adds the closed-form
    climb with beam polishes to the SOCP climb from phase 1's point and keeps it only if it ends
    above the SOCP climb's final point."""
    if case == "printed echo":
        sc = at.Scenario.paper(seed=4856, params=at.SystemParams.paper(altitude_m=100.0, ul_qos="echo",
                                                                       sensing_model="paper"))
        q = sc.position_of(15, 13)
    else:
        sc = _quick_radar_drop0()
        q = sc.position_of(*(9, 4) if "(9, 4)" in case else (4, 4))
    prob = SlotProblem.at(sc, q, 1)
    vals = []
    # the climbs are what is tested: without the priced starts, which reach a higher basin (89.2) from
    # either climb at the printed echo slot (the next test), and without the echo-scaled polish of the
    # echo QoS's starts and phase 1's point (echo_polish.py), which lifts "socp" there from 62.1 to 74.9
    # and without step 6's beam rounds where only DL floors bind after step 3, which lift "socp" there
    # to 81.14 as well
    unpolished = lambda prob, x, **_: (x, [prob.state(x).objective_nats])  # noqa: E731
    finish = bf.fast.finish_point
    sensing_side_only = lambda *a, **k: finish(*a, **{**k, "dl_floors": False})  # noqa: E731
    with mock.patch.object(dark_module, "dark_starts", functools.partial(dark_module.dark_starts, priced=False)), \
            mock.patch.object(echo_polish_module, "echo_polish", unpolished), \
            mock.patch.object(bf.fast, "finish_point", sensing_side_only):
        for constrained in ("socp", "both"):
            out = bf.fast.solve_fast(prob, constrained=constrained)
            m = at.evaluate(sc, q, prob.to_beams(out.x), 1)  # independent re-check
            assert m.feasible and np.all(m.sinr_sens > 0)
            vals.append(m.throughput)
    assert vals[1] >= gain * vals[0] - 1e-9


def test_the_priced_starts_lift_the_printed_echo_slot_above_both_climbs():
    """h = 100 m, UE seed 4856, cell (15, 13): the SOCP climb 62.1, the polished climb 81.2 bit/s/Hz;
    a priced point of the echo QoS (aisac_teach.beamforming.priced) polishes to 89.2, whichever climb."""
    sc = at.Scenario.paper(seed=4856, params=at.SystemParams.paper(altitude_m=100.0, ul_qos="echo",
                                                                   sensing_model="paper"))
    q = sc.position_of(15, 13)
    prob = SlotProblem.at(sc, q, 1)
    with mock.patch.object(dark_module, "dark_starts", functools.partial(dark_module.dark_starts, priced=False)):
        before = at.evaluate(sc, q, prob.to_beams(bf.fast.solve_fast(prob).x), 1).throughput
    for constrained in ("socp", "both"):
        m = at.evaluate(sc, q, prob.to_beams(bf.fast.solve_fast(prob, constrained=constrained).x), 1)
        assert m.feasible and m.throughput >= 1.05 * before


def test_an_unknown_climb_is_refused():
    sc = at.Scenario.paper()
    prob = SlotProblem.at(sc, sc.position_of(10, 10), 1)
    with pytest.raises(ValueError, match="constrained"):
        bf.fast.solve_fast(prob, constrained="sdr")


@pytest.mark.parametrize("option, value", [("n_explore", -1), ("n_local", 0), ("polish_iter", 2.5),
                                           ("n_polish", True), ("beam_rounds", -1), ("tol", float("nan")),
                                           ("tol", 0.0), ("socp_tol", -1e-3), ("socp_tol", float("inf"))])
def test_a_bad_option_of_fast_is_a_value_error_naming_it(option, value):
    sc = at.Scenario.paper()
    with pytest.raises(ValueError, match=option):
        at.optimize_beamforming(sc, sc.position_of(10, 10), 0, method="fast", **{option: value})


def test_fast_runs_the_echo_starts_where_no_candidate_is_blocked():
    """Printed echo slot 18 of benchmarks/study_echo_prices.py (h = 250 m, cell (4, 11)): the
    dual-search candidates polish freely to 136.6 bit/s/Hz, and the priced start reaches 141.5."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from study_echo import echo_slots, scenario

    sc, q = scenario(echo_slots(60, 1, 16, 11)[18])
    res = at.optimize_beamforming(sc, q, 1, method="fast")
    assert res.feasible and res.metrics.throughput >= 141.0
