"""The equal-power benchmark of Fig. 8: P_max / K per UE, R = 0, directions optimised under the QoS floors."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import equal_power as EP
from aisac_teach.beamforming.dual import _gram
from aisac_teach.beamforming.problem import SlotProblem
from aisac_teach.reproduce import executor as X


def toy_problem(hd, gamma=0.3):
    hd = np.asarray(hd, complex)
    K, Q = hd.shape
    return SimpleNamespace(hd=hd, K=K, Q=Q, gamma_dl=gamma, weights=(1.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def quick_params():
    return dataclasses.replace(at.SystemParams.paper(), grid_n=10, Q=8)


def test_orthogonal_channels_give_each_ue_its_own_maximum_ratio_beam_by_hand():
    # hd_1 = (a, 0), hd_2 = (0, b): every MMSE direction is the UE's own axis, no interference,
    # so SINR_k = |hd_k|^2 / K exactly (power 1 / K each in units of P_max, unit noise)
    a, b = 3.0, 1.5j
    prob = toy_problem([[a, 0.0], [0.0, b]])
    u = EP.equal_power_directions(prob)[0]
    np.testing.assert_allclose(np.abs(u), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(EP.equal_split_sinr(prob, u), [abs(a) ** 2 / 2, abs(b) ** 2 / 2], rtol=1e-12)


@pytest.mark.parametrize("Q", [12, 8, 4])
def test_the_k_by_k_form_equals_the_q_by_q_directions_and_its_jacobian_the_finite_differences(quick_params, Q):
    p = dataclasses.replace(quick_params, Q=Q)
    sc = at.Scenario.paper(seed=2, params=p)
    prob = SlotProblem.at(sc, sc.position_of(3, 6), 0)
    t = np.random.default_rng(1).uniform(*EP._T_BOUNDS, size=(40, p.K))
    direct = EP.equal_split_sinr(prob, EP._directions(prob, t))
    for G in (prob.hd.conj() @ prob.hd.T, _gram(prob)):  # complex Gram and the real rotated one
        sinr, J = EP._split_terms(G, t, jacobian=True)
        np.testing.assert_allclose(sinr, direct, rtol=1e-5)
        e = 1e-4
        fd = np.stack([(EP._split_terms(G, t + e * np.eye(p.K)[j]) - EP._split_terms(G, t - e * np.eye(p.K)[j]))
                       / (2 * e) for j in range(p.K)], axis=-1)
        # relative to each SINR: d log(sinr_k) / d t_j agrees to the differences' own accuracy (Q < K: 1e-7
        # relative in the values near zero forcing, so ~1e-4 here); a wrong term is off by O(1)
        assert np.max(np.abs(J - fd) / sinr[..., :, None]) <= 1e-3


def test_two_ues_the_search_finds_the_best_point_of_a_dense_grid_over_the_family():
    rng = np.random.default_rng(4)
    for trial in range(3):
        hd = 30.0 * (rng.standard_normal((2, 3)) + 1j * rng.standard_normal((2, 3)))
        prob = toy_problem(hd, gamma=2.0)
        g = np.linspace(*EP._T_BOUNDS, 241)
        T = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
        s = EP._split_terms(_gram(prob), T)
        ok = np.all(s >= prob.gamma_dl, axis=-1)
        assert ok.any()
        grid_best = np.max(np.sum(np.log1p(s[ok]), axis=-1))
        u = EP.equal_power_directions(prob)[0]
        su = EP.equal_split_sinr(prob, u)
        assert np.all(su >= prob.gamma_dl * (1 - 1e-7))
        found = np.sum(np.log1p(su))
        assert found >= grid_best * (1 - 1e-9)
        assert found <= grid_best * (1 + 1e-3)  # the grid is dense: nothing far above it in the family


@pytest.mark.parametrize("model", ["paper", "radar"])
def test_equal_power_beams_split_the_power_meet_the_floors_and_beat_the_equal_split(quick_params, model):
    p = dataclasses.replace(quick_params, sensing_model=model)
    sc = at.Scenario.paper(seed=0, params=p)
    for cell in ((0, 0), (4, 6), (8, 3), (9, 9)):
        q = sc.position_of(*cell)
        for psi in (0, 1):
            ref = at.optimize_beamforming(sc, q, psi, "fast", allow_infeasible=True)
            eq = at.baseline_beamforming(sc, q, psi, "equal_power", reference=ref.beams)
            np.testing.assert_allclose(np.trace(eq.beams.W, axis1=1, axis2=2).real, p.pmax_w / p.K, rtol=1e-12)
            assert np.all(eq.beams.R == 0)
            m = at.evaluate(sc, q, eq.beams, psi)  # independent re-check
            assert m.feasible == eq.feasible and m.throughput == pytest.approx(eq.throughput, rel=1e-12)
            assert np.all(m.sinr_dl > 0) and np.all(m.sinr_sens >= 0)
            split = at.baseline_beamforming(sc, q, psi, "equal_split", reference=ref.beams)
            if psi == 0 and split.feasible:  # the optimised directions are one of the candidates
                assert eq.throughput >= split.throughput * (1 - 1e-9)
            v = X.equal_power_rate(sc, q, psi)
            assert v == (eq.metrics.throughput if eq.feasible else -math.inf)
            if psi == 0 and ref.feasible:
                # the power-optimised problem contains the equal split: fast (within 0.5 % of the
                # certified optimum on the benchmark) is not below its benchmark
                assert ref.throughput >= eq.throughput * (1 - 1e-9) or not eq.feasible


def test_equal_power_meets_the_floors_where_the_equal_split_of_the_optimised_directions_misses(quick_params):
    # the quick scenario: the split meets (12b) at 17 of 100 cells, equal power at all 100
    sc = at.Scenario.paper(seed=0, params=quick_params)
    n_eq = n_split = 0
    for cell in ((1, 2), (5, 5), (7, 8)):
        q = sc.position_of(*cell)
        ref = at.optimize_beamforming(sc, q, 0, "fast")
        n_eq += at.baseline_beamforming(sc, q, 0, "equal_power", reference=ref.beams).feasible
        n_split += at.baseline_beamforming(sc, q, 0, "equal_split", reference=ref.beams).feasible
    assert n_eq == 3 and n_split < 3


def test_a_floor_no_equal_split_can_reach_is_reported_infeasible(quick_params):
    p = dataclasses.replace(quick_params, sinr_dl_min_db=60.0)
    sc = at.Scenario.paper(seed=0, params=p)
    q = sc.position_of(4, 4)
    eq = at.baseline_beamforming(sc, q, 0, "equal_power")
    assert not eq.feasible and any("DL" in v or "dl" in v for v in eq.metrics.violations)
    assert X.equal_power_rate(sc, q, 0) == -math.inf


def test_slsqp_reaches_the_floors_where_no_explored_point_meets_them(quick_params):
    # a 2 dB DL floor on drop 1, cell (4, 4): the best of the 3023 explored points reaches 0.93 of
    # it; SLSQP from the least infeasible ones (exact Jacobian of _split_terms) reaches the floor
    p = dataclasses.replace(quick_params, sinr_dl_min_db=2.0)
    sc = at.Scenario.paper(seed=1, params=p)
    prob = SlotProblem.at(sc, sc.position_of(4, 4), 0)
    explored = EP._split_terms(_gram(prob), EP._starts(prob, np.random.default_rng(0), 3000))
    assert np.max(np.min(explored / prob.gamma_dl, axis=1)) < 0.95  # the premise: the rescue path runs
    u = EP.equal_power_directions(prob)[0]
    assert np.min(EP.equal_split_sinr(prob, u) / prob.gamma_dl) >= 1.0 - 1e-7


def test_fast_starts_from_the_equal_power_beams_when_the_dl_optimum_under_senses(quick_params):
    # radar sensing, psi = 1: no DL-optimal candidate meets (P1a) here, so phase 1 restores it at the
    # floor's boundary, and the equal split is a second start that fast climbs from and keeps if higher.
    # (Until the fourteenth session the ascent from phase 1 stopped 10 % below the equal split here;
    # since Clarabel runs without its own equilibration it ends 0.2 % above it, so the start is checked
    # by its note and by fast never ending below it. The beam polish is switched off, as it climbs
    # above both starts.)
    p = dataclasses.replace(quick_params, sensing_model="radar")
    sc = at.Scenario.paper(seed=0, params=p)
    q = sc.position_of(6, 3)
    eq = at.baseline_beamforming(sc, q, 1, "equal_power")
    assert eq.feasible
    res = at.optimize_beamforming(sc, q, 1, "fast", beam_rounds=0)
    without = at.optimize_beamforming(sc, q, 1, "fast", equal_start=False, beam_rounds=0)
    assert any("equal-power beams" in note for note in res.notes)
    assert not any("equal-power beams" in note for note in without.notes)
    assert res.throughput >= eq.throughput * (1 - 1e-9)
    assert at.optimize_beamforming(sc, q, 1, "fast").throughput >= res.throughput
    assert at.evaluate(sc, q, res.beams, 1).feasible


def test_with_psi_1_explored_points_that_sense_rescue_a_slot_whose_top_candidates_do_not(quick_params):
    # radar sensing: the DL ranking ignores (P1a); its top candidates under-sense at these
    # cells, and points spread over the ranking meet every floor
    from aisac_teach.metrics import evaluate_channels

    p = dataclasses.replace(quick_params, sensing_model="radar", ul_qos="clean")
    sc = at.Scenario.paper(seed=0, params=p)
    for cell in ((3, 0), (6, 6)):
        q = sc.position_of(*cell)
        ch = at.channels(sc, q)
        top_only = evaluate_channels(p, ch, EP.equal_power_beams(p, ch, 1, n_spread=0), 1)
        assert not top_only.feasible and top_only.violations[0].startswith("(P1a)")
        rescued = evaluate_channels(p, ch, EP.equal_power_beams(p, ch, 1), 1)
        assert rescued.feasible and np.all(rescued.sinr_sens >= p.sinr_sens_min * (1 - 1e-6))
