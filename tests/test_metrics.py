import dataclasses

import numpy as np
import pytest

import aisac_teach as at
from conftest import random_beams, random_psd


def reference_metrics(p, sc, q, W, V, R, U, psi):
    """Eqs. (4), (5), (7) in the trace forms of P2, written with explicit loops."""
    K, J = p.K, p.J
    beta0 = 10 ** (p.beta0_db / 10)
    noise = 10 ** ((p.noise_dbm - 30) / 10)
    pk = 10 ** ((p.ue_power_dbm - 30) / 10)
    gp = 10 ** (p.processing_gain_db / 10)
    H = p.altitude_m
    n = np.arange(p.Q)

    def steer(pos):
        d = np.sqrt(H**2 + np.sum((np.asarray(q) - pos) ** 2))
        return np.exp(-1j * np.pi * (H / d) * n), d

    h = []
    for k in range(K):
        a, d = steer(sc.ue_positions[k])
        h.append(np.sqrt(beta0 / d**2) * a)
    G = []
    for j in range(J):
        b, d = steer(sc.sensing_positions[j])
        G.append(p.rcs / (2 * d) * np.outer(b, b.conj()) * np.exp(-2j * np.pi * p.carrier_hz * 2 * d / 299792458.0))
    Hm = [np.outer(x, x.conj()) for x in h]
    dl, ule, ulc = [], [], []
    S = sum(W) + psi * sum(R)
    for k in range(K):
        interf = sum(np.trace(Hm[k] @ W[i]).real for i in range(K) if i != k)
        interf += psi * sum(np.trace(Hm[k] @ R[j]).real for j in range(J))
        dl.append(np.trace(Hm[k] @ W[k]).real / (interf + noise))
        ui = sum(pk * np.trace(Hm[i] @ V[k]).real for i in range(K) if i != k) + noise * np.trace(V[k]).real
        sig = pk * np.trace(Hm[k] @ V[k]).real
        ulc.append(sig / ui)
        echo = sum(np.trace(G[j].conj().T @ V[k] @ G[j] @ S).real for j in range(J)) if psi else 0.0
        ule.append(sig / (ui + echo))
    sens = []
    for j in range(J):
        phi = [np.trace(U[j] @ G[i] @ (psi * R[i] + sum(W)) @ G[i].conj().T).real for i in range(J)]
        sens.append(gp * phi[j] / (sum(phi) - phi[j] + noise * np.trace(U[j]).real))
    tdl = p.dl_fraction * p.tau_s
    tul1 = p.echo_fraction * (p.tau_s - tdl) if psi else 0.0
    tul2 = p.tau_s - tdl - tul1
    half = p.tau_s / 2
    thr = sum(
        tdl / half * np.log2(1 + dl[k]) + tul1 / half * np.log2(1 + ule[k]) + tul2 / half * np.log2(1 + ulc[k])
        for k in range(K)
    )
    return np.array(dl), np.array(ule), np.array(ulc), np.array(sens), thr


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("psi", [0, 1])
def test_evaluate_matches_independent_loops(seed, psi):
    rng = np.random.default_rng(seed)
    p = at.SystemParams.paper(
        K=int(rng.integers(1, 5)),
        Q=int(rng.integers(1, 9)),
        altitude_m=float(rng.uniform(50, 400)),
        processing_gain_db=float(rng.uniform(0, 20)),
        dl_fraction=float(rng.uniform(0.2, 0.8)),
        echo_fraction=float(rng.uniform(0, 1)),
        rcs=float(rng.uniform(0.1, 3)),
        sensing_locations=tuple(map(tuple, rng.uniform(0, 1000, size=(int(rng.integers(1, 4)), 2)))),
    )
    sc = at.Scenario(p, rng.uniform(0, 1000, size=(p.K, 2)))
    q = rng.uniform(0, 1000, size=2)
    bm = random_beams(rng, p)
    m = at.evaluate(sc, q, bm, psi)
    dl, ule, ulc, sens, thr = reference_metrics(p, sc, q, bm.W, bm.V, bm.R, bm.U, psi)
    np.testing.assert_allclose(m.sinr_dl, dl, rtol=1e-8)
    np.testing.assert_allclose(m.sinr_ul_echo, ule, rtol=1e-8)
    np.testing.assert_allclose(m.sinr_ul_clean, ulc, rtol=1e-8)
    np.testing.assert_allclose(m.sinr_sens, sens, rtol=1e-8)
    assert m.throughput == pytest.approx(thr, rel=1e-8)


def one_user(Q=1, **kw):
    p = at.SystemParams.paper(K=1, Q=Q, altitude_m=100.0, sensing_locations=((500.0, 500.0),), **kw)
    return p, at.Scenario(p, [[300.0, 500.0]])


def test_hand_computed_q1_k1():
    p, sc = one_user()
    q = (300.0, 500.0)  # d_k = 100 m, d_j = sqrt(100^2 + 200^2)
    P = 2.0
    bm = at.Beams.from_vectors([[np.sqrt(P)]], [[1.0]], [[0.0]], [[1.0]])
    m = at.evaluate(sc, q, bm, psi=0)
    g = 1e-4 / 100.0**2
    assert m.sinr_dl[0] == pytest.approx(P * g / 1e-14)
    assert m.sinr_ul_clean[0] == pytest.approx(p.ue_power_w * g / 1e-14)
    assert m.sinr_ul_echo[0] == m.sinr_ul_clean[0]
    assert m.throughput == pytest.approx(np.log2(1 + P * g / 1e-14) + np.log2(1 + p.ue_power_w * g / 1e-14))
    assert m.power_w == pytest.approx(P)
    # psi = 1: the echo of the DL power P lands in the UL: |alpha|^2 P
    m1 = at.evaluate(sc, q, bm, psi=1)
    alpha = 1.0 / (2 * np.hypot(100.0, 200.0))
    assert m1.sinr_ul_echo[0] == pytest.approx(p.ue_power_w * g / (alpha**2 * P + 1e-14))
    assert m1.sinr_sens[0] == pytest.approx(10.0 * alpha**2 * P / 1e-14)  # G_p = 10 dB, no clutter with J = 1
    assert m1.throughput == pytest.approx(
        np.log2(1 + m1.sinr_dl[0]) + 0.5 * np.log2(1 + m1.sinr_ul_echo[0]) + 0.5 * np.log2(1 + m1.sinr_ul_clean[0])
    )


def test_beam_aimed_at_user_gets_full_array_gain():
    p, sc = one_user(Q=8)
    q = (500.0, 900.0)
    ch = at.channels(sc, q)
    h = ch.h[0]
    w = np.sqrt(p.pmax_w) * h / np.linalg.norm(h)
    bm = at.Beams.from_vectors([w], [h / np.linalg.norm(h)], [np.zeros(8)], [ch.b[0] / np.sqrt(8)])
    m = at.evaluate(sc, q, bm, psi=0)
    assert m.sinr_dl[0] == pytest.approx(p.pmax_w * np.linalg.norm(h) ** 2 / p.noise_w)
    d2 = 100.0**2 + 200.0**2 + 400.0**2
    assert np.linalg.norm(h) ** 2 == pytest.approx(8 * 1e-4 / d2)
    assert m.sinr_ul_clean[0] == pytest.approx(p.ue_power_w * np.linalg.norm(h) ** 2 / p.noise_w)


def test_invariances(scenario):
    rng = np.random.default_rng(11)
    p = scenario.params
    q = scenario.position_of(6, 12)
    w = rng.normal(size=(p.K, p.Q)) + 1j * rng.normal(size=(p.K, p.Q))
    w *= np.sqrt(p.pmax_w / np.sum(np.abs(w) ** 2) / 2)
    r = (rng.normal(size=(p.J, p.Q)) + 1j * rng.normal(size=(p.J, p.Q))) * 0.1
    v = rng.normal(size=(p.K, p.Q)) + 1j * rng.normal(size=(p.K, p.Q))
    u = rng.normal(size=(p.J, p.Q)) + 1j * rng.normal(size=(p.J, p.Q))
    base = at.evaluate(scenario, q, at.Beams.from_vectors(w, v / np.linalg.norm(v, axis=1, keepdims=True), r, u), 1)
    phases = np.exp(1j * rng.uniform(0, 2 * np.pi, size=(p.K, 1)))
    scaled = at.evaluate(scenario, q, at.Beams.from_vectors(w * phases, 3.7 * v, r * np.exp(0.4j), 0.2 * u), 1)
    for name in ("sinr_dl", "sinr_ul_echo", "sinr_ul_clean", "sinr_sens"):
        np.testing.assert_allclose(getattr(scaled, name), getattr(base, name), rtol=1e-10)
    assert scaled.throughput == pytest.approx(base.throughput, rel=1e-12)


def test_echo_and_sensing_beams_only_with_psi1(scenario):
    rng = np.random.default_rng(5)
    p = scenario.params
    q = scenario.position_of(10, 10)
    bm = random_beams(rng, p)
    m0, m1 = at.evaluate(scenario, q, bm, 0), at.evaluate(scenario, q, bm, 1)
    np.testing.assert_array_equal(m0.sinr_ul_echo, m0.sinr_ul_clean)
    assert np.all(m1.sinr_ul_echo < m1.sinr_ul_clean)
    np.testing.assert_allclose(m1.sinr_ul_clean, m0.sinr_ul_clean)
    assert np.all(m1.sinr_dl < m0.sinr_dl)  # R_j interferes with the DL only when transmitted
    trR = np.trace(bm.R, axis1=1, axis2=2).real.sum()
    assert m1.power_w == pytest.approx(m0.power_w + trR)
    # psi = 0: t^UL,1 = 0, so the echo-overlapped SINR has no weight
    w = p.rate_weights(0)
    np.testing.assert_allclose(m0.rate_ul, w[2] * np.log2(1 + m0.sinr_ul_clean))
    assert w[1] == 0.0


def test_feasibility_and_violation_messages(scenario):
    rng = np.random.default_rng(2)
    p = scenario.params
    q = scenario.position_of(10, 10)
    too_much = random_beams(rng, p, power_w=2 * p.pmax_w)
    m = at.evaluate(scenario, q, too_much, 0)
    assert not m.feasible and any(v.startswith("(P1d)") for v in m.violations)
    with pytest.raises(at.InfeasibleError, match="P1d") as err:
        m.raise_if_infeasible()
    assert isinstance(err.value, ValueError)
    zero = at.Beams.from_vectors(np.zeros((p.K, p.Q)), np.eye(p.Q)[: p.K], np.zeros((p.J, p.Q)), np.eye(p.Q)[: p.J])
    m = at.evaluate(scenario, q, zero, 1)
    assert sum(v.startswith("(P1b)") for v in m.violations) == p.K
    assert sum(v.startswith("(P1a)") for v in m.violations) == p.J
    assert m.throughput >= 0


def test_ul_qos_reading_selects_the_constrained_sinr(scenario):
    """With psi = 1, 'echo' constrains the echo-overlapped UL SINR, 'clean' only the echo-free one."""
    rng = np.random.default_rng(8)
    q = scenario.position_of(10, 10)
    bm = random_beams(rng, scenario.params)
    m = at.evaluate(scenario, q, bm, 1)
    # a threshold between the two: met by every echo-free SINR, missed by the echo-overlapped ones
    th_db = float(10 * np.log10(np.sqrt(m.sinr_ul_echo.max() * m.sinr_ul_clean.min())))
    assert m.sinr_ul_echo.max() < m.sinr_ul_clean.min()
    for reading, ul_fails in (("echo", True), ("clean", False)):
        p = dataclasses.replace(scenario.params, ul_qos=reading, sinr_ul_min_db=th_db)
        mr = at.evaluate(at.Scenario(p, scenario.ue_positions), q, bm, 1)
        assert any(v.startswith("(P1c)") for v in mr.violations) == ul_fails
        # with psi = 0 both readings constrain the echo-free SINR
        m0 = at.evaluate(at.Scenario(p, scenario.ue_positions), q, bm, 0)
        assert not any(v.startswith("(P1c)") for v in m0.violations)


def test_beams_validation():
    with pytest.raises(ValueError, match="W must have shape"):
        at.Beams(W=np.zeros((2, 3)), V=np.zeros((2, 3, 3)), R=np.zeros((1, 3, 3)), U=np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="V must have Q"):
        at.Beams(W=np.zeros((2, 3, 3)), V=np.zeros((2, 4, 4)), R=np.zeros((1, 3, 3)), U=np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="Hermitian"):
        at.Beams(W=np.triu(np.ones((1, 3, 3))), V=np.zeros((1, 3, 3)), R=np.zeros((1, 3, 3)), U=np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="U must hold"):
        at.Beams(W=np.zeros((2, 3, 3)), V=np.zeros((2, 3, 3)), R=np.zeros((1, 3, 3)), U=np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="psi"):
        p = at.SystemParams.paper()
        sc = at.Scenario.paper(params=p)
        rng = np.random.default_rng(0)
        at.evaluate(sc, (500, 500), random_beams(rng, p), 2)
    with pytest.raises(ValueError, match="scenario needs"):
        at.evaluate(sc, (500, 500), at.Beams.from_vectors(np.ones((2, 12)), np.ones((2, 12)), np.ones((3, 12)), np.ones((3, 12))), 0)


def test_evaluate_never_returns_a_nan_sinr():
    rng = np.random.default_rng(0)
    K, Q, J = 2, 3, 1
    sc = at.Scenario(at.SystemParams.paper(K=K, Q=Q, sensing_locations=((375.0, 175.0),)), np.array([[100.0, 500.0], [800.0, 600.0]]))
    w = 0.3 * (rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q)))
    v = rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q))
    r = 0.3 * (rng.normal(size=(J, Q)) + 1j * rng.normal(size=(J, Q)))
    m = at.evaluate(sc, (500.0, 500.0), at.Beams.from_vectors(w, v, r, np.zeros((J, Q))), 0)
    assert not np.any(np.isnan(m.sinr_sens))
    np.testing.assert_array_equal(m.sinr_sens, 0.0)  # a psi = 0 slot with no sensing combiner senses nothing
    with pytest.raises(ValueError, match="sinr_sens"):  # with psi = 1, (P1a) needs the combiner: said, not NaN
        at.evaluate(sc, (500.0, 500.0), at.Beams.from_vectors(w, v, r, np.zeros((J, Q))), 1)
