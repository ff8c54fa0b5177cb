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


def test_radar_reflection_coefficient_hand_computed():
    """sensing_model="radar": alpha = sqrt(sigma) lambda / ((4 pi)^(3/2) d^2), lambda = c / f_c (eq. (7) read as the radar equation)."""
    p = at.SystemParams.paper(K=1, Q=1, altitude_m=100.0, sensing_locations=((400.0, 500.0),),
                              sensing_model="radar", rcs=4.0, carrier_hz=3.0e9)
    sc = at.Scenario(p, [[300.0, 500.0]])
    ch = at.channels(sc, (300.0, 500.0))
    d2 = 100.0**2 + 100.0**2
    lam = 299_792_458.0 / 3.0e9  # 0.0999... m
    assert ch.alpha[0] == pytest.approx(2.0 * lam / ((4 * np.pi) ** 1.5 * d2), rel=1e-12)
    # received echo power P |alpha|^2 equals the radar equation P lambda^2 sigma / ((4 pi)^3 d^4)
    assert ch.alpha[0] ** 2 == pytest.approx(lam**2 * 4.0 / ((4 * np.pi) ** 3 * d2**2), rel=1e-12)
    # same round-trip phase as the printed model
    paper = at.channels(at.Scenario(dataclasses.replace(p, sensing_model="paper"), [[300.0, 500.0]]), (300.0, 500.0))
    np.testing.assert_allclose(ch.G / ch.alpha[:, None, None], paper.G / paper.alpha[:, None, None], rtol=1e-12)
    np.testing.assert_allclose(ch.h, paper.h)  # UE channels do not depend on the sensing model


def test_radar_echo_far_below_the_printed_one_and_falls_as_d_squared(scenario):
    radar = at.Scenario(dataclasses.replace(scenario.params, sensing_model="radar"), scenario.ue_positions)
    a1 = at.channels(radar, (25.0, 525.0)).alpha
    a0 = at.channels(scenario, (25.0, 525.0)).alpha
    # at 2.4 GHz, d ~ 400-800 m: the radar amplitude is 60-70 dB below sigma / (2 d)
    assert np.all(20 * np.log10(a0 / a1) > 55.0)
    ch_near, ch_far = at.channels(radar, (375.0, 175.0)), at.channels(radar, (975.0, 975.0))
    ratio = ch_far.alpha / ch_near.alpha
    np.testing.assert_allclose(ratio, (ch_near.d_sens_m / ch_far.d_sens_m) ** 2, rtol=1e-12)


def test_reflection_coefficient_rejects_unknown_model(params):
    with pytest.raises(ValueError, match="sensing_model"):
        at.SystemParams.paper(sensing_model="lidar")
