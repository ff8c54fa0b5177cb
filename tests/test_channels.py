import dataclasses

import numpy as np
import pytest

import aisac_teach as at


def test_steering_vector_eq2():
    a = at.steering_vector(np.pi / 3, 4)  # cos = 1/2
    np.testing.assert_allclose(a, np.exp(-1j * np.pi * 0.5 * np.arange(4)))
    assert at.steering_vector(np.zeros(5), 3).shape == (5, 3)


def test_hand_computed_single_antenna_channel():
    p = at.SystemParams.paper(K=1, Q=1, altitude_m=100.0, sensing_locations=((400.0, 500.0),))
    sc = at.Scenario(p, [[300.0, 500.0]])
    ch = at.channels(sc, (300.0, 500.0))  # UAV right above the UE: d = H_c
    np.testing.assert_allclose(ch.h, [[np.sqrt(1e-4) / 100.0]])
    assert ch.theta_ue[0] == pytest.approx(0.0)
    d = np.hypot(100.0, 100.0)
    assert ch.d_sens_m[0] == pytest.approx(d)
    assert ch.alpha[0] == pytest.approx(1.0 / (2 * d))
    phase = np.exp(-2j * np.pi * p.carrier_hz * 2 * d / at.channels.__globals__["SPEED_OF_LIGHT_MPS"])
    np.testing.assert_allclose(ch.G[0, 0, 0], ch.alpha[0] * phase, rtol=1e-9)


def test_same_horizontal_distance_same_steering(params):
    # Two UEs on a circle around the UAV: a vertical array cannot tell them apart.
    q = np.array([500.0, 500.0])
    ue = q + 200.0 * np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 5, 6)])
    sc = at.Scenario(params, ue)
    ch = at.channels(sc, q)
    for k in range(1, 6):
        np.testing.assert_allclose(ch.h[k], ch.h[0], atol=1e-15)


def test_sensing_channel_is_rank_one_and_phase_only_depends_on_fc(scenario):
    q = scenario.position_of(4, 9)
    ch = at.channels(scenario, q)
    assert ch.G.shape == (3, 12, 12) and ch.h.shape == (6, 12)
    for j in range(3):
        s = np.linalg.svd(ch.G[j], compute_uv=False)
        assert s[0] == pytest.approx(ch.alpha[j] * 12)
        assert s[1] < 1e-12 * s[0]
    other = at.channels(at.Scenario(dataclasses.replace(scenario.params, carrier_hz=5e9), scenario.ue_positions), q)
    np.testing.assert_allclose(np.abs(other.G), np.abs(ch.G), rtol=1e-12)
    np.testing.assert_allclose(other.h, ch.h)


def test_channels_reject_bad_position(scenario):
    with pytest.raises(ValueError, match="q must be"):
        at.channels(scenario, (1.0, 2.0, 3.0))
