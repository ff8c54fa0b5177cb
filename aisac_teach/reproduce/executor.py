"""Where rate-map cells are computed: local processes or a dask.distributed cluster (:class:`Executor`).

Also the rate backends of Fig. 8 (module level, so that worker processes can unpickle them).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..beamforming import baseline_beamforming, optimize_beamforming
from ..errors import InfeasibleError
from ..geometry import Scenario
from ..trajectory.rates import beamforming_rate, check_rate_value
from .ratemap import rate_map
from .settings import _map_scenario

__all__ = ["Executor", "equal_power_rate", "random_qos_rate", "random_rate", "random_seed"]


# ----------------------------------------------------------------------------
# Rate backends of Fig. 8 (module level: picklable for worker processes)
# ----------------------------------------------------------------------------
def _qos_rate(result) -> float:
    """A benchmark's slot throughput if its beams meet every QoS floor of the slot, else -inf."""
    return float(result.metrics.throughput) if result.feasible else -math.inf


def equal_power_rate(scenario, q, psi, method="fast") -> float:
    """The paper's equal-power benchmark of the same problem: -inf where it misses a QoS floor.

    Powers fixed at P_max / K along the optimised directions (:func:`aisac_teach.baseline_beamforming`);
    a slot whose equal-power beams miss a floor of (P1a)-(P1c) is infeasible for that problem, so
    the trajectory search must avoid the cell, as it avoids cells the optimised beams cannot serve.
    """
    try:
        ref = optimize_beamforming(scenario, np.asarray(q, float), psi, method=method, allow_infeasible=True)
    except InfeasibleError:
        return -math.inf
    return _qos_rate(baseline_beamforming(scenario, q, psi, "equal_power", reference=ref.beams))


def random_seed(q) -> int:
    """The seed of the random beams at UAV position q (the cell centre): one fixed draw per cell."""
    seed = int(round(float(q[0]) * 1000.0)) * 1_000_003 + int(round(float(q[1]) * 1000.0))
    return seed % (2**32)


def random_rate(scenario, q, psi, method="fast") -> float:
    """Throughput of random beamformers, seeded by the cell centre (QoS not enforced: see :func:`random_qos_rate`)."""
    return float(baseline_beamforming(scenario, q, psi, "random", seed=random_seed(q)).throughput)


def random_qos_rate(scenario, q, psi, method="fast") -> float:
    """The same random beams as :func:`random_rate`, -inf where they miss a QoS floor (to count the misses)."""
    return _qos_rate(baseline_beamforming(scenario, q, psi, "random", seed=random_seed(q)))


_BACKENDS = {"optimised": None, "equal_power": equal_power_rate, "random": random_rate,
             "random_qos": random_qos_rate}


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
        eq = _qos_rate(baseline_beamforming(scenario, q, psi, "equal_power", reference=ref.beams))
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
