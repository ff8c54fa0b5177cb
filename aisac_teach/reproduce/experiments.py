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
  and 1.  Equal power is the paper's power-allocation benchmark of the *same*
  problem: powers fixed at P_max / K, R = 0, the directions optimised under the QoS
  floors (:mod:`aisac_teach.beamforming.equal_power`), and a cell where no such
  beams meet a floor is infeasible for the trajectory search (:func:`equal_power_rate`).  Random beams are the paper's random
  beamforming: scored by their throughput over the optimised beams' cells, their
  QoS misses counted per trajectory (``qos_miss`` in the rows: the share of the
  path's slots whose random beams miss a floor, :func:`random_qos_rate`).

Every scheme of :data:`SCHEMES_SHOWN` is shown: the paper's FixST (``"fixst"``)
and the kit's whole-path variant (``"fixst_best"``) side by side.  Every figure's
data names the beamforming method that computed its rate maps (``method``) and
the model changes of the run (``model``, from ``--set`` / ``--config``).

Monte Carlo: ``drops`` UE placements with seeds ``ue_seed + 0, 1, ...``; each
curve point holds the per-drop values, their mean and a 95 % t-interval.  A
drop whose schedule admits no feasible trajectory for a scheme is counted in
``infeasible`` and left out of that point's mean (``n`` counts the drops used,
``drops`` all of them).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from pathlib import Path

import numpy as np

from ..beamforming import optimize_beamforming
from ..errors import InfeasibleError
from ..schedules import sensing_schedule
from ..trajectory import plan_trajectory, rates_from_maps
from .cachekey import MODEL_MODULES, code_key, json_checksum
from .cells import atomic_write, progress_bar
from .executor import _BACKENDS, Executor, equal_power_rate, random_qos_rate, random_rate
from .settings import Settings, _with_N, grid_params, scenario_for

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
    "random_qos_rate",
    "summarise",
]

FIGURES = ("fig4", "fig5", "fig6a", "fig6b", "fig7", "fig8")
#: The default schemes of every trajectory figure (``Settings.schemes``): the paper's three and the exact optimum.
SCHEMES_SHOWN = Settings.schemes
#: Beamforming kinds of Fig. 8.
KINDS = ("optimised", "equal_power", "random")
_FORMAT = "aisac-teach-experiments/1"
#: Modules besides the packages whose code the figure cache key covers.
_FIGURE_MODULES = ("aisac_teach.reproduce.experiments", "aisac_teach.reproduce.executor",
                   "aisac_teach.reproduce.cells", "aisac_teach.reproduce.settings", "aisac_teach.reproduce.ratemap")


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


def _qos_maps(ex: Executor, scenario, method, psis=(0, 1)):
    """Where the random beams meet every QoS floor (True), on the optimised beams' cells."""
    out = {}
    for psi in psis:
        m = ex.rate_map(scenario, psi, method, backend=_BACKENDS["random_qos"])
        out[psi] = np.isfinite(m)
    return out


def _miss_share(tr, schedule, qos) -> float | None:
    """Share of the trajectory's slots whose random beams miss a QoS floor (None: no trajectory)."""
    if tr is None:
        return None
    N = len(tr.cells)
    psi = np.broadcast_to(np.asarray(schedule, int), (N,))
    return float(np.mean([not qos[int(p)][int(c[0]), int(c[1])] for p, c in zip(psi, tr.cells)]))


def _curve_rows(points):
    """points: list of dicts with the per-drop ``values`` -> rows with mean / lo / hi / n / drops / infeasible."""
    rows = []
    for p in points:
        vals = [float(x) if x is not None else math.nan for x in p.pop("values")]
        miss = p.pop("qos_miss", None)
        row = {**p, **summarise(vals), "values": vals, "drops": len(vals),
               "infeasible": int(sum(1 for v in vals if not math.isfinite(v)))}
        if miss is not None:
            row["qos_miss"] = [None if m is None else float(m) for m in miss]
            row["qos_miss_mean"] = summarise(row["qos_miss"])["mean"]
        rows.append(row)
    return rows


def _tag(settings: Settings) -> dict:
    """What every figure's data says about how it was made: the beamformer and the model changes."""
    return {"method": settings.method, "model": settings.to_dict()["model"]}


# ----------------------------------------------------------------------------
# The figures
# ----------------------------------------------------------------------------
def fig4(settings: Settings, ex: Executor) -> dict:
    """Convergence of Alg. 4 (``method="paper"``, psi = 1) at two slots: over q_I and over the centre cell."""
    sc = scenario_for(settings, settings.ue_seed)
    n = sc.params.grid_n
    cells = [sc.start_cell, (n // 2, n // 2)]
    docs = [{"format": _FORMAT, "fig": "fig4", "params": dataclasses.asdict(sc.params),
             "ue": sc.ue_positions.tolist(), "cell": list(cell), "outer_iter": settings.fig4_outer_iter,
             "version": _version("paper", sc.params)} for cell in cells]
    slots = [_cache_get(ex.cache_dir, "fig4", doc) for doc in docs]
    todo = [i for i, got in enumerate(slots) if got is None]
    bar = progress_bar(len(cells), len(cells) - len(todo), "fig4: Alg. 4 at two slots", ex.progress)
    # the two runs are independent: side by side on the executor's workers
    for i, got in zip(todo, ex.map(_fig4_slot, [(sc, cells[i], settings.fig4_outer_iter) for i in todo])):
        slots[i] = got
        _cache_put(ex.cache_dir, "fig4", docs[i], got)
        bar.update(1)
    bar.close()
    return {"figure": "fig4", "psi": 1, **_tag(settings), "method": "paper", "slots": slots}


def _fig4_slot(sc, cell, outer_iter) -> dict:
    """One Fig. 4 curve: Alg. 4's history at ``cell`` (psi = 1)."""
    res = optimize_beamforming(sc, sc.position_of(*cell), 1, method="paper", allow_infeasible=True,
                               outer_iter=outer_iter, time_budget_s=1e9)
    return {"cell": [int(c) for c in cell], "history": [float(h) for h in res.history],
            "feasible": bool(res.feasible)}


def fig5(settings: Settings, ex: Executor) -> dict:
    """Trajectories of every scheme for psi = 0 and psi = 1 (first drop), period ``fig5_T``."""
    sc = scenario_for(settings, settings.ue_seed, T=settings.fig5_T)
    maps = _maps(ex, sc, settings.method)
    trajs = []
    for psi in (0, 1):
        for scheme in settings.schemes:
            tr = _plan(sc, psi, scheme, maps)
            trajs.append({
                "psi": psi, "scheme": scheme,
                "cells": None if tr is None else tr.cells.tolist(),
                "positions": None if tr is None else tr.positions.tolist(),
                "average": math.nan if tr is None else float(tr.average),
                "distinct_cells": 0 if tr is None else int(len({tuple(c) for c in tr.cells.tolist()})),
                "hover_slots": 0 if tr is None else int(tr.hover_slots),
            })
    per_drop = [_fig5_drop(settings, ex, seed, (sc, maps) if seed == settings.ue_seed else None)
                for seed in settings.seeds()]
    return {"figure": "fig5", **_tag(settings), "T": settings.fig5_T, "grid_n": sc.params.grid_n,
            "area_m": sc.params.area_m,
            "ue_positions": sc.ue_positions.tolist(), "sensing_positions": sc.sensing_positions.tolist(),
            "q_start_m": list(sc.params.q_start), "q_end_m": list(sc.params.q_end),
            "maps": {str(k): np.where(np.isfinite(v), v, np.nan).tolist() for k, v in maps.items()},
            "feasible_cells": {str(k): int(np.isfinite(v).sum()) for k, v in maps.items()},
            "trajectories": trajs, "per_drop": per_drop}


def _fig5_drop(settings, ex, seed, known=None) -> dict:
    """Fig. 5's numbers on one drop: distinct cells and average per (psi, scheme); None where infeasible."""
    if known is None:
        sc = scenario_for(settings, seed, T=settings.fig5_T)
        maps = _maps(ex, sc, settings.method)
    else:
        sc, maps = known
    out = {"seed": int(seed), "feasible_cells": {str(k): int(np.isfinite(v).sum()) for k, v in maps.items()},
           "distinct_cells": {}, "average": {}}
    for psi in (0, 1):
        for scheme in SCHEMES_SHOWN:
            tr = _plan(sc, psi, scheme, maps)
            key = f"{psi}/{scheme}"
            out["distinct_cells"][key] = None if tr is None else int(len({tuple(c) for c in tr.cells.tolist()}))
            out["average"][key] = None if tr is None else float(tr.average)
    return out


def fig6a(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs the period T (tau = 1 s, N = T), psi = 0 and 1, every scheme."""
    per = {}
    for seed in settings.seeds():
        sc = scenario_for(settings, seed)
        maps = _maps(ex, sc, settings.method)
        for T in settings.periods:
            scT = _with_N(sc, T)
            for psi in (0, 1):
                for scheme in settings.schemes:
                    tr = _plan(scT, psi, scheme, maps)
                    per.setdefault((T, psi, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": T, "scheme": s, "kind": "optimised", "schedule": f"psi={psi}", "values": per[(T, psi, s)]}
              for T in settings.periods for psi in (0, 1) for s in settings.schemes]
    return {"figure": "fig6a", **_tag(settings), "x_name": "T_s", "x": list(settings.periods),
            "rows": _curve_rows(points)}


def fig6b(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs the grid number at T = ``grid_T``; V_max = one cell (diagonal) per slot."""
    per = {}
    for seed in settings.seeds():
        for g in settings.grid_numbers:
            sc = scenario_for(settings, seed, grid_n=g, T=settings.grid_T)
            maps = _maps(ex, sc, settings.method)
            for psi in (0, 1):
                for scheme in settings.schemes:
                    tr = _plan(sc, psi, scheme, maps)
                    per.setdefault((g, psi, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": g, "scheme": s, "kind": "optimised", "schedule": f"psi={psi}", "values": per[(g, psi, s)]}
              for g in settings.grid_numbers for psi in (0, 1) for s in settings.schemes]
    return {"figure": "fig6b", **_tag(settings), "x_name": "grid_n", "x": list(settings.grid_numbers),
            "T_s": settings.grid_T,
            "rows": _curve_rows(points)}


def fig7(settings: Settings, ex: Executor) -> dict:
    """Average throughput of every scheme under sensing policies 1-4 at T = ``T``."""
    per = {}
    for seed in settings.seeds():
        sc = scenario_for(settings, seed)
        maps = _maps(ex, sc, settings.method)
        for policy in (1, 2, 3, 4):
            schedule = sensing_schedule(policy, sc.params.N)
            for scheme in settings.schemes:
                tr = _plan(sc, schedule, scheme, maps)
                per.setdefault((policy, scheme), []).append(None if tr is None else tr.average)
    points = [{"x": pol, "scheme": s, "kind": "optimised", "schedule": f"policy {pol}", "values": per[(pol, s)]}
              for pol in (1, 2, 3, 4) for s in settings.schemes]
    return {"figure": "fig7", **_tag(settings), "x_name": "policy", "x": [1, 2, 3, 4], "T_s": settings.T,
            "rows": _curve_rows(points)}


def fig8(settings: Settings, ex: Executor) -> dict:
    """Average throughput vs Q for optimised, equal-power and random beamforming, psi = 0 and 1."""
    per, miss = {}, {}
    for seed in settings.seeds():
        for Q in settings.antennas:
            sc = scenario_for(settings, seed, Q=Q)
            for kind in ("equal_power", "optimised", "random"):  # the pair first: one Alg. 4 run per cell
                maps = _maps(ex, sc, settings.method, kind)
                qos = _qos_maps(ex, sc, settings.method) if kind == "random" else None
                for psi in (0, 1):
                    for scheme in settings.schemes:
                        tr = _plan(sc, psi, scheme, maps)
                        per.setdefault((Q, kind, psi, scheme), []).append(None if tr is None else tr.average)
                        if qos is not None:
                            miss.setdefault((Q, kind, psi, scheme), []).append(_miss_share(tr, psi, qos))
    points = [{"x": Q, "scheme": s, "kind": k, "schedule": f"psi={psi}", "values": per[(Q, k, psi, s)],
               **({"qos_miss": miss[(Q, k, psi, s)]} if (Q, k, psi, s) in miss else {})}
              for Q in settings.antennas for k in KINDS for psi in (0, 1) for s in settings.schemes]
    return {"figure": "fig8", **_tag(settings), "x_name": "Q", "x": list(settings.antennas), "T_s": settings.T,
            "rows": _curve_rows(points)}


_FIG_FUNCS = {"fig4": fig4, "fig5": fig5, "fig6a": fig6a, "fig6b": fig6b, "fig7": fig7, "fig8": fig8}


def figure_data(name: str, settings: Settings, ex: Executor) -> dict:
    """The data of figure ``name`` (one of :data:`FIGURES`), computed on ``ex``."""
    if name not in _FIG_FUNCS:
        raise ValueError(f"figure must be one of {FIGURES}, got {name!r}")
    return _FIG_FUNCS[name](settings, ex)


def _figure_key_doc(name, settings):
    return {"format": _FORMAT, "fig": name, "settings": settings.to_dict(),
            "params": dataclasses.asdict(settings.base_params()), "version": _version(settings.method, settings.base_params())}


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
def _version(method: str, params) -> dict:
    """Package version and the code that computes a figure with beamforming ``method``: a change in either misses old caches.

    The code covered: the model, the beamforming and trajectory packages, this module
    and the executor, settings and rate-map modules, the modules of ``method`` and of Alg. 4
    (``"paper"``: Fig. 4 runs it whatever the method), and every module these import
    (:func:`aisac_teach.reproduce.cachekey.code_key`; the other registered methods' modules
    only where one of these imports them; the modules that ``params`` cannot run, e.g. the echo
    QoS's with ``ul_qos="clean"``, left out: ``cachekey.CONDITIONAL_MODULES``).
    """
    import aisac_teach
    from ..beamforming import METHODS

    return {"package": aisac_teach.__version__,
            **code_key(callables=(METHODS[method], METHODS["paper"]),
                       packages=("aisac_teach.beamforming", "aisac_teach.trajectory"),
                       modules=MODEL_MODULES + _FIGURE_MODULES, params=params)}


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
        entry = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        warnings.warn(f"ignoring unreadable figure cache {path}: {exc}; recomputing it", RuntimeWarning, stacklevel=2)
        return None
    # an entry is {"checksum": sha256 of the canonical JSON of "data", "data": ...}: edited values are not used
    if not (isinstance(entry, dict) and set(entry) == {"checksum", "data"}
            and entry["checksum"] == json_checksum(entry["data"])):
        warnings.warn(f"ignoring figure cache {path}: it fails its value checksum (edited, corrupted or an old "
                      "format); recomputing it", RuntimeWarning, stacklevel=2)
        return None
    return entry["data"]


def _cache_put(cache_dir, sub, doc, data):
    if cache_dir is None:
        return
    clean = _jsonable(data)
    payload = {"checksum": json_checksum(clean), "data": clean}
    atomic_write(_cache_path(cache_dir, sub, doc), lambda f: json.dump(payload, f), mode="w")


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
