"""The batched dual-uplink search of ``method="fast"`` (psi = 0): algebra, derivatives, batching, answers."""

import numpy as np
import pytest
from scipy.optimize import nnls

import aisac_teach as at
from aisac_teach.beamforming import dual, dual_slsqp
from aisac_teach.beamforming import SlotProblem

# (altitude m, UE seed, cell, printed 0.3 dB thresholds)
SLOTS = [(100.0, 824, (2, 12), True), (150.0, 175, (8, 5), False), (200.0, 218, (10, 5), False),
         (300.0, 819, (5, 4), False), (60.0, 682, (5, 3), True), (350.0, 173, (14, 0), False)]


def problem(alt, seed, cell, literal, psi=0, **changes):
    kw = dict(altitude_m=alt, **changes)
    if literal:
        kw.update(sinr_dl_min_db=0.3, sinr_ul_min_db=0.3)
    sc = at.Scenario.paper(seed=seed, params=at.SystemParams.paper(**kw))
    return sc, sc.position_of(*cell), SlotProblem.at(sc, sc.position_of(*cell), psi)


@pytest.fixture(scope="module")
def probs():
    return [problem(*s)[2] for s in SLOTS]


def test_kxk_sinr_terms_equal_the_qxq_dual_uplink(probs):
    """Woodbury: diag((I + N)^{-1}) = 1 / (1 + gamma) matches the Q x Q MMSE SINRs, for real and complex G."""
    rng = np.random.default_rng(0)
    for prob in probs:
        lam = rng.dirichlet(np.ones(prob.K), size=5)
        gam, _ = dual.dual_ul_sinr(prob, lam)
        G_complex = prob.hd.conj() @ prob.hd.T
        for G in (dual._gram(prob), G_complex):
            _, u, one_u, f, c = dual._sinr_terms(G, lam, prob.gamma_dl)
            np.testing.assert_allclose(u / one_u, gam, rtol=1e-7)
            np.testing.assert_allclose(f, np.log1p(gam).sum(axis=1), rtol=1e-9)
            np.testing.assert_allclose(c, np.log(gam / prob.gamma_dl), rtol=1e-7, atol=1e-9)
    assert np.isrealobj(dual._gram(probs[0]))  # the ULA's Gram matrix is real after a phase rotation


def test_analytic_derivatives_match_finite_differences(probs):
    prob = probs[1]
    G, gm = dual._gram(prob), prob.gamma_dl
    rng = np.random.default_rng(1)
    T = rng.normal(scale=2.0, size=(3, prob.K))
    z = rng.uniform(0.1, 2.0, size=(3, prob.K))
    f, c, gf, Jc, H = dual._lagrangian_derivs(G, T, z, gm)

    def lag_grad(T):
        _, _, gf, Jc, _ = dual._lagrangian_derivs(G, T, z, gm)
        return gf + np.einsum("bk,bkj->bj", z, Jc)

    eps = 1e-4
    for i in range(prob.K):
        e = np.zeros(prob.K)
        e[i] = eps
        _, _, _, fp, cp = dual._sinr_terms(G, dual._softmax(T + e), gm)
        _, _, _, fm, cm = dual._sinr_terms(G, dual._softmax(T - e), gm)
        np.testing.assert_allclose((fp - fm) / (2 * eps), gf[:, i], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose((cp - cm) / (2 * eps), Jc[:, :, i], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose((lag_grad(T + e) - lag_grad(T - e)) / (2 * eps), H[:, :, i], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2))


def _feasible_starts(prob, n, seed=0):
    G = dual._gram(prob)
    T = np.random.default_rng(seed).normal(scale=3.0, size=(400, prob.K))
    T, f, c = dual._repair(G, T, prob.gamma_dl)
    return G, T[np.all(c > 0, axis=1)][:n]


def test_batched_ascent_equals_the_ascent_of_each_start_alone(probs):
    """Without pruning (which compares starts) every start follows its own path, whatever the batch."""
    for prob in probs[:3]:
        G, S = _feasible_starts(prob, 5)
        assert len(S) >= 3
        T_batch, _ = dual._interior_point(G, S, prob.gamma_dl, prune_at=10**9)
        for i in range(len(S)):
            T_one, _ = dual._interior_point(G, S[i : i + 1], prob.gamma_dl, prune_at=10**9)
            np.testing.assert_allclose(dual._softmax(T_batch[i]), dual._softmax(T_one[0]), rtol=1e-9, atol=1e-12)


def test_ascent_ends_strictly_feasible_at_a_kkt_point(probs):
    """Returned points meet (12b) and grad f + Jc^T z = 0 with z >= 0 on the (nearly) active floors."""
    for prob in probs:
        G, S = _feasible_starts(prob, 4, seed=2)
        T, _ = dual._interior_point(G, S, prob.gamma_dl, prune_at=10**9, max_iter=100)
        f, c, gf, Jc, _ = dual._lagrangian_derivs(G, T, np.zeros_like(T), prob.gamma_dl)
        assert np.all(c > 0)
        for b in range(len(T)):
            act = c[b] < 1e-5
            if act.any():
                z, res = nnls(-Jc[b][act].T, gf[b])
            else:
                res = np.linalg.norm(gf[b])
            assert res <= 1e-5 * max(1.0, np.linalg.norm(gf[b])), (b, res, c[b])
        # and every start ends no lower than it began
        _, _, _, f0, _ = dual._sinr_terms(G, dual._softmax(S), prob.gamma_dl)
        assert np.all(f >= f0 - 1e-9)


def test_search_never_below_the_previous_slsqp_search(probs):
    for prob in probs:
        new = dual.search_dual(prob, np.random.default_rng(0))
        old = dual_slsqp.search_dual_slsqp(prob, np.random.default_rng(0), 2048, 20)
        assert new and old
        assert new[0][0] >= old[0][0] - 1e-7 * abs(old[0][0])
        values = [v for v, _, _ in new]
        assert values == sorted(values, reverse=True)


@pytest.mark.parametrize("slot", SLOTS[1:])
def test_fast_beams_feasible_by_evaluate(slot):
    """DL floors and power hold by the independent model; the UL floor too wherever a slot allows it."""
    sc, q, _ = problem(*slot)
    res = at.optimize_beamforming(sc, q, 0, "fast", allow_infeasible=True)
    m = at.evaluate(sc, q, res.beams, 0)
    assert res.feasible == m.feasible
    # the UL QoS (P1c) depends on the combiners alone (closed-form MVDR, the best possible): a slot property
    assert m.feasible or np.any(m.sinr_ul_clean < sc.params.sinr_ul_min)
    assert m.throughput == pytest.approx(res.throughput, rel=1e-9)
    assert m.power_w <= sc.params.pmax_w * (1 + 1e-9)
    assert np.all(m.sinr_dl >= sc.params.sinr_dl_min * (1 - 1e-9))
    assert res.dual_powers.shape == (sc.params.K,) and res.dual_powers.sum() == pytest.approx(1.0)


def test_balanced_point_is_the_max_min_sinr(probs):
    """All dual-UL SINRs equal at the balanced powers, and no random power split has a larger minimum."""
    rng = np.random.default_rng(5)
    for prob in probs[:3]:
        lam, g = dual.balanced_dual_powers(prob)
        gam, _ = dual.dual_ul_sinr(prob, lam)
        np.testing.assert_allclose(gam, g, rtol=1e-8)
        trial, _ = dual.dual_ul_sinr(prob, rng.dirichlet(np.ones(prob.K) * 0.5, size=4000))
        assert trial.min(axis=1).max() <= g * (1 + 1e-9)


def test_unreachable_floors_give_no_candidate_and_a_reachable_floor_one():
    slot = SLOTS[1]
    _, _, prob = problem(*slot)
    _, g_bal = dual.balanced_dual_powers(prob)
    _, _, hard = problem(*slot, sinr_dl_min_db=10 * np.log10(g_bal) + 0.5, sinr_ul_min_db=-20.0)
    assert dual.search_dual(hard, np.random.default_rng(0)) == []
    # just below the balanced SINR: random exploration rarely meets every floor, the balanced start does
    _, _, tight = problem(*slot, sinr_dl_min_db=10 * np.log10(g_bal) - 0.05, sinr_ul_min_db=-20.0)
    found = dual.search_dual(tight, np.random.default_rng(0))
    assert found
    gam, _ = dual.dual_ul_sinr(tight, dual._softmax(found[0][2]))
    assert np.all(gam >= tight.gamma_dl * (1 - 1e-9))


def test_warm_start_is_validated_and_never_lowers_the_value(probs):
    prob = probs[2]
    cold = dual.search_dual(prob, np.random.default_rng(0))
    lam = dual._softmax(cold[0][2])
    warm = dual.search_dual(prob, np.random.default_rng(0), warm_start=lam)
    assert warm[0][0] >= cold[0][0] - 1e-9 * abs(cold[0][0])
    for bad in (np.ones(prob.K + 1), -np.ones(prob.K), np.full(prob.K, np.nan), np.zeros(prob.K)):
        with pytest.raises(ValueError, match="warm_start"):
            dual.search_dual(prob, np.random.default_rng(0), warm_start=bad)


def test_single_user_search_is_full_power():
    p = at.SystemParams.paper(K=1, Q=4, sensing_locations=((500.0, 500.0),))
    sc = at.Scenario(p, [[300.0, 700.0]])
    prob = SlotProblem.at(sc, (450.0, 450.0), 0)
    found = dual.search_dual(prob, np.random.default_rng(0))
    assert len(found) == 1
    assert np.sum(np.abs(found[0][1]) ** 2) == pytest.approx(1.0)


def test_psi0_ul_infeasible_slot_is_reported_without_phase_one():
    """(P1c) with psi = 0 depends on the combiners alone; the MVDR ones are each UE's best, so no beams help."""
    sc, q, _ = problem(*SLOTS[0])  # 100 m, printed 0.3 dB thresholds: the UL QoS fails here
    res = at.optimize_beamforming(sc, q, 0, "fast", allow_infeasible=True)
    assert not res.feasible and any("MVDR" in n for n in res.notes)
    assert not any("SOCP" in s or "minpower" in s for s in res.statuses)
    m = at.evaluate(sc, q, res.beams, 0)
    assert np.all(m.sinr_dl >= sc.params.sinr_dl_min * (1 - 1e-9))
    bad = int(np.argmin(m.sinr_ul_clean))
    # no random combiner gives the failing UE a better UL SINR
    rng = np.random.default_rng(0)
    for _ in range(50):
        v = rng.normal(size=(sc.params.K, sc.params.Q)) + 1j * rng.normal(size=(sc.params.K, sc.params.Q))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        trial = at.Beams.from_vectors(np.sqrt(np.diag(res.beams.W.trace(axis1=1, axis2=2).real)) @ np.eye(sc.params.K, sc.params.Q),
                                      v, np.zeros((sc.params.J, sc.params.Q)), v[: sc.params.J])
        assert at.evaluate(sc, q, trial, 0).sinr_ul_clean[bad] <= m.sinr_ul_clean[bad] * (1 + 1e-9)
    with pytest.raises(at.InfeasibleError, match="P1c"):
        at.optimize_beamforming(sc, q, 0, "fast")


def test_active_set_exchange_finds_the_narrow_better_optimum():
    """Default scenario, cell (11, 19): from the starts alone the ascent ends at 40.576 (two UEs at
    their floors); releasing a floor UE from that point reaches 40.619, the SLSQP search's value."""
    sc = at.Scenario.paper()
    prob = SlotProblem.at(sc, sc.position_of(11, 19), 0)
    old = dual_slsqp.search_dual_slsqp(prob, np.random.default_rng(0), 2048, 20)[0][0]
    without = dual.search_dual(prob, np.random.default_rng(0), flip_steps=())[0][0]
    with_flip = dual.search_dual(prob, np.random.default_rng(0))[0][0]
    assert with_flip >= old - 1e-7 * abs(old)
    assert with_flip >= without


def test_psi1_candidates_keep_the_better_polish_at_default_cells():
    """Default scenario, psi = 1, cells (16, 14) and (17, 15): with a less converged active-set
    exchange (8 iterations) the polish started from other candidates and ended 2.7 % and 2.2 % lower
    (104.03 and 112.50 bit/s/Hz); these are the values of the converged exchange."""
    sc = at.Scenario.paper()
    for cell, value in (((16, 14), 106.862), ((17, 15), 114.998)):
        res = at.optimize_beamforming(sc, sc.position_of(*cell), 1, "fast")
        assert res.throughput >= value * (1 - 1e-5)
