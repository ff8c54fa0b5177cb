"""Settings of the reproduction and the scenarios they describe (grid, Q, period, UE drop).

:class:`Settings` holds the sizes and ranges of every figure (presets :meth:`Settings.full`,
:meth:`Settings.quick`, :meth:`Settings.tiny`); :func:`scenario_for` builds the scenario
of one drop, :func:`grid_params` puts the UAV on another grid's cell centres.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..geometry import Scenario, drop_ues
from ..params import CALIBRATED_UE_SEED, SystemParams

__all__ = ["Settings", "grid_params", "scenario_for"]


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
    method: str = "fast"  #: beamforming method of the rate maps (a key of aisac_teach.beamforming.METHODS)
    #: trajectory schemes of every trajectory figure (keys of aisac_teach.trajectory.SCHEMES), in legend order
    schemes: tuple = ("optt1", "optt2", "fixst", "dp")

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
