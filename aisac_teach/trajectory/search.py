"""The search context of the trajectory schemes: cached rates, reachability through feasible cells, diagnosis.

Every scheme of :data:`aisac_teach.trajectory.SCHEMES` is a function of one
:class:`SearchContext`; :func:`reachable_cells` is the same reachability as an
array, for pictures and for checking a path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import InfeasibleError
from ..geometry import Scenario
from ..params import _check_psi
from .grid import check_on_cell_centres, geometric_reach, grid_moves, min_moves, shift
from .rates import BeamformingRates, MapRates, check_rate_value

__all__ = ["SearchContext", "as_rates", "as_schedule", "reachable_cells"]

_NEG = -math.inf


def as_schedule(psi, N) -> np.ndarray:
    """The schedule as an int array (N,) of 0 and 1 (a scalar applies to every slot), else a ``ValueError``."""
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


def as_rates(scenario, rates):
    """A rate function from ``None`` (Alg. 4, lazily), a mapping of maps or a callable, else a ``ValueError``."""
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


class SearchContext:
    """What every trajectory scheme searches with, for one (scenario, schedule, rates).

    A scheme is a function ``scheme(ctx: SearchContext) -> cells`` (N cells ``(ix, iy)``,
    see :data:`aisac_teach.trajectory.SCHEMES`).  The context gives it the grid
    (:meth:`neighbours`, :meth:`geo`, :meth:`dilate`), the slot rates through one cache
    (:meth:`rate`, :meth:`rate_table`), feasibility-aware candidates
    (:meth:`alive`, :meth:`candidates`: next cells from which q_F can still be reached
    through feasible cells) and the infeasibility diagnosis (:meth:`check_feasible`,
    :meth:`raise_infeasible`).

    Parameters
    ----------
    scenario : Scenario
    psi : int or array_like of int, shape (N,)
        Sensing schedule (a scalar applies to every slot).
    rates : None, callable or mapping
        As in :func:`aisac_teach.plan_trajectory`.

    Attributes
    ----------
    N, n : int
        Slots and cells per side.
    psi : list of int
        The schedule, slot t (from 0) at index t.
    moves : list of (dx, dy)
        :func:`grid_moves`, hovering first (the tie-break order of every scheme).
    start, end : (ix, iy)
        q_I and q_F.
    ds, de : ndarray of int, shape (grid_n, grid_n)
        Fewest moves from q_I / to q_F (:func:`min_moves`).
    closelist : dict
        Slot rates keyed by (cell, psi) (Alg. 6's closelist); its size is ``lookups``.
    memo : dict
        Free space for a scheme's own caches (e.g. Alg. 6's path values), per context.
    """

    def __init__(self, scenario, psi, rates=None):
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        check_on_cell_centres(scenario)
        p = scenario.params
        psi = as_schedule(psi, p.N)
        rates = as_rates(scenario, rates)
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
        self.memo: dict = {}
        self._alive: dict = {}

    # --- bookkeeping ---------------------------------------------------
    @property
    def schedule(self) -> np.ndarray:
        """The schedule as an int array (N,)."""
        return np.array(self.psi, dtype=int)

    @property
    def lookups(self) -> int:
        """Distinct (cell, psi) rates looked at so far."""
        return len(self.closelist)

    @property
    def evaluations(self) -> int:
        """Rate-backend runs spent by this context (cache misses of a shared backend, else its distinct calls)."""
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
        value = check_rate_value(self._rates(c[0], c[1], key[1]), c[0], c[1], key[1])
        self.closelist[key] = value
        return value

    # --- grid ------------------------------------------------------------
    def geo(self, c, t) -> bool:
        """Whether cell c can be occupied at slot t ignoring QoS (reachable from q_I, able to reach q_F)."""
        return self.ds[c] <= t and self.de[c] <= self.N - 1 - t

    def neighbours(self, c):
        """Cells one move from c (inside the grid), in :attr:`moves` order."""
        n = self.n
        for dx, dy in self.moves:
            x, y = c[0] + dx, c[1] + dy
            if 0 <= x < n and 0 <= y < n:
                yield (x, y)

    def dilate(self, mask):
        """Cells one move from any True cell of ``mask`` (grid_n, grid_n)."""
        out = np.zeros_like(mask)
        for dx, dy in self.moves:
            out |= shift(mask, dx, dy, False)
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
        if need > self.n * self.n:  # min_moves' mark of a cell no sequence of moves reaches
            step, cell = self.params.max_step_m, self.params.cell_m
            err = InfeasibleError(
                [f"(Pf)/(Pg): q_F is unreachable from q_I: V_max tau = {step:g} m per slot allows no move "
                 f"between cells of {cell:g} m"],
                message=(
                    f"no trajectory exists: q_F is unreachable from q_I, since V_max tau = {step:g} m is shorter "
                    f"than a move to a neighbouring cell ({cell:g} m): raise vmax_mps or tau_s, or use fewer cells; "
                    "slot 1 has no reachable cell"
                ),
            )
            err.slot = 1
            raise err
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
        """Raise :class:`InfeasibleError` (via :meth:`raise_infeasible`) unless a feasible trajectory exists."""
        if self.de[self.start] > self.N - 1 or not self.alive(self.start, 0):
            self.raise_infeasible()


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
    plan = SearchContext(scenario, psi, rates)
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
