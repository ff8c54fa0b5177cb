"""benchmarks/certify_infeasible.py: floors that every feasible point meets, bounds below every feasible power."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.problem import SlotProblem

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))
import certify_infeasible as C  # noqa: E402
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
    t = C.sensing_floors(prob)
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


def test_a_feasible_point_meets_every_floor_and_no_bound_exceeds_its_power(feasible_slot):
    prob, x = feasible_slot
    t = C.sensing_floors(prob)
    s, _ = _s_values(prob, x)
    assert np.all(s >= t * (1 - 1e-7))  # the floors are necessary conditions of (P1a)
    power = prob.state(x).power
    out = C.certify(prob)
    assert not out["certified"]
    assert out["bound"] <= power * (1 + 1e-9)  # weak duality: below the least power, so below any feasible one
    if prob.echo_qos:
        assert out["echo"] >= 1.0
    rng = np.random.default_rng(0)
    for _ in range(5):  # any multipliers at all, once verified_bound has scaled them, give a valid bound
        lam = rng.exponential(size=prob.K + prob.J) * rng.choice([1e-3, 1.0, 1e3])
        assert C.verified_bound(prob, t, lam) <= power * (1 + 1e-9)
    assert C.verified_bound(prob, t, np.zeros(prob.K + prob.J)) == 0.0


def test_the_echo_bounds_hold_at_a_feasible_point(feasible_slot):
    prob, x = feasible_slot
    if not prob.echo_qos:
        assert C.echo_shortfall(prob, C.sensing_floors(prob)) == np.inf
        assert np.all(C.echo_ceilings(prob, C.sensing_floors(prob)) == np.inf)
        return
    st = prob.state(x)
    t = C.sensing_floors(prob)
    _, e = _s_values(prob, x)
    caps = C.echo_ceilings(prob, t)
    assert np.all(e <= caps * (1 + 1e-7))  # the caps are necessary conditions of the echo QoS
    ratio = C.echo_shortfall(prob, t)
    # every UE's bound is above its SINR at any point meeting the floors, so the smallest is too
    assert ratio * prob.gamma_ul >= np.min(st.sinr_ul_echo) * (1 - 1e-9)


def test_a_slot_fast_leaves_not_found_is_certified_and_a_solved_one_is_not():
    rows = {r["index"]: r for r in json.loads((BENCH / "results" / "audit_infeasible_radar.json").read_text())}
    # slot 28: 1.3 % short by SLSQP from seven starts, fast "not found"; slot 2: fast solved it
    assert rows[28]["fast"] is None and not rows[28]["certified"] and rows[2]["fast"] is not None
    out = C.certify(SlotProblem.at(*scenario(rows[28]), 1))
    assert out["certified"] and 1.0 < out["bound"] < 1.2
    assert not C.certify(SlotProblem.at(*scenario(rows[2]), 1))["certified"]


def test_certify_refuses_psi_0():
    sc = at.Scenario.paper()
    with pytest.raises(ValueError, match="psi must be 1"):
        C.certify(SlotProblem.at(sc, sc.position_of(3, 3), 0))
