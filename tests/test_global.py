"""The certified psi = 0 optimum (method="global"), the exact QoS test and the psi = 1 bound."""

import dataclasses

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach import beamforming as bf_fast
from aisac_teach.beamforming import global_opt, qos
from aisac_teach.beamforming import SlotProblem

LN2 = np.log(2.0)


def small_scenario(K=3, Q=6, seed=0, **changes):
    p = at.SystemParams.paper(K=K, Q=Q, **changes)
    return at.Scenario.paper(seed=seed, params=p)


def yates_T(prob, lam, gamma):
    """Yates' interference function with explicit inverses of C_{-k} (independent of the module's lemma)."""
    hd = prob.hd
    out = np.empty(prob.K)
    for k in range(prob.K):
        C = np.eye(prob.Q, dtype=complex)
        for i in range(prob.K):
            if i != k:
                C += lam[i] * np.outer(hd[i], hd[i].conj())
        out[k] = gamma[k] / np.real(hd[k].conj() @ np.linalg.inv(C) @ hd[k])
    return out


@pytest.fixture(scope="module")
def sc():
    return at.Scenario.paper()


def test_min_power_bracket_matches_the_minpower_socp(sc):
    """The certified bracket of the least DL power at the floors holds the cvxpy SOCP's optimum."""
    prob = SlotProblem.at(sc, sc.position_of(8, 12), 0)
    mp = global_opt.dl_min_power(prob, np.full(prob.K, prob.gamma_dl), stop_at_budget=False)
    log = bf_fast.Log()
    res = bf_fast.socp_wstep(prob, bf_fast.initial_beams(prob, "mrt"), log, mode="minpower", echo=False)
    p_socp = float(np.sum(np.abs(res[0].w) ** 2))
    assert mp.lower[0] <= mp.upper[0] * (1 + 1e-9)
    assert p_socp >= mp.lower[0] * (1 - 1e-9)  # no solver beats the certified lower bound
    assert p_socp == pytest.approx(mp.upper[0], rel=1e-2)  # Clarabel stops ~0.2 % above at this scale
    assert mp.lower[0] >= mp.upper[0] * (1 - 1e-6)  # the bracket is closed, not just valid
    # the upper certificate: beams meeting every floor with that power
    x = bf_fast.initial_beams(prob, "mrt")
    x.w = mp.w[0]
    st = prob.state(x)
    assert np.all(st.sinr_dl >= prob.gamma_dl * (1 - 1e-9))
    assert st.power == pytest.approx(mp.upper[0], rel=1e-9)


@pytest.mark.parametrize("floor_db, feasible", [(-5.23, True), (5.0, True), (10.0, False), (45.0, False)])
def test_dl_qos_feasible_returns_a_checkable_certificate(sc, floor_db, feasible):
    p = dataclasses.replace(sc.params, sinr_dl_min_db=floor_db)
    s2 = at.Scenario(p, sc.ue_positions)
    q = s2.position_of(10, 10)
    prob = SlotProblem.at(s2, q, 0)
    ok, cert = global_opt.dl_qos_feasible(prob)
    assert ok == feasible
    if ok:
        x = bf_fast.update_receivers(prob, bf_fast.initial_beams(prob, "mrt"))
        x.w = cert
        m = at.evaluate(s2, q, prob.to_beams(x), 0)
        assert np.all(m.sinr_dl >= p.sinr_dl_min * (1 - 1e-6)) and m.power_w <= p.pmax_w * (1 + 1e-6)
    else:
        # dual feasibility lam <= T(lam), with sum lam > 1 = P_max: the floors need more than P_max
        gamma = np.full(prob.K, prob.gamma_dl)
        assert np.all(np.isfinite(cert)) and cert.sum() > 1.0
        assert np.all(cert <= yates_T(prob, cert, gamma) * (1 + 1e-9))
        with pytest.raises(at.InfeasibleError, match="certified"):
            at.optimize_beamforming(s2, q, 0, "fast")


def brute_force_two_users(prob, n=40001):
    """K = 2: the dual-uplink powers (t, 1 - t) on a fine grid; the best value meeting both floors (nats)."""
    t = np.linspace(0.0, 1.0, n)[1:-1]
    lam = np.stack([t, 1 - t], axis=1)
    g = lam * global_opt._dual_gains(prob.hd, lam)
    ok = np.all(g >= prob.gamma_dl, axis=1)
    return float(np.max(np.where(ok, np.sum(np.log1p(g), axis=1), -np.inf)))


def brute_force_dl_beams(prob, n=20000, seed=0):
    """K = 2: random DL beam directions with the optimal power split found by a grid (a direct, duality-free check)."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, 2, prob.Q)) + 1j * rng.standard_normal((n, 2, prob.Q))
    z /= np.linalg.norm(z, axis=2, keepdims=True)
    G = np.abs(np.einsum("ka,nia->nki", prob.hd.conj(), z)) ** 2
    best = -np.inf
    for s in np.linspace(0.0, 1.0, 101)[1:-1]:
        p = np.array([s, 1 - s])
        sig = np.einsum("nkk->nk", G) * p
        sinr = sig / (G @ p - sig + 1.0)
        ok = np.all(sinr >= prob.gamma_dl, axis=1)
        best = max(best, float(np.max(np.where(ok, np.sum(np.log1p(sinr), axis=1), -np.inf))))
    return best


@pytest.mark.parametrize("Q, seed, cell", [(4, 5, (3, 4)), (4, 5, (10, 10)), (4, 5, (16, 12)),
                                           (2, 3, (5, 15)), (2, 4, (3, 4))])
def test_two_user_global_matches_brute_force(Q, seed, cell):
    """Q = 2 cases: several local maxima along the power split, the best one next to a DL floor."""
    s2 = small_scenario(K=2, Q=Q, seed=seed)
    q = s2.position_of(*cell)
    prob = SlotProblem.at(s2, q, 0)
    res = at.optimize_beamforming(s2, q, 0, "global", tol=1e-4)
    _, _, ul = qos._ul_part(prob)
    grid = (brute_force_two_users(prob) + ul) / LN2
    beams = (brute_force_dl_beams(prob) + ul) / LN2
    assert res.feasible and at.evaluate(s2, q, res.beams, 0).feasible
    assert res.gap <= 1e-4 and res.upper_bound >= res.throughput
    assert res.upper_bound >= grid * (1 - 1e-9) and res.upper_bound >= beams
    assert res.throughput >= grid * (1 - 1e-4)  # within tol of the (slightly suboptimal) grid


@pytest.mark.parametrize("seed, cell", [(1, (5, 5)), (2, (12, 3)), (4, (18, 15)), (6, (9, 17))])
def test_upper_bound_dominates_every_method(seed, cell):
    s3 = small_scenario(K=3, Q=6, seed=seed)
    q = s3.position_of(*cell)
    g = at.optimize_beamforming(s3, q, 0, "global", tol=1e-3, allow_infeasible=True)
    assert g.gap <= 1e-3
    m = at.evaluate(s3, q, g.beams, 0)
    assert m.feasible and m.throughput == pytest.approx(g.throughput, rel=1e-9)
    others = [at.optimize_beamforming(s3, q, 0, "fast", allow_infeasible=True),
              at.optimize_beamforming(s3, q, 0, "paper", allow_infeasible=True, outer_iter=2, w_iter=3)]
    others += [at.baseline_beamforming(s3, q, 0, kind, reference=others[0].beams) for kind in at.BASELINES]
    for r in others:
        if r.feasible:  # a point that misses a floor is outside the problem and may exceed its optimum
            assert r.throughput <= g.upper_bound * (1 + 1e-9), r.method
    # psi = 1: fast stays under the certified bound built from the psi = 0 optimum
    f1 = at.optimize_beamforming(s3, q, 1, "fast", allow_infeasible=True)
    prob1 = SlotProblem.at(s3, q, 1)
    g0 = global_opt.GlobalResult(None, g.throughput * LN2, g.upper_bound * LN2, 0, 0, True)
    assert f1.throughput <= global_opt.psi1_upper_bound(prob1, g0) / LN2 * (1 + 1e-9)


def test_more_power_never_lowers_the_certified_optimum():
    s3 = small_scenario(K=3, Q=6, seed=2)
    hi = at.Scenario(dataclasses.replace(s3.params, pmax_dbm=s3.params.pmax_dbm + 3.0), s3.ue_positions)
    q = s3.position_of(7, 7)
    lo_r = at.optimize_beamforming(s3, q, 0, "global", tol=1e-4)
    hi_r = at.optimize_beamforming(hi, q, 0, "global", tol=1e-4)
    assert hi_r.upper_bound >= lo_r.throughput
    assert hi_r.throughput >= lo_r.throughput * (1 - 1e-4)


def test_the_exact_test_rescues_a_search_that_found_nothing(sc, monkeypatch):
    """psi = 0: when the search returns no feasible point, the exact test's point seeds the ascent."""
    q = sc.position_of(10, 10)

    def nothing(prob, rng=None, **kw):
        return bf_fast.MethodOutput(x=None)

    monkeypatch.setitem(bf_fast.METHODS, "fast", nothing)
    res = at.optimize_beamforming(sc, q, 0, "fast")
    assert res.feasible and at.evaluate(sc, q, res.beams, 0).feasible
    assert any("exact psi = 0 test" in n for n in res.notes)


def test_bad_inputs_raise_clear_errors(sc):
    q = sc.position_of(0, 10)
    with pytest.raises(ValueError, match="psi = 0"):
        at.optimize_beamforming(sc, q, 1, "global")
    for tol in (0.0, 1.0, -1e-3, True):
        with pytest.raises(ValueError, match="tol"):
            at.optimize_beamforming(sc, q, 0, "global", tol=tol)
    for name, bad in (("time_limit_s", 0.0), ("time_limit_s", -1), ("max_boxes", 0), ("max_boxes", 2.5)):
        with pytest.raises(ValueError, match=name):
            at.optimize_beamforming(sc, q, 0, "global", **{name: bad})
    s7 = small_scenario(K=7, Q=8)
    with pytest.raises(ValueError, match="K <= 6"):
        at.optimize_beamforming(s7, s7.position_of(0, 10), 0, "global")
    prob = SlotProblem.at(sc, q, 0)
    with pytest.raises(ValueError, match="gamma"):
        global_opt.dl_min_power(prob, -np.ones(prob.K))


def test_certified_infeasible_global_raises_unless_asked(sc):
    p = dataclasses.replace(sc.params, sinr_dl_min_db=45.0)
    s2 = at.Scenario(p, sc.ue_positions)
    q = s2.position_of(10, 10)
    with pytest.raises(at.InfeasibleError, match="certified"):
        at.optimize_beamforming(s2, q, 0, "global")
    res = at.optimize_beamforming(s2, q, 0, "global", allow_infeasible=True)
    assert not res.feasible and res.upper_bound is None


def test_two_ues_at_one_place_share_a_channel():
    """Identical channels: with floors gamma each, feasible iff 2 gamma / (1 + gamma) < 1 (at any power).

    Floors of -5.2 dB (0.3) pass; 0.3 dB (1.07) can never be met, and both methods say so with a certificate.
    """
    p = at.SystemParams.paper(K=3, Q=6)
    ue = np.array([[300.0, 300.0], [300.0, 300.0], [700.0, 600.0]])
    q = at.Scenario(p, ue).position_of(10, 10)
    ok = at.optimize_beamforming(at.Scenario(p, ue), q, 0, "global")
    assert ok.feasible and ok.gap <= 1e-3
    assert ok.throughput >= at.optimize_beamforming(at.Scenario(p, ue), q, 0, "fast").throughput - 1e-9
    bad = at.Scenario(dataclasses.replace(p, sinr_dl_min_db=0.3), ue)
    for method in ("fast", "global"):
        with pytest.raises(at.InfeasibleError, match="certified"):
            at.optimize_beamforming(bad, q, 0, method)
