"""Trajectory schemes against brute force on small grids, with synthetic rates.

Everything here uses synthetic rate functions ``rates(ix, iy, psi)`` (random
throughputs with infeasible holes), so no beamforming is run.  The reference
for every claim is an independent brute-force enumeration of all feasible grid
paths written below.
"""

import dataclasses
import itertools
import math

import numpy as np
import pytest

import aisac_teach as at

CELL_M = 50.0
NEG = -math.inf


# ----------------------------------------------------------------------------
# helpers (independent of the implementation)
# ----------------------------------------------------------------------------
def small_scenario(grid_n=4, N=5, start=(0, 1), end=(3, 2), **changes):
    def centre(c):
        return ((c[0] + 0.5) * CELL_M, (c[1] + 0.5) * CELL_M)

    p = at.SystemParams.paper(
        area_m=CELL_M * grid_n,
        grid_n=grid_n,
        N=N,
        q_start=centre(start),
        q_end=centre(end),
        sensing_locations=(centre((0, 0)),),
        **changes,
    )
    return at.Scenario(p, np.full((p.K, 2), CELL_M / 2))


def allowed_offsets(radius_cells):
    """All integer offsets within the radius (the definition of (Pf) on the grid)."""
    k = int(math.floor(radius_cells + 1e-9))
    return [(dx, dy) for dx in range(-k, k + 1) for dy in range(-k, k + 1) if math.hypot(dx, dy) <= radius_cells + 1e-9]


def table_rates(table):
    return lambda ix, iy, psi: float(table[psi, ix, iy])


def random_table(rng, grid_n, hole=0.25):
    t = rng.uniform(0.0, 10.0, size=(2, grid_n, grid_n))
    t[rng.random(t.shape) < hole] = NEG
    return t


def brute_force_paths(sc, psi, table, offsets=None):
    """Every feasible grid path from q_I to q_F: depth-first over all move sequences.

    Branches are cut only when they leave the grid, hit an infeasible cell or can
    no longer reach q_F (Chebyshev-scaled distance check with the largest move).
    """
    p = sc.params
    n, N = p.grid_n, p.N
    offsets = allowed_offsets(p.max_step_m / p.cell_m) if offsets is None else offsets
    reach = max(max(abs(dx), abs(dy)) for dx, dy in offsets)
    start, end = sc.start_cell, sc.end_cell
    paths = []

    def ok(c, t):
        return 0 <= c[0] < n and 0 <= c[1] < n and table[psi[t], c[0], c[1]] > NEG

    def go(path):
        t = len(path) - 1
        c = path[-1]
        if max(abs(c[0] - end[0]), abs(c[1] - end[1])) > reach * (N - 1 - t):
            return
        if t == N - 1:
            if c == end:
                paths.append(tuple(path))
            return
        for dx, dy in offsets:
            nxt = (c[0] + dx, c[1] + dy)
            if ok(nxt, t + 1):
                go(path + [nxt])

    if ok(start, 0):
        go([start])
    return paths


def path_value(path, psi, table):
    return float(np.mean([table[psi[t], c[0], c[1]] for t, c in enumerate(path)]))


def cells_of(tr):
    return tuple(map(tuple, tr.cells.tolist()))


def random_case(rng, grid_n=4, N=6, vmax=None):
    start = (0, int(rng.integers(grid_n)))
    end = (grid_n - 1, int(rng.integers(grid_n)))
    changes = {} if vmax is None else {"vmax_mps": vmax}
    sc = small_scenario(grid_n=grid_n, N=N, start=start, end=end, **changes)
    table = random_table(rng, grid_n, hole=float(rng.uniform(0.1, 0.4)))
    psi = rng.integers(0, 2, size=N)
    return sc, psi, table


# ----------------------------------------------------------------------------
# grid map
# ----------------------------------------------------------------------------
def test_default_moves_are_hovering_and_the_8_neighbours(params):
    m = at.grid_moves(params)
    assert m[0].tolist() == [0, 0]
    assert sorted(map(tuple, m.tolist())) == sorted(itertools.product((-1, 0, 1), repeat=2))


@pytest.mark.parametrize(
    "vmax, tau, count",
    [
        (50.0, 1.0, 5),
        (100.0, 1.0, 13),
        (50.0 * math.sqrt(2), 2.0, 25),  # 2 sqrt(2) cells: the (2, 2) jump fits exactly
        (40.0, 1.0, 1),
        (50.0 * math.sqrt(2), 1.0, 9),
        (70.710678118, 1.0, 9),  # a rounded V_max still reaches the diagonal (tolerance)
    ],
)
def test_moves_follow_vmax_tau_with_the_distance_not_its_square(vmax, tau, count):
    p = at.SystemParams.paper(vmax_mps=vmax, tau_s=tau)
    m = at.grid_moves(p)
    assert len(m) == count
    assert set(map(tuple, m.tolist())) == set(allowed_offsets(vmax * tau / p.cell_m))


def test_min_moves_is_chebyshev_for_8_neighbours_and_manhattan_for_4(scenario):
    n = scenario.params.grid_n
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    d8 = at.min_moves(scenario, (3, 7))
    assert np.array_equal(d8, np.maximum(abs(ix - 3), abs(iy - 7)))
    sc4 = at.Scenario(dataclasses.replace(scenario.params, vmax_mps=50.0), scenario.ue_positions)
    assert np.array_equal(at.min_moves(sc4, (3, 7)), abs(ix - 3) + abs(iy - 7))


def test_erratum_n20_every_move_advances_one_column_no_hovering(scenario):
    """N = 20 on the 20 x 20 grid from (25,525) to (975,525): slot n is in column n, no hovering."""
    geo = at.geometric_reach(scenario)
    assert geo.shape == (20, 20, 20)
    for t in range(20):
        assert set(np.argwhere(geo[t])[:, 0].tolist()) == {t}
    rng = np.random.default_rng(0)
    table = random_table(rng, 20, hole=0.1)
    table[:, :, 10] = rng.uniform(0, 10, size=(2, 20))  # keep the straight row feasible
    for scheme in at.SCHEMES:
        tr = at.plan_trajectory(scenario, 1, scheme, rates=table_rates(table))
        assert tr.cells[:, 0].tolist() == list(range(20))
        assert tr.hover_slots == 0


def test_reachable_set_matches_brute_force_and_excludes_dead_ends():
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(30):
        sc, psi, table = random_case(rng)
        paths = brute_force_paths(sc, psi, table)
        reach = at.reachable_cells(sc, psi, rates=table_rates(table))
        for t in range(sc.params.N):
            assert set(map(tuple, np.argwhere(reach[t]).tolist())) == {path[t] for path in paths}
        checked += bool(paths)
    assert checked >= 10


def test_no_scheme_walks_into_a_dead_end():
    """A 100-rate pocket at (1, 4) next to the start, whose only feasible continuation is hovering in it."""
    sc = small_scenario(grid_n=5, N=7, start=(0, 3), end=(4, 2))
    psi = np.array([0, 1, 1, 1, 1, 1, 1])
    table = np.ones((2, 5, 5))
    table[1, 1, 4] = 100.0
    for c in [(0, 3), (0, 4), (1, 3), (2, 3), (2, 4)]:  # the pocket's exits when sensing
        table[1, c[0], c[1]] = NEG
    rates = table_rates(table)
    reach = at.reachable_cells(sc, psi, rates=rates)
    assert not reach[1, 1, 4]  # feasible at slot 2, but q_F cannot be reached from it
    paths = set(brute_force_paths(sc, psi, table))
    assert paths
    for scheme in at.SCHEMES:
        tr = at.plan_trajectory(sc, psi, scheme, rates=rates)
        assert cells_of(tr) in paths
        assert (1, 4) not in cells_of(tr)


# ----------------------------------------------------------------------------
# every scheme: valid paths, dp exact, rollout never worse than greedy
# ----------------------------------------------------------------------------
def check_valid(tr, sc, psi, table):
    p = sc.params
    assert tr.cells.shape == (p.N, 2) and tr.positions.shape == (p.N, 2)
    assert tuple(tr.cells[0]) == sc.start_cell and tuple(tr.cells[-1]) == sc.end_cell
    assert np.allclose(tr.positions[0], p.q_start) and np.allclose(tr.positions[-1], p.q_end)
    steps = np.linalg.norm(np.diff(tr.positions, axis=0), axis=1)
    assert np.all(steps <= p.max_step_m * (1 + 1e-9))  # (Pf): at most V_max tau per slot
    expected = [table[psi[t], c[0], c[1]] for t, c in enumerate(tr.cells)]
    assert np.allclose(tr.slot_throughput, expected) and np.all(np.isfinite(tr.slot_throughput))
    assert math.isclose(tr.average, float(np.mean(expected)))


@pytest.mark.parametrize("vmax", [None, 100.0])
def test_dp_equals_brute_force_and_schemes_are_valid(vmax):
    rng = np.random.default_rng(2024 if vmax is None else 7)
    feasible = infeasible = 0
    for _ in range(40):
        sc, psi, table = random_case(rng, N=5 if vmax else 6, vmax=vmax)
        paths = brute_force_paths(sc, psi, table)
        rates = table_rates(table)
        if not paths:
            infeasible += 1
            for scheme in at.SCHEMES:
                with pytest.raises(at.InfeasibleError):
                    at.plan_trajectory(sc, psi, scheme, rates=rates)
            continue
        feasible += 1
        best = max(path_value(path, psi, table) for path in paths)
        dp = at.plan_trajectory(sc, psi, "dp", rates=rates)
        assert math.isclose(dp.average, best, rel_tol=1e-12)
        assert cells_of(dp) in set(paths)
        for scheme in ("optt1", "optt2"):
            tr = at.plan_trajectory(sc, psi, scheme, rates=rates)
            check_valid(tr, sc, psi, table)
            assert cells_of(tr) in set(paths)
            assert tr.average <= dp.average + 1e-12
        try:
            fx = at.plan_trajectory(sc, psi, "fixst", rates=rates)
        except at.InfeasibleError as err:
            assert err.slot is None  # FixST's shape only; a feasible path exists
        else:
            check_valid(fx, sc, psi, table)
            assert fx.average <= dp.average + 1e-12
    assert feasible >= 10 and infeasible >= 1


def test_rollout_optt1_never_worse_than_greedy_optt2_and_sometimes_better():
    rng = np.random.default_rng(5)
    strictly_better = gap_to_dp = 0
    cases = 0
    while cases < 150:
        sc, psi, table = random_case(rng, grid_n=int(rng.integers(3, 7)), N=int(rng.integers(4, 10)))
        rates = table_rates(table)
        try:
            o2 = at.plan_trajectory(sc, psi, "optt2", rates=rates)
        except at.InfeasibleError:
            continue
        cases += 1
        o1 = at.plan_trajectory(sc, psi, "optt1", rates=rates)
        dp = at.plan_trajectory(sc, psi, "dp", rates=rates)
        assert o2.average <= o1.average + 1e-12 <= dp.average + 2e-12
        strictly_better += o1.average > o2.average + 1e-9
        gap_to_dp += dp.average > o1.average + 1e-9
    assert strictly_better > 0 and gap_to_dp > 0  # the bounds are not trivially tight


def test_optt2_takes_the_best_reachable_cell_each_slot():
    rng = np.random.default_rng(8)
    for _ in range(25):
        sc, psi, table = random_case(rng)
        paths = brute_force_paths(sc, psi, table)
        if not paths:
            continue
        path = cells_of(at.plan_trajectory(sc, psi, "optt2", rates=table_rates(table)))
        for t in range(sc.params.N - 1):
            options = {q[t + 1] for q in paths if q[: t + 1] == path[: t + 1]}
            chosen = table[psi[t + 1], path[t + 1][0], path[t + 1][1]]
            assert chosen == max(table[psi[t + 1], c[0], c[1]] for c in options)


def test_optt1_takes_the_first_step_with_the_best_greedy_continuation():
    rng = np.random.default_rng(9)

    def greedy_total(prefix, paths, psi, table):
        prefix = list(prefix)
        total = table[psi[len(prefix) - 1], prefix[-1][0], prefix[-1][1]]
        while len(prefix) < len(paths[0]):
            t = len(prefix)
            options = sorted({q[t] for q in paths if q[:t] == tuple(prefix)})
            nxt = max(options, key=lambda c: table[psi[t], c[0], c[1]])
            prefix.append(nxt)
            total += table[psi[t], nxt[0], nxt[1]]
        return total

    for _ in range(20):
        sc, psi, table = random_case(rng)
        paths = brute_force_paths(sc, psi, table)
        if not paths:
            continue
        path = cells_of(at.plan_trajectory(sc, psi, "optt1", rates=table_rates(table)))
        for t in range(sc.params.N - 1):
            options = {q[t + 1] for q in paths if q[: t + 1] == path[: t + 1]}
            scores = {c: greedy_total(path[: t + 1] + (c,), paths, psi, table) for c in options}
            assert math.isclose(scores[path[t + 1]], max(scores.values()), rel_tol=1e-12)


def test_optt1_sees_past_a_greedy_lure():
    """Greedy takes the slightly better neighbour and misses the hotspot behind the other one."""
    sc = small_scenario(grid_n=5, N=7, start=(0, 2), end=(4, 2))
    table = np.ones((2, 5, 5))
    table[:, 1, 3] = 2.0  # the lure: best neighbour of the start
    table[:, 1, 1] = 1.5
    table[:, 2, 0] = 20.0  # the hotspot, next to (1, 1), three moves from (1, 3)
    rates = table_rates(table)
    o2 = at.plan_trajectory(sc, 0, "optt2", rates=rates)
    o1 = at.plan_trajectory(sc, 0, "optt1", rates=rates)
    assert tuple(o2.cells[1]) == (1, 3) and tuple(o1.cells[1]) == (1, 1)
    assert o1.average > o2.average


# ----------------------------------------------------------------------------
# FixST
# ----------------------------------------------------------------------------
def fixst_shape(tr, sc):
    """(hover cell, first slot there, last slot there) of a straight-hover-straight path, checked."""
    c = [tuple(x) for x in tr.cells.tolist()]
    start, end = sc.start_cell, sc.end_cell
    cheb = lambda a, b: max(abs(a[0] - b[0]), abs(a[1] - b[1]))  # noqa: E731
    best = None
    for h in set(c):
        i, j = c.index(h), len(c) - 1 - c[::-1].index(h)
        if all(x == h for x in c[i : j + 1]) and i == cheb(start, h) and len(c) - 1 - j == cheb(h, end):
            if best is None or j - i > best[2] - best[1]:
                best = (h, i, j)
    assert best is not None, "not full speed to a hovering cell and full speed on"
    h, i, j = best
    for leg, a, b in ((c[: i + 1], start, h), (c[j:], h, end)):  # straight: near the segment
        a, b = np.array(a, float), np.array(b, float)
        for x in leg:
            x = np.array(x, float)
            s = 0.0 if np.allclose(a, b) else np.clip(np.dot(x - a, b - a) / np.dot(b - a, b - a), 0, 1)
            assert np.linalg.norm(x - (a + s * (b - a))) <= math.sqrt(0.5) + 1e-9
    return best


def test_fixst_hovers_at_the_hotspot_as_long_as_possible(scenario):
    sc = at.Scenario(dataclasses.replace(scenario.params, N=50), scenario.ue_positions)
    table = np.ones((2, 20, 20))
    table[:, 10, 3] = 30.0
    tr = at.plan_trajectory(sc, 1, "fixst", rates=table_rates(table))
    h, i, j = fixst_shape(tr, sc)
    assert h == (10, 3) and i == 10 and j == 49 - 9  # 10 moves there, 9 moves on: 31 slots at h
    assert tr.hover_slots == 30


def test_fixst_avoids_a_hotspot_whose_straight_leg_is_blocked(scenario):
    sc = at.Scenario(dataclasses.replace(scenario.params, N=50), scenario.ue_positions)
    table = np.ones((2, 20, 20))
    table[:, 10, 3] = 30.0
    table[:, 10, 16] = 29.0
    free = at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table))
    assert fixst_shape(free, sc)[0] == (10, 3)
    on_leg = tuple(free.cells[5])
    table[:, on_leg[0], on_leg[1]] = NEG  # block the straight leg from q_I to the hotspot
    blocked = at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table))
    assert on_leg not in cells_of(blocked) and fixst_shape(blocked, sc)[0] == (10, 16)
    assert blocked.average < free.average


def test_fixst_shape_on_random_maps():
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(40):
        sc, psi, table = random_case(rng, grid_n=5, N=9)
        try:
            tr = at.plan_trajectory(sc, psi, "fixst", rates=table_rates(table))
        except at.InfeasibleError:
            continue
        fixst_shape(tr, sc)
        seen += 1
    assert seen >= 5


# ----------------------------------------------------------------------------
# infeasibility, evaluations, input checks
# ----------------------------------------------------------------------------
def test_infeasible_schedule_names_the_first_slot_without_a_feasible_reachable_cell():
    sc = small_scenario(grid_n=4, N=4, start=(0, 1), end=(3, 1))  # one column per slot
    table = np.ones((2, 4, 4))
    table[1, 2, :] = NEG  # column 2 is infeasible when sensing
    rates = table_rates(table)
    for scheme in at.SCHEMES:
        at.plan_trajectory(sc, [0, 0, 0, 0], scheme, rates=rates)
        at.plan_trajectory(sc, [1, 1, 0, 1], scheme, rates=rates)
        with pytest.raises(at.InfeasibleError, match=r"slot 3 \(psi = 1\) is the first slot") as err:
            at.plan_trajectory(sc, [0, 1, 1, 0], scheme, rates=rates)
        assert err.value.slot == 3


@pytest.mark.parametrize("cell, slot, what", [((0, 1), 1, "start cell"), ((3, 2), 5, "end cell")])
def test_infeasible_start_or_end_is_named(cell, slot, what):
    sc = small_scenario()
    table = np.ones((2, 4, 4))
    table[:, cell[0], cell[1]] = NEG
    for scheme in at.SCHEMES:
        with pytest.raises(at.InfeasibleError, match=what) as err:
            at.plan_trajectory(sc, 0, scheme, rates=table_rates(table))
        assert err.value.slot == slot


def test_too_slow_uav_cannot_reach_the_end():
    sc = small_scenario(N=3)  # q_F is 3 moves away, 2 fit
    with pytest.raises(at.InfeasibleError, match="only N - 1 = 2 moves fit"):
        at.plan_trajectory(sc, 0, "dp", rates=lambda ix, iy, psi: 1.0)


def test_evaluations_count_distinct_backend_calls():
    rng = np.random.default_rng(1)
    sc, psi, table = random_case(rng, grid_n=5, N=8)
    table[table == NEG] = 1.0
    for scheme in at.SCHEMES:
        calls = []

        def rates(ix, iy, p):
            calls.append((ix, iy, p))
            return table[p, ix, iy]

        tr = at.plan_trajectory(sc, psi, scheme, rates=rates)
        assert tr.evaluations == len(calls) == len(set(calls)) == tr.lookups
    geo = at.geometric_reach(sc)
    dp = at.plan_trajectory(sc, 1, "dp", rates=table_rates(table))
    assert dp.evaluations == int(np.any(geo, axis=0).sum())  # every reachable cell once per psi
    o2 = at.plan_trajectory(sc, 1, "optt2", rates=table_rates(table))
    assert o2.evaluations < dp.evaluations


def test_precomputed_maps_spend_no_evaluations():
    rng = np.random.default_rng(4)
    sc, psi, table = random_case(rng, grid_n=5, N=8)
    table[table == NEG] = 2.0
    via_map = at.plan_trajectory(sc, psi, "optt1", rates={0: table[0], 1: table[1]})
    via_fn = at.plan_trajectory(sc, psi, "optt1", rates=table_rates(table))
    assert via_map.evaluations == 0 and via_map.lookups == via_fn.evaluations > 0
    assert np.array_equal(via_map.cells, via_fn.cells)


def test_default_rates_run_the_backend_lazily_with_a_cell_psi_cache(monkeypatch):
    import aisac_teach.trajectory.rates as rm  # where BeamformingRates finds its default backend

    sc = small_scenario(grid_n=5, N=8, start=(0, 2), end=(4, 2))
    calls = []

    def fake(scenario, q, psi, method):
        calls.append((tuple(q), psi, method))
        return 1.0 + q[0] / 1000 - abs(q[1] - 125.0) / 500 + 0.1 * psi

    monkeypatch.setattr(rm, "beamforming_rate", fake)
    tr = at.plan_trajectory(sc, [1, 0, 1, 0, 1, 0, 1, 0], "optt1")
    assert tr.evaluations == len(calls) == len(set(calls)) > 0
    assert all(m == "fast" for _, _, m in calls)
    shared = at.BeamformingRates(sc)
    first = at.plan_trajectory(sc, 1, "optt2", rates=shared)
    again = at.plan_trajectory(sc, 1, "optt2", rates=shared)
    assert first.evaluations > 0 and again.evaluations == 0 and again.lookups == first.lookups


def test_scalar_psi_is_the_constant_schedule():
    rng = np.random.default_rng(6)
    sc, _, table = random_case(rng, grid_n=5, N=8)
    table[table == NEG] = 0.5
    a = at.plan_trajectory(sc, 1, "dp", rates=table_rates(table))
    b = at.plan_trajectory(sc, np.ones(8, dtype=int), "dp", rates=table_rates(table))
    assert np.array_equal(a.cells, b.cells) and a.psi.tolist() == [1] * 8


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scheme": "astar"}, r"scheme must be one of \('optt1', 'optt2', 'fixst', 'fixst_best', 'dp'\)"),
        ({"psi": [0, 1]}, r"psi must be 0, 1 or an array of N = 5"),
        ({"psi": [0, 2, 0, 1, 0]}, r"psi must hold only the integers 0 and 1"),
        ({"psi": 3}, r"psi must be 0 or 1"),
        ({"rates": 5}, r"rates must be None"),
        ({"rates": lambda ix, iy, psi: float("nan")}, r"finite throughput or -inf"),
        ({"rates": {0: np.ones((3, 3))}}, r"rate maps must have shape"),
    ],
)
def test_bad_input_raises_a_clear_value_error(kwargs, match):
    args = {"psi": 0, "scheme": "dp", "rates": lambda ix, iy, psi: 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        at.plan_trajectory(small_scenario(), args["psi"], args["scheme"], rates=args["rates"])


def test_result_is_read_only_and_prints_briefly():
    tr = at.plan_trajectory(small_scenario(), 0, "dp", rates=lambda ix, iy, psi: 1.0 + ix)
    with pytest.raises(ValueError):
        tr.cells[0, 0] = 3
    assert repr(tr).startswith("Trajectory(scheme='dp', N=5, average=")


def test_an_unreachable_end_cell_is_named_unreachable_not_a_move_count():
    with pytest.raises(at.InfeasibleError) as err:
        at.plan_trajectory(at.Scenario.paper(params=at.SystemParams.paper(vmax_mps=1.0)), 0, "dp", rates=lambda i, j, p: 1.0)
    assert "401 moves" not in str(err.value) and "unreachable" in str(err.value)


def test_a_start_off_every_cell_centre_is_refused_or_kept():
    sc = at.Scenario.paper(params=at.SystemParams.paper(grid_n=7, vmax_mps=203.0))
    try:
        tr = at.plan_trajectory(sc, 0, "dp", rates=lambda i, j, p: 1.0)
    except ValueError as err:
        assert "q_start" in str(err) and "cell centre" in str(err)
        return
    assert np.allclose(tr.positions[0], sc.params.q_start) and np.allclose(tr.positions[-1], sc.params.q_end)


def test_an_end_off_every_cell_centre_is_named_and_a_snapped_grid_plans():
    from aisac_teach.reproduce.settings import grid_params

    p = at.SystemParams.paper(q_end=(960.0, 525.0))
    with pytest.raises(ValueError, match="q_end .*not a cell centre"):
        at.plan_trajectory(at.Scenario.paper(params=p), 0, "dp", rates=lambda i, j, psi: 1.0)
    snapped = grid_params(at.SystemParams.paper(N=12), 7)  # q_I, q_F moved to centres of the 7 x 7 grid
    tr = at.plan_trajectory(at.Scenario.paper(params=snapped), 0, "dp", rates=lambda i, j, psi: 1.0)
    assert np.allclose(tr.positions[0], snapped.q_start) and np.allclose(tr.positions[-1], snapped.q_end)
