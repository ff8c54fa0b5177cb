"""Rate functions ``rates(ix, iy, psi) -> bit/s/Hz`` in memory: the only input a trajectory scheme needs.

Once the sensing indicator psi_n of a slot is fixed, the beamforming problem of
that slot (problem P2, solved by Alg. 4) depends on the UAV's position q_n only:
channels, QoS constraints and objective are those of the cell the UAV hovers
over.  A trajectory scheme therefore needs nothing but a *rate function*

    r(ix, iy, psi) -> slot throughput in bit/s/Hz (``-inf``: the slot is infeasible),

which is the "closelist" of the paper's Alg. 6 (keyed by the cell and psi).

* :class:`BeamformingRates`: runs Alg. 4 (:func:`aisac_teach.optimize_beamforming`)
  lazily and caches by ``(cell, psi)``, counting the runs it spent;
* :class:`MapRates` / :func:`rates_from_maps`: a rate function over precomputed
  maps (for example two :func:`aisac_teach.rate_map` results, psi = 0 and psi = 1).

Whole-grid maps on disk (parallel, resumable) live one layer up, in
:mod:`aisac_teach.reproduce.ratemap`.

References
----------
C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory Optimization for
UAV-Empowered Adaptable Integrated Sensing and Communication", IEEE TWC 2023,
Section III-B (Algs. 5 and 6) and Section III-A (Alg. 4).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..beamforming import check_method
from ..errors import InfeasibleError
from ..geometry import Scenario
from ..params import _check_psi

__all__ = ["RATE_ABS_MAX", "BeamformingRates", "MapRates", "beamforming_rate", "check_rate_value", "rates_from_maps"]


def beamforming_rate(scenario: Scenario, q, psi: int, method: str = "fast") -> float:
    """Slot throughput at UAV position ``q`` after Alg. 4, or ``-inf`` if the slot is infeasible.

    Runs :func:`aisac_teach.optimize_beamforming` (imported on first use) with
    ``allow_infeasible=True``.

    Parameters
    ----------
    scenario : Scenario
    q : array_like, shape (2,)
        UAV horizontal position in metres (a cell centre in the grid search).
    psi : {0, 1}
        Sensing indicator of the slot.
    method : str
        A key of :data:`aisac_teach.beamforming.METHODS`.

    Returns
    -------
    float
        ``sum_k (R_k^DL + R_k^UL)`` in bit/s/Hz, or ``-inf`` when no beamformer
        meets the slot's QoS constraints (P1a)-(P1c).
    """
    from ..beamforming import optimize_beamforming  # at call time: tests swap the module

    try:
        res = optimize_beamforming(scenario, np.asarray(q, dtype=float), psi, method=method, allow_infeasible=True)
    except InfeasibleError:
        return -math.inf
    if not res.feasible:
        return -math.inf
    return float(res.metrics.throughput)


#: Largest slot throughput (bit/s/Hz, either sign) a rate function may return.  The schemes add
#: up to N <= 10 000 slot rates (the bound of ``SystemParams.N``); N x 1e300 stays below the
#: largest float (1.8e308), so no path value overflows to inf, which the search would read as
#: "infeasible".  The model itself never comes near it: log2(1 + SINR) < 1025 per link.
RATE_ABS_MAX = 1e300


def check_rate_value(value, ix, iy, psi) -> float:
    """``value`` as a float, else a ``ValueError``.

    A rate is a finite throughput with ``|value| <= RATE_ABS_MAX`` (sums over N slots must
    not overflow) or ``-inf`` (infeasible).
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"rate at cell ({ix}, {iy}), psi={psi} must be a float, got {value!r}") from None
    if math.isnan(v) or v == math.inf:
        raise ValueError(
            f"rate at cell ({ix}, {iy}), psi={psi} must be a finite throughput or -inf (infeasible), got {v!r}"
        )
    if v != -math.inf and abs(v) > RATE_ABS_MAX:
        raise ValueError(
            f"rate at cell ({ix}, {iy}), psi={psi} must be within [-{RATE_ABS_MAX:g}, {RATE_ABS_MAX:g}] bit/s/Hz "
            f"(or -inf: infeasible) so that sums over N slots cannot overflow, got {v!r}"
        )
    return v


class BeamformingRates:
    """Rate function r(ix, iy, psi) backed by Alg. 4, cached by (cell, psi).

    This is the closelist of Alg. 6: a cell's slot throughput depends on the
    cell and on psi only, so each pair is optimised at most once.  Share one
    instance between several calls of :func:`aisac_teach.plan_trajectory` to
    share its cache; each call reports only the runs it added.

    Parameters
    ----------
    scenario : Scenario
    method : str
        A key of :data:`aisac_teach.beamforming.METHODS`, passed to :func:`aisac_teach.optimize_beamforming`.
    backend : callable, optional
        ``backend(scenario, q, psi, method) -> float`` replacing
        :func:`beamforming_rate` (for tests and what-if studies).

    Attributes
    ----------
    cache : dict
        ``(ix, iy, psi) -> throughput`` (``-inf`` if infeasible).
    evaluations : int
        Backend runs spent (cache misses).

    Examples
    --------
    >>> rates = BeamformingRates(sc)                 # doctest: +SKIP
    >>> rates(0, 10, 1)                              # doctest: +SKIP
    """

    def __init__(self, scenario: Scenario, method: str = "fast", backend=None):
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.scenario = scenario
        self.method = check_method(method)
        self.backend = backend
        self.cache: dict[tuple[int, int, int], float] = {}
        self.evaluations = 0

    def __call__(self, ix, iy, psi) -> float:
        key = (int(ix), int(iy), _check_psi(int(psi)))
        try:
            return self.cache[key]
        except KeyError:
            pass
        fn = self.backend if self.backend is not None else beamforming_rate
        q = self.scenario.position_of(key[0], key[1])
        value = check_rate_value(fn(self.scenario, q, key[2], self.method), *key)
        self.evaluations += 1
        self.cache[key] = value
        return value

    def __repr__(self):
        return f"BeamformingRates(method={self.method!r}, cached={len(self.cache)}, evaluations={self.evaluations})"


class MapRates:
    """Rate function r(ix, iy, psi) read from precomputed maps (no Alg. 4 run).

    Parameters
    ----------
    maps : mapping {psi: array of shape (grid_n, grid_n)}
        ``maps[psi][ix, iy]`` is the slot throughput at cell (ix, iy), ``-inf``
        where the slot is infeasible (as returned by :func:`rate_map`).
    """

    evaluations = 0  #: a lookup in a precomputed map spends no Alg. 4 run

    def __init__(self, maps: Mapping):
        if not isinstance(maps, Mapping) or not maps:
            raise ValueError("maps must be a non-empty mapping {psi: (grid_n, grid_n) array}")
        clean = {}
        shape = None
        for psi, m in maps.items():
            psi = _check_psi(psi)
            arr = np.array(m, dtype=float)
            if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
                raise ValueError(f"maps[{psi}] must be a square (grid_n, grid_n) array, got shape {arr.shape}")
            if shape is not None and arr.shape != shape:
                raise ValueError(f"all maps must have one shape, got {shape} and {arr.shape}")
            if np.any(np.isnan(arr)) or np.any(arr == np.inf):
                raise ValueError(f"maps[{psi}] must hold finite throughputs or -inf (infeasible), found NaN or +inf")
            if np.any(np.isfinite(arr) & (np.abs(arr) > RATE_ABS_MAX)):
                raise ValueError(f"maps[{psi}] must hold throughputs within [-{RATE_ABS_MAX:g}, {RATE_ABS_MAX:g}] "
                                 "bit/s/Hz (or -inf: infeasible) so that sums over N slots cannot overflow")
            arr.setflags(write=False)
            clean[psi], shape = arr, arr.shape
        self.maps = clean
        self.shape = shape

    def __call__(self, ix, iy, psi) -> float:
        try:
            m = self.maps[int(psi)]
        except KeyError:
            raise ValueError(f"no rate map for psi={psi}; maps are given for psi in {sorted(self.maps)}") from None
        return float(m[int(ix), int(iy)])

    def __repr__(self):
        return f"MapRates(psi={sorted(self.maps)}, shape={self.shape})"


def rates_from_maps(maps: Mapping) -> MapRates:
    """Rate function over precomputed maps ``{psi: (grid_n, grid_n) array}``; see :class:`MapRates`."""
    return MapRates(maps)
