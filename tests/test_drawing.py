"""One style table and one way to draw (aisac_teach.drawing), and the grid helpers the chapters share."""

import itertools

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach import drawing as D  # noqa: E402
from aisac_teach import plotting as atp  # noqa: E402
from aisac_teach.reproduce import figures as F  # noqa: E402


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def test_every_builtin_has_one_style_and_styles_tell_them_apart():
    assert set(D.SCHEME_STYLES) == set(at.SCHEMES)
    assert set(D.METHOD_STYLES) == set(at.METHODS)
    assert set(D.BASELINE_STYLES) == {"optimised", *at.BASELINES}
    for table in (D.SCHEME_STYLES, D.METHOD_STYLES):
        assert len({(s.color, s.marker) for s in table.values()}) == len(table)
    assert len({s.ls for s in D.BASELINE_STYLES.values()}) == len(D.BASELINE_STYLES)  # curves differ by line style


def test_an_unknown_name_gets_a_plain_style_with_its_name_the_same_every_time():
    st = D.style("my_scheme")
    assert st.label == "my_scheme" and st == D.style("my_scheme")
    assert D.style("optt1") is D.SCHEME_STYLES["optt1"]
    assert D.style("optt1", D.METHOD_STYLES).label == "optt1"  # looked up in the table asked for only


def test_draw_area_marks_every_point_where_it_is(ax):
    p = at.SystemParams.paper()
    sc = at.Scenario.paper()
    out = D.draw_area(ax, area_m=p.area_m, grid_n=p.grid_n, ue_positions=sc.ue_positions,
                      sensing_positions=sc.sensing_positions, q_start=p.q_start, q_end=p.q_end, q=(10.0, 20.0))
    np.testing.assert_array_equal(np.c_[out["ue"].get_data()], sc.ue_positions)
    np.testing.assert_array_equal(np.c_[out["sensing"].get_data()], sc.sensing_positions)
    assert tuple(np.ravel(out["start"].get_data())) == p.q_start and tuple(np.ravel(out["end"].get_data())) == p.q_end
    assert tuple(np.ravel(out["uav"].get_data())) == (10.0, 20.0)
    assert ax.get_xlim() == (0.0, p.area_m) and ax.get_ylim() == (0.0, p.area_m)


def test_the_chapters_and_the_reproduced_fig5_draw_the_ues_alike(ax):
    sc = at.Scenario.paper()
    mine = atp.draw_scenario(ax, sc)["ue"]
    fig = F.draw("fig5", {
        "T": 3, "grid_n": 2, "area_m": 100.0, "ue_positions": [[10.0, 10.0]], "sensing_positions": [[50.0, 50.0]],
        "q_start_m": [25.0, 25.0], "q_end_m": [75.0, 25.0], "maps": {"0": [[1.0, 2.0], [3.0, None]],
                                                                      "1": [[1.0, 2.0], [3.0, None]]},
        "trajectories": [{"psi": 0, "scheme": "dp", "positions": [[25, 25], [75, 25], [75, 25]], "average": 2.0}]})
    theirs = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == mine.get_label()]
    assert len(theirs) == 1
    assert (theirs[0].get_marker(), theirs[0].get_color()) == (mine.get_marker(), mine.get_color())
    path = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("DP optimum")]
    assert path and path[0].get_color() == D.SCHEME_STYLES["dp"].color
    plt.close(fig)


def test_fig5_panels_share_the_colour_scale_of_their_one_colour_bar():
    """psi = 0 maps are usually higher: each panel scaled to its own range, the one bar misread one of them."""
    fig = F.draw("fig5", {
        "T": 3, "grid_n": 2, "area_m": 100.0, "ue_positions": [[10.0, 10.0]], "sensing_positions": [[60.0, 60.0]],
        "q_start_m": [25.0, 25.0], "q_end_m": [75.0, 25.0], "trajectories": [],
        "maps": {"0": [[10.0, 20.0], [15.0, None]], "1": [[1.0, 2.0], [1.5, float("-inf")]]}})
    norms = [(ax.images[0].norm.vmin, ax.images[0].norm.vmax) for ax in fig.axes[:2]]
    assert norms[0] == norms[1] == (1.0, 20.0)
    plt.close(fig)


def test_draw_trajectory_circles_hovering_cells_by_the_slots_spent(ax):
    pos = [[25, 25], [75, 25], [75, 25], [75, 25], [125, 25]]
    out = D.draw_trajectory(ax, pos, "optt2", offset_m=(1.0, -1.0))
    np.testing.assert_array_equal(np.c_[out["path"].get_data()], np.array(pos, float) + [1.0, -1.0])
    assert out["path"].get_label() == D.SCHEME_STYLES["optt2"].label
    np.testing.assert_array_equal(out["hover"].get_offsets(), [[76.0, 24.0]])
    assert out["hover"].get_sizes().tolist() == [30.0]
    assert D.draw_trajectory(ax, pos[:2], "dp")["hover"] is None  # no hovering: nothing circled


# ----------------------------------------------------------------------------
# grid helpers the chapters share
# ----------------------------------------------------------------------------
def test_local_maxima_hand_case():
    m = np.array([[1.0, 2.0, 1.0],
                  [0.0, -np.inf, 0.5],
                  [3.0, 0.0, np.nan]])
    king = at.grid_moves(at.SystemParams.paper())  # hover and the 8 neighbours
    assert at.local_maxima(m, king) == [(0, 1), (2, 0)]
    rook = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
    diag = np.array([[3.0, 0.0], [0.0, 2.0]])
    assert at.local_maxima(diag, king) == [(0, 0)]  # (1, 1) sees 3 one diagonal move away
    assert at.local_maxima(diag, rook) == [(0, 0), (1, 1)]  # without diagonal moves it does not


def test_local_maxima_match_brute_force_on_random_maps():
    rng = np.random.default_rng(3)
    moves = at.grid_moves(at.SystemParams.paper())
    for _ in range(20):
        m = rng.integers(0, 4, size=(5, 4)).astype(float)  # ties on purpose
        m[rng.random(m.shape) < 0.2] = -np.inf
        brute = []
        for ix, iy in itertools.product(range(5), range(4)):
            nb = [m[ix + dx, iy + dy] for dx, dy in moves[1:] if 0 <= ix + dx < 5 and 0 <= iy + dy < 4]
            if np.isfinite(m[ix, iy]) and m[ix, iy] >= max(nb):
                brute.append((ix, iy))
        assert at.local_maxima(m, moves) == brute
    with pytest.raises(ValueError, match="rate_map must be a 2-D array"):
        at.local_maxima(np.zeros(3), moves)


def _scenario(N=4):
    p = at.SystemParams.paper(area_m=200.0, grid_n=4, N=N, q_start=(25.0, 75.0), q_end=(175.0, 75.0),
                              sensing_locations=((75.0, 75.0),))
    return at.Scenario(p, at.drop_ues(p, 0))


@pytest.mark.parametrize("cells, ok", [
    ([(0, 1), (1, 1), (2, 1), (3, 1)], True),
    ([(0, 1), (1, 2), (2, 2), (3, 1)], True),          # diagonals are moves
    ([(0, 1), (1, 1), (2, 1)], False),                 # N - 1 cells
    ([(0, 1), (2, 1), (2, 1), (3, 1)], False),         # a jump of two cells (constraint (Pf))
    ([(1, 1), (1, 1), (2, 1), (3, 1)], False),         # not from q_I (constraint (Pg))
    ([(0, 1), (1, 1), (2, 1), (3, 2)], False),         # not to q_F
    ([(0, 1), (1, 1), (2, 1), (4, 1)], False),         # outside the grid
    ("not a path", False),
])
def test_is_valid_path(cells, ok):
    assert at.is_valid_path(_scenario(), cells) is ok


def test_is_valid_path_with_rates_refuses_infeasible_cells():
    sc = _scenario()
    cells = [(0, 1), (1, 1), (2, 1), (3, 1)]
    holes = lambda ix, iy, psi: -np.inf if (ix, iy, psi) == (2, 1, 1) else 1.0  # noqa: E731
    assert at.is_valid_path(sc, cells, 0, holes)
    assert not at.is_valid_path(sc, cells, 1, holes)


def test_points_of_the_wrong_shape_are_refused_by_name(ax):
    kw = dict(area_m=100.0, grid_n=2, ue_positions=[[10.0, 10.0]], sensing_positions=[[50.0, 50.0]],
              q_start=[25.0, 25.0], q_end=[75.0, 25.0])
    D.draw_area(ax, **kw)  # the good call draws
    with pytest.raises(ValueError, match="ue_positions"):
        D.draw_area(ax, **{**kw, "ue_positions": [[25.0, 75.0, 125.0], [525.0, 525.0, 525.0]]})  # transposed
    with pytest.raises(ValueError, match="q_end"):
        D.draw_area(ax, **{**kw, "q_end": [75.0, 25.0, 100.0]})
    with pytest.raises(ValueError, match="positions"):
        D.draw_trajectory(ax, np.zeros((4, 3)), "dp")
    assert len(D.draw_trajectory(ax, [25.0, 25.0], "dp")["path"].get_xdata()) == 1  # one waypoint as a pair


def test_plot_helpers_refuse_what_they_would_draw_wrong(ax):
    from aisac_teach import steering_vector

    a = steering_vector(0.5, 4)
    S = np.outer(a, a.conj())
    with pytest.raises(ValueError, match="labels"):
        atp.plot_beampattern(ax, np.stack([S, S, S]), labels=["only one"])
    (zero,) = atp.plot_beampattern(ax, np.zeros((4, 4)), db=True, floor_db=-40.0)
    assert np.all(zero.get_ydata() == -40.0)  # R = 0 radiates nothing: the floor, not 0 dB
    for bad in ([0, 0.5, 1], [0, 2, 1], [[0, 1], [1, 0]], []):
        with pytest.raises(ValueError, match="schedules"):
            atp.plot_schedules(ax, [bad])
    with pytest.raises(ValueError, match="labels"):
        atp.plot_schedules(ax, [[0, 1], [1, 1]], labels=["one"])


def _curve_data(values_by_x, drops):
    from aisac_teach.reproduce.experiments import _curve_rows

    pts = [{"x": x, "scheme": "optt1", "kind": "optimised", "schedule": sched, "values": list(v)}
           for x, v in values_by_x.items() for sched in ("psi=0", "psi=1")]
    return {"figure": "fig6a", "x_name": "T_s", "x": sorted(values_by_x), "rows": _curve_rows(pts),
            "method": "fast", "model": {}}


def _texts(fig):
    return [t.get_text() for t in fig.texts]


def test_a_mean_over_fewer_drops_is_drawn_open_and_said_under_the_figure():
    data = _curve_data({10: [1.0, 2.0, None], 20: [2.0, 3.0, 4.0]}, 3)
    fig = F.draw("fig6a", data)
    assert F.PARTIAL_NOTE in _texts(fig)
    ax = fig.axes[0]
    open_markers = [ln for ln in ax.lines if ln.get_linestyle() == "None" and ln.get_markerfacecolor() == "white"]
    assert {float(x) for ln in open_markers for x in ln.get_xdata()} == {10.0}  # the point with 2 of 3 drops
    plt.close(fig)


def test_complete_drops_draw_no_open_marker_and_no_note():
    fig = F.draw("fig6a", _curve_data({10: [1.0, 2.0], 20: [2.0, 3.0]}, 2))
    assert F.PARTIAL_NOTE not in _texts(fig)
    assert not [ln for ln in fig.axes[0].lines if ln.get_markerfacecolor() == "white"]
    plt.close(fig)
