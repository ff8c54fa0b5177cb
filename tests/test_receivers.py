import numpy as np
import pytest
import scipy.linalg

import aisac_teach as at
from aisac_teach.beamforming import receivers
from aisac_teach.beamforming import SlotProblem
from conftest import random_beams


def _setup(seed=0, psi=1):
    sc = at.Scenario.paper()
    rng = np.random.default_rng(seed)
    q = sc.position_of(*rng.integers(0, 20, 2))
    bm = random_beams(rng, sc.params)
    return sc, q, bm


def test_sensing_combiner_attains_the_generalised_eigenvalue_bound():
    """u_j ~ C_j^{-1} b_j maximises SINR_j: equal to the largest generalised eigenvalue of (signal, C_j)."""
    sc, q, bm = _setup(1)
    p, ch = sc.params, at.channels(sc, q)
    Wsum = bm.W.sum(axis=0)
    u = receivers.sensing_combiners(p, ch, Wsum, bm.R, 1)
    m = at.evaluate(sc, q, at.Beams(bm.W, bm.V, bm.R, u[:, :, None] * u[:, None, :].conj()), 1)
    C = receivers.sensing_interference_covariances(p, ch, Wsum, bm.R, 1)
    for j in range(p.J):
        Sig = p.processing_gain * ch.G[j] @ (bm.R[j] + Wsum) @ ch.G[j].conj().T
        top = scipy.linalg.eigh(Sig, C[j], eigvals_only=True)[-1]
        assert m.sinr_sens[j] == pytest.approx(top, rel=1e-6)


def test_ul_combiner_psi0_attains_the_generalised_eigenvalue_bound():
    sc, q, bm = _setup(2)
    p, ch = sc.params, at.channels(sc, q)
    v = receivers.ul_combiners(p, ch, bm.W.sum(axis=0), 0)
    m = at.evaluate(sc, q, at.Beams(bm.W, v[:, :, None] * v[:, None, :].conj(), bm.R, bm.U), 0)
    B_clean, _ = receivers.ul_interference_covariances(p, ch, bm.W.sum(axis=0), 0)
    for k in range(p.K):
        Sk = p.ue_power_w * np.outer(ch.h[k], ch.h[k].conj())
        assert m.sinr_ul_clean[k] == pytest.approx(scipy.linalg.eigh(Sk, B_clean[k], eigvals_only=True)[-1], rel=1e-6)


def test_ul_combiner_psi1_beats_random_and_endpoint_combiners():
    sc, q, bm = _setup(3)
    p, ch = sc.params, at.channels(sc, q)
    S = bm.W.sum(axis=0) + bm.R.sum(axis=0)
    prob = SlotProblem(p, ch, 1)
    w1, w2 = p.rate_weights(1)[1:]

    def rates(v):
        x = at.Beams(bm.W, v[:, :, None] * v[:, None, :].conj(), bm.R, bm.U)
        m = at.evaluate(sc, q, x, 1)
        return w1 * np.log2(1 + m.sinr_ul_echo) + w2 * np.log2(1 + m.sinr_ul_clean)

    best = rates(receivers.ul_combiners(p, ch, S, 1, qos="clean"))
    B_clean, B_echo = receivers.ul_interference_covariances(p, ch, S, 1)
    for cand in (receivers.mvdr(B_clean, ch.h), receivers.mvdr(B_echo, ch.h)):
        assert np.all(best >= rates(cand) - 1e-9)
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.normal(size=(p.K, p.Q)) + 1j * rng.normal(size=(p.K, p.Q))
        assert np.all(best >= rates(v) - 1e-9)


@pytest.mark.parametrize("dark", [False, True])
def test_echo_factor_reproduces_the_echo_covariance(dark):
    """F F^H = sum_j G_j S G_j^H, also with a sensing direction carrying no power (a zero column)."""
    sc, q, bm = _setup(4)
    p, ch = sc.params, at.channels(sc, q)
    S = bm.W.sum(axis=0) + bm.R.sum(axis=0)
    if dark:
        P = np.eye(p.Q) - np.outer(ch.b[0], ch.b[0].conj()) / np.vdot(ch.b[0], ch.b[0]).real
        S = P @ S @ P
    F = receivers.echo_factor(ch, S)
    E = receivers.echo_covariance(ch, S)
    assert F.shape == (p.Q, p.J)
    np.testing.assert_allclose(F @ F.conj().T, E, rtol=0, atol=1e-12 * np.abs(E).max())
    if dark:
        assert np.linalg.norm(F[:, 0]) <= 1e-6 * np.linalg.norm(F)  # sqrt of a rounding residue


def test_pareto_basis_carries_every_combiner_of_the_front():
    """v(lam) ~ (B_clean + lam E)^{-1} h_k from the J + 1 directions equals the direct solve, for every lam."""
    sc, q, bm = _setup(5)
    p, ch = sc.params, at.channels(sc, q)
    S = bm.W.sum(axis=0) + bm.R.sum(axis=0)
    B_clean, B_echo = receivers.ul_interference_covariances(p, ch, S, 1)
    F = receivers.echo_factor(ch, S)
    L, e, mu, c, h_perp = receivers._pareto_basis(B_clean, F, ch.h)
    assert mu.shape == (p.K, p.J + 1) and np.all(mu[:, -1] == 1.0) and np.all(mu >= 1.0)
    for k in range(p.K):
        np.testing.assert_allclose(e[k].conj().T @ e[k], np.eye(p.J), atol=1e-12)  # orthonormal
        assert np.abs(e[k].conj().T @ h_perp[k]).max() <= 1e-9 * np.linalg.norm(h_perp[k])  # off their span
        for lam in (0.0, 0.01, 0.5, 1.0):
            direct = np.linalg.solve(B_clean[k] + lam * (B_echo[k] - B_clean[k]), ch.h[k])
            d = 1.0 / (1.0 + lam * (mu[k, :-1] - 1.0))
            v = np.linalg.solve(L[k].conj().T, e[k] @ (d * c[k]) + h_perp[k])
            # the echo is up to 1e8 times the UL signal, so v is ill-conditioned: the two agree to ~1e-6
            # and their SINRs (the echo term as sum_j |F_j^H v|^2, not v^H B_echo v, which cancels)
            # to ~1e-8 (against a 50-digit solve: 1.6e-8 for this basis, 3.1e-8 for the direct solve)
            for echo in (False, True):
                def sinr(x):
                    den = np.vdot(x, B_clean[k] @ x).real + (np.sum(np.abs(F.conj().T @ x) ** 2) if echo else 0.0)
                    return np.abs(np.vdot(x, ch.h[k])) ** 2 / den

                assert sinr(v) == pytest.approx(sinr(direct), rel=1e-7)
            np.testing.assert_allclose(v, direct, rtol=1e-5, atol=1e-5 * np.abs(direct).max())
