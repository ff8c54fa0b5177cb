"""Grid trajectories: the paper's OptT1 (Alg. 5), OptT2 (Alg. 6), FixST, and the exact optimum.

The UAV flies over the centres of a ``grid_n`` x ``grid_n`` grid (Section III-B).
In each slot it hovers or moves to a cell whose centre lies within
``V_max tau`` (constraint (Pf), read without the square: a speed bound limits
the distance, not its square).  Slot 1 is at the start cell q_I, slot N at the
end cell q_F (constraint (Pg)): N - 1 moves.

Once psi_n is fixed, the beamforming of slot n depends on the UAV's cell only,
so every scheme here needs only a rate function ``rates(ix, iy, psi)`` (see
:mod:`aisac_teach.trajectory.rates`).  This turns the trajectory problem P0 into a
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

Layout of this package (the algorithm layer: model and beamforming below it, nothing above):

* :mod:`.grid`: moves of one slot, fewest moves, geometric reach;
* :mod:`.rates`: in-memory rate functions (Alg. 4 lazily, or precomputed maps);
* :mod:`.search`: :class:`SearchContext`, what every scheme searches with (cached rates,
  feasibility-aware candidates, infeasibility diagnosis) and :func:`reachable_cells`;
* :mod:`.schemes`: the schemes as plain functions ``scheme(ctx) -> cells`` and the
  registry :data:`SCHEMES`;
* here: :class:`Trajectory`, :func:`check_path` and :func:`plan_trajectory`.

References
----------
C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory Optimization for
UAV-Empowered Adaptable Integrated Sensing and Communication", IEEE TWC 2023:
problem P0 (constraints (Pf), (Pg)), Algs. 5 and 6 (Section III-B), FixST
(Section IV-B).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import Scenario
from .grid import geometric_reach, grid_moves, local_maxima, min_moves
from .rates import BeamformingRates, MapRates, beamforming_rate, rates_from_maps
from .schemes import SCHEMES
from .search import SearchContext, reachable_cells

__all__ = [
    "SCHEMES",
    "BeamformingRates",
    "MapRates",
    "SearchContext",
    "Trajectory",
    "beamforming_rate",
    "check_path",
    "geometric_reach",
    "grid_moves",
    "is_valid_path",
    "local_maxima",
    "min_moves",
    "plan_trajectory",
    "rates_from_maps",
    "reachable_cells",
]


@dataclass(frozen=True, repr=False, eq=False)
class Trajectory:
    """A planned trajectory and its throughput.

    Attributes
    ----------
    scheme : str
        A key of :data:`SCHEMES` (``"optt1"``, ``"optt2"``, ``"fixst"``, ``"fixst_best"``, ``"dp"``), or the
        ``__name__`` of the callable scheme that planned it.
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


def _scheme_function(scheme):
    if callable(scheme):
        return scheme, str(getattr(scheme, "__name__", type(scheme).__name__))
    if isinstance(scheme, str) and scheme in SCHEMES:
        return SCHEMES[scheme], scheme
    raise ValueError(f"scheme must be one of {tuple(SCHEMES)} or a callable scheme(ctx) -> cells, got {scheme!r}")


def check_path(ctx: SearchContext, cells, scheme: str = "scheme") -> np.ndarray:
    """``cells`` as an (N, 2) int array if it is a trajectory of ``ctx``, else a ``ValueError`` saying why.

    A trajectory has N cells inside the grid, starts at q_I and ends at q_F
    (constraint (Pg)), makes one move of :func:`grid_moves` per slot (constraint (Pf))
    and visits only feasible cells (finite rate at that slot's psi).  Every scheme's
    path passes here, built-in or yours.
    """
    try:
        arr = np.asarray(cells)
        ok = arr.shape == (ctx.N, 2) and (np.issubdtype(arr.dtype, np.integer) or np.all(arr == np.round(arr)))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{scheme} must return N = {ctx.N} cells (ix, iy), got {cells!r:.200}")
    arr = arr.astype(int).reshape(-1, 2)
    cell = lambda t: (int(arr[t, 0]), int(arr[t, 1]))  # noqa: E731  (plain ints in the messages)
    if np.any(arr < 0) or np.any(arr >= ctx.n):
        t = int(np.argmax(np.any((arr < 0) | (arr >= ctx.n), axis=1)))
        raise ValueError(f"{scheme}: slot {t + 1} cell {cell(t)} is outside the {ctx.n} x {ctx.n} grid")
    if cell(0) != ctx.start or cell(ctx.N - 1) != ctx.end:
        raise ValueError(f"{scheme}: a trajectory runs from q_I {ctx.start} to q_F {ctx.end} (constraint (Pg)), "
                         f"got {cell(0)} to {cell(ctx.N - 1)}")
    moves = set(ctx.moves)
    for t in range(ctx.N - 1):
        step = (int(arr[t + 1, 0] - arr[t, 0]), int(arr[t + 1, 1] - arr[t, 1]))
        if step not in moves:
            raise ValueError(f"{scheme}: the move {step} from slot {t + 1} to {t + 2} exceeds V_max tau = "
                             f"{ctx.params.max_step_m:g} m (constraint (Pf))")
    for t in range(ctx.N):
        if ctx.rate(cell(t), t) == -math.inf:
            raise ValueError(f"{scheme}: slot {t + 1} (psi = {ctx.psi[t]}) is at cell {cell(t)}, "
                             "where the slot's QoS cannot be met")
    return arr


def is_valid_path(scenario: Scenario, cells, psi=0, rates=None) -> bool:
    """Whether :func:`check_path` accepts ``cells`` as a trajectory of ``scenario``.

    With ``rates=None`` only the geometry is checked (N cells in the grid, q_I to q_F,
    one allowed move per slot: constraints (Pf), (Pg)); with ``rates`` (anything
    :func:`plan_trajectory` accepts) also that every slot's cell is feasible at its psi.
    """
    ctx = SearchContext(scenario, psi, rates if rates is not None else (lambda ix, iy, psi_t: 0.0))
    try:
        check_path(ctx, cells)
    except ValueError:
        return False
    return True


def plan_trajectory(scenario: Scenario, psi, scheme: str, rates=None) -> Trajectory:
    """Plan the UAV's grid trajectory for a sensing schedule (problem P0 on the grid).

    Every scheme starts at q_I (slot 1), ends at q_F (slot N), moves by one of
    :func:`grid_moves` per slot, and only steps into cells from which q_F can
    still be reached through feasible cells (:func:`reachable_cells`), so it
    never walks into a dead end while a feasible trajectory exists.

    The schemes (``SCHEMES``, functions of ``aisac_teach.trajectory.schemes``):

    ``"optt2"`` (Alg. 6, greedy)
        At each slot, move to the reachable cell with the highest slot
        throughput.  Slot rates are cached by (cell, psi) (Alg. 6's closelist).
    ``"optt1"`` (Alg. 5, rollout)
        At each slot, score each reachable next cell by the average throughput
        of Alg. 6's path from it to q_F, and take the best; repeat.  Path values
        are cached by (cell, slot), not by cell as the paper's closelist does
        (erratum: a path value depends on the remaining slots).  OptT1 is never
        worse than OptT2 (the rollout improvement property).
    ``"fixst"`` (Section IV-B, as printed)
        Fly straight at full speed to the hovering cell h with the highest slot
        throughput among those where hovering fits in the period, hover, fly
        straight at full speed to q_F (ties and blocked legs:
        :func:`aisac_teach.trajectory.schemes.fixst`).
    ``"fixst_best"`` (the kit's variant)
        The same shape, h chosen by the whole path's average
        (:func:`aisac_teach.trajectory.schemes.fixst_best`); never below ``"fixst"``.
    ``"dp"`` (exact)
        Dynamic programming (Viterbi) over slots: the maximum average over *all*
        grid paths, in O(N x cells x moves).
    a callable ``scheme(ctx: SearchContext) -> cells``
        Your own scheme: it gets the search context of this call and returns N
        cells ``(ix, iy)``; the path is checked like the built-ins' (:func:`check_path`).

    Ties are broken by the order of :func:`grid_moves` (hovering first).

    Parameters
    ----------
    scenario : Scenario
    psi : int or array_like of int, shape (N,)
        Sensing schedule psi_1..psi_N (slot n at index n - 1); a scalar 0 or 1
        applies to every slot.
    scheme : str or callable
        A key of :data:`SCHEMES` or a function ``scheme(ctx) -> cells``.
    rates : None, callable or mapping, optional
        ``None``: run Alg. 4 lazily (:class:`aisac_teach.trajectory.rates.BeamformingRates`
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
        For a bad ``scheme``, ``psi`` or ``rates`` (a NaN or +inf rate, or one beyond
        ``RATE_ABS_MAX`` = 1e300 in magnitude, whose sums could overflow), or a path
        from a scheme that breaks (Pf), (Pg) or crosses an infeasible cell.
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
    fn, name = _scheme_function(scheme)
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    ctx = SearchContext(scenario, psi, rates)
    cells = check_path(ctx, fn(ctx), name)
    thr = np.array([ctx.rate((int(c[0]), int(c[1])), t) for t, c in enumerate(cells)])
    schedule = ctx.schedule
    for arr in (schedule, cells, thr):
        arr.setflags(write=False)
    positions = scenario.position_of(cells[:, 0], cells[:, 1])
    positions.setflags(write=False)
    return Trajectory(
        scheme=name,
        psi=schedule,
        cells=cells,
        positions=positions,
        slot_throughput=thr,
        average=float(thr.mean()),
        evaluations=int(ctx.evaluations),
        lookups=ctx.lookups,
    )
