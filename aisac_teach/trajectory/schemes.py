"""The trajectory schemes: the paper's OptT1 (Alg. 5), OptT2 (Alg. 6), FixST, and the exact optimum.

Each scheme is a plain function ``scheme(ctx: SearchContext) -> cells``: ``cells`` is
a sequence of N cells ``(ix, iy)``, slot 1 at q_I, slot N at q_F, one move of
:func:`grid_moves` per slot, through feasible cells only; a scheme raises
:class:`aisac_teach.InfeasibleError` (via ``ctx.check_feasible()`` or
``ctx.raise_infeasible()``) when the schedule admits no trajectory.
:func:`aisac_teach.plan_trajectory` checks every returned path, so a scheme of
your own runs through the same checks as these.  Register it with
``SCHEMES["mine"] = mine``.

Ties are broken by the order of :func:`grid_moves` (hovering first).

References
----------
C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory Optimization for
UAV-Empowered Adaptable Integrated Sensing and Communication", IEEE TWC 2023:
Algs. 5 and 6 (Section III-B), FixST (Section IV-B).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InfeasibleError
from .grid import shift
from .search import SearchContext

__all__ = ["SCHEMES", "dp", "fixst", "fixst_path", "greedy_next", "greedy_value", "optt1", "optt2", "straight"]

_NEG = -math.inf


def greedy_next(ctx, c, t):
    """Alg. 6 step: the reachable next cell with the highest slot throughput (first in move order on ties)."""
    nxt = ctx.memo.setdefault("greedy_next", {})
    key = (c, t)
    if key not in nxt:
        best, best_r = None, _NEG
        for k in ctx.candidates(c, t):
            r = ctx.rate(k, t + 1)
            if best is None or r > best_r:
                best, best_r = k, r
        nxt[key] = best
    return nxt[key]


def greedy_value(ctx, c, t) -> float:
    """Sum of slot throughputs along Alg. 6's path from cell c at slot t to q_F.

    Memoised in ``path_value`` keyed by (cell, slot): the same waypoint at
    another slot has another remaining horizon (and schedule), hence another
    value (the erratum to the paper's closelist keyed by waypoint only).
    """
    pv = ctx.memo.setdefault("path_value", {})
    nxt = ctx.memo.setdefault("greedy_next", {})
    chain = []
    while (c, t) not in pv:
        if t == ctx.N - 1:
            pv[(c, t)] = ctx.rate(c, t)
            break
        chain.append((c, t))
        c, t = greedy_next(ctx, c, t), t + 1
    for cc, tt in reversed(chain):
        pv[(cc, tt)] = ctx.rate(cc, tt) + pv[(nxt[(cc, tt)], tt + 1)]
    return pv[chain[0]] if chain else pv[(c, t)]


def optt2(ctx: SearchContext) -> list:
    """OptT2 (Alg. 6, greedy): at each slot, move to the reachable cell with the highest slot throughput.

    Slot rates are cached by (cell, psi) (Alg. 6's closelist, :attr:`SearchContext.closelist`).
    """
    ctx.check_feasible()
    cells = [ctx.start]
    for t in range(ctx.N - 1):
        cells.append(greedy_next(ctx, cells[-1], t))
    return cells


def optt1(ctx: SearchContext) -> list:
    """OptT1 (Alg. 5, rollout): take the next cell whose Alg. 6 path to q_F has the highest average; repeat.

    Path values are cached by (cell, slot), not by cell as the paper's closelist does
    (erratum: a path value depends on the remaining slots).  Alg. 6's path from the cell
    Alg. 6 itself would pick is among the candidates, so OptT1 is never worse than OptT2
    (the rollout improvement property).
    """
    ctx.check_feasible()
    cells = [ctx.start]
    for t in range(ctx.N - 1):
        best, best_v = None, _NEG
        for k in ctx.candidates(cells[-1], t):
            v = greedy_value(ctx, k, t + 1)
            if best is None or v > best_v:
                best, best_v = k, v
        cells.append(best)
    return cells


def dp(ctx: SearchContext) -> list:
    """The exact optimum over all grid paths: dynamic programming (Viterbi) over slots.

    ``V_n(c) = r(c, psi_n) + max_{c' in moves(c)} V_{n+1}(c')``, ``V_N(q_F) = r(q_F, psi_N)``,
    infeasible cells excluded, in O(N x cells x moves).
    """
    if ctx.de[ctx.start] > ctx.N - 1:
        ctx.raise_infeasible()
    R = ctx.rate_table()
    V = np.full_like(R, _NEG)
    V[-1] = R[-1]
    for t in range(ctx.N - 2, -1, -1):
        best = np.full(R.shape[1:], _NEG)
        for dx, dy in ctx.moves:
            np.maximum(best, shift(V[t + 1], dx, dy, _NEG), out=best)
        # -inf marks "no feasible path"; rates are bounded (check_rate_value), so no sum overflows.
        V[t] = np.where((R[t] > _NEG) & (best > _NEG), R[t] + best, _NEG)
    if not V[0][ctx.start] > _NEG:
        ctx.raise_infeasible()
    cells = [ctx.start]
    for t in range(ctx.N - 1):
        best, best_v = None, _NEG
        for k in ctx.neighbours(cells[-1]):
            if best is None or V[t + 1][k] > best_v:
                best, best_v = k, V[t + 1][k]
        cells.append(best)
    return cells


def straight(ctx, a, b, dist_to_b):
    """Cells from a to b in the fewest moves, each as close as possible to the segment a-b."""
    k = int(dist_to_b[a])
    path, x = [a], a
    for s in range(k):
        ideal = (a[0] + (b[0] - a[0]) * (s + 1) / k, a[1] + (b[1] - a[1]) * (s + 1) / k)
        best, best_d = None, math.inf
        for y in ctx.neighbours(x):
            if dist_to_b[y] <= k - s - 1:
                d = (y[0] - ideal[0]) ** 2 + (y[1] - ideal[1]) ** 2
                if d < best_d - 1e-12:
                    best, best_d = y, d
        path.append(best)
        x = best
    return path


def fixst_path(ctx, h):
    """FixST through hovering cell h: straight to h, hover, straight to q_F (N cells)."""
    leg1 = straight(ctx, h, ctx.start, ctx.ds)[::-1]
    leg2 = straight(ctx, h, ctx.end, ctx.de)
    hover = ctx.N - 1 - int(ctx.ds[h]) - int(ctx.de[h])
    return leg1 + [h] * hover + leg2[1:]


def fixst(ctx: SearchContext) -> list:
    """FixST (Section IV-B): straight at full speed to a hovering cell h, hover, straight to q_F.

    Hover for the remaining ``N - 1 - d(q_I, h) - d(h, q_F)`` slots; on the grid, d is
    the fewest moves (:func:`aisac_teach.trajectory.min_moves`) and a *straight* leg takes d moves, each to the
    cell closest to the point a fraction s/d along the segment between the leg's cell
    centres (a Bresenham line for 8-neighbour moves).  The *best* h is the one whose whole
    FixST path has the highest average throughput among those whose path is feasible (for
    a constant psi this is the paper's "location with the maximum average system
    throughput", with the legs counted).  Raises :class:`InfeasibleError` with
    ``err.slot = None`` when feasible trajectories exist but none of FixST's shape.
    """
    if ctx.de[ctx.start] > ctx.N - 1:
        ctx.raise_infeasible()
    best, best_v = None, _NEG
    for h in map(tuple, np.argwhere(ctx.ds + ctx.de <= ctx.N - 1).tolist()):
        path = fixst_path(ctx, h)
        total = 0.0
        for t, c in enumerate(path):
            r = ctx.rate(c, t)
            if r == _NEG:
                total = _NEG
                break
            total += r
        if total > best_v:
            best, best_v = path, total
    if best is None:
        ctx.check_feasible()  # raises if no feasible trajectory exists at all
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


#: Trajectory schemes of :func:`aisac_teach.plan_trajectory`: name -> ``scheme(ctx) -> cells``.
SCHEMES: dict = {
    "optt1": optt1,
    "optt2": optt2,
    "fixst": fixst,
    "dp": dp,
}
