"""The UAV moved by nanometres: where one run of a local method is one path among several.

fast has many branches (which start wins, which SLSQP iterate is kept, whether a power step
succeeds), so at some slots its last bits decide between basins (README, the stability bullet;
``benchmarks/stability.py``). A test that pins a value or a comparison at such a slot states it on
the median over these positions, as stability.py does, so that it judges the method and not a path.
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from stability import DEFAULT_SHIFTS_M  # noqa: E402


def nanometre_positions(q) -> list[np.ndarray]:
    """q, then q moved along x by each of stability.py's default shifts (metres)."""
    q = np.asarray(q, dtype=float)
    return [q] + [q + np.array([d, 0.0]) for d in DEFAULT_SHIFTS_M]


def median_over_moves(value_at, q) -> float:
    """The median of ``value_at(position)`` over ``nanometre_positions(q)``."""
    return float(statistics.median(value_at(p) for p in nanometre_positions(q)))
