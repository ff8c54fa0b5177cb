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
