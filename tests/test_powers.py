"""The power step of the fast method: P1 in the K + J beam powers for fixed directions and receivers."""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming.powers import _PowerModel, power_step
from aisac_teach.beamforming.problem import SlotProblem
from aisac_teach.beamforming.steps import initial_beams, update_receivers


def slot(sensing_model="radar", ul_qos="clean", altitude_m=100.0, seed=8012, cell=(17, 11), psi=1):
    params = at.SystemParams.paper(altitude_m=altitude_m, ul_qos=ul_qos, sensing_model=sensing_model)
    sc = at.Scenario.paper(seed=seed, params=params)
    q = sc.position_of(*cell)
    return sc, q, SlotProblem.at(sc, q, psi)


def beams_with_sensing(prob, share=0.2):
    x = initial_beams(prob, "rzf")
    x.w = x.w * np.sqrt(1.0 - share)
    if prob.psi:
        x.r = prob.b / np.linalg.norm(prob.b, axis=1, keepdims=True) * np.sqrt(share / prob.J)
    return update_receivers(prob, x)


@pytest.fixture(params=["clean", "echo"])
def power_model(request):
    """A radar-model psi = 1 slot with either UL QoS reading, RZF beams with a fifth of the power sensing."""
    _, _, prob = slot(ul_qos=request.param)
    x = beams_with_sensing(prob)
    return prob, x, _PowerModel(prob, x)


def test_value_differences_and_gradient_match_the_slot_model(power_model):
    prob, x, model = power_model
    rng = np.random.default_rng(1)
    p1, p2 = (model.p0 * rng.uniform(0.3, 1.0, model.p0.size) for _ in range(2))
    # the model drops the p-independent terms (the clean UL rates): differences must agree
    dv = model.value_and_grad(p1)[0] - model.value_and_grad(p2)[0]
    ds = prob.state(model.beams(x, p1)).objective_nats - prob.state(model.beams(x, p2)).objective_nats
    assert dv == pytest.approx(ds, rel=1e-10, abs=1e-10)
    _, g = model.value_and_grad(p1)
    h = 1e-5 * np.maximum(p1, 1e-3)
    num = np.array([(model.value_and_grad(p1 + hi * e)[0] - model.value_and_grad(p1 - hi * e)[0]) / (2 * hi)
                    for hi, e in zip(h, np.eye(p1.size))])
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_each_linear_constraint_has_the_sign_of_its_slack_in_the_slot_model(power_model):
    prob, x, model = power_model
    rng = np.random.default_rng(2)
    K, J = prob.K, prob.J

    def slacks(st):  # the model's row order: (P1b) per UE, (P1d), (P1c) per UE with the echo QoS, (P1a) per location
        return np.concatenate([st.slack_dl, [st.slack_budget], st.slack_ul if prob.echo_qos else [], st.slack_sens])
    agree = 0
    for _ in range(200):
        p = rng.uniform(0.0, 2.0 / (K + J), K + J)
        lin = model.c + 1e-9 - model.A @ p  # >= 0 iff met (without the margin)
        slack = slacks(prob.state(model.beams(x, p)))
        decided = np.abs(slack) > 1e-6
        assert np.all((lin[decided] >= 0) == (slack[decided] >= 0))
        agree += decided.sum()
    assert agree > 200 * (K + J) // 2  # the test decided most constraints, not a few


def test_one_ue_without_binding_constraints_takes_the_whole_budget():
    # psi = 0: the DL rate rises with the UE's own power; the budget (P1d) is the only limit
    _, _, prob = slot(sensing_model="paper", altitude_m=150.0, seed=3, cell=(10, 10), psi=0)
    x = update_receivers(prob, initial_beams(prob, "mrt"))
    x.w = x.w * np.sqrt(0.5)  # half the budget
    y = power_step(prob, x)
    assert y is not None
    st = prob.state(y)
    assert st.feasible and st.power == pytest.approx(1.0, abs=1e-6)
    assert st.objective_nats > prob.state(x).objective_nats
    # the directions are kept
    cos = np.abs(np.einsum("ka,ka->k", y.w.conj(), x.w)) / np.linalg.norm(y.w, axis=1) / np.linalg.norm(x.w, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_power_step_is_monotone_and_feasible_on_random_starts():
    rng = np.random.default_rng(5)
    for model_name, ul_qos in (("paper", "clean"), ("radar", "clean"), ("radar", "echo")):
        _, _, prob = slot(sensing_model=model_name, ul_qos=ul_qos, altitude_m=150.0, seed=11, cell=(4, 9))
        for share in (0.05, 0.3):
            x = beams_with_sensing(prob, share)
            x.w = x.w * rng.uniform(0.5, 1.0, (prob.K, 1))
            y = power_step(prob, x)
            if y is None:
                continue
            assert prob.state(y).feasible
            assert prob.state(y).objective_nats > prob.state(x).objective_nats


def test_fast_moves_power_between_beams_where_the_qt_ascent_creeps():
    # radar model, psi = 1: four DL floors, the budget and one sensing floor bind at fast's point;
    # the QT ascent had stopped at 48.06 nats (SLSQP on all beams from there: 50.25); the power step
    # lifts it to 49.35 (benchmarks/audit_fast.py, this slot)
    sc, q, _ = slot()
    res = at.optimize_beamforming(sc, q, 1, "fast")
    m = at.evaluate(sc, q, res.beams, 1)
    assert m.feasible
    assert m.throughput > 1.02 * 69.343  # fast's throughput (bit/s/Hz) before the power step
