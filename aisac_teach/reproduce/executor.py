"""Where rate-map cells are computed: local processes or a dask.distributed cluster (:class:`Executor`).

The loop itself is :func:`aisac_teach.reproduce.cells.fill_cells`, shared with :func:`aisac_teach.rate_map`.

Also the rate backends of Fig. 8 (module level, so that worker processes can unpickle them).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..beamforming import baseline_beamforming, optimize_beamforming
from ..errors import InfeasibleError
from ..geometry import Scenario
from .cells import one_blas_thread, with_one_blas_thread
from .ratemap import rate_maps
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

    Powers fixed at P_max / K, directions optimised under the floors, the optimised beams'
    directions among the candidates (:func:`aisac_teach.baseline_beamforming`, ``"equal_power"``);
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
        # One BLAS thread per process, here and on dask workers (cells.one_blas_thread says why).
        self._limits = one_blas_thread()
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

    def map(self, fn, arg_list) -> list:
        """``[fn(*args) for args in arg_list]`` on this executor's workers, in order (``fn`` picklable).

        For the few independent long calls a figure makes besides its rate maps (Fig. 4's two
        Alg. 4 runs): one process per call up to ``jobs``, or the dask cluster; one BLAS
        thread each, as for rate-map cells.
        """
        arg_list = [tuple(a) for a in arg_list]
        if len(arg_list) <= 1 or (self._client is None and self.jobs <= 1):
            return [fn(*a) for a in arg_list]
        if self._client is not None:
            futures = [self._client.submit(with_one_blas_thread, fn, a, pure=False) for a in arg_list]
            return self._client.gather(futures)
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=min(self.jobs, len(arg_list))) as pool:
            return list(pool.map(with_one_blas_thread, [fn] * len(arg_list), arg_list))

    def rate_map(self, scenario: Scenario, psi: int, method: str = "fast", backend=None) -> np.ndarray:
        """:func:`aisac_teach.rate_map` of ``scenario`` on this executor."""
        return self._maps(scenario, psi, method, (backend,))[0]

    def optimised_and_equal_power(self, scenario: Scenario, psi: int, method: str = "fast"):
        """The optimised map and the equal-power map (:func:`equal_power_rate`) from one Alg. 4 run per cell.

        The two maps land in the files :func:`aisac_teach.rate_map` uses for
        ``backend=None`` and ``backend=equal_power_rate``, with the same values.
        """
        return self._maps(scenario, psi, method, (None, equal_power_rate), cell=_optimised_and_equal_power)

    def _maps(self, scenario, psi, method, backends, cell=None):
        # every map goes through the one resumable loop (aisac_teach.reproduce.cells.fill_cells)
        return rate_maps(_map_scenario(scenario), psi, method, backends=backends, cell=cell,
                         cache_dir=self.cache_dir, jobs=self.jobs, client=self._client,
                         progress=self.progress, flush_s=self.flush_s)


def _optimised_and_equal_power(scenario, q, psi, method):
    """The optimised and the equal-power rate of one cell from one Alg. 4 run.

    The equal-power search takes the optimised directions as one of its candidates, so
    running the optimisation twice would only repeat the same deterministic computation.
    """
    try:
        ref = optimize_beamforming(scenario, np.asarray(q, float), psi, method=method, allow_infeasible=True)
    except InfeasibleError:
        return [-math.inf, -math.inf]
    opt = float(ref.metrics.throughput) if ref.feasible else -math.inf
    eq = _qos_rate(baseline_beamforming(scenario, q, psi, "equal_power", reference=ref.beams))
    return [opt, eq]
