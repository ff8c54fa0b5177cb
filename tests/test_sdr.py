import numpy as np
import pytest

from aisac_teach.beamforming import sdr
from conftest import random_psd


def test_rank_one_ratio():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 5)) + 1j * rng.normal(size=(3, 5))
    np.testing.assert_allclose(sdr.rank_one_ratio(x[:, :, None] * x[:, None, :].conj()), 1.0)
    np.testing.assert_allclose(sdr.rank_one_ratio(np.eye(4)[None]), 0.25)
    assert sdr.rank_one_ratio(np.zeros((1, 3, 3)))[0] == 1.0


def test_matched_vector_keeps_signal_and_is_dominated_by_W():
    rng = np.random.default_rng(1)
    W = random_psd(rng, 4, 6)
    h = rng.normal(size=(4, 6)) + 1j * rng.normal(size=(4, 6))
    w = sdr.matched_vector(W, h)
    for k in range(4):
        assert abs(h[k].conj() @ w[k]) ** 2 == pytest.approx(np.real(h[k].conj() @ W[k] @ h[k]), rel=1e-10)
        gap = np.linalg.eigvalsh(W[k] - np.outer(w[k], w[k].conj()))
        assert gap.min() >= -1e-9 * np.abs(W[k]).max()  # w w^H <= W: no other term can grow


def test_gaussian_randomization_has_the_right_covariance():
    rng = np.random.default_rng(2)
    M = random_psd(rng, 1, 3)[0]
    x = sdr.gaussian_randomization(M[None], 40000, rng)[:, 0]
    emp = np.einsum("sa,sb->ab", x, x.conj()) / x.shape[0]
    np.testing.assert_allclose(emp, M, atol=0.05 * np.abs(M).max())


def test_psd_project_and_principal_vector():
    A = np.diag([3.0, -1.0, 0.5]).astype(complex)[None]
    P = sdr.psd_project(A)
    np.testing.assert_allclose(np.linalg.eigvalsh(P[0]), [0.0, 0.5, 3.0], atol=1e-12)
    v = sdr.principal_vector(P)
    np.testing.assert_allclose(np.abs(v[0]), [np.sqrt(3), 0, 0], atol=1e-12)
