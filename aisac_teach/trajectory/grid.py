"""The grid of Section III-B: the moves of one slot (constraint (Pf)) and which cells can be reached when.

The UAV flies over the centres of a ``grid_n`` x ``grid_n`` grid.  In each slot it
hovers or moves to a cell whose centre lies within ``V_max tau`` (constraint (Pf),
read without the square: a speed bound limits the distance, not its square).
Slot 1 is at the start cell q_I, slot N at the end cell q_F (constraint (Pg)).

Erratum shown here: with the paper's N = 20 on the 20 x 20 grid, the 19 moves
from (25, 525) to (975, 525) must each advance one column (a diagonal move may
change the row), so no hovering is possible: slot n is always in column n - 1
(:func:`geometric_reach`).  The hovering described for Fig. 5 needs a longer
period, e.g. N = 50 slots (T = 50 s as in Fig. 6b).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..geometry import Scenario
from ..params import SystemParams

__all__ = ["check_cell", "geometric_reach", "grid_moves", "local_maxima", "min_moves", "shift"]


def grid_moves(params: SystemParams) -> np.ndarray:
    """Cell offsets the UAV can make in one slot, hovering first.

    A move from cell c to c' is allowed iff the distance between their centres
    is at most ``params.max_step_m`` = V_max tau (constraint (Pf) without the
    square), with a relative tolerance of 1e-9.  With the defaults (50 m cells,
    V_max = 50 sqrt(2) m/s, tau = 1 s) these are hovering and the 8 neighbours;
    a faster UAV may jump two or more cells.

    Returns
    -------
    ndarray of int, shape (M, 2)
        Offsets (dx, dy) in cells, sorted by length then angle; row 0 is (0, 0).
        This order breaks ties in every scheme.
    """
    r = params.max_step_m / params.cell_m
    r_tol = r * (1.0 + 1e-9)
    k = min(int(math.floor(r_tol)), params.grid_n - 1)
    offs = [(dx, dy) for dx in range(-k, k + 1) for dy in range(-k, k + 1) if math.hypot(dx, dy) <= r_tol]
    offs.sort(key=lambda o: (o[0] ** 2 + o[1] ** 2, math.atan2(o[1], o[0])))
    return np.array(offs, dtype=int).reshape(-1, 2)


def shift(arr, dx, dy, fill):
    """``out[x, y] = arr[x + dx, y + dy]`` where that index exists, else ``fill``."""
    out = np.full_like(arr, fill)
    n0, n1 = arr.shape
    xs, xd = slice(max(dx, 0), n0 + min(dx, 0)), slice(max(-dx, 0), n0 + min(-dx, 0))
    ys, yd = slice(max(dy, 0), n1 + min(dy, 0)), slice(max(-dy, 0), n1 + min(-dy, 0))
    out[xd, yd] = arr[xs, ys]
    return out


@lru_cache(maxsize=512)
def _min_moves_cached(grid_n: int, moves: tuple, cell: tuple) -> np.ndarray:
    unreachable = grid_n * grid_n + 1
    dist = np.full((grid_n, grid_n), unreachable, dtype=int)
    dist[cell] = 0
    frontier = np.zeros((grid_n, grid_n), dtype=bool)
    frontier[cell] = True
    step = 0
    while frontier.any():
        step += 1
        grown = np.zeros_like(frontier)
        for dx, dy in moves:
            grown |= shift(frontier, dx, dy, False)
        frontier = grown & (dist == unreachable)
        dist[frontier] = step
    dist.setflags(write=False)
    return dist


def min_moves(scenario: Scenario, cell) -> np.ndarray:
    """Fewest moves from ``cell`` to every cell (breadth-first search over :func:`grid_moves`).

    With the default 8-neighbour moves this is the Chebyshev distance
    ``max(|dx|, |dy|)``.  Moves are symmetric, so it is also the fewest moves
    *to* ``cell``.

    Returns
    -------
    ndarray of int, shape (grid_n, grid_n)
        Read-only; ``grid_n**2 + 1`` marks a cell that cannot be reached at all.
    """
    p = scenario.params
    ix, iy = check_cell("cell", cell, p.grid_n)
    moves = tuple(map(tuple, grid_moves(p).tolist()))
    return _min_moves_cached(p.grid_n, moves, (ix, iy))


def geometric_reach(scenario: Scenario) -> np.ndarray:
    """Cells the UAV can occupy at each slot, ignoring QoS: reachable from q_I, able to reach q_F.

    ``reach[n, ix, iy]`` (slot n counted from 0) holds iff the cell is at most
    n moves from the start cell and at most N - 1 - n moves from the end cell.
    With the paper's N = 20 on the 20 x 20 grid, slot n (from 0) allows only
    cells of column n: every move must advance one column, no hovering is
    possible (the erratum in the module docstring).

    Returns
    -------
    ndarray of bool, shape (N, grid_n, grid_n)
    """
    p = scenario.params
    ds = min_moves(scenario, scenario.start_cell)
    de = min_moves(scenario, scenario.end_cell)
    n = np.arange(p.N)[:, None, None]
    return (ds[None] <= n) & (de[None] <= p.N - 1 - n)


def check_on_cell_centres(scenario: Scenario) -> None:
    """A ``ValueError`` naming q_start or q_end where it is not the centre of its cell.

    The trajectories fly between cell centres (the grid of Alg. 5-6), so the first and last
    positions are q_I and q_F only where those are centres; elsewhere a path would start and
    end at another point than the one asked for.  :func:`aisac_teach.reproduce.settings.grid_params`
    moves them to the centres of the cells that contain them, on purpose.
    """
    p = scenario.params
    for name in ("q_start", "q_end"):
        q = np.asarray(getattr(p, name))
        centre = scenario.position_of(*scenario.index_of(q))
        if not np.allclose(centre, q, rtol=0.0, atol=1e-9 * p.cell_m):
            raise ValueError(
                f"{name} = {tuple(q.tolist())} m is not a cell centre of the {p.grid_n} x {p.grid_n} grid "
                f"(cells of {p.cell_m:g} m; the centre of its cell is {tuple(centre.tolist())}): trajectories fly "
                f"between cell centres, so give {name} a centre (reproduce.settings.grid_params moves both there)"
            )


def check_cell(name, cell, grid_n):
    """``cell`` as a pair of ints ``(ix, iy)`` inside the grid, else a ``ValueError`` naming ``name``."""
    try:
        ix, iy = (int(c) for c in cell)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of cell indices (ix, iy), got {cell!r}") from None
    if not (0 <= ix < grid_n and 0 <= iy < grid_n):
        raise ValueError(f"{name} must have indices in [0, {grid_n - 1}], got {cell!r}")
    return ix, iy


def local_maxima(rate_map, moves) -> list[tuple[int, int]]:
    """The cells of a rate map whose rate is at least that of every cell one move away.

    These are where a greedy search (OptT2, Alg. 6) can settle and hover: no single move
    raises the slot throughput.  Infeasible cells (``-inf``, NaN) are never maxima.

    Parameters
    ----------
    rate_map : (n0, n1) array_like
        ``[ix, iy]`` -> slot throughput (e.g. :func:`aisac_teach.rate_map`).
    moves : (M, 2) array_like of int
        The moves of one slot (:func:`grid_moves`); hovering ``(0, 0)`` is ignored.

    Returns
    -------
    list of (ix, iy)
        In increasing ``(ix, iy)`` order.
    """
    m = np.asarray(rate_map, dtype=float)
    if m.ndim != 2:
        raise ValueError(f"rate_map must be a 2-D array [ix, iy], got shape {m.shape}")
    mv = np.asarray(moves, dtype=int).reshape(-1, 2)
    vals = np.where(np.isnan(m), -np.inf, m)
    best = np.full(m.shape, -np.inf)  # the best neighbour of every cell
    for dx, dy in mv.tolist():
        if (dx, dy) != (0, 0):
            best = np.maximum(best, shift(vals, dx, dy, -np.inf))
    return [(int(ix), int(iy)) for ix, iy in np.argwhere(np.isfinite(vals) & (vals >= best))]
