import numpy as np
import pytest

import aisac_teach as at


def test_paper_scenario_is_seeded_and_inside(params):
    a = at.Scenario.paper(seed=7, params=params)
    b = at.Scenario.paper(seed=7, params=params)
    np.testing.assert_array_equal(a.ue_positions, b.ue_positions)
    assert a.ue_positions.shape == (6, 2)
    assert np.all((a.ue_positions >= 0) & (a.ue_positions <= params.area_m))
    np.testing.assert_array_equal(a.sensing_positions, np.array(params.sensing_locations))
    rng = np.random.default_rng(7)
    np.testing.assert_array_equal(a.ue_positions, rng.uniform(0, 1000, size=(6, 2)))


def test_grid_helpers(scenario):
    cc = scenario.cell_centers
    assert cc.shape == (20, 20, 2)
    np.testing.assert_allclose(cc[0, 10], [25.0, 525.0])
    assert scenario.start_cell == (0, 10) and scenario.end_cell == (19, 10)
    np.testing.assert_allclose(scenario.position_of(3, 4), [175.0, 225.0])
    for ix, iy in [(0, 0), (19, 19), (7, 13)]:
        assert scenario.index_of(scenario.position_of(ix, iy)) == (ix, iy)
    assert scenario.index_of((1000.0, 1000.0)) == (19, 19)
    # the paper's sensing locations are cell centres
    for loc in scenario.params.sensing_locations:
        ix, iy = scenario.index_of(loc)
        np.testing.assert_allclose(scenario.position_of(ix, iy), loc)
    with pytest.raises(ValueError, match="cell index"):
        scenario.position_of(20, 0)
    with pytest.raises(ValueError, match="inside"):
        scenario.index_of((-1.0, 3.0))


@pytest.mark.parametrize(
    "ue,sens,match",
    [
        (np.zeros((5, 2)), None, "K = 6"),
        (np.full((6, 2), 1001.0), None, "inside"),
        (np.zeros((6, 3)), None, "shape"),
        (np.zeros((6, 2)), np.zeros((2, 2)), "J = 3"),
        (np.zeros((6, 2)), -np.ones((3, 2)), "sensing_positions"),
    ],
)
def test_scenario_validation(params, ue, sens, match):
    with pytest.raises(ValueError, match=match):
        at.Scenario(params, ue, sens)


def test_index_of_a_nan_position_is_a_value_error():
    with pytest.raises(ValueError):
        at.Scenario.paper().index_of((np.nan, 0.0))


def test_position_of_a_fractional_index_is_a_value_error():
    with pytest.raises(ValueError):
        at.Scenario.paper().position_of(1.5, 0)


def test_position_of_takes_whole_valued_indices_and_refuses_others():
    sc = at.Scenario.paper()
    np.testing.assert_array_equal(sc.position_of(2.0, np.int64(3)), sc.position_of(2, 3))
    np.testing.assert_array_equal(sc.position_of(np.array([0.0, 1.0]), np.array([4, 5])),
                                  sc.position_of(np.array([0, 1]), np.array([4, 5])))
    for bad in ((True, 0), (0, np.inf), ("1", 0), (np.array([1.0, 1.5]), np.array([0, 0]))):
        with pytest.raises(ValueError, match="cell index"):
            sc.position_of(*bad)
