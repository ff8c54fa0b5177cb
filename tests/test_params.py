import dataclasses
import math

import numpy as np
import pytest

import aisac_teach as at


def test_paper_values_and_linear_units():
    p = at.SystemParams.paper()
    assert (p.K, p.Q, p.N, p.J, p.grid_n) == (6, 12, 20, 3, 20)
    assert p.period_s == 20.0 and p.cell_m == 50.0
    assert p.beta0 == pytest.approx(1e-4)
    assert p.ue_power_w == pytest.approx(10 ** (-0.5))
    assert p.pmax_w == pytest.approx(10 ** 0.7)
    assert p.noise_w == pytest.approx(1e-14)
    assert p.sinr_sens_min == pytest.approx(10 ** 0.3)
    assert p.max_step_m == pytest.approx(50 * math.sqrt(2))


def test_literal_reading():
    p = at.SystemParams.literal()
    assert p.altitude_m == 100.0 and p.sinr_dl_min_db == 0.3 and p.sinr_ul_min_db == 0.3 and p.ul_qos == "echo"


def test_durations_follow_eq5():
    p = at.SystemParams.paper()
    assert p.durations_s(1) == (0.5, 0.25, 0.25)
    assert p.durations_s(0) == (0.5, 0.0, 0.5)
    np.testing.assert_allclose(p.rate_weights(1), [1.0, 0.5, 0.5])
    np.testing.assert_allclose(p.rate_weights(0), [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="psi"):
        p.durations_s(2)


def test_frozen_and_replace_revalidates():
    p = at.SystemParams.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.Q = 3
    assert dataclasses.replace(p, Q=8).Q == 8
    with pytest.raises(ValueError, match="Q"):
        dataclasses.replace(p, Q=0)


BAD_VALUES = [
    ("K", 0), ("K", 2.5), ("K", True), ("K", 1000),
    ("Q", 0), ("Q", "12"),
    ("N", 0), ("N", 1.0),
    ("tau_s", 0.0), ("tau_s", -1.0), ("tau_s", math.inf),
    ("area_m", 0.0), ("area_m", math.nan),
    ("grid_n", 0), ("grid_n", 2.0),
    ("altitude_m", 0.0), ("altitude_m", -5.0),
    ("beta0_db", 1.0), ("beta0_db", math.nan),
    ("ue_power_dbm", 1e3), ("ue_power_dbm", "25"),
    ("pmax_dbm", math.inf),
    ("noise_dbm", 100.0),
    ("rcs", 0.0), ("rcs", -1.0),
    ("sinr_dl_min_db", math.nan),
    ("sinr_ul_min_db", 1e3),
    ("sinr_sens_min_db", None),
    ("processing_gain_db", math.inf),
    ("carrier_hz", 0.0),
    ("dl_fraction", 0.0), ("dl_fraction", 1.0),
    ("echo_fraction", -0.1), ("echo_fraction", 1.1),
    ("vmax_mps", 0.0),
    ("q_start", (-1.0, 5.0)), ("q_start", (5.0,)), ("q_start", (1e4, 5.0)),
    ("q_end", (5.0, 2000.0)), ("q_end", "ab"),
    ("sensing_locations", ()), ("sensing_locations", ((1.0, 2.0), (3.0, -4.0))), ("sensing_locations", 5),
    ("ul_qos", "both"),
    ("sensing_model", "sonar"), ("sensing_model", None), ("sensing_model", ["radar"]), ("sensing_model", "Radar"),
]


@pytest.mark.parametrize("name,value", BAD_VALUES)
def test_every_field_is_validated(name, value):
    with pytest.raises(ValueError) as err:
        at.SystemParams.paper(**{name: value})
    assert name in str(err.value)


def test_every_field_has_a_documented_source():
    fields = {f.name for f in dataclasses.fields(at.SystemParams)}
    assert fields == set(at.PARAMETER_SOURCES)
    assert fields == {n for n, _ in BAD_VALUES}  # every field has a validation test


def test_sensing_locations_define_J():
    p = at.SystemParams.paper(sensing_locations=[[100, 100]])
    assert p.J == 1 and p.sensing_locations == ((100.0, 100.0),)
    hash(p)  # stays hashable: usable as a cache key


def test_default_carrier_matches_the_printed_beta0():
    # beta_0 = -40 dB at 1 m is the free-space gain (lambda / 4 pi)^2 of f_c = 2.39 GHz: the default
    # carrier (which the radar sensing model's lambda uses) agrees with it to 0.1 dB
    p = at.SystemParams.paper()
    lam_m = at.channels.__globals__["SPEED_OF_LIGHT_MPS"] / p.carrier_hz
    assert abs(20 * math.log10(lam_m / (4 * math.pi)) - p.beta0_db) < 0.1


def test_the_link_budget_guard_rejects_a_radar_budget_beyond_double_precision():
    with pytest.raises(ValueError, match="link budget"):
        at.SystemParams.paper(K=2, Q=3, sensing_locations=((375.0, 175.0), (600.0, 800.0)), sensing_model="radar", carrier_hz=1.0,
          rcs=10.0, ul_qos="echo")


def test_the_link_budget_guard_accepts_a_radar_budget_well_inside_double_precision():
    assert at.SystemParams.paper(sensing_model="radar", rcs=1000.0).rcs == 1000.0


def test_rate_map_keys_take_numpy_scalars_and_equal_values_give_one_key():
    key = at.rate_map_key(at.Scenario.paper(params=at.SystemParams.paper(K=3)), 0)
    assert at.rate_map_key(at.Scenario.paper(params=at.SystemParams.paper(K=np.int64(3))), 0) == key
    assert at.rate_map_key(at.Scenario.paper(params=at.SystemParams.paper(altitude_m=100)), 0) == \
        at.rate_map_key(at.Scenario.paper(params=at.SystemParams.paper(altitude_m=100.0)), 0)


def test_a_slot_length_with_an_infinite_step_is_a_value_error_naming_it():
    with pytest.raises(ValueError, match="tau_s"):
        at.SystemParams.paper(tau_s=1e308)
