"""Sensing that costs something (issue 11, items 1-2): the radar sensing channel, (P1a) as a
constraint of both beamforming methods, certified vs not-found infeasibility, no negative SINR."""

import dataclasses

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import SlotProblem


def _scenario(**changes):
    return at.Scenario.paper(params=at.SystemParams.paper(**changes))


def _nulling_beams(sc, q, rng):
    """Full-power DL beams exactly orthogonal to every sensing direction (no echo, no sensing signal)."""
    p, ch = sc.params, at.channels(sc, q)
    B = ch.b.T
    P = np.eye(p.Q) - B @ np.linalg.pinv(B)
    w = (P @ (rng.normal(size=(p.Q, p.K)) + 1j * rng.normal(size=(p.Q, p.K)))).T
    w *= np.sqrt(p.pmax_w / np.sum(np.abs(w) ** 2))
    v = ch.h / np.linalg.norm(ch.h, axis=1, keepdims=True)
    u = ch.b / np.linalg.norm(ch.b, axis=1, keepdims=True)
    return at.Beams.from_vectors(w, v, np.zeros((p.J, p.Q)), u)


def _undersensed(sc, q, beams):
    """Do these DL beams (R = 0) miss (P1a) even with the best (MVDR) sensing combiners?"""
    from aisac_teach.beamforming.receivers import sensing_combiners

    p = sc.params
    R0 = np.zeros((p.J, p.Q, p.Q))
    u = sensing_combiners(p, at.channels(sc, q), beams.W.sum(axis=0), R0, 1)
    m = at.evaluate(sc, q, at.Beams(W=beams.W, V=beams.V, R=R0, U=u[:, :, None] * u[:, None, :].conj()), 1)
    return bool(np.any(m.sinr_sens < p.sinr_sens_min * (1 - 1e-6)))


@pytest.mark.parametrize("model", ["paper", "radar"])
def test_no_sinr_is_negative_when_beams_null_the_sensing_directions(model):
    """evaluate gave ~-1e-6 here: rounding in a product of covariances.  Every power is now a squared norm."""
    sc = _scenario(altitude_m=300.0, ul_qos="echo", sensing_model=model)
    rng = np.random.default_rng(1)
    for cell in [(10, 10), (3, 17), (18, 2)]:
        q = sc.position_of(*cell)
        m = at.evaluate(sc, q, _nulling_beams(sc, q, rng), 1)
        for name in ("sinr_dl", "sinr_ul_echo", "sinr_ul_clean", "sinr_sens"):
            assert np.all(getattr(m, name) >= 0.0), name
        # the nulled sensing SINRs are at the rounding floor, far below the threshold: (P1a) reported
        assert np.all(m.sinr_sens < 1e-3) and any(v.startswith("(P1a)") for v in m.violations)


def test_evaluate_matches_the_trace_forms_on_random_covariances():
    """The factored powers equal tr(...) computed naively where nothing cancels."""
    from conftest import random_beams

    sc = _scenario(sensing_model="radar")
    rng = np.random.default_rng(4)
    q = sc.position_of(7, 12)
    bm = random_beams(rng, sc.params)
    ch = at.channels(sc, q)
    m = at.evaluate(sc, q, bm, 1)
    T = bm.W.sum(0)[None] + bm.R
    phi = np.einsum("jab,ibc,icd,iad->ji", bm.U, ch.G, T, ch.G.conj()).real
    sens = sc.params.processing_gain * np.diag(phi) / (phi.sum(1) - np.diag(phi) + sc.params.noise_w)
    np.testing.assert_allclose(m.sinr_sens, sens, rtol=1e-9)
    S = bm.W.sum(0) + bm.R.sum(0)
    echo = np.einsum("jpq,kpr,jrs,sq->k", ch.G.conj(), bm.V, ch.G, S).real
    hVh = np.einsum("iq,kqp,ip->ki", ch.h.conj(), bm.V, ch.h).real
    pk = sc.params.ue_power_w
    den = pk * (hVh.sum(1) - np.diag(hVh)) + sc.params.noise_w + echo
    np.testing.assert_allclose(m.sinr_ul_echo, pk * np.diag(hVh) / den, rtol=1e-9)


def test_non_psd_covariance_is_rejected_naming_the_field():
    p = at.SystemParams.paper()
    bad = np.zeros((p.J, p.Q, p.Q))
    bad[0, 0, 0] = -1.0
    ok = np.tile(np.eye(p.Q), (p.K, 1, 1))
    with pytest.raises(ValueError, match="R must be positive semidefinite"):
        at.Beams(W=ok, V=ok, R=bad, U=np.tile(np.eye(p.Q), (p.J, 1, 1)))


@pytest.fixture(scope="module")
def radar():
    return _scenario(sensing_model="radar")


@pytest.mark.parametrize("cell", [(0, 10), (19, 19), (5, 7)])
def test_fast_meets_binding_sensing_qos_under_radar(radar, cell):
    """Cells where the DL-optimal beams (R = 0) miss (P1a): fast steers power to the sensing
    directions until the constraint holds, as re-checked by evaluate, and it binds."""
    q = radar.position_of(*cell)
    prob = SlotProblem.at(radar, q, 1)
    res = at.optimize_beamforming(radar, q, 1, "fast")
    m = at.evaluate(radar, q, res.beams, 1)
    assert m.feasible and res.feasible
    thr = radar.params.sinr_sens_min
    assert np.all(m.sinr_sens >= thr * (1 - 1e-6))
    assert np.min(m.sinr_sens) <= thr * 1.05  # (P1a) binds: it costs throughput
    # psi = 1 costs more than the time split: the psi = 0 beams, re-evaluated with psi = 1, miss (P1a)
    r0 = at.optimize_beamforming(radar, q, 0, "fast")
    assert _undersensed(radar, q, r0.beams)
    assert res.throughput < r0.throughput
    del prob


def test_certified_infeasibility_from_the_sensing_bound():
    """Radar with a 1000 x smaller RCS: no beams reach 3 dB at the far cells; the error says it is proven."""
    sc = _scenario(sensing_model="radar", rcs=1e-3)
    q = sc.position_of(19, 19)
    with pytest.raises(at.InfeasibleError) as err:
        at.optimize_beamforming(sc, q, 1, "fast")
    assert err.value.certified is True
    assert "certified" in str(err.value) and "(P1a)" in str(err.value)
    # psi = 0 does not need sensing: the same cell is feasible
    assert at.optimize_beamforming(sc, q, 0, "fast").feasible


def test_certified_infeasibility_from_the_dl_power():
    sc = _scenario(pmax_dbm=-70.0)
    with pytest.raises(at.InfeasibleError) as err:
        at.optimize_beamforming(sc, sc.position_of(10, 10), 0, "fast")
    assert err.value.certified is True and "P_max" in err.value.certificate


def test_infeasible_error_wording():
    e = at.InfeasibleError(["(P1a) x"], certified=False, certificate="phase 1 stalled")
    assert str(e).startswith("no feasible point found (not certified: phase 1 stalled)")
    e = at.InfeasibleError(["(P1b) y"], certified=True, certificate="needs 2 x P_max")
    assert str(e).startswith("infeasible (certified: needs 2 x P_max)")
    assert str(at.InfeasibleError(["(P1c) z"])) == "infeasible: (P1c) z"


def test_sensing_bound_certificate_is_a_true_upper_bound(radar):
    """No beams exceed the bound: the best case (every watt on b_j, MVDR) stays below it."""
    from aisac_teach.beamforming.receivers import sensing_combiners

    p = radar.params
    for cell in [(0, 0), (10, 10), (19, 5)]:
        q = radar.position_of(*cell)
        prob = SlotProblem.at(radar, q, 1)
        ch = prob.ch
        bound = prob.gp * prob.alpha_s**2 * p.Q**2
        for j in range(p.J):
            bj = ch.b[j] / np.linalg.norm(ch.b[j])
            S = p.pmax_w * np.outer(bj, bj.conj())
            u = sensing_combiners(p, ch, S, np.zeros((p.J, p.Q, p.Q)), 1)
            W = np.zeros((p.K, p.Q, p.Q), complex)
            W[0] = S
            bm = at.Beams(W=W, V=np.tile(np.eye(p.Q), (p.K, 1, 1)), R=np.zeros((p.J, p.Q, p.Q)),
                          U=u[:, :, None] * u[:, None, :].conj())
            best = at.evaluate(radar, q, bm, 1).sinr_sens[j]
            assert best <= bound[j] * (1 + 1e-9)
    # with one location (no clutter) the bound is attained by that beam
    one = at.Scenario(dataclasses.replace(p, sensing_locations=((375.0, 175.0),)), radar.ue_positions)
    q = one.position_of(12, 4)
    prob = SlotProblem.at(one, q, 1)
    b = prob.ch.b[0] / np.linalg.norm(prob.ch.b[0])
    bm = at.Beams.from_vectors(np.sqrt(p.pmax_w) * np.r_[[b], np.zeros((p.K - 1, p.Q))], np.tile(b, (p.K, 1)),
                               np.zeros((1, p.Q)), [b])
    assert at.evaluate(one, q, bm, 1).sinr_sens[0] == pytest.approx(prob.gp * prob.alpha_s[0] ** 2 * p.Q**2, rel=1e-9)



def test_joint_sensing_certificate_sees_what_each_location_alone_does_not():
    """Two sensing locations at orthogonal elevations, each reachable alone (the harder with 90 % of P_max),
    but together they need ~130 % of it: only the joint relaxation sees that."""
    from aisac_teach.beamforming import Log, joint_sensing_certificate, sensing_bound_certificate

    H, Q = 300.0, 12
    cos0 = H / np.hypot(H, 150.0)
    cos1 = cos0 - 2.0 / Q  # b_0 and b_1 exactly orthogonal: Q (cos0 - cos1) / 2 = 1
    r1 = np.sqrt((H / cos1) ** 2 - H**2)
    base = at.SystemParams.paper(sensing_model="radar", altitude_m=H,
                                 sensing_locations=((675.0, 525.0), (525.0, 525.0 + r1)))
    q = (525.0, 525.0)

    def prob_at(pmax_dbm):
        sc = at.Scenario.paper(params=dataclasses.replace(base, pmax_dbm=pmax_dbm))
        return SlotProblem.at(sc, q, 1)

    prob = prob_at(base.pmax_dbm)
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    share = prob.gamma_sens / (prob.gp * prob.alpha_s**2 * nb**2)  # of P_max, clutter-free, all on b_j
    assert abs(prob.b[0].conj() @ prob.b[1]) / np.sqrt(nb[0] * nb[1]) < 1e-9
    assert 1.1 < share.sum() / share.max() * 0.9 < 1.5
    tight = prob_at(base.pmax_dbm + 10 * np.log10(share.max() / 0.9))  # the harder location needs 90 %
    assert sensing_bound_certificate(tight) == []  # each alone is possible
    assert joint_sensing_certificate(tight, Log())  # both at once are not
    with pytest.raises(at.InfeasibleError) as err:
        sc = at.Scenario.paper(params=tight.params)
        at.optimize_beamforming(sc, q, 1, "fast")
    assert err.value.certified is True
    # a relaxation: it never certifies a slot where beams meet (P1a) (with 4x the power both fit)
    roomy = prob_at(base.pmax_dbm + 10 * np.log10(share.max() / 0.9) + 6.0)
    assert joint_sensing_certificate(roomy, Log()) == ""
    res = at.optimize_beamforming(at.Scenario.paper(params=roomy.params), q, 1, "fast", allow_infeasible=True)
    assert res.feasible
