"""The experiments of Section IV: one function per figure, returning plain data.

Every trajectory figure rests on *rate maps* (:func:`aisac_teach.rate_map`): a
slot's throughput depends only on the UAV's cell and on psi, so one map per
(scenario, psi, beamforming kind) serves every scheme, period T and sensing
policy.  The maps are cached on disk (atomic, resumable, keyed by every input),
so a second run is fast and a killed run resumes.  Cells are computed by an
:class:`Executor`: local processes (``jobs``) or a dask.distributed cluster
(``scheduler``); both fill the same cache files and give the same numbers.

How each figure is computed (ranges the paper does not print are our choice):

* Fig. 4 -- convergence of Alg. 4 (``method="paper"``, psi = 1) at two slots:
  the UAV over the start cell q_I and over the centre cell.
* Fig. 5 -- trajectories of OptT1, OptT2, FixST and the exact DP optimum for
  psi = 0 and psi = 1 at period ``fig5_T`` (full: T = 50 s; with N = 20 on the
  20 x 20 grid no hovering is possible, see :mod:`aisac_teach.trajectory`).
* Fig. 6a -- average throughput vs the period T (``periods``; tau = 1 s so
  N = T), psi = 0 and 1.
* Fig. 6b -- vs the grid number (``grid_numbers``) at T = ``grid_T`` (50 s).
  The UAV stays on the centres of *that* grid: q_I, q_F map to the centres of
  the cells that contain them and V_max = cell sqrt(2) / tau (one cell per slot
  including diagonals), which is the paper's argument for the decline.
* Fig. 7 -- policies 1-4 (:func:`aisac_teach.sensing_schedule`) at T = ``T``.
* Fig. 8 -- vs the antenna number Q (``antennas``) for optimised, equal-power
  and random beamforming (:func:`aisac_teach.baseline_beamforming`), psi = 0
  and 1.  The baselines are scored by their throughput alone (random beams
  almost never meet the QoS); they fly over the same cells as the optimised
  beams, those where the slot's QoS can be met.

Monte Carlo: ``drops`` UE placements with seeds ``ue_seed + 0, 1, ...``; each
curve point holds the per-drop values, their mean and a 95 % t-interval.  A
drop whose schedule admits no feasible trajectory is left out of that point
(``n`` counts the drops used).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ..beamforming import baseline_beamforming, optimize_beamforming
from ..errors import InfeasibleError
from ..geometry import Scenario, drop_ues
from ..params import CALIBRATED_UE_SEED, SystemParams
from .cachekey import MODEL_MODULES, code_key
from .ratemap import rate_map
from ..schedules import sensing_schedule
from ..trajectory import plan_trajectory, rates_from_maps
from ..trajectory.rates import beamforming_rate, check_rate_value

__all__ = [
    "FIGURES",
    "SCHEMES_SHOWN",
    "KINDS",
    "Settings",
    "Executor",
    "scenario_for",
    "grid_params",
    "figure_data",
    "run_figure",
    "load_cached_figure",
    "fig4",
    "fig5",
    "fig6a",
    "fig6b",
    "fig7",
    "fig8",
    "equal_power_rate",
    "random_rate",
    "summarise",
]

FIGURES = ("fig4", "fig5", "fig6a", "fig6b", "fig7", "fig8")
#: The schemes of every trajectory figure: the paper's three and the exact optimum.
SCHEMES_SHOWN = ("optt1", "optt2", "fixst", "dp")
#: Beamforming kinds of Fig. 8.
KINDS = ("optimised", "equal_power", "random")
_FORMAT = "aisac-teach-experiments/1"


# ----------------------------------------------------------------------------
# Settings
# ----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Settings:
    """Sizes and ranges of the reproduction (paper values where the paper prints them).

    Use :meth:`full` (the paper's settings, our ranges where it prints none) or
    :meth:`quick` (the same code path on a 10 x 10 grid, for students);
    ``dataclasses.replace`` for anything else.
    """

    name: str = "full"
    grid_n: int = 20  #: cells per side (paper: 20 x 20)
    Q: int = 12  #: antennas (paper: 12)
    T: int = 20  #: period in s when a figure does not vary it (paper: 20 s); tau = 1 s
    periods: tuple = (20, 30, 40, 50)  #: Fig. 6a, our range
    grid_numbers: tuple = (10, 20, 25)  #: Fig. 6b, our range
    grid_T: int = 50  #: Fig. 6b period (paper: 50 s)
    antennas: tuple = (4, 8, 12, 16)  #: Fig. 8, our range
    fig5_T: int = 50  #: Fig. 5 period (N = 20 on 20 x 20 forbids hovering)
    fig4_outer_iter: int = 10  #: outer iterations of Alg. 4 in Fig. 4
    drops: int = 1  #: Monte Carlo UE placements
    ue_seed: int = CALIBRATED_UE_SEED  #: seed of the first drop
    method: str = "fast"  #: beamforming method of the rate maps

    @classmethod
    def full(cls, **changes) -> "Settings":
        return dataclasses.replace(cls(), **changes)

    @classmethod
    def quick(cls, **changes) -> "Settings":
        """10 x 10 grid (100 m cells, V_max = 100 sqrt 2), Q = 8, T in {10, 20}, Q in {4, 8}."""
        base = cls(name="quick", grid_n=10, Q=8, T=10, periods=(10, 20), grid_numbers=(5, 10), grid_T=20,
                   antennas=(4, 8), fig5_T=20, fig4_outer_iter=3)
        return dataclasses.replace(base, **changes)

    @classmethod
    def tiny(cls, **changes) -> "Settings":
        """A 3 x 3 grid with Q = 3 for tests and the live chapter (seconds, not minutes)."""
        base = cls(name="tiny", grid_n=3, Q=3, T=5, periods=(3, 5), grid_numbers=(2, 3), grid_T=5,
                   antennas=(3, 4), fig5_T=5, fig4_outer_iter=1)
        return dataclasses.replace(base, **changes)

    def seeds(self) -> list[int]:
        return [int(self.ue_seed) + i for i in range(int(self.drops))]

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


# ----------------------------------------------------------------------------
# Scenarios
# ----------------------------------------------------------------------------
def _centre_of_containing_cell(q, cell_m, grid_n):
    idx = np.minimum(np.floor(np.asarray(q, float) / cell_m).astype(int), grid_n - 1)
    return tuple(float(c) for c in (idx + 0.5) * cell_m)


def grid_params(params: SystemParams, grid_n: int) -> SystemParams:
    """``params`` on a ``grid_n`` x ``grid_n`` grid, the UAV kept on that grid's cell centres.

    q_I and q_F move to the centres of the cells that contain them and
    V_max becomes ``cell sqrt(2) / tau`` (one cell per slot, diagonals included),
    so a finer grid means a slower UAV (the paper's reading of Fig. 6b).
    """
    cell = params.area_m / grid_n
    return dataclasses.replace(
        params,
        grid_n=int(grid_n),
        vmax_mps=cell * math.sqrt(2.0) / params.tau_s,
        q_start=_centre_of_containing_cell(params.q_start, cell, grid_n),
        q_end=_centre_of_containing_cell(params.q_end, cell, grid_n),
    )


def scenario_for(settings: Settings, seed: int, *, grid_n=None, Q=None, T=None) -> Scenario:
    """The paper's scenario with the settings' grid, Q and period, UEs from ``default_rng(seed)``."""
    p = SystemParams.paper(Q=int(Q if Q is not None else settings.Q), N=int(T if T is not None else settings.T))
    p = grid_params(p, int(grid_n if grid_n is not None else settings.grid_n))
    return Scenario(p, drop_ues(p, seed))


def _with_N(scenario: Scenario, N: int) -> Scenario:
    return Scenario(dataclasses.replace(scenario.params, N=int(N)), scenario.ue_positions, scenario.sensing_positions)


def _map_scenario(scenario: Scenario) -> Scenario:
    """The scenario with N fixed to 1: a rate map does not depend on N, so share its cache."""
    return _with_N(scenario, 1)


# ----------------------------------------------------------------------------
# Rate backends of Fig. 8 (module level: picklable for worker processes)
# ----------------------------------------------------------------------------
def equal_power_rate(scenario, q, psi, method="fast") -> float:
    """Throughput of equal-power beams along the optimised directions (QoS not enforced); -inf if none."""
    try:
        ref = optimize_beamforming(scenario, np.asarray(q, float), psi, method=method, allow_infeasible=True)
    except InfeasibleError:
        return -math.inf
    return float(baseline_beamforming(scenario, q, psi, "equal_power", reference=ref.beams).throughput)


def random_rate(scenario, q, psi, method="fast") -> float:
    """Throughput of random beamformers (QoS not enforced), seeded by the cell centre."""
    seed = int(round(float(q[0]) * 1000.0)) * 1_000_003 + int(round(float(q[1]) * 1000.0))
    return float(baseline_beamforming(scenario, q, psi, "random", seed=seed % (2**32)).throughput)


_BACKENDS = {"optimised": None, "equal_power": equal_power_rate, "random": random_rate}


# ----------------------------------------------------------------------------
# Executor: local processes or dask
# ----------------------------------------------------------------------------
class Executor:
    """Where rate-map cells are computed: ``jobs`` local processes or a dask.distributed cluster.

    Parameters
    ----------
    jobs : int
        Local worker processes (1: in this process).
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler (``"tcp://host:8786"``), or a
        ``Client``.  Cells are sent to the cluster; results land in the same
        cache files as a local run (same key, same layout), so a run can resume
        locally what a cluster started and vice versa.
    cache_dir : path-like or None
        Rate-map cache folder (None: no files).
    progress : bool
        tqdm progress bars.
    """

    def __init__(self, jobs: int = 1, scheduler=None, cache_dir=None, progress: bool = True, flush_s: float = 5.0):
        self.jobs = int(jobs)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.progress = bool(progress)
        self.flush_s = float(flush_s)
        self._client = None
        self._own_client = False
        # One BLAS thread per process, here and on dask workers: the numbers then do not depend on
        # where a cell runs (multi-threaded BLAS sums in another order: last-bit differences that
        # the iterative optimiser amplifies), and processes do not fight over the cores.
        self._limits = _one_blas_thread()
        if scheduler is not None:
            from distributed import Client

            if isinstance(scheduler, Client):
                self._client = scheduler
            else:
                self._client = Client(scheduler)
                self._own_client = True

    @property
    def kind(self) -> str:
        return "dask" if self._client is not None else "local"

    def close(self):
        if self._own_client and self._client is not None:
            self._client.close()
        self._client = None
        if self._limits is not None:
            self._limits.restore_original_limits()
            self._limits = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def rate_map(self, scenario: Scenario, psi: int, method: str = "fast", backend=None) -> np.ndarray:
        """:func:`aisac_teach.rate_map` of ``scenario`` on this executor."""
        scenario = _map_scenario(scenario)
        if self._client is None:
            return rate_map(scenario, psi, method, cache_dir=self.cache_dir, jobs=self.jobs,
                            progress=self.progress, backend=backend, flush_s=self.flush_s)
        return self._fill(scenario, psi, method, (backend,))[0]

    def optimised_and_equal_power(self, scenario: Scenario, psi: int, method: str = "fast"):
        """The optimised map and the equal-power map (:func:`equal_power_rate`) from one Alg. 4 run per cell.

        The two maps land in the files :func:`aisac_teach.rate_map` uses for
        ``backend=None`` and ``backend=equal_power_rate``, with the same values.
        """
        return self._fill(_map_scenario(scenario), psi, method, (None, equal_power_rate))

    def _fill(self, scenario, psi, method, backends):
        """Rate maps for several backends at once, in the cache layout of aisac_teach.rate_map.

        Cells missing from any of the maps are computed (locally in ``jobs``
        processes, or on the dask cluster) and flushed atomically every
        ``flush_s`` seconds, so an interrupted run resumes.
        """
        from . import ratemap as rm

        n = scenario.params.grid_n
        shape = (n, n)
        states = []
        for b in backends:
            key_json = rm._canonical_json(rm._key_document(scenario, psi, method, b))
            rates, done = np.full(shape, np.nan), np.zeros(shape, dtype=bool)
            path = None if self.cache_dir is None else rm.rate_map_path(scenario, psi, method, self.cache_dir, b)
            if path is not None:
                loaded = rm._load(path, key_json, shape)
                if loaded is not None:
                    rates, done = loaded
                    rates[~done] = np.nan
            states.append((key_json, path, rates, done))
        todo = [(ix, iy) for ix in range(n) for iy in range(n) if not all(st[3][ix, iy] for st in states)]
        if not todo:
            return [st[2].copy() for st in states]

        def flush():
            for key_json, path, rates, done in states:
                if path is not None:
                    rm._atomic_save(path, {"rates": rates, "done": done, "key": np.array(key_json)})

        where = "dask" if self._client is not None else f"{self.jobs} jobs"
        bar = rm._progress_bar(n * n, n * n - len(todo), f"rate maps psi={psi} ({where})", self.progress)
        last = time.monotonic()

        def record(ix, iy, values):
            nonlocal last
            for (_, _, rates, done), v in zip(states, values):
                rates[ix, iy], done[ix, iy] = v, True
            bar.update(1)
            if time.monotonic() - last >= self.flush_s:
                flush()
                last = time.monotonic()

        try:
            if self._client is not None:
                from distributed import as_completed

                futures = [self._client.submit(_cells_one_thread, backends, scenario, ix, iy, psi, method, pure=False)
                           for ix, iy in todo]
                try:
                    for fut in as_completed(futures):
                        record(*fut.result())
                finally:
                    for fut in futures:
                        fut.cancel()
            elif self.jobs == 1:
                for ix, iy in todo:
                    record(*_cells(backends, scenario, ix, iy, psi, method))
            else:
                from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

                with ProcessPoolExecutor(max_workers=min(self.jobs, len(todo))) as pool:
                    pending = {pool.submit(_cells, backends, scenario, ix, iy, psi, method) for ix, iy in todo}
                    try:
                        while pending:
                            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                            for fut in finished:
                                record(*fut.result())
                    finally:
                        for fut in pending:
                            fut.cancel()
        finally:
            bar.close()
            flush()
        return [st[2].copy() for st in states]


def _one_blas_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # then results may differ in the last bits between executors
        return None
    import cvxpy  # noqa: F401  -- load every BLAS first: a library loaded later would keep its threads
    import scipy.linalg  # noqa: F401

    return threadpool_limits(limits=1, user_api="blas")


def _cells(backends, scenario, ix, iy, psi, method):
    """One cell of several rate maps: (ix, iy, [value per backend]).

    The pair (optimised, :func:`equal_power_rate`) shares one Alg. 4 run: the
    equal-power beams take the optimised directions, so running it twice
    would only repeat the same deterministic optimisation.
    """
    q = scenario.position_of(ix, iy)
    if tuple(backends) == (None, equal_power_rate):
        try:
            ref = optimize_beamforming(scenario, np.asarray(q, float), psi, method=method, allow_infeasible=True)
        except InfeasibleError:
            return ix, iy, [-math.inf, -math.inf]
        opt = float(ref.metrics.throughput) if ref.feasible else -math.inf
        eq = float(baseline_beamforming(scenario, q, psi, "equal_power", reference=ref.beams).throughput)
        return ix, iy, [check_rate_value(opt, ix, iy, psi), check_rate_value(eq, ix, iy, psi)]
    out = []
    for b in backends:
        fn = b if b is not None else beamforming_rate
        out.append(check_rate_value(fn(scenario, q, psi, method), ix, iy, psi))
    return ix, iy, out


def _cells_one_thread(backends, scenario, ix, iy, psi, method):
    """:func:`_cells` on a dask worker, with one BLAS thread as in :class:`Executor`."""
    limits = _one_blas_thread()
    try:
        return _cells(backends, scenario, ix, iy, psi, method)
    finally:
        if limits is not None:
            limits.restore_original_limits()


# ----------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------
def summarise(values) -> dict:
    """Mean and 95 % t-interval of the finite values (NaN entries: infeasible drops, left out)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    n = int(v.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "n": 0}
    mean = float(v.mean())
    if n == 1:
        return {"mean": mean, "lo": mean, "hi": mean, "n": 1}
    from scipy import stats

    half = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "n": n}


def _plan(scenario, schedule, scheme, maps):
    try:
        return plan_trajectory(scenario, schedule, scheme, rates=rates_from_maps(maps))
    except InfeasibleError:
        return None


def _maps(ex: Executor, scenario, method, kind="optimised", psis=(0, 1)):
    if kind == "equal_power":  # one Alg. 4 run per cell serves both maps
        pairs = {psi: ex.optimised_and_equal_power(scenario, psi, method) for psi in psis}
        base = {psi: pairs[psi][0] for psi in psis}
    else:
        base = {psi: ex.rate_map(scenario, psi, method) for psi in psis}
    if kind == "optimised":
        return base
    out = {}
    for psi in psis:
        m = pairs[psi][1] if kind == "equal_power" else ex.rate_map(scenario, psi, method, backend=_BACKENDS[kind])
        out[psi] = np.where(np.isfinite(base[psi]), m, -np.inf)  # same flight region as optimised
    return out


def _curve_rows(points):
    """points: list of dicts with the per-drop ``values`` -> rows with mean / lo / hi / n added."""
    rows = []
    for p in points:
        vals = [float(x) if x is not None else math.nan for x in p.pop("values")]
        rows.append({**p, **summarise(vals), "values": vals})
    return rows


def _bar(iterable, desc, enabled, total=None):
    if enabled:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return iterable
        return tqdm(iterable, desc=desc, total=total, leave=False)
    return iterable


# ----------------------------------------------------------------------------
# The figures
# ----------------------------------------------------------------------------
def fig4(settings: Settings, ex: Executor) -> dict:
    """Convergence of Alg. 4 (``method="paper"``, psi = 1) at two slots: over q_I and over the centre cell."""
    sc = scenario_for(settings, settings.ue_seed)
    n = sc.params.grid_n
    cells = [sc.start_cell, (n // 2, n // 2)]
    slots = []
    for cell in _bar(cells, "fig4: Alg. 4 at two slots", ex.progress):
        doc = {"format": _FORMAT, "fig": "fig4", "params": dataclasses.asdict(sc.params),
               "ue": sc.ue_positions.tolist(), "cell": list(cell), "outer_iter": settings.fig4_outer_iter,
               "version": _version()}
        cached = _cache_get(ex.cache_dir, "fig4", doc)
        if cached is None:
            res = optimize_beamforming(sc, sc.position_of(*cell), 1, method="paper", allow_infeasible=True,
                                       outer_iter=settings.fig4_outer_iter, time_budget_s=1e9)
            cached = {"cell": [int(c) for c in cell], "history": [float(h) for h in res.history],
                      "feasible": bool(res.feasible)}
            _cache_put(ex.cache_dir, "fig4", doc, cached)
        slots.append(cached)
    return {"figure": "fig4", "psi": 1, "method": "paper", "slots": slots}


def fig5(settings: Settings, ex: Executor) -> dict:
    """Trajectories of every scheme for psi = 0 and psi = 1 (first drop), period ``fig5_T``."""
    sc = scenario_for(settings, settings.ue_seed, T=settings.fig5_T)
    maps = _maps(ex, sc, settings.method)
    trajs = []
    for psi in (0, 1):
        for scheme in SCHEMES_SHOWN:
            tr = _plan(sc, psi, scheme, maps)
            trajs.append({
                "psi": psi, "scheme": scheme,
                "cells": None if tr is None else tr.cells.tolist(),
                "positions": None if tr is None else tr.positions.tolist(),
                "average": math.nan if tr is None else float(tr.average),
                "distinct_cells": 0 if tr is None else int(len({tuple(c) for c in tr.cells.tolist()})),
                "hover_slots": 0 if tr is None else int(tr.hover_slots),
            })
    return {"figure": "fig5", "T": settings.fig5_T, "grid_n": sc.params.grid_n, "area_m": sc.params.area_m,
            "ue_positions": sc.ue_positions.tolist(), "sensing_positions": sc.sensing_positions.tolist(),
            "maps": {str(k): np.where(np.isfinite(v), v, np.nan).tolist() for k, v in maps.items()},
            "feasible_cells": {str(k): int(np.isfinite(v).sum()) for k, v in maps.items()},
            "trajectories": trajs}


def fig6a(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs the period T (tau = 1 s, N = T), psi = 0 and 1, every scheme."""
    per = {}
    for seed in settings.seeds():
        sc = scenario_for(settings, seed)
        maps = _maps(ex, sc, settings.method)
        for T in settings.periods:
            scT = _with_N(sc, T)
            for psi in (0, 1):
                for scheme in SCHEMES_SHOWN:
                    tr = _plan(scT, psi, scheme, maps)
                    per.setdefault((T, psi, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": T, "scheme": s, "kind": "optimised", "schedule": f"psi={psi}", "values": per[(T, psi, s)]}
              for T in settings.periods for psi in (0, 1) for s in SCHEMES_SHOWN]
    return {"figure": "fig6a", "x_name": "T_s", "x": list(settings.periods), "rows": _curve_rows(points)}


def fig6b(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs the grid number at T = ``grid_T``; V_max = one cell (diagonal) per slot."""
    per = {}
    for seed in settings.seeds():
        for g in settings.grid_numbers:
            sc = scenario_for(settings, seed, grid_n=g, T=settings.grid_T)
            maps = _maps(ex, sc, settings.method)
            for psi in (0, 1):
                for scheme in SCHEMES_SHOWN:
                    tr = _plan(sc, psi, scheme, maps)
                    per.setdefault((g, psi, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": g, "scheme": s, "kind": "optimised", "schedule": f"psi={psi}", "values": per[(g, psi, s)]}
              for g in settings.grid_numbers for psi in (0, 1) for s in SCHEMES_SHOWN]
    return {"figure": "fig6b", "x_name": "grid_n", "x": list(settings.grid_numbers), "T_s": settings.grid_T,
            "rows": _curve_rows(points)}


def fig7(settings: Settings, ex: Executor) -> dict:
    """Average throughput of every scheme under sensing policies 1-4 at T = ``T``."""
    per = {}
    for seed in settings.seeds():
        sc = scenario_for(settings, seed)
        maps = _maps(ex, sc, settings.method)
        for policy in (1, 2, 3, 4):
            schedule = sensing_schedule(policy, sc.params.N)
            for scheme in SCHEMES_SHOWN:
                tr = _plan(sc, schedule, scheme, maps)
                per.setdefault((policy, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": pol, "scheme": s, "kind": "optimised", "schedule": f"policy {pol}", "values": per[(pol, s)]}
              for pol in (1, 2, 3, 4) for s in SCHEMES_SHOWN]
    return {"figure": "fig7", "x_name": "policy", "x": [1, 2, 3, 4], "T_s": settings.T, "rows": _curve_rows(points)}


def fig8(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs Q for optimised, equal-power and random beamforming, psi = 0 and 1."""
    per = {}
    for seed in settings.seeds():
        for Q in settings.antennas:
            sc = scenario_for(settings, seed, Q=Q)
            for kind in ("equal_power", "optimised", "random"):  # the pair first: one Alg. 4 run per cell
                maps = _maps(ex, sc, settings.method, kind)
                for psi in (0, 1):
                    for scheme in SCHEMES_SHOWN:
                        tr = _plan(sc, psi, scheme, maps)
                        per.setdefault((Q, kind, psi, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": Q, "scheme": s, "kind": k, "schedule": f"psi={psi}", "values": per[(Q, k, psi, s)]}
              for Q in settings.antennas for k in KINDS for psi in (0, 1) for s in SCHEMES_SHOWN]
    return {"figure": "fig8", "x_name": "Q", "x": list(settings.antennas), "T_s": settings.T,
            "rows": _curve_rows(points)}


_FIG_FUNCS = {"fig4": fig4, "fig5": fig5, "fig6a": fig6a, "fig6b": fig6b, "fig7": fig7, "fig8": fig8}


def figure_data(name: str, settings: Settings, ex: Executor) -> dict:
    """The data of figure ``name`` (one of :data:`FIGURES`), computed on ``ex``."""
    if name not in _FIG_FUNCS:
        raise ValueError(f"figure must be one of {FIGURES}, got {name!r}")
    return _FIG_FUNCS[name](settings, ex)


def _figure_key_doc(name, settings):
    return {"format": _FORMAT, "fig": name, "settings": settings.to_dict(),
            "params": dataclasses.asdict(SystemParams.paper()), "version": _version()}


def run_figure(name: str, settings: Settings, ex: Executor) -> dict:
    """:func:`figure_data`, also stored in the cache (``<cache>/figures/``) for :func:`load_cached_figure`."""
    data = figure_data(name, settings, ex)
    data = {**data, "settings": settings.to_dict()}
    _cache_put(ex.cache_dir, "figures", _figure_key_doc(name, settings), data)
    return data


def load_cached_figure(name: str, settings: Settings, cache_dir) -> dict | None:
    """The data of a figure computed earlier by :func:`run_figure` with these settings, or None."""
    return _cache_get(None if cache_dir is None else Path(cache_dir), "figures", _figure_key_doc(name, settings))


# ----------------------------------------------------------------------------
# Small JSON cache (atomic writes)
# ----------------------------------------------------------------------------
def _version() -> dict:
    """Package version and the code that computes a figure: a change in either misses old caches.

    The code covered: the model, the beamforming and trajectory packages, this module
    (figure functions and the Fig. 8 backends) and the registered beamforming methods'
    modules (:func:`aisac_teach.reproduce.cachekey.code_key`).
    """
    import aisac_teach
    from ..beamforming import METHODS

    return {"package": aisac_teach.__version__,
            **code_key(callables=tuple(METHODS.values()), packages=("aisac_teach.beamforming", "aisac_teach.trajectory"),
                       modules=MODEL_MODULES + (__name__, "aisac_teach.reproduce.ratemap"))}


def _cache_path(cache_dir, sub, doc):
    key = hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:32]
    return Path(cache_dir) / sub / f"{doc.get('fig', sub)}_{key}.json"


def _cache_get(cache_dir, sub, doc):
    if cache_dir is None:
        return None
    path = _cache_path(cache_dir, sub, doc)
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _cache_put(cache_dir, sub, doc, data):
    if cache_dir is None:
        return
    path = _cache_path(cache_dir, sub, doc)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(_jsonable(data), f)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x
