"""The compiled searches of the closed-form steps (``closed_forms_jit``) against their numpy statements."""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import closed_forms_jit as cj
from aisac_teach.beamforming import receivers, steps
from aisac_teach.beamforming.problem import SlotProblem


def _pareto_cases():
    """(mu, c2, pk, th, w1, w2) of real slots' pencils (several altitudes, UE drops, both QoS readings)
    and random ones, with thresholds that every, some and no lam meets."""
    out = []
    for h, seed, cell in ((60.0, 3, (2, 16)), (100.0, 4856, (15, 13)), (250.0, 77, (9, 4))):
        p = at.SystemParams.paper(altitude_m=h)
        sc = at.Scenario.paper(seed=seed, params=p)
        prob = SlotProblem.at(sc, sc.position_of(*cell), 1)
        rng = np.random.default_rng(seed)
        w = (rng.normal(size=(p.K, p.Q)) + 1j * rng.normal(size=(p.K, p.Q))) / np.sqrt(2 * p.K * p.Q)
        S = p.pmax_w * (w.T @ w.conj() + np.eye(p.Q) / (2 * p.Q))
        B_clean, _ = receivers.ul_interference_covariances(p, prob.ch, S, 0)
        _, _, mu, c, h_perp = receivers._pareto_basis(B_clean, receivers.echo_factor(prob.ch, S), prob.ch.h)
        c2 = np.concatenate([np.abs(c) ** 2, np.sum(np.abs(h_perp) ** 2, axis=1, keepdims=True)], axis=1)
        _, w1, w2 = p.rate_weights(1)
        for th in (1e-6, p.sinr_ul_min, 1e6):
            out.append((mu, c2, p.ue_power_w, th, w1, w2))
    rng = np.random.default_rng(1)
    for _ in range(6):
        K, J = rng.integers(1, 8), rng.integers(1, 5)
        mu = np.concatenate([1.0 + 10.0 ** rng.uniform(-6, 6, (K, J)), np.ones((K, 1))], axis=1)
        c2 = 10.0 ** rng.uniform(-8, 2, (K, J + 1))
        out.append((mu, c2, 10.0 ** rng.uniform(-3, 3), 10.0 ** rng.uniform(-2, 2), rng.random(), rng.random()))
    return out


@pytest.mark.parametrize("constrain_echo", [False, True])
def test_the_compiled_pareto_search_picks_numpys_weights(constrain_echo):
    for mu, c2, pk, th, w1, w2 in _pareto_cases():
        ref = receivers.pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo)
        got = cj.pareto_lambda(mu, c2, pk, th, w1, w2, constrain_echo, receivers._LAM_GRID, receivers._LAM_FINE)
        # the same grid points: equal, unless two of them tie to rounding (then either rate is the best's)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        assert np.all((0.0 <= got) & (got <= 1.0))


def test_the_pareto_weight_meets_the_qos_where_the_grid_can_and_is_the_best_rate_there():
    """Brute force over the same grid points: the compiled pick's rate is the largest of those that meet the QoS."""
    def sinrs(mu, c2, pk, lam):
        d = 1.0 / (1.0 + lam * (mu - 1.0))
        g = np.sum(d * c2) ** 2
        return pk * g / np.sum(mu * d**2 * c2), pk * g / np.sum(d**2 * c2)

    for mu, c2, pk, th, w1, w2 in _pareto_cases():
        got = cj.pareto_lambda(mu, c2, pk, th, w1, w2, False, receivers._LAM_GRID, receivers._LAM_FINE)
        for k in range(mu.shape[0]):
            coarse = [sinrs(mu[k], c2[k], pk, lam) for lam in receivers._LAM_GRID]
            e, c = sinrs(mu[k], c2[k], pk, got[k])
            if any(cl >= th for _, cl in coarse):  # a coarse point meets it: so does the refined pick
                assert c >= th
                best_coarse = max(w1 * np.log2(1 + ee) + w2 * np.log2(1 + cc) for ee, cc in coarse if cc >= th)
                assert w1 * np.log2(1 + e) + w2 * np.log2(1 + c) >= best_coarse * (1 - 1e-12)
            else:  # none does: the pick has the largest clean SINR of the coarse points, or better
                assert c >= max(cl for _, cl in coarse) * (1 - 1e-12)


def _wstep_cases():
    rng = np.random.default_rng(2)
    out = []
    for _ in range(40):
        Q = int(rng.integers(1, 16))
        lam = np.sort(10.0 ** rng.uniform(-4, 4, Q))
        if rng.random() < 0.4:
            lam[: rng.integers(1, Q + 1)] = 0.0  # a singular Phi: mu > 0 where its null space carries beta
        zz = 10.0 ** rng.uniform(-6, 3, Q)
        if rng.random() < 0.3:
            zz[rng.integers(0, Q)] = 0.0  # 0 / 0 at mu = 0 where lam is 0 too (numpy's NaN: bisect)
        out.append((lam, zz, float(10.0 ** rng.uniform(-2, 2))))
    return out


def test_the_compiled_budget_multiplier_is_numpys_and_meets_the_budget():
    for lam, zz, power in _wstep_cases():
        ref = steps.budget_multiplier(lam, zz, power)
        got = cj.budget_multiplier(lam, zz, power)
        assert got == pytest.approx(ref, rel=1e-11, abs=0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            p_got = np.nansum(zz / (lam + got) ** 2)
        if got > 0:  # the budget binds: met to the bisection's tolerance, and any less mu breaks it
            assert p_got <= power * (1 + 1e-9)
            assert np.nansum(zz / (lam + got * (1 - 1e-9)) ** 2) > power * (1 - 1e-9)
        else:
            assert np.all(lam > 0) and p_got <= power


def test_budget_multiplier_is_zero_where_the_unconstrained_maximiser_fits():
    lam, zz = np.array([1.0, 2.0, 4.0]), np.array([0.25, 1.0, 4.0])  # p(0) = 0.25 + 0.25 + 0.25
    assert cj.budget_multiplier(lam, zz, 1.0) == 0.0 == steps.budget_multiplier(lam, zz, 1.0)
    # a budget of 0.5 instead: the least mu > 0 meets it with equality
    mu = cj.budget_multiplier(lam, zz, 0.5)
    assert np.sum(zz / (lam + mu) ** 2) == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("constrain_echo", [False, True])
def test_the_compiled_combiners_are_numpys(constrain_echo):
    """receivers.pareto_combiners (numpy) against closed_forms_jit.pareto_combiners: the same combiners up to
    a phase, to the echo's conditioning (the SINRs they give agree to ~1e-8: tests/test_receivers.py)."""
    for h_m, seed, cell in ((60.0, 3, (2, 16)), (100.0, 4856, (15, 13)), (250.0, 77, (9, 4)), (350.0, 5, (0, 0))):
        p = at.SystemParams.paper(altitude_m=h_m)
        sc = at.Scenario.paper(seed=seed, params=p)
        prob = SlotProblem.at(sc, sc.position_of(*cell), 1)
        rng = np.random.default_rng(seed)
        for dark in (False, True):
            w = (rng.normal(size=(p.K, p.Q)) + 1j * rng.normal(size=(p.K, p.Q))) / np.sqrt(2 * p.K * p.Q)
            S = p.pmax_w * (w.T @ w.conj() + np.eye(p.Q) / (2 * p.Q))
            F = receivers.echo_factor(prob.ch, S)
            if dark:
                F[:, 0] = 0.0  # a location whose direction carries no power
            B_clean, _ = receivers.ul_interference_covariances(p, prob.ch, S, 0)
            _, w1, w2 = p.rate_weights(1)
            args = (B_clean, F, prob.ch.h, p.ue_power_w, p.sinr_ul_min, w1, w2, constrain_echo)
            ref = receivers.pareto_combiners(*args)
            got = cj.pareto_combiners(*args, receivers._LAM_GRID, receivers._LAM_FINE)
            assert got.shape == ref.shape
            np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, rtol=1e-12)
            overlap = np.abs(np.sum(got.conj() * ref, axis=1))  # |<got, ref>| = 1 for the same direction
            np.testing.assert_allclose(overlap, 1.0, rtol=0, atol=1e-9)
