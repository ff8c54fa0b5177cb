"""The compiled inner loops of the dual search (``dual_jit``) against the numpy statement of the method (``dual``)."""

import numpy as np
import pytest

from aisac_teach.beamforming import dual, dual_jit

from test_dual import SLOTS, problem


def _gram_cases():
    """(G, gamma_th) pairs: the ULA's real Gram matrices, their complex originals, and a random K = 7 channel."""
    out = []
    for s in SLOTS[:4]:
        prob = problem(*s)[2]
        out.append((dual._gram(prob), prob.gamma_dl))
        out.append((prob.hd.conj() @ prob.hd.T, prob.gamma_dl))
    rng = np.random.default_rng(3)
    H = rng.normal(size=(7, 12)) + 1j * rng.normal(size=(7, 12))
    out.append((H.conj() @ H.T, 0.5))
    return out


@pytest.fixture(scope="module")
def cases():
    return _gram_cases()


def test_sinr_terms_equal_numpys_for_real_and_complex_gram_matrices(cases):
    """The Cholesky-based inverse of I + N and every term built from it: those of ``dual._sinr_terms``."""
    rng = np.random.default_rng(0)
    for G, gm in cases:
        K = G.shape[0]
        for lam in rng.dirichlet(np.ones(K), size=4):
            Ni, u, one_u, f, c = dual._sinr_terms(G, lam, gm)
            Nj, uj, ouj, fj, cj = dual_jit.sinr_terms(np.ascontiguousarray(G), lam, np.full(K, np.log(gm)))
            np.testing.assert_allclose(Nj, Ni, rtol=1e-10, atol=1e-11)
            # u = 1 - one_u cancels where a UE's SINR is low: absolute rounding of one_u
            np.testing.assert_allclose(uj, u, rtol=1e-10, atol=1e-11)
            np.testing.assert_allclose(ouj, one_u, rtol=1e-10)
            assert fj == pytest.approx(f, rel=1e-9)
            np.testing.assert_allclose(cj, c, rtol=1e-8, atol=1e-9)


def test_derivatives_equal_numpys(cases):
    rng = np.random.default_rng(1)
    for G, gm in cases:
        K = G.shape[0]
        T = rng.normal(scale=2.0, size=(3, K))
        z = rng.uniform(0.1, 2.0, size=(3, K))
        f, c, gf, Jc, H = dual._lagrangian_derivs(G, T, z, gm)
        for b in range(3):
            fj, cj, gfj, Jcj, Hj = dual_jit.derivatives(np.ascontiguousarray(G), T[b], z[b], np.full(K, np.log(gm)))
            assert fj == pytest.approx(f[b], rel=1e-9)
            scale = np.abs(H[b]).max()
            # the derivatives carry the inverse's rounding (differences of nearly equal terms)
            np.testing.assert_allclose(gfj, gf[b], rtol=1e-7, atol=1e-9 * np.abs(gf[b]).max())
            np.testing.assert_allclose(Jcj, Jc[b], rtol=1e-7, atol=1e-9 * np.abs(Jc[b]).max())
            np.testing.assert_allclose(Hj, H[b], rtol=1e-7, atol=1e-9 * scale)


def test_repair_and_interior_point_end_where_numpys_do(cases):
    """Same starts, same algorithm: the same repaired points and the same KKT points (to rounding)."""
    for G, gm in cases:
        K = G.shape[0]
        log_gm = np.full(K, np.log(gm))
        T0 = np.random.default_rng(2).normal(scale=6.0, size=(200, K))
        Tn, fn, cn = dual._repair(G, T0, gm, keep_best=96)
        Tj, fj, cj = dual_jit.repair(G, T0, log_gm, keep_best=96)
        assert np.array_equal(np.all(cn > 0, axis=1), np.all(cj > 0, axis=1))
        np.testing.assert_allclose(dual._softmax(Tj), dual._softmax(Tn), rtol=1e-5, atol=1e-9)
        S = Tn[np.all(cn > 0, axis=1)][:24]
        assert len(S) >= 3
        Ta, _ = dual._interior_point(G, S, gm)
        Tb, _ = dual_jit.interior_point(G, S, log_gm)
        _, _, _, fa, ca = dual._sinr_terms(G, dual._softmax(Ta), gm)
        _, _, _, fb, cb = dual._sinr_terms(G, dual._softmax(Tb), gm)
        assert np.all(cb > 0)  # strictly feasible (12b), as the starts
        assert fb.max() == pytest.approx(fa.max(), rel=1e-9)
        np.testing.assert_allclose(fb, fa, rtol=1e-6)


def test_keywords_and_defaults_reach_the_kernel(cases):
    """The Python wrappers pass every option through: no pruning keeps every start moving, 0 iterations none."""
    G, gm = cases[0]
    K = G.shape[0]
    log_gm = np.full(K, np.log(gm))
    T, f, c = dual_jit.repair(G, np.random.default_rng(4).normal(scale=6.0, size=(60, K)), log_gm)
    S = T[np.all(c > 0, axis=1)][:8]
    same, it0 = dual_jit.interior_point(G, S, log_gm, max_iter=0)
    assert it0 == 0 and np.array_equal(same, S)
    T_all, _ = dual_jit.interior_point(G, S, log_gm, prune_at=10**9)
    for i in range(len(S)):
        T_one, _ = dual_jit.interior_point(G, S[i:i + 1], log_gm, prune_at=10**9)
        np.testing.assert_array_equal(T_all[i], T_one[0])
