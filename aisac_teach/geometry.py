"""Scenario geometry: UE and sensing positions and the trajectory grid (Sections II-A, III-B)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import CALIBRATED_UE_SEED, SystemParams

__all__ = ["Scenario", "drop_ues"]


def drop_ues(params: SystemParams, seed: int) -> np.ndarray:
    """K UE positions uniform over the square area, from ``numpy.random.default_rng(seed)``.

    Returns
    -------
    ndarray, shape (K, 2), metres.
    """
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, params.area_m, size=(params.K, 2))


@dataclass(frozen=True, eq=False)
class Scenario:
    """One AISAC scenario: parameters, UE positions and sensing positions.

    Parameters
    ----------
    params : SystemParams
    ue_positions : array_like, shape (K, 2)
        Horizontal UE coordinates q_k^UE in metres, inside the area.
    sensing_positions : array_like, shape (J, 2), optional
        Horizontal sensing coordinates q_j^Sens; default ``params.sensing_locations``.
    """

    params: SystemParams
    ue_positions: np.ndarray
    sensing_positions: np.ndarray = None

    def __post_init__(self):
        p = self.params
        if not isinstance(p, SystemParams):
            raise ValueError(f"params must be a SystemParams, got {type(p).__name__}")
        ue = _points("ue_positions", self.ue_positions, p.area_m)
        if ue.shape[0] != p.K:
            raise ValueError(f"ue_positions must have K = {p.K} rows, got {ue.shape[0]}")
        sens = p.sensing_locations if self.sensing_positions is None else self.sensing_positions
        sens = _points("sensing_positions", sens, p.area_m)
        if sens.shape[0] != p.J:
            raise ValueError(f"sensing_positions must have J = {p.J} rows, got {sens.shape[0]}")
        ue.setflags(write=False)
        sens.setflags(write=False)
        object.__setattr__(self, "ue_positions", ue)
        object.__setattr__(self, "sensing_positions", sens)

    @classmethod
    def paper(cls, seed: int | None = None, params: SystemParams | None = None) -> "Scenario":
        """The paper's scenario with K UEs dropped by ``default_rng(seed)``.

        ``seed=None`` takes the calibrated UE seed.
        """
        params = SystemParams.paper() if params is None else params
        seed = CALIBRATED_UE_SEED if seed is None else seed
        return cls(params, drop_ues(params, seed))

    # ----- grid ----------------------------------------------------------
    @property
    def cell_centers(self) -> np.ndarray:
        """Cell centres, shape (grid_n, grid_n, 2): ``[ix, iy] -> (x, y)`` metres."""
        c = (np.arange(self.params.grid_n) + 0.5) * self.params.cell_m
        return np.stack(np.meshgrid(c, c, indexing="ij"), axis=-1)

    def position_of(self, ix, iy) -> np.ndarray:
        """Centre of cell (ix, iy) in metres; accepts integers or integer arrays (whole-valued floats too)."""
        ix, iy = _cell_index("ix", ix), _cell_index("iy", iy)
        n = self.params.grid_n
        if np.any((ix < 0) | (ix >= n) | (iy < 0) | (iy >= n)):
            raise ValueError(f"cell index must be in [0, {n - 1}] on both axes, got ({ix}, {iy})")
        return np.stack([(ix + 0.5) * self.params.cell_m, (iy + 0.5) * self.params.cell_m], axis=-1)

    def index_of(self, q) -> tuple[int, int]:
        """Index (ix, iy) of the cell that contains the point q (metres)."""
        q = np.asarray(q, dtype=float)
        a = self.params.area_m
        # NaN fails every comparison, so the range test alone would let it through (to a garbage index)
        if q.shape != (2,) or not np.all(np.isfinite(q)) or np.any(q < 0) or np.any(q > a):
            raise ValueError(f"q must be an (x, y) point inside [0, {a}]^2 m, got {q}")
        idx = np.minimum((q // self.params.cell_m).astype(int), self.params.grid_n - 1)
        return int(idx[0]), int(idx[1])

    @property
    def start_cell(self) -> tuple[int, int]:
        return self.index_of(self.params.q_start)

    @property
    def end_cell(self) -> tuple[int, int]:
        return self.index_of(self.params.q_end)


def _cell_index(name: str, value) -> np.ndarray:
    """``value`` as an integer array: a cell index must be a whole number (1.5 names no cell)."""
    arr = np.asarray(value)
    if arr.dtype.kind in "iu":
        return arr
    if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
        return arr.astype(int)
    raise ValueError(f"cell index {name} must be a whole number (or an array of them), got {value!r}")


def _points(name, value, area_m) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of (x, y) metres") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must have shape (n, 2) of finite metres, got shape {arr.shape}")
    if np.any(arr < 0) or np.any(arr > area_m):
        raise ValueError(f"{name} must lie inside the area [0, {area_m}] x [0, {area_m}] m")
    return arr
