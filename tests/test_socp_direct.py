"""The compact Clarabel form of the surrogate W step equals cvxpy's form of the same SOCP."""

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import socp_direct, steps
from aisac_teach.beamforming.problem import SlotProblem
from aisac_teach.beamforming.socp import get_wstep
from aisac_teach.beamforming.socp_direct import solve_surrogate_step
from aisac_teach.channels import channels


def _point(model, ul_qos, altitude_m, cell, seed, **shape):
    params = at.SystemParams.paper(altitude_m=altitude_m, ul_qos=ul_qos, sensing_model=model, **shape)
    sc = at.Scenario.paper(seed=seed, params=params)
    prob = SlotProblem(sc.params, channels(sc, sc.position_of(*cell)), 1)
    rng = np.random.default_rng(seed)
    x = steps.update_receivers(prob, steps.initial_beams(prob, "rzf"))
    x.w *= 0.3  # strictly inside the budget; a little dedicated sensing power so R enters every term
    x.r = 0.05 * (rng.normal(size=x.r.shape) + 1j * rng.normal(size=x.r.shape))
    return prob, x


def _both(prob, x, echo, sensing):
    beta, Phi = steps.fp_auxiliaries(prob, x)
    Fw = steps._echo_weights(prob, x) if echo else None
    sens = steps._sensing_data(prob, x) if sensing else None
    ev, U = np.linalg.eigh(Phi)
    F = None if Fw is None else [np.sqrt(Fw[k])[:, None] * prob.b.conj() for k in range(prob.K)]
    ref = get_wstep(prob.K, prob.Q, prob.J, 1, "surrogate", echo, sensing).solve(
        prob, beta=beta, L=U * np.sqrt(ev.clip(min=0))[None, :], F=F,
        sensing_data=None if sens is None else sens[:4])
    return ref, solve_surrogate_step(prob, beta, Phi, Fw, sens)


@pytest.mark.parametrize("model", ["paper", "radar"])
@pytest.mark.parametrize("echo,sensing", [(False, False), (True, False), (False, True), (True, True)])
@pytest.mark.parametrize("altitude_m,cell,seed", [(100.0, (10, 10), 0), (250.0, (3, 16), 5)])
def test_same_optimum_as_cvxpy(model, echo, sensing, altitude_m, cell, seed):
    prob, x = _point(model, "echo" if echo else "clean", altitude_m, cell, seed)
    if echo and steps._echo_weights(prob, x) is None:
        pytest.skip("no echo budget at this point")
    ref, new = _both(prob, x, echo, sensing)
    ref_ok = ref[0] is not None
    new_ok = new[0] is not None
    assert ref_ok == new_ok, (ref[2], new[2])
    if not ref_ok:
        return
    assert new[3] == pytest.approx(ref[3], rel=1e-5, abs=1e-7)
    # the step meets what it promises: DL QoS and power exactly, the echo and linearised sensing rows
    y = x.copy()
    y.w, y.r = new[0], new[1]
    st = prob.state(y)
    assert st.power <= 1 + 1e-6
    assert np.all(st.sinr_dl >= prob.gamma_dl * (1 - 1e-5))
    if echo:
        assert np.all(st.sinr_ul_echo >= prob.gamma_ul * (1 - 1e-5))


@pytest.mark.parametrize("shape", [
    dict(K=2, Q=8, sensing_locations=((375.0, 175.0),)),  # span of dimension 3 of 8: the reduction bites
    dict(K=6, Q=4),  # K + J > Q: the span is all of C^Q
    dict(K=3, Q=6, sensing_locations=((375.0, 175.0), (375.0, 725.0), (775.0, 275.0))),  # K + J = Q
])
def test_same_optimum_as_cvxpy_other_shapes(shape):
    """The span coordinates (``_span_basis``) hold for every shape: r < Q, r = Q, K + J > Q."""
    prob, x = _point("radar", "echo", 150.0, (4, 12), 3, **shape)
    assert socp_direct._span_basis(prob.hd, prob.b).shape[1] == min(prob.K + prob.J, prob.Q)
    for echo, sensing in [(False, False), (True, True)]:
        if echo and steps._echo_weights(prob, x) is None:
            continue
        ref, new = _both(prob, x, echo, sensing)
        assert (ref[0] is None) == (new[0] is None), (ref[2], new[2])
        if ref[0] is not None:
            assert new[3] == pytest.approx(ref[3], rel=1e-5, abs=1e-7)
            assert new[0].shape == (prob.K, prob.Q) and new[1].shape == (prob.J, prob.Q)


def test_span_basis_keeps_every_projection():
    """A beam and its projection onto the span give the same ``c^H z`` for every hd_k and b_j, and no more power."""
    prob, _ = _point("paper", "clean", 100.0, (10, 10), 0, K=2, Q=8, sensing_locations=((375.0, 175.0),))
    B = socp_direct._span_basis(prob.hd, prob.b)
    np.testing.assert_allclose(B.conj().T @ B, np.eye(B.shape[1]), atol=1e-12)
    z = np.random.default_rng(1).normal(size=prob.Q) + 1j * np.random.default_rng(2).normal(size=prob.Q)
    zp = B @ (B.conj().T @ z)
    C = np.vstack([prob.hd, prob.b])
    np.testing.assert_allclose(C.conj() @ zp, C.conj() @ z, rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(zp) < np.linalg.norm(z)


def test_objective_value_is_the_surrogate_at_the_solution():
    prob, x = _point("paper", "clean", 100.0, (10, 10), 0)
    beta, Phi = steps.fp_auxiliaries(prob, x)
    w, r, status, value, _ = solve_surrogate_step(prob, beta, Phi)
    assert status == "optimal"
    surrogate = float(np.sum(2 * np.real(np.einsum("ka,ka->k", beta.conj(), w)))
                      - np.real(np.einsum("ka,ab,kb->", w.conj(), Phi, w))
                      - np.real(np.einsum("ja,ab,jb->", r.conj(), Phi, r)))
    assert value == pytest.approx(surrogate, rel=1e-6)


_POINTS = [("paper", True, True, 100.0, (10, 10), 0), ("radar", True, True, 250.0, (3, 16), 5),
           ("radar", False, True, 100.0, (10, 10), 0), ("paper", True, False, 250.0, (3, 16), 5)]


def test_dl_cones_left_out_and_added_where_broken_give_the_whole_step(monkeypatch):
    """``dl_first``: a relaxation whose optimum meets the cones left out is the whole step's optimum; broken cones join."""
    solves = []
    real = socp_direct._solve_step

    def counted(prob, beta, Phi, Fw, sens, dl_cones):
        solves.append(list(dl_cones))
        return real(prob, beta, Phi, Fw, sens, dl_cones)

    monkeypatch.setattr(socp_direct, "_solve_step", counted)
    re_solved = solved = 0
    for model, echo, sensing, altitude_m, cell, seed in _POINTS:
        prob, x = _point(model, "echo" if echo else "clean", altitude_m, cell, seed)
        beta, Phi = steps.fp_auxiliaries(prob, x)
        Fw = steps._echo_weights(prob, x) if echo else None
        sens = steps._sensing_data(prob, x) if sensing else None
        whole = solve_surrogate_step(prob, beta, Phi, Fw, sens)
        if whole[0] is None:  # an infeasible step stays infeasible: the cones join until all are in
            assert solve_surrogate_step(prob, beta, Phi, Fw, sens, dl_first=[])[0] is None
            continue
        solved += 1
        for first in ([], [0], list(range(1, prob.K))):
            solves.clear()
            w, r, status, value, _ = solve_surrogate_step(prob, beta, Phi, Fw, sens, dl_first=first)
            assert w is not None, status
            assert value == pytest.approx(whole[3], rel=1e-6, abs=1e-8)
            assert all(socp_direct._dl_cone_met(prob, w, r, k, rtol=1e-7) for k in range(prob.K))
            y = x.copy()
            y.w, y.r = w, r
            assert np.all(prob.state(y).sinr_dl >= prob.gamma_dl * (1 - 1e-5))
            assert solves[0] == sorted(first)  # the first solve has exactly the cones asked for
            assert all(set(a) < set(b) for a, b in zip(solves, solves[1:]))  # each re-solve adds cones
            re_solved += len(solves) > 1
    assert solved >= 2 and re_solved > 0  # some relaxation broke a cone left out: the re-solve ran


def test_dl_cone_met_reads_the_real_part_of_the_own_term():
    prob, x = _point("paper", "clean", 100.0, (10, 10), 0)
    w, r = np.zeros((prob.K, prob.Q), complex), np.zeros((prob.J, prob.Q), complex)
    assert not socp_direct._dl_cone_met(prob, w, r, 0)  # sqrt(gamma) * 1 > 0 = Re(hd^H w)
    h = prob.hd[0]
    need = np.sqrt(prob.gamma_dl)  # no interference: Re(hd_0^H w_0) >= sqrt(gamma)
    w[0] = 1.01 * need * h / np.vdot(h, h).real
    assert socp_direct._dl_cone_met(prob, w, r, 0)
    w[0] = 0.99 * need * h / np.vdot(h, h).real
    assert not socp_direct._dl_cone_met(prob, w, r, 0)
    w[0] = 1j * 10 * need * h / np.vdot(h, h).real  # the SINR is met, the cone's phase is not
    assert not socp_direct._dl_cone_met(prob, w, r, 0)


def test_a_failed_relaxation_falls_back_to_every_cone(monkeypatch):
    prob, x = _point("paper", "echo", 100.0, (10, 10), 0)
    beta, Phi = steps.fp_auxiliaries(prob, x)
    calls = []
    real = socp_direct._solve_step

    def failing_subsets(prob_, beta_, Phi_, Fw, sens, dl_cones):
        calls.append(list(dl_cones))
        if len(dl_cones) < prob_.K:
            return None, None, "InsufficientProgress", None, 0.0
        return real(prob_, beta_, Phi_, Fw, sens, dl_cones)

    monkeypatch.setattr(socp_direct, "_solve_step", failing_subsets)
    w, r, status, value, _ = solve_surrogate_step(prob, beta, Phi, dl_first=[1])
    assert calls == [[1], list(range(prob.K))]
    assert w is not None and status == "optimal"
    assert value == pytest.approx(solve_surrogate_step(prob, beta, Phi)[3], rel=1e-12)


@pytest.mark.parametrize("model,ul_qos", [("paper", "echo"), ("radar", "echo"), ("radar", "clean")])
def test_socp_wstep_is_the_whole_step_whichever_dl_cones_come_first(monkeypatch, model, ul_qos):
    """fast's step (``steps.socp_wstep``) with no DL cone first, the near ones (the default), or all: the same step."""
    prob, x = _point(model, ul_qos, 100.0, (10, 10), 0)
    out = {}
    for label, first in (("none", -np.inf), ("default", steps._DL_CONES_FIRST), ("all", np.inf)):
        monkeypatch.setattr(steps, "_DL_CONES_FIRST", first)
        log = steps.Log()
        res = steps.socp_wstep(prob, x, log, mode="surrogate", sensing=True)
        out[label] = None if res is None else res[1]
        if res is None:  # the printed-model echo step here: (12c) and (12a) leave nothing
            assert log.statuses == ["surrogate:PrimalInfeasible"], label
            continue
        y, value = res
        assert np.all(prob.state(y).sinr_dl >= prob.gamma_dl * (1 - 1e-6)), label
    if out["all"] is None:
        assert out["none"] is None and out["default"] is None
        return
    assert out["none"] == pytest.approx(out["all"], rel=1e-7)
    assert out["default"] == pytest.approx(out["all"], rel=1e-7)
