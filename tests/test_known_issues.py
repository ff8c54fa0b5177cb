"""Known defects, each as the behaviour the design asks for, marked ``xfail(strict=True)`` until mended.

A pass of hostile inputs over the public API (session of 2026-12-17) found these. Each fix
belongs in a module that the cache keys cover (the model, ``trajectory/``, ``reproduce/settings``),
so it lands with a regeneration of the stored results (CONTRIBUTING, "Refreshing stored outputs"),
which that session could not afford. ``strict=True``: once the behaviour is right the test
passes, pytest reports XPASS as a failure, and the fix removes the mark. Each reproducer is the
smallest input seen to fail; the fix should hold for the general case, not this input alone.
"""

import numpy as np
import pytest

import aisac_teach as at

P = at.SystemParams.paper


def _known(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@_known("params.peak_echo_snr_db uses the printed alpha for sensing_model='radar' too: a radar link budget "
        "of ~200 dB passes the guard and the receivers fail with LinAlgError (fix in params.py)")
def test_the_link_budget_guard_rejects_a_radar_budget_beyond_double_precision():
    with pytest.raises(ValueError, match="link budget"):
        P(K=2, Q=3, sensing_locations=((375.0, 175.0), (600.0, 800.0)), sensing_model="radar", carrier_hz=1.0,
          rcs=10.0, ul_qos="echo")


@_known("the same guard rejects rcs = 1000 m^2 under sensing_model='radar', whose echo SNR is ~46 dB")
def test_the_link_budget_guard_accepts_a_radar_budget_well_inside_double_precision():
    assert P(sensing_model="radar", rcs=1000.0).rcs == 1000.0


@_known("SystemParams takes numpy scalars, but the rate-map key's JSON does not (TypeError), and "
        "altitude_m=100 and 100.0 give two keys (fix: coerce fields in SystemParams.__post_init__)")
def test_rate_map_keys_take_numpy_scalars_and_equal_values_give_one_key():
    key = at.rate_map_key(at.Scenario.paper(params=P(K=3)), 0)
    assert at.rate_map_key(at.Scenario.paper(params=P(K=np.int64(3))), 0) == key
    assert at.rate_map_key(at.Scenario.paper(params=P(altitude_m=100)), 0) == \
        at.rate_map_key(at.Scenario.paper(params=P(altitude_m=100.0)), 0)


@_known("tau_s = 1e308 passes validation and plan_trajectory raises OverflowError (V_max tau is infinite)")
def test_a_slot_length_with_an_infinite_step_is_a_value_error_naming_it():
    with pytest.raises(ValueError, match="tau_s"):
        P(tau_s=1e308)


@_known("Scenario.index_of((nan, 0)) returns (-9223372036854775808, 0): NaN passes the range test")
def test_index_of_a_nan_position_is_a_value_error():
    with pytest.raises(ValueError):
        at.Scenario.paper().index_of((np.nan, 0.0))


@_known("Scenario.position_of(1.5, 0) returns (100, 25), not a cell centre: the index is not checked")
def test_position_of_a_fractional_index_is_a_value_error():
    with pytest.raises(ValueError):
        at.Scenario.paper().position_of(1.5, 0)


@_known("with V_max tau below a cell the error says 'q_F is 401 moves from q_I' (the BFS sentinel grid_n^2 + 1)")
def test_an_unreachable_end_cell_is_named_unreachable_not_a_move_count():
    with pytest.raises(at.InfeasibleError) as err:
        at.plan_trajectory(at.Scenario.paper(params=P(vmax_mps=1.0)), 0, "dp", rates=lambda i, j, p: 1.0)
    assert "401 moves" not in str(err.value) and "unreachable" in str(err.value)


@_known("q_start / q_end off a cell centre are moved to the centre by plan_trajectory without a word")
def test_a_start_off_every_cell_centre_is_refused_or_kept():
    try:
        sc = at.Scenario.paper(params=P(grid_n=7, vmax_mps=203.0))
    except ValueError as err:
        assert "q_start" in str(err)
        return
    tr = at.plan_trajectory(sc, 0, "dp", rates=lambda i, j, p: 1.0)
    assert np.allclose(tr.positions[0], sc.params.q_start) and np.allclose(tr.positions[-1], sc.params.q_end)


@_known("evaluate(..., psi=0) returns sinr_sens = NaN for all-zero sensing combiners (psi = 1 raises clearly)")
def test_evaluate_never_returns_a_nan_sinr():
    rng = np.random.default_rng(0)
    K, Q, J = 2, 3, 1
    sc = at.Scenario(P(K=K, Q=Q, sensing_locations=((375.0, 175.0),)), np.array([[100.0, 500.0], [800.0, 600.0]]))
    w = 0.3 * (rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q)))
    v = rng.normal(size=(K, Q)) + 1j * rng.normal(size=(K, Q))
    r = 0.3 * (rng.normal(size=(J, Q)) + 1j * rng.normal(size=(J, Q)))
    m = at.evaluate(sc, (500.0, 500.0), at.Beams.from_vectors(w, v, r, np.zeros((J, Q))), 0)
    assert not np.any(np.isnan(m.sinr_sens))


@_known("Alg. 1 decides f = f_th by rounding: zeta 1 -> 1.1 gives f = 0.10000000000000009 > 0.1, 'decrease'")
def test_alg1_doubles_the_interval_at_f_equal_to_the_threshold():
    trace = at.aisac_trace([1.0, 1.1, 1.0, 1.0, 1.0], 0.1, 1, 8)
    assert trace[1]["decision"] == "increase"


def _reproduce_with(setting, tmp_path, capsys):
    """``reproduce fig7 --preset tiny --set SETTING``: its exit status and standard error."""
    from aisac_teach.reproduce.cli import main

    rc = main(["reproduce", "fig7", "--preset", "tiny", "--set", setting, "--out", str(tmp_path / "o"),
               "--cache", str(tmp_path / "c"), "--no-progress"])
    return rc, capsys.readouterr().err


@_known("reproduce --set grid_n=0 ends in a ZeroDivisionError traceback from settings.grid_params, before "
        "SystemParams checks the field")
def test_a_grid_of_zero_cells_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    rc, err = _reproduce_with("grid_n=0", tmp_path, capsys)
    assert rc == 2 and "grid_n" in err


@_known("reproduce --set 'q_start={[1]:2}' ends in a TypeError traceback: settings.parse_set catches only "
        "ValueError and SyntaxError from ast.literal_eval")
def test_an_unhashable_literal_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    rc, err = _reproduce_with("q_start={[1]:2}", tmp_path, capsys)
    assert rc == 2 and "q_start" in err
