"""aisac-teach: a teaching kit for UAV-enabled adaptable ISAC.

Reproduces C. Deng, X. Fang, X. Wang, "Beamforming Design and Trajectory
Optimization for UAV-Empowered Adaptable Integrated Sensing and
Communication" (IEEE TWC 2023).

Layers (each imports only the ones before it):

1. model: :mod:`.errors`, :mod:`.params`, :mod:`.geometry`, :mod:`.channels`,
   :mod:`.metrics`, :mod:`.schedules`;
2. algorithms: :mod:`.beamforming` (one slot: methods registry ``METHODS``),
   :mod:`.trajectory` (the grid search: schemes registry ``SCHEMES``);
3. experiments: :mod:`.reproduce` (rate maps on disk, figures, claims, calibration, CLI);
4. book helpers: :mod:`.plotting`, :mod:`.examples`.

The names below are the public API of DESIGN.md section 3.
"""

from .beamforming import BASELINES, METHODS, BeamformingResult, baseline_beamforming, optimize_beamforming
from .channels import Channels, channels, elevation_angle, steering_vector
from .errors import InfeasibleError
from .geometry import Scenario, drop_ues
from .metrics import Beams, Metrics, evaluate
from .params import PARAMETER_SOURCES, SystemParams
from .schedules import (
    POLICY_NAMES,
    aisac_schedule,
    aisac_trace,
    sensing_schedule,
    sensing_slots,
    target_range_profile,
)
from .reproduce.ratemap import BeamformingRates, MapRates, rate_map, rate_map_key, rate_map_path, rates_from_maps
from .trajectory import (
    SCHEMES,
    Trajectory,
    geometric_reach,
    grid_moves,
    is_valid_path,
    local_maxima,
    min_moves,
    plan_trajectory,
    reachable_cells,
)

__version__ = "0.1.0"

__all__ = [
    "BASELINES",
    "BeamformingResult",
    "METHODS",
    "baseline_beamforming",
    "optimize_beamforming",
    "Beams",
    "Channels",
    "InfeasibleError",
    "Metrics",
    "PARAMETER_SOURCES",
    "POLICY_NAMES",
    "Scenario",
    "SystemParams",
    "aisac_schedule",
    "aisac_trace",
    "channels",
    "drop_ues",
    "elevation_angle",
    "evaluate",
    "sensing_schedule",
    "sensing_slots",
    "steering_vector",
    "target_range_profile",
    # trajectories (aisac_teach.trajectory, aisac_teach.reproduce.ratemap)
    "BeamformingRates",
    "MapRates",
    "SCHEMES",
    "Trajectory",
    "geometric_reach",
    "grid_moves",
    "is_valid_path",
    "local_maxima",
    "min_moves",
    "plan_trajectory",
    "rate_map",
    "rate_map_key",
    "rate_map_path",
    "rates_from_maps",
    "reachable_cells",
]
