"""The beam polish of the fast method: SLSQP on all beams with exact gradients, receivers fixed."""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import SlotProblem
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.echo_polish import _ScaledBeamModel, echo_metric
from aisac_teach.beamforming.polish import _BeamModel, beam_polish

from nanometre import median_over_moves
from test_powers import beams_with_sensing, slot


@pytest.fixture(params=[("radar", "clean"), ("radar", "echo"), ("paper", "echo")])
def beam_model(request):
    """A psi = 1 slot under two sensing models and both UL QoS readings, RZF beams with a fifth of the power sensing."""
    sensing_model, ul_qos = request.param
    _, _, prob = slot(sensing_model=sensing_model, ul_qos=ul_qos)
    x = beams_with_sensing(prob)
    return prob, x, _BeamModel(prob, x)


@pytest.fixture(params=[("radar", "clean", False), ("radar", "echo", False), ("paper", "echo", False),
                        ("radar", "echo", True), ("paper", "echo", True)])
def any_beam_model(request):
    """As ``beam_model``, and the same model in the echo-scaled coordinates of echo_polish.py (echo QoS only)."""
    sensing_model, ul_qos, scaled = request.param
    _, _, prob = slot(sensing_model=sensing_model, ul_qos=ul_qos)
    x = beams_with_sensing(prob)
    return prob, x, _ScaledBeamModel(prob, x, echo_metric(prob, x)) if scaled else _BeamModel(prob, x)


def _model_order(prob, st):
    """``st``'s slacks in the model's constraint order: (P1b), (P1c) with the echo, (P1d), (P1a)."""
    ul = st.slack_ul if prob.echo_qos else []
    return np.concatenate([st.slack_dl, ul, [st.slack_budget], st.slack_sens])


def test_objective_and_constraints_equal_the_slot_model(any_beam_model):
    prob, x, model = any_beam_model
    rng = np.random.default_rng(3)
    for _ in range(5):
        z = model.pack(x) * rng.uniform(0.5, 1.2) + 0.05 * rng.standard_normal(model.pack(x).size)
        obj, _, cons, _ = model.evaluate(z)
        st = prob.state(model.unpack(z))
        assert obj == pytest.approx(st.objective_nats, rel=1e-12)
        np.testing.assert_allclose(cons, _model_order(prob, st), rtol=1e-7, atol=1e-10)


def test_the_compiled_evaluation_is_the_numpy_statement(any_beam_model):
    """``evaluate`` (closed_forms_jit.beam_model_evaluate) against ``evaluate_numpy``, term by term, off x too."""
    prob, x, model = any_beam_model
    rng = np.random.default_rng(5)
    z0 = model.pack(x)
    for z in [z0] + [z0 * rng.uniform(0.3, 1.5) + 0.1 * rng.standard_normal(z0.size) for _ in range(4)]:
        got, ref = model.evaluate(z), model.evaluate_numpy(z)
        assert got[0] == pytest.approx(ref[0], rel=1e-13)
        for a, b in zip(got[1:], ref[1:]):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * max(np.abs(b).max(), 1.0))


def test_packing_projects_onto_the_channel_span_without_changing_any_sinr(any_beam_model):
    prob, x, model = any_beam_model
    y = model.unpack(model.pack(x))
    sx, sy = prob.state(x), prob.state(y)
    for part in ("slack_dl", "slack_ul"):
        np.testing.assert_allclose(getattr(sy, part), getattr(sx, part), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sy.sinr_sens, sx.sinr_sens, rtol=1e-10)
    assert sy.power <= sx.power + 1e-12  # only the part no channel sees is dropped


def test_gradients_match_central_differences(any_beam_model):
    prob, x, model = any_beam_model
    z = model.pack(x)
    _, g, _, jac = model.evaluate(z)
    rng = np.random.default_rng(4)
    for _ in range(4):
        d = rng.standard_normal(z.size)
        d *= 1e-6 / np.linalg.norm(d)
        op, _, cp, _ = model.evaluate(z + d)
        om, _, cm, _ = model.evaluate(z - d)
        assert (op - om) / 2 == pytest.approx(g @ d, rel=1e-5, abs=1e-12)
        np.testing.assert_allclose((cp - cm) / 2, jac @ d, rtol=1e-4, atol=1e-9 * np.abs(jac @ d).max())


def test_polish_is_feasible_and_higher_or_declines(beam_model):
    prob, _, _ = beam_model
    # the point the polish gets inside fast, without the echo QoS's own starts (dark=False); with the
    # echo QoS the echo-scaled polish that ends step 3's SOCP climb (fast._socp_climb) may already end
    # where this one would, so only the radar-model clean slot must gain
    x = solve_fast(prob, beam_rounds=0, dark=False).x
    st = prob.state(x)
    out = beam_polish(prob, x)
    if prob.params.sensing_model == "radar" and not prob.echo_qos:
        # four DL floors, the budget and (P1a) bind at fast's point there (test_powers.py)
        assert out is not None
    if out is not None:
        y, obj = out
        sy = prob.state(y)
        assert sy.feasible and sy.objective_nats > st.objective_nats
        assert obj == pytest.approx(sy.objective_nats, rel=1e-12)  # the objective it reports is y's
        again = beam_polish(prob, y, state=sy)
        assert again is None or prob.state(again[0]).objective_nats > sy.objective_nats


def _count_calls(monkeypatch, cls, name):
    """A one-element list counting the calls of method ``cls.name`` from now on (reset it by hand)."""
    count = [0]
    real = getattr(cls, name)

    def counting(self, *args):
        count[0] += 1
        return real(self, *args)

    monkeypatch.setattr(cls, name, counting)
    return count


def test_patience_ends_a_fruitless_polish_early(beam_model, monkeypatch):
    """Patience stops SLSQP after that many iterations without a new best feasible point.

    Whether the default (150) loses anything is measured, not pinned: from a feasible start the
    iterates' path is sensitive to the last digits of the start (the full suite once gave this
    test a start, from solve_fast, on which an unlimited polish found a point after the default
    gave up), so benchmarks/bench_polish.py and the held-out slots of the patience commit carry
    that evidence."""
    prob, _, _ = beam_model
    x = solve_fast(prob, beam_rounds=0, constrained="socp").x  # the point step 6 polishes
    start = prob.state(x).objective_nats
    calls = _count_calls(monkeypatch, _BeamModel, "evaluate")
    out, used = {}, {}
    for patience in (5, 150, 10**9):
        calls[0] = 0
        out[patience], used[patience] = beam_polish(prob, x, patience=patience), calls[0]
    assert used[5] < used[10**9]  # stopped 5 iterations without a new best feasible point
    assert used[5] <= used[150] <= used[10**9]
    for res in out.values():  # whatever it returns is feasible and above the start
        assert res is None or (prob.state(res[0]).feasible and res[1] > start)


def test_skipping_state_at_lower_iterates_changes_nothing(beam_model, monkeypatch):
    """The iterates the model puts below the best are not checked by state, and the polish returns the same point."""
    import aisac_teach.beamforming.polish as polish

    prob, _, _ = beam_model
    x = solve_fast(prob, beam_rounds=0, constrained="socp").x
    checks = _count_calls(monkeypatch, SlotProblem, "state")
    out, used = {}, {}
    for skip in (np.inf, polish._SKIP):  # inf: every iterate checked
        monkeypatch.setattr(polish, "_SKIP", skip)
        checks[0] = 0
        out[skip], used[skip] = beam_polish(prob, x), checks[0]
    assert (out[np.inf] is None) == (out[polish._SKIP] is None)
    if out[np.inf] is not None:
        np.testing.assert_array_equal(out[np.inf][0].w, out[polish._SKIP][0].w)
        assert out[np.inf][1] == out[polish._SKIP][1]
    assert used[polish._SKIP] <= used[np.inf]


def test_psi_zero_is_refused():
    _, _, prob = slot(psi=0)
    with pytest.raises(ValueError, match="psi"):
        beam_polish(prob, beams_with_sensing(prob))


@pytest.mark.parametrize("ul_qos, altitude_m, seed, cell, before, after", [
    # SLSQP on all beams with finite differences (benchmarks/audit_fast.py) reached 52.653 here
    # (without the polish fast gives 49.35 at four of stability.py's six positions, and 50.03 and 49.64 at
    # the others: that start is pinned on the median over them)
    ("clean", 60.0, 6827, (4, 16), 49.35, 52.6),
    # without the polish the SOCP path's basin moves with the dual search's last digits (147.81 with the
    # numpy search, 158.76 with the compiled one, dual_jit); with it fast ends at 159.98 from either
    ("echo", 100.0, 8458, (1, 11), None, 159.9),
    # benchmarks/results/polish.md: 53.28 -> 78.9, +48 %; fast without the polish stops at 53.28 with the
    # compiled dual search on an Intel Xeon, at 59.41 on an AMD EPYC (59.21 with the numpy search, 59.39
    # before Clarabel ran without its own equilibration): this slot's SOCP path moves with the machine's
    # last digits, so the start is not pinned
    ("echo", 350.0, 2172, (4, 6), None, 78.9),
])
def test_fast_turns_directions_where_sensing_and_dl_floors_bind(ul_qos, altitude_m, seed, cell, before, after):
    sc, q, prob = slot(ul_qos=ul_qos, altitude_m=altitude_m, seed=seed, cell=cell)
    old = solve_fast(prob, beam_rounds=0, constrained="socp")  # no beam polish anywhere
    new = solve_fast(prob)
    thr_old = at.evaluate(sc, q, prob.to_beams(old.x), 1)
    thr_new = at.evaluate(sc, q, prob.to_beams(new.x), 1)
    assert thr_new.feasible and new.log.beam_polishes >= 1
    if before is None:  # the start without the polish is not pinned: its basin is fragile here
        assert thr_new.throughput >= max(after, thr_old.throughput)
    else:
        def unpolished(p):
            pr = SlotProblem.at(sc, p, 1)
            return at.evaluate(sc, p, pr.to_beams(solve_fast(pr, beam_rounds=0, constrained="socp").x), 1).throughput

        assert median_over_moves(unpolished, q) == pytest.approx(before, abs=0.01)
        assert thr_new.throughput >= after


def test_after_step_3_the_beam_rounds_run_where_only_dl_floors_bind():
    """benchmarks/audit_fast.py --seed 31 --scaled: radar model, echo QoS, h = 100 m, UE seed 4243, cell (13, 2).

    fast ended at 65.530 there and SLSQP from its point at 66.212: the final point binds only DL
    floors, and the beam rounds of step 6 ran only where the sensing side binds.
    """
    params = at.SystemParams.paper(altitude_m=100.0, ul_qos="echo", sensing_model="radar")
    sc = at.Scenario.paper(seed=4243, params=params)
    q = sc.position_of(13, 2)
    res = at.optimize_beamforming(sc, q, 1, "fast")
    assert any("phase 1 and the constrained ascent" in n for n in res.notes)
    assert res.feasible and at.evaluate(sc, q, res.beams, 1).feasible
    assert res.throughput >= 66.2
