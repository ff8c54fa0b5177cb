"""How everything is drawn, in one place: the style tables and the drawing of a scenario and of a trajectory.

The chapters (through :mod:`aisac_teach.plotting`) and the reproduced figures
(:mod:`aisac_teach.reproduce.figures`) both draw with these, so Fig. 5 looks the same in
the book and in ``python -m aisac_teach reproduce``.

* :data:`SCHEME_STYLES`, :data:`METHOD_STYLES`, :data:`BASELINE_STYLES`: one
  :class:`Style` (label, colour, marker, line style) per trajectory scheme, beamforming
  method and beamforming kind of Fig. 8; :func:`style` looks a name up and gives a
  plain style to a name that is not in the table (a scheme or method you registered).
* :func:`draw_area`: the service area (grid, UEs, sensing locations, start, end).
* :func:`draw_trajectory`: a UAV path with its scheme's style, hovering cells circled.

This module imports nothing else of the package (it draws arrays in metres), so every
layer may use it; matplotlib is only touched through the ``Axes`` handed in.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = [
    "BASELINE_STYLES",
    "METHOD_STYLES",
    "PATH_STYLE",
    "SCENARIO_STYLE",
    "SCHEME_STYLES",
    "Style",
    "draw_area",
    "draw_trajectory",
    "style",
]


@dataclasses.dataclass(frozen=True)
class Style:
    """How one scheme, method or kind is drawn (matplotlib colour, marker and line style)."""

    label: str
    color: str
    marker: str = "o"
    ls: str = "-"

    def line_kwargs(self, **changes) -> dict:
        """Keyword arguments for ``Axes.plot`` (``changes`` override)."""
        return {"color": self.color, "marker": self.marker, "ls": self.ls, "label": self.label, **changes}


#: Trajectory schemes (keys of ``aisac_teach.trajectory.SCHEMES``).
SCHEME_STYLES = {
    "optt1": Style("OptT1 (Alg. 5)", "tab:red", "o", "-"),
    "optt2": Style("OptT2 (Alg. 6)", "tab:orange", "s", "--"),
    "fixst": Style("FixST", "tab:cyan", "^", "-."),
    "fixst_best": Style("FixST (best path)", "tab:purple", "v", "-."),
    "dp": Style("DP optimum", "k", "*", ":"),
}
#: Beamforming methods (keys of ``aisac_teach.beamforming.METHODS``).
METHOD_STYLES = {
    "paper": Style("paper (Alg. 4, SDPs)", "tab:blue", "o", "-"),
    "fast": Style("fast (duality, SOCP)", "tab:green", "s", "--"),
    "global": Style("global (branch and bound)", "tab:purple", "D", ":"),
}
#: Beamforming kinds of Fig. 8: the optimised beams and the baselines
#: (keys of ``aisac_teach.beamforming.BASELINES``); the line style tells them apart.
BASELINE_STYLES = {
    "optimised": Style("optimised", "k", "o", "-"),
    "equal_power": Style("equal power", "0.35", "v", "--"),
    "random": Style("random", "0.6", "x", ":"),
    "equal_split": Style("equal split of the optimised directions", "0.5", "^", "-."),
}
#: A path drawn without a scheme (:func:`aisac_teach.plotting.draw_scenario`'s ``trajectory``).
PATH_STYLE = Style("trajectory", "k", ".", "-")
#: Markers of the scenario (``Axes.plot`` keyword arguments).
SCENARIO_STYLE = {
    "ue": {"marker": "o", "ls": "none", "color": "tab:blue", "ms": 7, "label": "UE $k$"},
    "sensing": {"marker": "^", "ls": "none", "color": "tab:red", "ms": 9, "label": "sensing location $j$"},
    "start": {"marker": "s", "ls": "none", "color": "tab:green", "ms": 9, "label": r"start $\mathbf{q}_I$"},
    "end": {"marker": "D", "ls": "none", "color": "tab:purple", "ms": 8, "label": r"end $\mathbf{q}_F$"},
    "uav": {"marker": "*", "ls": "none", "color": "k", "ms": 14, "label": "UAV"},
}
_SPARE_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:purple", "tab:gray")


def style(name: str, table: dict | None = None) -> Style:
    """The style of ``name`` in ``table`` (default: schemes, then methods, then kinds).

    A name in no table (a scheme or method you registered) gets a plain style with
    its name as label and a spare colour chosen from the name, the same in every run.
    """
    tables = (SCHEME_STYLES, METHOD_STYLES, BASELINE_STYLES) if table is None else (table,)
    for t in tables:
        if name in t:
            return t[name]
    colour = _SPARE_COLOURS[sum(map(ord, str(name))) % len(_SPARE_COLOURS)]
    return Style(str(name), colour, "d", "-")


def _points(name: str, value) -> np.ndarray:
    """``value`` as an (n, 2) array of points in metres (one point may come as a pair), else a ValueError naming it."""
    a = np.asarray(value, float)
    if a.size == 0:
        return a.reshape(0, 2)
    if a.shape == (2,):
        return a.reshape(1, 2)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must hold (x, y) points in metres, shape (n, 2), got shape {a.shape}")
    return a


def _point(name: str, value) -> np.ndarray:
    """``value`` as one (x, y) point in metres, else a ValueError naming it."""
    a = np.asarray(value, float)
    if a.shape != (2,):
        raise ValueError(f"{name} must be one (x, y) point in metres, got shape {a.shape}")
    return a


def draw_area(ax, *, area_m, grid_n, ue_positions, sensing_positions, q_start, q_end, q=None,
              show_grid=True, annotate=True, legend=True) -> dict:
    """Draw the service area: grid, UEs, sensing locations, start, end (and optionally the UAV at ``q``).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    area_m : float
        Side of the square area, metres.
    grid_n : int
        Cells per side (the grid lines, when ``show_grid``).
    ue_positions, sensing_positions : (K, 2), (J, 2) array_like
        Metres.
    q_start, q_end : (2,) array_like
        q_I and q_F, metres.
    q : (2,) array_like, optional
        A UAV position to mark.
    show_grid, annotate, legend : bool
        Cell boundaries; numbers ``1..K`` and ``1..J`` beside UEs and sensing
        locations (the paper counts from 1); a legend.

    Returns
    -------
    dict
        The artists: ``"ue"``, ``"sensing"``, ``"start"``, ``"end"`` and ``"uav"`` if ``q``.
    """
    a = float(area_m)
    if show_grid:
        edges = np.arange(int(grid_n) + 1) * a / int(grid_n)
        ax.vlines(edges, 0, a, colors="0.88", linewidths=0.6, zorder=0)
        ax.hlines(edges, 0, a, colors="0.88", linewidths=0.6, zorder=0)
    ue = _points("ue_positions", ue_positions)
    sens = _points("sensing_positions", sensing_positions)
    out = {
        "ue": ax.plot(ue[:, 0], ue[:, 1], zorder=3, **SCENARIO_STYLE["ue"])[0],
        "sensing": ax.plot(sens[:, 0], sens[:, 1], zorder=3, **SCENARIO_STYLE["sensing"])[0],
        "start": ax.plot(*_point("q_start", q_start), zorder=3, **SCENARIO_STYLE["start"])[0],
        "end": ax.plot(*_point("q_end", q_end), zorder=3, **SCENARIO_STYLE["end"])[0],
    }
    if annotate:
        for name, pts in (("ue", ue), ("sensing", sens)):
            for k, (x, y) in enumerate(pts):
                ax.annotate(str(k + 1), (x, y), textcoords="offset points", xytext=(5, 4), fontsize=8,
                            color=SCENARIO_STYLE[name]["color"])
    if q is not None:
        out["uav"] = ax.plot(*_point("q", q), zorder=4, **SCENARIO_STYLE["uav"])[0]
    ax.set_xlim(0, a)
    ax.set_ylim(0, a)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    return out


def draw_trajectory(ax, positions, scheme: str, *, label=None, offset_m=(0.0, 0.0), markers=False,
                    hover=True, lw=1.7, table=None) -> dict:
    """Draw a UAV path (waypoints in metres) in the style of ``scheme``.

    Parameters
    ----------
    positions : (N, 2) array_like
        Waypoints (cell centres), metres.
    scheme : str
        Looked up with :func:`style` (in ``table`` if given).
    label : str, optional
        Legend entry (default the style's label).
    offset_m : (2,) array_like
        Shift in metres, for display only: overlapping paths of several schemes stay visible.
    markers : bool
        Mark every waypoint with the style's marker.
    hover : bool
        Circle the cells where the UAV hovers, the circle growing with the slots spent there.
    lw : float
        Line width.

    Returns
    -------
    dict
        ``"path"`` (the line) and ``"hover"`` (the circles, or None).
    """
    st = style(scheme, table)
    xy = _points("positions", positions) + _point("offset_m", offset_m)
    kw = st.line_kwargs(label=st.label if label is None else label, lw=lw)
    if not markers:
        kw["marker"] = None
    else:
        kw["ms"] = 4
    out = {"path": ax.plot(xy[:, 0], xy[:, 1], zorder=4, **kw)[0], "hover": None}
    if hover and len(xy):
        pts, counts = np.unique(xy, axis=0, return_counts=True)
        many = counts > 1
        if many.any():
            out["hover"] = ax.scatter(pts[many, 0], pts[many, 1], s=10 * counts[many], facecolors="none",
                                      edgecolors=st.color, linewidths=1.3, zorder=5)
    return out
