"""FixST as printed (Section IV-B) and the kit's variant "fixst_best", on hand-made rate maps.

The reference for the printed rule is written here independently: Chebyshev distances
on the 8-neighbour grid, the cells where hovering fits, their schedule-weighted slot
throughput, ties by the longest hover then (ix, iy), the next cell when a leg is blocked.
"""

import math

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.trajectory import SearchContext
from aisac_teach.trajectory.schemes import fixst_path

from test_trajectory import NEG, cells_of, fixst_shape, random_case, small_scenario, table_rates


def cheb(a, b):
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def reference_hover_cell(sc, psi, table):
    """The printed rule's ranking: [(h, score)] best first (independent of the package)."""
    p = sc.params
    sched = [int(psi)] * p.N if np.ndim(psi) == 0 else [int(v) for v in psi]
    start, end = sc.start_cell, sc.end_cell
    ranked = []
    for ix in range(p.grid_n):
        for iy in range(p.grid_n):
            h = (ix, iy)
            moves = cheb(start, h) + cheb(h, end)
            if moves > p.N - 1:
                continue
            vals = [table[s, ix, iy] for s in sched]
            if not all(np.isfinite(vals)):
                continue
            ranked.append((-float(np.mean(vals)), moves, h))
    ranked.sort()
    return [r[2] for r in ranked]


def path_ok(cells, psi, table, N):
    sched = [int(psi)] * N if np.ndim(psi) == 0 else [int(v) for v in psi]
    return all(np.isfinite(table[s, x, y]) for s, (x, y) in zip(sched, cells))


def test_fixst_hovers_at_the_best_slot_cell_not_the_best_path():
    """A hotspot far off the line loses fixst_best's path average but wins the printed rule."""
    sc = small_scenario(grid_n=7, N=9, start=(0, 3), end=(6, 3))
    table = np.ones((2, 7, 7))
    table[:, 3, 0] = 10.0  # the best cell: 3 moves each way, 2 hover slots
    table[:, 3, 3] = 9.0   # on the line: 6 moves in all, 2 hover slots + more good cells on the legs
    table[:, 2, 3] = table[:, 4, 3] = 8.0
    tr = at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table))
    best = at.plan_trajectory(sc, 0, "fixst_best", rates=table_rates(table))
    assert fixst_shape(tr, sc)[0] == (3, 0)
    assert fixst_shape(best, sc)[0] in {(3, 3), (2, 3), (4, 3)}
    # hand count: fixst path (0,3)->(1,2)->(2,1)->(3,0) x3 ->(4,1)->(5,2)->(6,3): 6 ones + 3 x 10
    assert tr.average == pytest.approx((6 * 1.0 + 3 * 10.0) / 9)
    assert best.average > tr.average


def test_fixst_tie_prefers_the_longer_hover_then_the_smaller_cell():
    sc = small_scenario(grid_n=7, N=9, start=(0, 3), end=(6, 3))
    table = np.ones((2, 7, 7))
    table[:, 3, 0] = table[:, 3, 3] = 5.0  # tie: (3, 3) is on the line (6 moves), (3, 0) needs 6 as well
    table[:, 3, 6] = 5.0
    # (3, 0), (3, 3) and (3, 6) all need 3 + 3 moves: equal hover; the smallest (ix, iy) wins
    assert fixst_shape(at.plan_trajectory(sc, 1, "fixst", rates=table_rates(table)), sc)[0] == (3, 0)
    table[:, 2, 3] = 5.0  # also 2 + 4 = 6 moves: still a tie in hover; (2, 3) < (3, 0)
    assert fixst_shape(at.plan_trajectory(sc, 1, "fixst", rates=table_rates(table)), sc)[0] == (2, 3)
    sc2 = small_scenario(grid_n=7, N=8, start=(0, 3), end=(6, 3))
    table2 = np.ones((2, 7, 7))
    table2[:, 1, 1] = 5.0  # 2 + 5 = 7 moves: no hover slot left
    table2[:, 3, 3] = 5.0  # 6 moves: one hover slot; the longer hover wins the tie
    assert fixst_shape(at.plan_trajectory(sc2, 0, "fixst", rates=table_rates(table2)), sc2)[0] == (3, 3)


def test_fixst_ignores_infeasible_and_unreachable_cells():
    sc = small_scenario(grid_n=7, N=8, start=(0, 3), end=(6, 3))
    table = np.ones((2, 7, 7))
    table[:, 3, 0] = 50.0  # 3 + 3 = 6 moves fits N - 1 = 7 ... but infeasible for psi = 1
    table[1, 3, 0] = NEG
    table[:, 0, 0] = 99.0  # 3 + 6 = 9 moves > 7: hovering does not fit
    table[:, 3, 2] = 7.0
    assert fixst_shape(at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table)), sc)[0] == (3, 0)
    assert fixst_shape(at.plan_trajectory(sc, 1, "fixst", rates=table_rates(table)), sc)[0] == (3, 2)
    # a mixed schedule: (3, 0) is infeasible for one of its psi values, so it is not a hovering cell
    mixed = [0, 1, 0, 0, 0, 0, 0, 0]
    assert fixst_shape(at.plan_trajectory(sc, mixed, "fixst", rates=table_rates(table)), sc)[0] == (3, 2)


def test_fixst_takes_the_next_cell_when_a_leg_is_blocked():
    sc = small_scenario(grid_n=7, N=9, start=(0, 3), end=(6, 3))
    table = np.ones((2, 7, 7))
    table[:, 3, 3] = 10.0
    table[:, 3, 5] = 6.0
    table[:, 1, 3] = NEG  # on the straight leg from q_I to (3, 3)
    tr = at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table))
    h = fixst_shape(tr, sc)[0]
    assert h != (3, 3) and (1, 3) not in cells_of(tr)
    # the next in the ranking with a clear path: (3, 5) scores 6, its legs avoid (1, 3)
    assert h == (3, 5)


def test_fixst_infeasible_shape_and_schedule():
    sc = small_scenario(grid_n=5, N=5, start=(0, 2), end=(4, 2))
    table = np.ones((2, 5, 5))
    table[:, 1, :] = NEG
    table[:, 1, 2] = 1.0  # the only gate, on the straight line: every FixST path passes it
    assert cells_of(at.plan_trajectory(sc, 0, "fixst", rates=table_rates(table)))[1] == (1, 2)
    sc6 = small_scenario(grid_n=5, N=6, start=(0, 2), end=(4, 2))
    table[:, 1, 2] = NEG
    table[:, 1, 0] = 1.0  # a gate off the line: a trajectory exists, no straight-hover-straight one
    assert at.plan_trajectory(sc6, 0, "dp", rates=table_rates(table)).average > 0
    with pytest.raises(at.InfeasibleError) as err:
        at.plan_trajectory(sc6, 0, "fixst", rates=table_rates(table))
    assert err.value.slot is None and "FixST" in str(err.value)
    table[:, 1, 0] = NEG  # no trajectory at all: the ordinary slot diagnosis
    with pytest.raises(at.InfeasibleError) as err:
        at.plan_trajectory(sc6, 0, "fixst", rates=table_rates(table))
    assert err.value.slot == 3  # slot 2 may still wait in column 0; slot 3 must be in column 1


def test_fixst_matches_the_rule_on_random_maps():
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(120):
        sc, psi, table = random_case(rng, grid_n=5, N=int(rng.integers(5, 10)))
        if rng.random() < 0.5:
            psi = int(psi[0])
        try:
            tr = at.plan_trajectory(sc, psi, "fixst", rates=table_rates(table))
        except at.InfeasibleError:
            continue
        ranked = reference_hover_cell(sc, psi, table)
        # the path is the first of the ranking whose straight-hover-straight path is feasible
        # (the straight-leg geometry is the package's fixst_path, checked by fixst_shape)
        ctx = SearchContext(sc, psi, table_rates(table))
        expected = next(p for p in (fixst_path(ctx, h) for h in ranked) if path_ok(p, psi, table, sc.params.N))
        assert cells_of(tr) == tuple(expected)
        best = at.plan_trajectory(sc, psi, "fixst_best", rates=table_rates(table))
        assert best.average >= tr.average - 1e-12
        dp = at.plan_trajectory(sc, psi, "dp", rates=table_rates(table))
        assert dp.average >= best.average - 1e-12
        checked += 1
    assert checked >= 15


def test_fixst_on_a_constant_map_is_the_straight_line():
    sc = small_scenario(grid_n=6, N=6, start=(0, 2), end=(5, 2))
    tr = at.plan_trajectory(sc, 0, "fixst", rates=lambda ix, iy, psi: 1.0)
    assert cells_of(tr) == tuple((i, 2) for i in range(6))
    assert math.isclose(tr.average, 1.0)
