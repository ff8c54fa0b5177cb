import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach import plotting as atp  # noqa: E402


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


@pytest.mark.parametrize("Q", [4, 12])
@pytest.mark.parametrize("theta0_deg", [10.0, 35.0, 70.0])
def test_beampattern_peaks_at_steered_angle(Q, theta0_deg):
    theta0 = np.radians(theta0_deg)
    a = at.steering_vector(theta0, Q)
    th, P = atp.beampattern(np.outer(a, a.conj()))
    assert P.shape == (1, th.size)
    assert abs(th[P[0].argmax()] - theta0) < np.radians(0.2)
    # Peak value |a^H a|^2 = Q^2 and the pattern never exceeds it.
    assert P[0].max() == pytest.approx(Q**2, rel=1e-3)
    assert np.all(P <= Q**2 * (1 + 1e-12)) and np.all(P >= -1e-9)


def test_beampattern_stack_and_sum_of_covariances():
    Q = 8
    a1, a2 = at.steering_vector(np.radians(20), Q), at.steering_vector(np.radians(60), Q)
    S = np.stack([np.outer(a1, a1.conj()), 2 * np.outer(a2, a2.conj())])
    th, P = atp.beampattern(S)
    assert P.shape == (2, th.size)
    _, Psum = atp.beampattern(S.sum(axis=0))
    np.testing.assert_allclose(Psum[0], P.sum(axis=0), rtol=1e-10, atol=1e-9)
    # Each curve peaks at its own angle.
    assert abs(np.degrees(th[P[0].argmax()]) - 20) < 0.2
    assert abs(np.degrees(th[P[1].argmax()]) - 60) < 0.2


def test_beampattern_rejects_bad_shapes():
    with pytest.raises(ValueError):
        atp.beampattern(np.ones(4))
    with pytest.raises(ValueError, match="Q = 3"):
        atp.beampattern(np.eye(4), Q=3)


def test_plot_beampattern_db_normalised(ax):
    a = at.steering_vector(np.radians(40), 12)
    lines = atp.plot_beampattern(ax, np.outer(a, a.conj()), labels=["w"], marks={"UE 1": np.radians(40)})
    x, y = lines[0].get_data()
    assert y.max() == pytest.approx(0.0, abs=1e-9)
    assert abs(x[y.argmax()] - 40.0) < 0.2


def test_steering_correlation_rings(scenario):
    q = np.array([500.0, 500.0])
    ref = np.array([800.0, 500.0])
    x, y, corr = atp.steering_correlation(scenario, q, ref, n=201)
    assert corr.shape == (201, 201) and np.all(corr <= 1 + 1e-12)
    # On the lattice, (800, 500) and the points at the same distance (200, 500), (500, 800), (500, 200)
    for px, py in [(800, 500), (200, 500), (500, 800), (500, 200)]:
        ix, iy = np.argmin(abs(x - px)), np.argmin(abs(y - py))
        assert corr[ix, iy] == pytest.approx(1.0, abs=1e-9)
    # The UAV's own position (theta = 0) is at a different distance: correlation below 1.
    assert corr[100, 100] < 0.9


def test_grid_values_and_heatmap_orientation(scenario, ax):
    n = scenario.params.grid_n
    vals = atp.grid_values(scenario, lambda q: q[0] + 1000 * q[1])
    assert vals.shape == (n, n)
    ix, iy = 3, 11
    qx, qy = scenario.position_of(ix, iy)
    assert vals[ix, iy] == pytest.approx(qx + 1000 * qy)
    vals[0, 1] = -np.inf  # an infeasible cell is left blank
    im = atp.heatmap(ax, vals, scenario, label="test")
    arr = im.get_array()
    assert arr.shape == (n, n)
    # Image row = iy, column = ix, origin lower left.
    assert arr[iy, ix] == pytest.approx(vals[ix, iy])
    assert np.ma.is_masked(arr[1, 0])
    assert im.get_extent() == [0, scenario.params.area_m, 0, scenario.params.area_m]
    with pytest.raises(ValueError, match="grid's shape"):
        atp.heatmap(ax, np.zeros((n, n + 1)), scenario)


def test_draw_scenario_marks_every_point(scenario, ax):
    out = atp.draw_scenario(ax, scenario, q=(525.0, 525.0), trajectory=[(25, 525), (75, 525)])
    np.testing.assert_allclose(np.c_[out["ue"].get_data()], scenario.ue_positions)
    np.testing.assert_allclose(np.c_[out["sensing"].get_data()], scenario.sensing_positions)
    assert tuple(np.ravel(out["start"].get_data())) == scenario.params.q_start
    assert tuple(np.ravel(out["end"].get_data())) == scenario.params.q_end
    assert "uav" in out and "trajectory" in out
    assert ax.get_xlim() == (0.0, scenario.params.area_m)


def test_plot_schedules_one_box_per_sensing_slot(ax):
    psi = {f"policy {k}": at.sensing_schedule(k, 20) for k in (1, 2, 3, 4)}
    artists = atp.plot_schedules(ax, psi)
    assert [len(a.get_paths()) for a in artists] == [int(s.sum()) for s in psi.values()]
    # The boxes sit at the sensing slots (1-based centres).
    xs = sorted(round(p.get_extents().x0 + 0.5) for p in artists[1].get_paths())
    assert xs == at.sensing_slots(psi["policy 2"]).tolist()


def test_markdown_table():
    text = atp.markdown_table(["a", "b"], [[1, "x|y"], [2.5, None]])
    lines = text.splitlines()
    assert len(lines) == 4 and lines[0] == "| a | b |"
    assert r"x\|y" in lines[2]
    with pytest.raises(ValueError):
        atp.markdown_table(["a"], [[1, 2]])
