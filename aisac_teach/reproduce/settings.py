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

__all__ = ["Settings", "grid_params", "scenario_for", "parse_model_value", "parse_set", "load_model_toml",
           "check_model", "PRESET_FIELDS"]

#: SystemParams fields that a preset sweeps or derives: ``--set`` moves them into the Settings
#: (Q -> ``Settings.Q``, N -> ``Settings.T`` with tau = 1 s, grid_n -> ``Settings.grid_n``).
PRESET_FIELDS = {"Q": "Q", "N": "T", "grid_n": "grid_n"}
#: Fields that :func:`grid_params` derives from the grid; a value given in the model wins.
_GRID_DERIVED = ("vmax_mps", "q_start", "q_end")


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
    schemes: tuple = ("optt1", "optt2", "fixst", "fixst_best", "dp")
    #: Changes to :class:`SystemParams` (``--set`` / ``--config``): sorted ``(field, value)`` pairs,
    #: applied to every scenario of the run; part of every record and cache key.
    model: tuple = ()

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

    def __post_init__(self):
        model = tuple(sorted((str(k), _freeze(v)) for k, v in dict(self.model).items()))
        object.__setattr__(self, "model", model)
        check_model(dict(model))

    def with_model(self, changes: dict) -> "Settings":
        """These settings with the SystemParams ``changes`` (Q, N, grid_n go to the preset's fields)."""
        changes = dict(changes)
        moved = {PRESET_FIELDS[k]: changes.pop(k) for k in list(changes) if k in PRESET_FIELDS}
        return dataclasses.replace(self, model=tuple({**dict(self.model), **changes}.items()), **moved)

    def base_params(self) -> SystemParams:
        """The model of this run before a figure's sweep: the paper's defaults with :attr:`model` applied."""
        return SystemParams.paper(**dict(self.model), Q=int(self.Q), N=int(self.T))

    def to_dict(self) -> dict:
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
        out["model"] = {k: _thaw(v) for k, v in self.model}
        return out


def _freeze(v):
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v):
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v


# ----------------------------------------------------------------------------
# Model changes: --set FIELD=VALUE and --config FILE.toml
# ----------------------------------------------------------------------------
def _fields() -> dict:
    return {f.name: f for f in dataclasses.fields(SystemParams)}


def _type_name(field) -> str:
    t = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", str(field.type))
    return t.split("[")[0].strip()


def parse_model_value(name: str, value):
    """``value`` for the SystemParams field ``name``, parsed by the field's type.

    Strings (from ``--set``) are parsed: ``int`` fields take an integer literal, ``float``
    fields a real literal (``1e9``, ``0.1``), ``str`` fields the text as is, ``tuple`` fields a
    JSON or Python literal (``[25, 525]``, ``((375, 175), (375, 725))``).  Values of other
    types (from TOML) are checked against the field's type (an integer is accepted for a
    float field).  The range of a value is checked later by :class:`SystemParams` itself.

    Raises
    ------
    ValueError
        ``name`` is no SystemParams field, or ``value`` is not of the field's type.
    """
    fields = _fields()
    if name not in fields:
        raise ValueError(f"unknown SystemParams field {name!r}; fields: {', '.join(fields)}")
    kind = _type_name(fields[name])
    if isinstance(value, str) and kind != "str":
        text = value.strip()
        try:
            if kind == "int":
                value = int(text, 10)
            elif kind == "float":
                value = float(text)
            else:  # tuple
                import ast

                value = ast.literal_eval(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            # literal_eval raises TypeError for an unhashable key ({[1]: 2}), the last two for deep nesting
            what = {"int": "an integer", "float": "a real-number", "tuple": "a tuple"}.get(kind, kind)
            raise ValueError(f"{name} must be {what} literal, got {text!r}") from None
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    elif kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a real number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name} must be a finite real number, got {value!r}")
    elif kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {value!r}")
    else:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name} must be a sequence (e.g. [25, 525]), got {value!r}")
        value = _freeze(value)
    return value


def parse_set(items) -> dict:
    """``["FIELD=VALUE", ...]`` (``--set``, repeatable) -> {field: parsed value}; later items win."""
    out = {}
    for item in items or ():
        name, sep, text = str(item).partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"--set takes FIELD=VALUE, got {item!r}")
        out[name] = parse_model_value(name, text)
    return out


def load_model_toml(path) -> dict:
    """SystemParams changes from a TOML file: top-level ``field = value`` keys, or a ``[model]`` table.

    Raises
    ------
    ValueError
        The file cannot be read or parsed, has other tables, or a key is not a field.
    """
    import tomllib

    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as err:
        raise ValueError(f"--config: cannot read {path}: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"--config: {path} is not valid TOML: {err}") from None
    if "model" in doc:
        if not isinstance(doc["model"], dict) or len(doc) != 1:
            raise ValueError(f"--config: {path}: put the fields either at the top level or in one [model] table")
        doc = doc["model"]
    return {k: parse_model_value(k, v) for k, v in doc.items()}


def check_model(changes: dict) -> None:
    """Raise ValueError unless ``changes`` are valid SystemParams changes (field names, types, ranges)."""
    parsed = {k: parse_model_value(k, v) for k, v in changes.items()}
    bad = sorted(set(parsed) & set(PRESET_FIELDS))
    if bad:
        where = ", ".join(f"Settings.{PRESET_FIELDS[b]}" for b in bad)
        raise ValueError(f"{', '.join(bad)} belong to the preset ({where}); "
                         "use Settings.with_model, which moves them there")
    SystemParams.paper(**parsed)  # ranges: the dataclass's own checks name the field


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
    on_grid = dataclasses.replace(params, grid_n=grid_n)  # SystemParams checks grid_n (>= 1) before it divides
    cell, grid_n = on_grid.cell_m, on_grid.grid_n
    return dataclasses.replace(
        on_grid,
        vmax_mps=cell * math.sqrt(2.0) / params.tau_s,
        q_start=_centre_of_containing_cell(params.q_start, cell, grid_n),
        q_end=_centre_of_containing_cell(params.q_end, cell, grid_n),
    )


def scenario_for(settings: Settings, seed: int, *, grid_n=None, Q=None, T=None) -> Scenario:
    """The paper's scenario with the settings' model changes, grid, Q and period; UEs from ``default_rng(seed)``.

    ``settings.model`` is applied first; the grid then moves q_I, q_F to cell centres and
    sets V_max (:func:`grid_params`) unless the model gives ``vmax_mps``, ``q_start`` or
    ``q_end`` itself.
    """
    model = dict(settings.model)
    p = SystemParams.paper(**model, Q=int(Q if Q is not None else settings.Q),
                           N=int(T if T is not None else settings.T))
    p = grid_params(p, int(grid_n if grid_n is not None else settings.grid_n))
    kept = {k: model[k] for k in _GRID_DERIVED if k in model}
    if kept:
        p = dataclasses.replace(p, **kept)
    return Scenario(p, drop_ues(p, seed))


def _with_N(scenario: Scenario, N: int) -> Scenario:
    return Scenario(dataclasses.replace(scenario.params, N=int(N)), scenario.ue_positions, scenario.sensing_positions)


def _map_scenario(scenario: Scenario) -> Scenario:
    """The scenario with N fixed to 1: a rate map does not depend on N, so share its cache."""
    return _with_N(scenario, 1)
