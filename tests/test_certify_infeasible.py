"""The least-power certificate of psi = 1 infeasibility (feasibility.least_power_bound): sound at feasible points, strong where fast finds none."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import Log, echo_ceilings, least_power_certificate, phase_one, sensing_floors
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.feasibility import _least_power_lhs, _least_power_rows, _verified_bound, least_power_bound
from aisac_teach.beamforming.problem import SlotProblem
from aisac_teach.beamforming.sdp_steps import _subspace

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))
import certify_infeasible  # noqa: E402
from audit_infeasible import scenario  # noqa: E402


def _s_values(prob, x):
    """``s_j = b_j^H (sum_k w_k w_k^H + r_j r_j^H) b_j`` and ``e_j = b_j^H S b_j`` of beams x (units of P_max)."""
    bw = np.sum(np.abs(prob.b.conj() @ x.w.T) ** 2, axis=1)
    br = np.abs(prob.b.conj() @ x.r.T) ** 2
    return bw + np.diag(br), bw + br.sum(axis=1)


@pytest.fixture(scope="module", params=[("clean", 150.0, 11, (4, 12)), ("echo", 250.0, 8050, (0, 16))])
def feasible_slot(request):
    """A radar-model psi = 1 slot where fast finds beams that evaluate() calls feasible."""
    ul_qos, h, seed, cell = request.param
    params = at.SystemParams.paper(altitude_m=h, ul_qos=ul_qos, sensing_model="radar")
    sc = at.Scenario.paper(seed=seed, params=params)
    q = sc.position_of(*cell)
    prob = SlotProblem.at(sc, q, 1)
    out = solve_fast(prob)
    assert out.x is not None and at.evaluate(sc, q, prob.to_beams(out.x), 1).feasible
    return prob, out.x


def test_the_sensing_floors_are_a_fixed_point_above_the_clutter_free_floors(feasible_slot):
    prob, _ = feasible_slot
    t = sensing_floors(prob)
    a2, b = prob.alpha_s**2, prob.b
    no_clutter = prob.gamma_sens / (prob.gp * a2 * np.sum(np.abs(b) ** 2, axis=1))
    assert np.all(t >= no_clutter * (1 - 1e-12))
    for j in range(prob.J):  # t_j = gamma / (G_p |alpha_j|^2 b_j^H C_j(t)^{-1} b_j), written out
        C_j = np.eye(prob.Q, dtype=complex)
        for i in range(prob.J):
            if i != j:
                C_j += a2[i] * t[i] * np.outer(b[i], b[i].conj())
        gain = np.real(b[j].conj() @ np.linalg.inv(C_j) @ b[j])
        assert t[j] == pytest.approx(prob.gamma_sens / (prob.gp * a2[j] * gain), rel=1e-9)


def test_a_feasible_point_meets_every_floor_and_cap_and_no_bound_exceeds_its_power(feasible_slot):
    prob, x = feasible_slot
    t = sensing_floors(prob)
    s, e = _s_values(prob, x)
    assert np.all(s >= t * (1 - 1e-7))  # the floors are necessary conditions of (P1a)
    caps = echo_ceilings(prob, t)
    assert np.all(e <= caps * (1 + 1e-7))  # and the caps of the echo QoS (inf with ul_qos="clean")
    assert prob.echo_qos or np.all(caps == np.inf)
    power = prob.state(x).power
    bound, how = least_power_bound(prob)
    assert how == "sdp" and bound <= power * (1 + 1e-9)  # weak duality: below the least power
    assert least_power_certificate(prob) == ""
    nb = np.sum(np.abs(prob.b) ** 2, axis=1)
    basis = _subspace(prob)
    A, Ag, Bn, f = _least_power_rows(prob, t, np.minimum(caps, nb), basis)
    rng = np.random.default_rng(0)
    for _ in range(5):  # any multipliers at all, once scaled, give a bound below every feasible power
        lam = rng.exponential(size=f.size) * rng.choice([1e-3, 1.0, 1e3])
        assert _verified_bound(A, Ag, Bn, f, lam) <= power * (1 + 1e-9)
    assert _verified_bound(A, Ag, Bn, f, np.zeros(f.size)) == 0.0
    # the rows are those of the exact model at x: <F_m, X> >= f_m for the rank-one X of x's beams, where
    # a DL row is ((1 + s_k)(I_k + 1) - I_k) / ||hd_k||^2 >= 1 / ||hd_k||^2 at relative SINR slack s_k and
    # interference-plus-noise I_k + 1: the model's tolerance on s_k (1e-7) is (I_k + 1) times that on the row
    X = [np.outer(basis.conj().T @ w, (basis.conj().T @ w).conj()) for w in x.w]
    X += [np.outer(basis.conj().T @ r, (basis.conj().T @ r).conj()) for r in x.r]
    st = prob.state(x)
    g = np.abs(prob.hd.conj() @ np.concatenate([x.w, x.r]).T) ** 2
    noise_plus_interference = g.sum(axis=1) - np.diag(g[:, :prob.K]) + 1.0
    for m in range(f.size):
        unit = np.zeros(f.size)
        unit[m] = 1.0
        lhs = sum(np.real(np.trace(L @ Xb)) for L, Xb in zip(_least_power_lhs(A, Ag, Bn, unit), X))
        if m < prob.K:
            assert st.slack_dl[m] >= -1e-7
            assert np.isclose(lhs, f[m] * (1.0 + st.slack_dl[m] * noise_plus_interference[m]), rtol=1e-6)
        else:
            assert lhs >= f[m] - 1e-9 * abs(f[m])


def test_the_slots_fast_left_not_found_are_certified_now():
    rows = {r["index"]: r for r in json.loads((BENCH / "results" / "audit_infeasible_radar.json").read_text())}
    # slot 28: 1.3 % short by SLSQP from seven starts; slot 23 (echo): certified by the SDP, not the floors;
    # slot 2: fast solved it. Both were "not found" before the certificate was in phase 1; the audit rerun
    # with it (2026-12-17) records fast's own certificate at both
    assert all(rows[i]["fast"] is None and rows[i]["certified"] for i in (23, 28)) and rows[2]["fast"] is not None
    bound, how = least_power_bound(SlotProblem.at(*scenario(rows[28]), 1))
    assert how == "floors" and 1.0 < bound < 1.2
    prob = SlotProblem.at(*scenario(rows[23]), 1)
    bound, how = least_power_bound(prob)
    assert how == "sdp" and 1.3 < bound < 1.5
    log = Log()
    x, ok = phase_one(prob, log)
    assert not ok and log.certified and "needs at least 1.4" in log.certificate
    with pytest.raises(at.InfeasibleError, match="1.4"):
        at.optimize_beamforming(*scenario(rows[23]), 1, "fast")
    assert not certify_infeasible.certify(SlotProblem.at(*scenario(rows[2]), 1))["certified"]


def test_psi_0_has_no_sensing_bound():
    sc = at.Scenario.paper()
    prob = SlotProblem.at(sc, sc.position_of(3, 3), 0)
    assert least_power_bound(prob) == (0.0, "psi = 0") and least_power_certificate(prob) == ""
    with pytest.raises(ValueError, match="psi must be 1"):
        certify_infeasible.certify(prob)
