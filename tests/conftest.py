import numpy as np
import pytest

import aisac_teach as at


@pytest.fixture
def params():
    return at.SystemParams.paper()


@pytest.fixture
def scenario(params):
    return at.Scenario.paper(seed=3, params=params)


def random_psd(rng, n, Q, rank=None):
    """n random Hermitian PSD matrices of size Q (full rank unless ``rank``)."""
    r = Q if rank is None else rank
    X = rng.normal(size=(n, Q, r)) + 1j * rng.normal(size=(n, Q, r))
    return X @ X.conj().transpose(0, 2, 1)


def random_beams(rng, p, power_w=None):
    W = random_psd(rng, p.K, p.Q)
    R = random_psd(rng, p.J, p.Q)
    power_w = p.pmax_w if power_w is None else power_w
    scale = power_w / (np.trace(W, axis1=1, axis2=2).real.sum() + np.trace(R, axis1=1, axis2=2).real.sum())
    V = random_psd(rng, p.K, p.Q)
    V /= np.trace(V, axis1=1, axis2=2).real[:, None, None]
    U = random_psd(rng, p.J, p.Q)
    U /= np.trace(U, axis1=1, axis2=2).real[:, None, None]
    return at.Beams(W=W * scale, V=V, R=R * scale, U=U)
