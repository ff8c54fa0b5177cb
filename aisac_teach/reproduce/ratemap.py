"""Whole-grid rate maps on disk: the slot throughput of every cell for one psi, parallel and resumable.

A trajectory scheme needs only a rate function ``r(ix, iy, psi)`` (see
:mod:`aisac_teach.trajectory.rates`, which also holds :class:`BeamformingRates`,
:class:`MapRates` and :func:`rates_from_maps`, re-exported here).  This module
computes the whole grid for one psi (:func:`rate_map`) in parallel on local
processes, stored on disk under a key that cannot go stale (:func:`rate_map_key`:
a hash of every input, including the source of the code that computes the map),
resumable after an interruption.

References
----------
C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory Optimization for
UAV-Empowered Adaptable Integrated Sensing and Communication", IEEE TWC 2023,
Section III-B (Algs. 5 and 6) and Section III-A (Alg. 4).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import numbers
import os
import pickle
from pathlib import Path

import numpy as np

from ..beamforming import check_method
from ..geometry import Scenario
from ..params import _check_psi
from ..trajectory.rates import BeamformingRates, MapRates, beamforming_rate, check_rate_value, rates_from_maps
from .cachekey import code_key
from .cells import CellMap, fill_cells

__all__ = [
    "BeamformingRates",
    "MapRates",
    "beamforming_rate",
    "default_cache_dir",
    "rate_map",
    "rate_map_key",
    "rate_maps",
    "rate_map_path",
    "rates_from_maps",
]

#: Version of the on-disk layout; part of every cache key.
_CACHE_FORMAT = "aisac-teach-ratemap/1"

_DEFAULT = object()


def _backend_name(fn) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__qualname__)}"


# ----------------------------------------------------------------------------
# Disk cache
# ----------------------------------------------------------------------------
def default_cache_dir() -> Path:
    """Where rate maps are stored unless told otherwise.

    ``$AISAC_TEACH_CACHE`` if set, else ``$XDG_CACHE_HOME/aisac_teach``, else
    ``~/.cache/aisac_teach``.
    """
    env = os.environ.get("AISAC_TEACH_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "aisac_teach"


def _key_document(scenario: Scenario, psi: int, method: str, backend) -> dict:
    import aisac_teach  # lazy: this module is imported while the package initialises
    from ..beamforming import METHODS

    fn = backend if backend is not None else beamforming_rate
    return {
        "format": _CACHE_FORMAT,
        "params": dataclasses.asdict(scenario.params),
        "ue_positions": np.asarray(scenario.ue_positions, dtype=float).tolist(),
        "sensing_positions": np.asarray(scenario.sensing_positions, dtype=float).tolist(),
        "psi": int(psi),
        "method": method,
        "backend": _backend_name(fn),
        "version": aisac_teach.__version__,
        # the code that computes the map: model, beamforming package, the method's and the backend's modules
        **code_key(callables=(METHODS[method], fn), params=scenario.params),
    }


def _canonical_json(doc) -> str:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)


def rate_map_key(scenario: Scenario, psi: int, method: str = "fast", backend=None) -> str:
    """The cache key of a rate map: sha256 of a canonical JSON of every input that changes it.

    The JSON holds ``dataclasses.asdict(scenario.params)``, the UE and sensing
    positions, ``psi``, ``method``, the backend's qualified name,
    ``aisac_teach.__version__``, the cache format and
    :func:`aisac_teach.reproduce.cachekey.code_key` of the computation: a hash of the
    code of the model modules, of the beamforming package, of the module of the
    method (``METHODS[method]``, also one you registered) and of the backend's module, and
    of every module these import (the modules of the *other* registered methods only where
    something covered imports them: a change to ``fast.py`` keeps the keys of
    ``method="paper"``), plus the versions of numpy, scipy, cvxpy, clarabel and numba.  Any change to that code
    misses the old files; no revision needs bumping.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    psi = _check_psi(psi)
    method = check_method(method)
    return hashlib.sha256(_canonical_json(_key_document(scenario, psi, method, backend)).encode()).hexdigest()


def rate_map_path(scenario: Scenario, psi: int, method: str = "fast", cache_dir=_DEFAULT, backend=None) -> Path:
    """The file that holds (or will hold) this rate map: ``<cache_dir>/ratemaps/ratemap_psi<psi>_<method>_<key>.npz``."""
    psi = _check_psi(psi)
    key = rate_map_key(scenario, psi, method, backend)
    root = default_cache_dir() if cache_dir is _DEFAULT else Path(cache_dir)
    return root / "ratemaps" / f"ratemap_psi{psi}_{method}_{key}.npz"


def _cell_values(fns, cell, scenario, psi, method, ix, iy):
    """The values of one cell for every map: ``cell(...)`` if given, else each rate function in turn.

    The unit of work of a worker (module level, so a :func:`functools.partial` of it pickles).
    """
    q = scenario.position_of(ix, iy)
    if cell is not None:
        values = cell(scenario, q, psi, method)
    else:
        values = [fn(scenario, q, psi, method) for fn in fns]
    return [check_rate_value(v, ix, iy, psi) for v in values]


def _check_jobs(jobs) -> int:
    if jobs is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) or jobs < 1:
        raise ValueError(f"jobs must be None (all cores) or an integer >= 1, got {jobs!r}")
    return int(jobs)


def rate_map(
    scenario: Scenario,
    psi: int,
    method: str = "fast",
    *,
    cache_dir=_DEFAULT,
    jobs: int | None = None,
    progress: bool = True,
    backend=None,
    flush_s: float = 5.0,
) -> np.ndarray:
    """Slot throughput of every cell of the grid for one sensing indicator (Alg. 4 per cell).

    Cells are optimised in parallel on local processes
    (:class:`concurrent.futures.ProcessPoolExecutor`), with a progress bar when
    ``tqdm`` is installed.  The map is stored in one ``.npz`` file per cache
    key (:func:`rate_map_key`: a hash of the parameters, the UE and sensing
    positions, psi, the method, the backend and the package version).  Files are
    written atomically (temporary file, then :func:`os.replace`) and finished
    cells are flushed every ``flush_s`` seconds, so an interrupted run (Ctrl-C,
    a killed kernel) resumes where it stopped: finished cells are not recomputed.

    Parameters
    ----------
    scenario : Scenario
    psi : {0, 1}
        Sensing indicator used in every cell.
    method : str
        A key of :data:`aisac_teach.beamforming.METHODS` (``"paper"``, ``"fast"`` or one you registered).
    cache_dir : path-like or None, optional
        Folder of the cache (default :func:`default_cache_dir`); ``None``
        computes without reading or writing any file.
    jobs : int, optional
        Worker processes; default all cores.  ``jobs=1`` runs in this process.
    progress : bool, default True
        Show a tqdm progress bar (silently off if tqdm is not installed).
    backend : callable, optional
        ``backend(scenario, q, psi, method) -> float`` replacing
        :func:`beamforming_rate`; must be picklable (a module-level function)
        when ``jobs > 1``.  Its qualified name is part of the cache key.
    flush_s : float, default 5.0
        Write finished cells to the cache at most this often (seconds); 0
        writes after every cell.

    Returns
    -------
    ndarray, shape (grid_n, grid_n)
        ``[ix, iy]`` -> slot throughput in bit/s/Hz; ``-inf`` where the slot is
        infeasible.  Use with :func:`rates_from_maps`.

    Raises
    ------
    ValueError
        For a bad ``psi``, ``method``, ``jobs`` or ``flush_s``, or a backend
        that cannot be sent to worker processes.

    Notes
    -----
    A cell whose backend raises (or whose worker process dies) costs that cell
    only: every other cell is computed and saved, then the first error is raised;
    Ctrl-C stops at once after saving what finished.  Call again with the same
    inputs to compute only the missing cells.  The key covers the code
    that computes the map (:func:`rate_map_key`), so a changed optimiser never
    reads the maps of the old one.

    Examples
    --------
    >>> maps = {psi: rate_map(sc, psi) for psi in (0, 1)}         # doctest: +SKIP
    >>> tr = plan_trajectory(sc, 1, "dp", rates=rates_from_maps(maps))  # doctest: +SKIP
    """
    return rate_maps(scenario, psi, method, backends=(backend,), cache_dir=cache_dir, jobs=jobs,
                     progress=progress, flush_s=flush_s)[0]


def rate_maps(
    scenario: Scenario,
    psi: int,
    method: str = "fast",
    *,
    backends=(None,),
    cell=None,
    cache_dir=_DEFAULT,
    jobs: int | None = None,
    client=None,
    progress: bool = True,
    flush_s: float = 5.0,
    desc: str | None = None,
) -> list[np.ndarray]:
    """Several rate maps of one scenario and psi at once, each in the file :func:`rate_map` uses.

    Like :func:`rate_map` for every backend of ``backends`` (``None``: Alg. 4 through
    :func:`beamforming_rate`), filled together by
    :func:`aisac_teach.reproduce.cells.fill_cells`: a cell is computed when any map
    lacks it; every finished cell is saved even when another fails.

    Parameters
    ----------
    backends : sequence of callables or None
        One map per entry; each entry's qualified name keys its file.
    cell : callable, optional
        ``cell(scenario, q, psi, method) -> [value per backend]`` computing all maps of
        a cell in one go (e.g. the optimised and the equal-power rate from one Alg. 4
        run); it must give what the backends would give, as the files are theirs.
    client : distributed.Client, optional
        Compute the cells on this dask cluster (``jobs`` ignored).
    desc : str, optional
        Label of the progress bar.
    scenario, psi, method, cache_dir, jobs, progress, flush_s
        As in :func:`rate_map`.

    Returns
    -------
    list of ndarray, shape (grid_n, grid_n)
        One map per backend.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    psi = _check_psi(psi)
    method = check_method(method)
    jobs = _check_jobs(jobs)
    if isinstance(flush_s, bool) or not isinstance(flush_s, numbers.Real) or not flush_s >= 0:
        raise ValueError(f"flush_s must be a number of seconds >= 0, got {flush_s!r}")
    backends = tuple(backends)
    if not backends:
        raise ValueError("backends must name at least one rate backend (None: Alg. 4)")
    fns = tuple(b if b is not None else beamforming_rate for b in backends)
    compute = functools.partial(_cell_values, fns, cell, scenario, psi, method)
    if jobs > 1 or client is not None:
        try:
            pickle.dumps(compute)
        except Exception:
            raise ValueError(
                "backend must be picklable (a module-level function) when jobs > 1; "
                "use jobs=1 for a lambda or closure"
            ) from None
    n = scenario.params.grid_n
    maps = [CellMap((n, n), _canonical_json(_key_document(scenario, psi, method, b)),
                    None if cache_dir is None else rate_map_path(scenario, psi, method, cache_dir, b),
                    what="rate-map cache")
            for b in backends]
    where = "dask" if client is not None else f"{jobs} jobs"
    fill_cells(maps, compute, jobs=jobs, client=client, progress=progress,
               desc=desc or f"rate map{'s' if len(maps) > 1 else ''} psi={psi} ({where})", flush_s=flush_s)
    return [m.values.copy() for m in maps]
