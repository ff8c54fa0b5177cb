"""Grid trajectories: the paper's OptT1 (Alg. 5), OptT2 (Alg. 6), FixST, and the exact optimum.

The UAV flies over the centres of a ``grid_n`` x ``grid_n`` grid (Section III-B).
In each slot it hovers or moves to a cell whose centre lies within
``V_max tau`` (constraint (Pf), read without the square: a speed bound limits
the distance, not its square).  Slot 1 is at the start cell q_I, slot N at the
end cell q_F (constraint (Pg)): N - 1 moves.

Once psi_n is fixed, the beamforming of slot n depends on the UAV's cell only,
so every scheme here needs only a rate function ``rates(ix, iy, psi)`` (see
:mod:`aisac_teach.ratemap`).  This turns the trajectory problem P0 into a
longest path in a layered graph (N layers of cells, at most 9 edges per cell
with the default speed): dynamic programming solves it *exactly* in
O(N x cells x moves) (scheme ``"dp"``), although the paper calls exhaustive
search "intolerable".  The paper's heuristics can then be measured against the
true optimum.

Erratum shown here: with the paper's N = 20 on the 20 x 20 grid, the 19 moves
from (25, 525) to (975, 525) must each advance one column (a diagonal move may
change the row), so no hovering is possible: slot n is always in column n - 1
(:func:`geometric_reach`).  The hovering described for Fig. 5 needs a longer
period, e.g. N = 50 slots (T = 50 s as in Fig. 6b).

References
----------
C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory Optimization for
UAV-Empowered Adaptable Integrated Sensing and Communication", IEEE TWC 2023:
problem P0 (constraints (Pf), (Pg)), Algs. 5 and 6 (Section III-B), FixST
(Section IV-B).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InfeasibleError
from ..geometry import Scenario
from ..params import SystemParams, _check_psi
from ..reproduce.ratemap import BeamformingRates, MapRates, _check_rate_value

__all__ = [
    "SCHEMES",
    "Trajectory",
    "geometric_reach",
    "grid_moves",
    "min_moves",
    "plan_trajectory",
    "reachable_cells",
]

#: Trajectory schemes of :func:`plan_trajectory`.
SCHEMES = ("optt1", "optt2", "fixst", "dp")

_NEG = -math.inf


# ----------------------------------------------------------------------------
# Grid map: moves and reachability
# ----------------------------------------------------------------------------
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


def _shift(arr, dx, dy, fill):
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
            grown |= _shift(frontier, dx, dy, False)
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
    ix, iy = _check_cell("cell", cell, p.grid_n)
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


def reachable_cells(scenario: Scenario, psi, rates=None) -> np.ndarray:
    """The reachable set at every slot: cells on at least one feasible trajectory.

    A cell belongs to the set of slot n iff the UAV can be there at slot n
    through feasible cells from q_I, *and* q_F can still be reached from it in
    the remaining N - 1 - n slots through feasible cells.  Every scheme of
    :func:`plan_trajectory` only steps into cells with the second property, so
    none walks into a dead end while a feasible trajectory exists.

    Parameters
    ----------
    scenario : Scenario
    psi : int or array_like of int, shape (N,)
        Sensing schedule (a scalar applies to every slot).
    rates : callable or mapping, optional
        As in :func:`plan_trajectory`; ``-inf`` marks an infeasible (cell, psi).
        Every geometrically reachable cell is evaluated.

    Returns
    -------
    ndarray of bool, shape (N, grid_n, grid_n)
        All False if the schedule admits no feasible trajectory.
    """
    plan = _Planner(scenario, _as_schedule(psi, scenario.params.N), _as_rates(scenario, rates))
    R = plan.rate_table()
    ok = np.isfinite(R)
    fwd = np.zeros_like(ok)
    bwd = np.zeros_like(ok)
    fwd[0] = ok[0]
    for t in range(1, plan.N):
        fwd[t] = plan.dilate(fwd[t - 1]) & ok[t]
    bwd[-1] = ok[-1]
    for t in range(plan.N - 2, -1, -1):
        bwd[t] = plan.dilate(bwd[t + 1]) & ok[t]
    return fwd & bwd


# ----------------------------------------------------------------------------
# Result
# ----------------------------------------------------------------------------
@dataclass(frozen=True, repr=False, eq=False)
class Trajectory:
    """A planned trajectory and its throughput.

    Attributes
    ----------
    scheme : str
        ``"optt1"``, ``"optt2"``, ``"fixst"`` or ``"dp"``.
    psi : ndarray of int, shape (N,)
        The sensing schedule it was planned for.
    cells : ndarray of int, shape (N, 2)
        Cell (ix, iy) at each slot; ``cells[0]`` is the start cell, ``cells[-1]`` the end cell.
    positions : ndarray, shape (N, 2)
        Cell centres q_n in metres.
    slot_throughput : ndarray, shape (N,)
        ``rates(ix, iy, psi[n])`` at each slot, bit/s/Hz.
    average : float
        Mean of ``slot_throughput``: the objective of P0, ``(1/N) sum_n sum_k (R_k,n^DL + R_k,n^UL)``.
    evaluations : int
        Runs of the rate backend (Alg. 4) this call spent: cache misses only.
    lookups : int
        Distinct (cell, psi) rates the scheme looked at (what it would cost
        with an empty cache, even when ``rates`` is a precomputed map).
    """

    scheme: str
    psi: np.ndarray
    cells: np.ndarray
    positions: np.ndarray
    slot_throughput: np.ndarray
    average: float
    evaluations: int
    lookups: int

    @property
    def N(self) -> int:
        return len(self.cells)

    @property
    def hover_slots(self) -> int:
        """Number of moves that stay in the same cell."""
        return int(np.sum(np.all(np.diff(self.cells, axis=0) == 0, axis=1)))

    def __repr__(self):
        return (
            f"Trajectory(scheme={self.scheme!r}, N={self.N}, average={self.average:.4g}, "
            f"hover_slots={self.hover_slots}, evaluations={self.evaluations})"
        )


# ----------------------------------------------------------------------------
# Input checks
# ----------------------------------------------------------------------------
def _check_cell(name, cell, grid_n):
    try:
        ix, iy = (int(c) for c in cell)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of cell indices (ix, iy), got {cell!r}") from None
    if not (0 <= ix < grid_n and 0 <= iy < grid_n):
        raise ValueError(f"{name} must have indices in [0, {grid_n - 1}], got {cell!r}")
    return ix, iy


def _as_schedule(psi, N) -> np.ndarray:
    arr = np.asarray(psi)
    if arr.ndim == 0:
        return np.full(N, _check_psi(arr.item()), dtype=int)
    if arr.shape != (N,):
        raise ValueError(f"psi must be 0, 1 or an array of N = {N} values in {{0, 1}}, got shape {arr.shape}")
    if arr.dtype == bool:
        return arr.astype(int)
    if not np.issubdtype(arr.dtype, np.integer) or not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"psi must hold only the integers 0 and 1, got {np.unique(arr)!r}")
    return arr.astype(int)


def _as_rates(scenario, rates):
    if rates is None:
        return BeamformingRates(scenario)
    if isinstance(rates, Mapping):
        m = MapRates(rates)
        n = scenario.params.grid_n
        if m.shape != (n, n):
            raise ValueError(f"rate maps must have shape (grid_n, grid_n) = ({n}, {n}), got {m.shape}")
        return m
    if callable(rates):
        return rates
    raise ValueError(
        "rates must be None (run Alg. 4 lazily), a callable rates(ix, iy, psi) -> float "
        f"or a mapping {{psi: (grid_n, grid_n) array}}, got {type(rates).__name__}"
    )


# ----------------------------------------------------------------------------
# The planner: one schedule, one rate function, the closelists
# ----------------------------------------------------------------------------
class _Planner:
    """State shared by the schemes for one (scenario, schedule, rates).

    ``closelist``: slot rates keyed by (cell, psi) (Alg. 6); ``path_value``:
    Alg. 6 continuation values keyed by (cell, slot) (Alg. 5, with the
    erratum's key); ``_alive``: whether q_F is reachable from (cell, slot)
    through feasible cells.
    """

    def __init__(self, scenario, psi, rates):
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        p = scenario.params
        self.scenario, self.params = scenario, p
        self.N, self.n = p.N, p.grid_n
        self.psi = [int(v) for v in psi]
        self.moves = [tuple(m) for m in grid_moves(p).tolist()]
        self.start, self.end = scenario.start_cell, scenario.end_cell
        self.ds = min_moves(scenario, self.start)
        self.de = min_moves(scenario, self.end)
        self._rates = rates
        self._backend_before = getattr(rates, "evaluations", None)
        self.closelist: dict = {}
        self.calls = 0
        self.path_value: dict = {}
        self._greedy_next: dict = {}
        self._alive: dict = {}

    # --- bookkeeping ---------------------------------------------------
    @property
    def evaluations(self) -> int:
        after = getattr(self._rates, "evaluations", None)
        if isinstance(self._backend_before, int) and isinstance(after, int):
            return after - self._backend_before
        return self.calls

    def rate(self, c, t) -> float:
        """Slot throughput of cell c at slot t (the closelist of Alg. 6, keyed by (cell, psi))."""
        key = (c, self.psi[t])
        try:
            return self.closelist[key]
        except KeyError:
            pass
        self.calls += 1
        value = _check_rate_value(self._rates(c[0], c[1], key[1]), c[0], c[1], key[1])
        self.closelist[key] = value
        return value

    # --- grid ------------------------------------------------------------
    def geo(self, c, t) -> bool:
        return self.ds[c] <= t and self.de[c] <= self.N - 1 - t

    def neighbours(self, c):
        n = self.n
        for dx, dy in self.moves:
            x, y = c[0] + dx, c[1] + dy
            if 0 <= x < n and 0 <= y < n:
                yield (x, y)

    def dilate(self, mask):
        out = np.zeros_like(mask)
        for dx, dy in self.moves:
            out |= _shift(mask, dx, dy, False)
        return out

    def rate_table(self) -> np.ndarray:
        """R[t, ix, iy] for every geometrically reachable (cell, slot), -inf elsewhere."""
        geo = geometric_reach(self.scenario)
        R = np.full(geo.shape, _NEG)
        for t, ix, iy in np.argwhere(geo):
            R[t, ix, iy] = self.rate((int(ix), int(iy)), int(t))
        return R

    # --- reachability through feasible cells ----------------------------
    def alive(self, c, t) -> bool:
        """True iff q_F can be reached from cell c at slot t through feasible cells.

        Depth-first search, trying cells closer to q_F first, memoised by
        (cell, slot); it evaluates rates lazily and only where needed.
        """
        memo = self._alive
        if (c, t) in memo:
            return memo[(c, t)]
        stack = [[c, t, None, None]]  # cell, slot, children iterator, pending child
        while stack:
            frame = stack[-1]
            cell, slot, children, pending = frame
            if children is None:
                if not self.geo(cell, slot) or self.rate(cell, slot) == _NEG:
                    memo[(cell, slot)] = False
                    stack.pop()
                    continue
                if slot == self.N - 1:
                    memo[(cell, slot)] = cell == self.end
                    stack.pop()
                    continue
                kids = [k for k in self.neighbours(cell) if self.geo(k, slot + 1)]
                kids.sort(key=lambda k: (self.de[k], (k[0] - self.end[0]) ** 2 + (k[1] - self.end[1]) ** 2))
                frame[2] = children = iter(kids)
            if pending is not None and memo[(pending, slot + 1)]:
                memo[(cell, slot)] = True
                stack.pop()
                continue
            frame[3] = None
            result = False
            for kid in children:
                known = memo.get((kid, slot + 1))
                if known is None:
                    frame[3] = kid
                    stack.append([kid, slot + 1, None, None])
                    result = None
                    break
                if known:
                    result = True
                    break
            if result is not None:
                memo[(cell, slot)] = result
                stack.pop()
        return memo[(c, t)]

    def candidates(self, c, t):
        """Next cells (slot t + 1) from c at slot t that still lead to q_F, in move order."""
        return [k for k in self.neighbours(c) if self.alive(k, t + 1)]

    # --- infeasibility diagnosis ----------------------------------------
    def raise_infeasible(self):
        """Raise InfeasibleError naming the first slot without a feasible reachable cell."""
        N, k = self.N, self.N - 1
        need = int(self.de[self.start])
        if need > k:
            err = InfeasibleError(
                [f"(Pf)/(Pg): q_F is {need} moves from q_I at V_max tau = {self.params.max_step_m:g} m per slot, "
                 f"but only N - 1 = {k} moves fit"],
                message=(
                    f"no trajectory exists: q_F is {need} moves from q_I but only N - 1 = {k} moves fit "
                    f"(V_max tau = {self.params.max_step_m:g} m, cells of {self.params.cell_m:g} m); "
                    "slot 1 has no reachable cell"
                ),
            )
            err.slot = 1
            raise err
        front = {self.start}
        for t in range(N):
            if t > 0:
                front = {kid for c in front for kid in self.neighbours(c) if self.geo(kid, t)}
            cands = len(front)
            front = {c for c in front if self.rate(c, t) != _NEG}
            if not front:
                slot = t + 1
                what = "the start cell q_I is" if t == 0 else (
                    "the end cell q_F is" if t == N - 1 else
                    f"all {cands} cells the UAV can occupy there (reached from q_I through feasible cells, "
                    f"able to reach q_F in the remaining {N - 1 - t} moves) are")
                err = InfeasibleError(
                    [f"slot {slot} (psi = {self.psi[t]}): no feasible reachable cell"],
                    message=(
                        f"no feasible trajectory for this sensing schedule: slot {slot} (psi = {self.psi[t]}) is "
                        f"the first slot with no feasible reachable cell: {what} infeasible"
                    ),
                )
                err.slot = slot
                raise err
        raise AssertionError("raise_infeasible called although a feasible trajectory exists")  # pragma: no cover

    def check_feasible(self):
        if self.de[self.start] > self.N - 1 or not self.alive(self.start, 0):
            self.raise_infeasible()

    # --- Alg. 6 ------------------------------------------------------------
    def greedy_next(self, c, t):
        """Alg. 6 step: the reachable next cell with the highest slot throughput (first in move order on ties)."""
        key = (c, t)
        if key not in self._greedy_next:
            best, best_r = None, _NEG
            for k in self.candidates(c, t):
                r = self.rate(k, t + 1)
                if best is None or r > best_r:
                    best, best_r = k, r
            self._greedy_next[key] = best
        return self._greedy_next[key]

    def greedy_value(self, c, t) -> float:
        """Sum of slot throughputs along Alg. 6's path from cell c at slot t to q_F.

        Memoised in ``path_value`` keyed by (cell, slot): the same waypoint at
        another slot has another remaining horizon (and schedule), hence another
        value (the erratum to the paper's closelist keyed by waypoint only).
        """
        pv = self.path_value
        chain = []
        while (c, t) not in pv:
            if t == self.N - 1:
                pv[(c, t)] = self.rate(c, t)
                break
            chain.append((c, t))
            c, t = self.greedy_next(c, t), t + 1
        for cc, tt in reversed(chain):
            pv[(cc, tt)] = self.rate(cc, tt) + pv[(self._greedy_next[(cc, tt)], tt + 1)]
        return pv[chain[0]] if chain else pv[(c, t)]

    # --- schemes -----------------------------------------------------------
    def optt2(self):
        self.check_feasible()
        cells = [self.start]
        for t in range(self.N - 1):
            cells.append(self.greedy_next(cells[-1], t))
        return cells

    def optt1(self):
        self.check_feasible()
        cells = [self.start]
        for t in range(self.N - 1):
            best, best_v = None, _NEG
            for k in self.candidates(cells[-1], t):
                v = self.greedy_value(k, t + 1)
                if best is None or v > best_v:
                    best, best_v = k, v
            cells.append(best)
        return cells

    def dp(self):
        if self.de[self.start] > self.N - 1:
            self.raise_infeasible()
        R = self.rate_table()
        V = np.full_like(R, _NEG)
        V[-1] = R[-1]
        for t in range(self.N - 2, -1, -1):
            best = np.full(R.shape[1:], _NEG)
            for dx, dy in self.moves:
                np.maximum(best, _shift(V[t + 1], dx, dy, _NEG), out=best)
            V[t] = np.where(np.isfinite(R[t]) & np.isfinite(best), R[t] + best, _NEG)
        if not np.isfinite(V[0][self.start]):
            self.raise_infeasible()
        cells = [self.start]
        for t in range(self.N - 1):
            best, best_v = None, _NEG
            for k in self.neighbours(cells[-1]):
                if best is None or V[t + 1][k] > best_v:
                    best, best_v = k, V[t + 1][k]
            cells.append(best)
        return cells

    def straight(self, a, b, dist_to_b):
        """Cells from a to b in the fewest moves, each as close as possible to the segment a-b."""
        k = int(dist_to_b[a])
        path, x = [a], a
        for s in range(k):
            ideal = (a[0] + (b[0] - a[0]) * (s + 1) / k, a[1] + (b[1] - a[1]) * (s + 1) / k)
            best, best_d = None, math.inf
            for y in self.neighbours(x):
                if dist_to_b[y] <= k - s - 1:
                    d = (y[0] - ideal[0]) ** 2 + (y[1] - ideal[1]) ** 2
                    if d < best_d - 1e-12:
                        best, best_d = y, d
            path.append(best)
            x = best
        return path

    def fixst_path(self, h):
        """FixST through hovering cell h: straight to h, hover, straight to q_F (N cells)."""
        leg1 = self.straight(h, self.start, self.ds)[::-1]
        leg2 = self.straight(h, self.end, self.de)
        hover = self.N - 1 - int(self.ds[h]) - int(self.de[h])
        return leg1 + [h] * hover + leg2[1:]

    def fixst(self):
        if self.de[self.start] > self.N - 1:
            self.raise_infeasible()
        best, best_v = None, _NEG
        for h in map(tuple, np.argwhere(self.ds + self.de <= self.N - 1).tolist()):
            path = self.fixst_path(h)
            total = 0.0
            for t, c in enumerate(path):
                r = self.rate(c, t)
                if r == _NEG:
                    total = _NEG
                    break
                total += r
            if total > best_v:
                best, best_v = path, total
        if best is None:
            self.check_feasible()  # raises if no feasible trajectory exists at all
            err = InfeasibleError(
                ["FixST: every straight-hover-straight path crosses an infeasible cell"],
                message=(
                    "no FixST trajectory is feasible for this schedule: every path that flies straight at full "
                    "speed to a hovering cell, hovers and flies straight to q_F crosses an infeasible cell, "
                    "although a feasible trajectory exists (use scheme 'dp' or 'optt1')"
                ),
            )
            err.slot = None
            raise err
        return best


# ----------------------------------------------------------------------------
# Public entry point
# ----------------------------------------------------------------------------
def plan_trajectory(scenario: Scenario, psi, scheme: str, rates=None) -> Trajectory:
    """Plan the UAV's grid trajectory for a sensing schedule (problem P0 on the grid).

    Every scheme starts at q_I (slot 1), ends at q_F (slot N), moves by one of
    :func:`grid_moves` per slot, and only steps into cells from which q_F can
    still be reached through feasible cells (:func:`reachable_cells`), so it
    never walks into a dead end while a feasible trajectory exists.

    Schemes
    -------
    ``"optt2"`` (Alg. 6, greedy)
        At each slot, move to the reachable cell with the highest slot
        throughput.  Slot rates are cached by (cell, psi) (Alg. 6's closelist).
    ``"optt1"`` (Alg. 5, rollout)
        At each slot, score each reachable next cell by the average throughput
        of Alg. 6's path from it to q_F, and take the best; repeat.  Path values
        are cached by (cell, slot), not by cell as the paper's closelist does
        (erratum: a path value depends on the remaining slots).  Alg. 6's path
        from the cell Alg. 6 itself would pick is among the candidates, so
        OptT1 is never worse than OptT2 (the rollout improvement property).
    ``"fixst"`` (Section IV-B)
        Fly straight at full speed to a hovering cell h, hover there for the
        remaining ``N - 1 - d(q_I, h) - d(h, q_F)`` slots, fly straight at full
        speed to q_F.  On the grid, d is the fewest moves (:func:`min_moves`) and
        a *straight* leg takes d moves, each to the cell closest to the point a
        fraction s/d along the segment between the leg's cell centres (a
        Bresenham line for 8-neighbour moves).  The *best* h is the one whose
        whole FixST path has the highest average throughput among those whose
        path is feasible (for a constant psi this is the paper's "location with
        the maximum average system throughput", with the legs counted).
    ``"dp"`` (exact)
        Dynamic programming (Viterbi) over slots:
        ``V_n(c) = r(c, psi_n) + max_{c' in moves(c)} V_{n+1}(c')``,
        ``V_N(q_F) = r(q_F, psi_N)``, infeasible cells excluded: the maximum
        average over *all* grid paths, in O(N x cells x moves).

    Ties are broken by the order of :func:`grid_moves` (hovering first).

    Parameters
    ----------
    scenario : Scenario
    psi : int or array_like of int, shape (N,)
        Sensing schedule psi_1..psi_N (slot n at index n - 1); a scalar 0 or 1
        applies to every slot.
    scheme : {"optt1", "optt2", "fixst", "dp"}
    rates : None, callable or mapping, optional
        ``None``: run Alg. 4 lazily (:class:`aisac_teach.ratemap.BeamformingRates`
        with ``method="fast"``, cached by (cell, psi) for this call; pass your own
        ``BeamformingRates(sc, method="paper")`` to choose the method or to share
        the cache between calls).  A callable ``rates(ix, iy, psi) -> float``
        (``-inf``: infeasible cell) or a mapping ``{psi: (grid_n, grid_n) array}``
        such as :func:`aisac_teach.rate_map` results.

    Returns
    -------
    Trajectory
        ``.cells`` (N, 2), ``.positions`` (N, 2) m, ``.slot_throughput`` (N,),
        ``.average``, ``.evaluations`` (backend runs spent: cache misses; for a
        plain callable, its distinct (cell, psi) calls), ``.lookups``.

    Raises
    ------
    ValueError
        For a bad ``scheme``, ``psi`` or ``rates`` (or a NaN / +inf rate).
    InfeasibleError
        If the schedule admits no feasible trajectory; the message names the
        first slot that has no feasible reachable cell (also in ``err.slot``,
        counted from 1).  ``"fixst"`` also raises it (with ``err.slot = None``)
        when feasible trajectories exist but none of FixST's shape.

    Examples
    --------
    >>> import aisac_teach as at
    >>> sc = at.Scenario.paper()
    >>> tr = at.plan_trajectory(sc, 0, "dp", rates=lambda ix, iy, psi: 1.0 + iy / 100)
    >>> tr.cells[:3].tolist(), tr.hover_slots    # N = 20: one column per slot, no hovering
    ([[0, 10], [1, 11], [2, 12]], 0)
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    schedule = _as_schedule(psi, scenario.params.N)
    plan = _Planner(scenario, schedule, _as_rates(scenario, rates))
    cells = getattr(plan, scheme)()
    cells = np.array(cells, dtype=int).reshape(-1, 2)
    thr = np.array([plan.rate((int(c[0]), int(c[1])), t) for t, c in enumerate(cells)])
    for arr in (schedule, cells, thr):
        arr.setflags(write=False)
    positions = scenario.position_of(cells[:, 0], cells[:, 1])
    positions.setflags(write=False)
    return Trajectory(
        scheme=scheme,
        psi=schedule,
        cells=cells,
        positions=positions,
        slot_throughput=thr,
        average=float(thr.mean()),
        evaluations=int(plan.evaluations),
        lookups=len(plan.closelist),
    )
