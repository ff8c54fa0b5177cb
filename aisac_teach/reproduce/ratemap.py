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

import contextlib
import dataclasses
import hashlib
import json
import numbers
import os
import pickle
import tempfile
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from ..beamforming import check_method
from ..geometry import Scenario
from ..params import _check_psi
from ..trajectory.rates import BeamformingRates, MapRates, beamforming_rate, check_rate_value, rates_from_maps
from .cachekey import code_key

__all__ = [
    "BeamformingRates",
    "MapRates",
    "beamforming_rate",
    "default_cache_dir",
    "rate_map",
    "rate_map_key",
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
        **code_key(callables=(METHODS[method], fn)),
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
    method (``METHODS[method]``, also one you registered) and of the backend's module,
    plus the versions of numpy, scipy, cvxpy and clarabel.  Any change to that code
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


def _checksum(rates, done, key) -> str:
    """sha256 over the values of a cache entry (rates as float64, done as bytes, the key), stored with it.

    :func:`_load` recomputes it: an entry edited or corrupted after it was written (values that
    still load, but are not what was computed) fails it and is recomputed, never used.
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(rates, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(done, dtype=bool).astype(np.uint8).tobytes())
    h.update(str(np.asarray(key)[()]).encode())
    return h.hexdigest()


def _write_payload(f, arrays: dict) -> None:
    if {"rates", "done", "key"} <= set(arrays):
        arrays = {**arrays, "checksum": np.array(_checksum(arrays["rates"], arrays["done"], arrays["key"]))}
    np.savez(f, **arrays)


def _atomic_save(path: Path, arrays: dict) -> None:
    """Write ``arrays`` to ``path`` so that readers see the old file or the new one, never a part.

    The data go to a temporary file in the same folder, are flushed to disk and
    then moved over ``path`` with :func:`os.replace` (atomic on POSIX and Windows).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            _write_payload(f, arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _load(path: Path, key_json: str, shape) -> tuple[np.ndarray, np.ndarray] | None:
    """(rates, done) from a cache file, or None if it is missing, unreadable, for other inputs or fails its checksum.

    Each rejection is one ``RuntimeWarning`` naming the file; the caller then recomputes.
    Finished cells holding NaN or +inf (a rate is finite or -inf) are reported and marked
    not done, so only they are recomputed.
    """
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            stored_key = str(data["key"][()])
            rates = np.array(data["rates"], dtype=float)
            done = np.array(data["done"], dtype=bool)
            stored_sum = str(data["checksum"][()]) if "checksum" in data.files else None
    except Exception as exc:  # a torn or foreign file: recompute, do not crash
        warnings.warn(f"ignoring unreadable rate-map cache {path}: {exc}; recomputing it", RuntimeWarning,
                      stacklevel=3)
        return None
    if stored_key != key_json or rates.shape != shape or done.shape != shape:
        warnings.warn(f"ignoring rate-map cache {path}: it was written for other inputs", RuntimeWarning, stacklevel=3)
        return None
    if stored_sum != _checksum(rates, done, stored_key):
        what = "has no value checksum" if stored_sum is None else "fails its value checksum (edited or corrupted)"
        warnings.warn(f"ignoring rate-map cache {path}: it {what}; recomputing it", RuntimeWarning, stacklevel=3)
        return None
    bad = done & (np.isnan(rates) | (rates == np.inf))
    if bad.any():
        warnings.warn(f"rate-map cache {path}: {int(bad.sum())} finished cells hold NaN or +inf; recomputing them",
                      RuntimeWarning, stacklevel=3)
        done = done & ~bad
    return rates, done


def _progress_bar(total, initial, desc, enabled):
    if enabled:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            pass
        else:
            return tqdm(total=total, initial=initial, desc=desc, unit="cell", leave=False)
    return _NoBar()


class _NoBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def _cell_rate(fn, scenario, ix, iy, psi, method):
    """One Alg. 4 run at cell (ix, iy): the unit of work of a worker process."""
    q = scenario.position_of(ix, iy)
    return ix, iy, check_rate_value(fn(scenario, q, psi, method), ix, iy, psi)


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
    A backend error (or Ctrl-C) stops the run after saving every finished
    cell; call again with the same inputs to resume.  The key covers the code
    that computes the map (:func:`rate_map_key`), so a changed optimiser never
    reads the maps of the old one.

    Examples
    --------
    >>> maps = {psi: rate_map(sc, psi) for psi in (0, 1)}         # doctest: +SKIP
    >>> tr = plan_trajectory(sc, 1, "dp", rates=rates_from_maps(maps))  # doctest: +SKIP
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    psi = _check_psi(psi)
    method = check_method(method)
    jobs = _check_jobs(jobs)
    if isinstance(flush_s, bool) or not isinstance(flush_s, numbers.Real) or not flush_s >= 0:
        raise ValueError(f"flush_s must be a number of seconds >= 0, got {flush_s!r}")
    fn = backend if backend is not None else beamforming_rate
    if jobs > 1:
        try:
            pickle.dumps(fn)
        except Exception:
            raise ValueError(
                "backend must be picklable (a module-level function) when jobs > 1; "
                "use jobs=1 for a lambda or closure"
            ) from None
    n = scenario.params.grid_n
    shape = (n, n)

    path = None
    key_json = _canonical_json(_key_document(scenario, psi, method, backend))
    rates = np.full(shape, np.nan)
    done = np.zeros(shape, dtype=bool)
    if cache_dir is not None:
        path = rate_map_path(scenario, psi, method, cache_dir, backend)
        loaded = _load(path, key_json, shape)
        if loaded is not None:
            rates, done = loaded
            rates[~done] = np.nan

    def flush():
        if path is not None:
            _atomic_save(path, {"rates": rates, "done": done, "key": np.array(key_json)})

    todo = [(ix, iy) for ix in range(n) for iy in range(n) if not done[ix, iy]]
    if not todo:
        return rates.copy()

    bar = _progress_bar(n * n, n * n - len(todo), f"rate map psi={psi}", progress)
    last_flush = time.monotonic()
    dirty = False

    def record(ix, iy, value):
        nonlocal last_flush, dirty
        rates[ix, iy] = value
        done[ix, iy] = True
        dirty = True
        bar.update(1)
        if time.monotonic() - last_flush >= flush_s:
            flush()
            last_flush, dirty = time.monotonic(), False

    try:
        if jobs == 1 or len(todo) == 1:
            for ix, iy in todo:
                record(*_cell_rate(fn, scenario, ix, iy, psi, method))
        else:
            ex = ProcessPoolExecutor(max_workers=min(jobs, len(todo)))
            try:
                pending = {ex.submit(_cell_rate, fn, scenario, ix, iy, psi, method) for ix, iy in todo}
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    failed = [fut for fut in finished if fut.exception() is not None]
                    for fut in finished:
                        if fut.exception() is None:
                            record(*fut.result())
                    if failed:  # keep what finished, then stop (the cache lets a rerun resume)
                        raise failed[0].exception()
            finally:
                ex.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()
        if dirty:
            flush()
    return rates.copy()
