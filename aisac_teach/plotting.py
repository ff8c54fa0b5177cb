"""Small, reusable figures and tables for the book (matplotlib only).

Every function here either computes the data of a figure from the model
(:func:`beampattern`, :func:`steering_correlation`, :func:`grid_values`) or
draws on an ``Axes`` that the caller created (:func:`draw_scenario`,
:func:`plot_beampattern`, :func:`heatmap`, :func:`plot_schedules`), and returns
what it drew so a caller (or a test) can inspect it.  Nothing here knows about
notebooks; :func:`markdown_table` returns plain text.
"""

from __future__ import annotations

import numpy as np

from .channels import elevation_angle, steering_vector
from .drawing import PATH_STYLE, draw_area, draw_trajectory
from .geometry import Scenario

__all__ = [
    "draw_scenario",
    "beampattern",
    "plot_beampattern",
    "steering_correlation",
    "grid_values",
    "heatmap",
    "plot_schedules",
    "markdown_table",
]

#: Default elevation-angle axis of :func:`beampattern`: 0 (straight down) to 90 degrees.
THETA_DEFAULT = np.linspace(0.0, np.pi / 2, 721)


def _as_stack(covariances) -> np.ndarray:
    S = np.asarray(covariances, dtype=complex)
    if S.ndim == 2:
        S = S[None]
    if S.ndim != 3 or S.shape[1] != S.shape[2]:
        raise ValueError(f"covariances must have shape (Q, Q) or (n, Q, Q), got {np.shape(covariances)}")
    return S


def draw_scenario(ax, scenario: Scenario, q=None, trajectory=None, show_grid=True, annotate=True, legend=True):
    """Draw the service area: grid, UEs, sensing locations, start and end (and optionally the UAV).

    :func:`aisac_teach.drawing.draw_area` for a :class:`Scenario` (the reproduced figures draw
    with the same function and styles).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    scenario : Scenario
    q : (2,) array_like, optional
        A UAV horizontal position to mark.
    trajectory : (N, 2) array_like, optional
        UAV waypoints in metres, drawn as a line with markers.
    show_grid : bool
        Draw the ``grid_n`` x ``grid_n`` cell boundaries.
    annotate : bool
        Label UEs ``1..K`` and sensing locations ``1..J`` (the paper counts from 1).
    legend : bool

    Returns
    -------
    dict
        The artists drawn: ``"ue"``, ``"sensing"``, ``"start"``, ``"end"`` and,
        when given, ``"uav"``, ``"trajectory"``.
    """
    p = scenario.params
    out = draw_area(ax, area_m=p.area_m, grid_n=p.grid_n, ue_positions=scenario.ue_positions,
                    sensing_positions=scenario.sensing_positions, q_start=p.q_start, q_end=p.q_end, q=q,
                    show_grid=show_grid, annotate=annotate, legend=False)
    if trajectory is not None:
        out["trajectory"] = draw_trajectory(ax, trajectory, "trajectory", table={"trajectory": PATH_STYLE},
                                            markers=True, hover=False, lw=1.2)["path"]
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    return out


def beampattern(covariances, Q: int | None = None, theta=None):
    """Transmit power ``a(theta)^H S a(theta)`` versus elevation angle for covariance(s) S.

    ``a(theta)`` is the vertical ULA steering vector of eq. (2), so the value
    is the power a ground receiver at elevation angle theta would see per unit
    channel gain (the numerator of the DL SINR for ``S = W_k``).

    Parameters
    ----------
    covariances : (Q, Q) or (n, Q, Q) array_like
        Transmit covariances, e.g. ``W_k`` or ``sum_k W_k + sum_j R_j``.
    Q : int, optional
        Number of antennas; inferred from the covariances when omitted.
    theta : array_like, optional
        Elevation angles in radians (0 = straight down); default 0 to pi/2.

    Returns
    -------
    theta : ndarray, shape (m,)
    power : ndarray, shape (n, m)
        Real, non-negative for PSD covariances.

    Examples
    --------
    >>> import numpy as np
    >>> from aisac_teach import steering_vector
    >>> a = steering_vector(0.5, 8)
    >>> th, P = beampattern(np.outer(a, a.conj()))
    >>> round(float(th[P[0].argmax()]), 2)
    0.5
    """
    S = _as_stack(covariances)
    if Q is not None and S.shape[1] != Q:
        raise ValueError(f"covariances have Q = {S.shape[1]} rows, expected Q = {Q}")
    theta = THETA_DEFAULT if theta is None else np.asarray(theta, dtype=float)
    A = steering_vector(theta, S.shape[1])  # (m, Q)
    power = np.einsum("mq,nqp,mp->nm", A.conj(), S, A, optimize=True).real
    return theta, power


def plot_beampattern(ax, covariances, labels=None, theta=None, db=True, marks=None, floor_db=-40.0):
    """Plot :func:`beampattern` curves versus elevation angle in degrees.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    covariances : (Q, Q) or (n, Q, Q) array_like
    labels : sequence of str, optional
        One legend label per covariance.
    theta : array_like, optional
        Elevation angles in radians.
    db : bool
        Plot ``10 log10`` of the power normalised to the largest value over all
        curves (floored at ``floor_db``); otherwise the linear power.
    marks : dict, optional
        ``{label: angle_rad}`` drawn as vertical dotted lines (e.g. the UEs' angles).
    floor_db : float

    Returns
    -------
    list of matplotlib.lines.Line2D
        The curves, in the order of ``covariances``.
    """
    th, power = beampattern(covariances, theta=theta)
    if labels is not None and len(labels) != len(power):
        raise ValueError(f"labels: {len(labels)} given for {len(power)} covariances; give one per covariance")
    if db:
        ref = float(power.max())
        # all-zero covariances (R = 0, the usual optimum) radiate nothing: the floor, not 0 dB
        y = (np.maximum(10 * np.log10(np.maximum(power, 1e-300) / ref), floor_db) if ref > 0
             else np.full_like(power, floor_db))
        ax.set_ylabel("normalised power (dB)")
        ax.set_ylim(floor_db, 3)
    else:
        y = power
        ax.set_ylabel(r"$\mathbf{a}(\theta)^H \mathbf{S}\, \mathbf{a}(\theta)$ (W)")
    labels = [None] * len(y) if labels is None else list(labels)
    lines = [ax.plot(np.degrees(th), yi, lw=1.4, label=lab)[0] for yi, lab in zip(y, labels)]
    if marks:
        for i, (name, ang) in enumerate(marks.items()):
            ax.axvline(np.degrees(ang), color="0.5", ls=":", lw=1)
            ax.annotate(str(name), (np.degrees(ang), 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -10 - 9 * (i % 3)), textcoords="offset points", fontsize=7, color="0.3")
    ax.set_xlabel(r"elevation angle $\theta$ (deg)")
    ax.set_xlim(np.degrees(th[0]), np.degrees(th[-1]))
    if any(lab is not None for lab in labels):
        ax.legend(fontsize=8)
    return lines


def steering_correlation(scenario: Scenario, q, ref_point, n: int = 201):
    """Normalised correlation ``|a(theta_ref)^H a(theta(p))| / Q`` over the ground.

    With the UAV at ``q``, ``theta(p) = arccos(H_c / d(p))`` for every ground
    point p of an ``n`` x ``n`` lattice over the area.  The value is 1 wherever
    p is at the same horizontal distance from the UAV as ``ref_point``: a
    vertical ULA cannot tell such points apart (the "rings" of the book).

    Returns
    -------
    x, y : ndarray, shape (n,)
        Lattice coordinates in metres.
    corr : ndarray, shape (n, n)
        ``corr[ix, iy]`` at the point ``(x[ix], y[iy])``, in [0, 1].
    """
    p = scenario.params
    q = np.asarray(q, dtype=float)
    x = np.linspace(0.0, p.area_m, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    theta, _ = elevation_angle(p.altitude_m, np.hypot(X - q[0], Y - q[1]))
    theta_ref, _ = elevation_angle(p.altitude_m, np.linalg.norm(np.asarray(ref_point, dtype=float) - q))
    a_ref = steering_vector(theta_ref, p.Q)
    A = steering_vector(theta, p.Q)
    corr = np.abs(A @ a_ref.conj()) / p.Q
    return x, x.copy(), corr


def grid_values(scenario: Scenario, fn) -> np.ndarray:
    """``fn(q)`` at every cell centre q of the trajectory grid.

    Parameters
    ----------
    scenario : Scenario
    fn : callable
        ``fn(q) -> float`` with q a (2,) array of metres.

    Returns
    -------
    ndarray, shape (grid_n, grid_n)
        ``values[ix, iy] = fn(scenario.position_of(ix, iy))``.
    """
    centres = scenario.cell_centers
    n = scenario.params.grid_n
    out = np.empty((n, n))
    for ix in range(n):
        for iy in range(n):
            out[ix, iy] = fn(centres[ix, iy])
    return out


def heatmap(ax, values, scenario: Scenario, cmap="viridis", vmin=None, vmax=None, colorbar=True, label=None):
    """Show a per-cell quantity over the area as an image.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    values : (grid_n, grid_n) array_like
        Indexed like the grid, ``values[ix, iy]`` (as :func:`grid_values` returns).
        NaN and -inf cells (e.g. infeasible ones) are left blank.
    scenario : Scenario
    cmap, vmin, vmax : passed to ``imshow``.
    colorbar : bool
    label : str, optional
        Colour bar label.

    Returns
    -------
    matplotlib.image.AxesImage
        Its array is ``values`` transposed, so row iy, column ix, origin lower left.
    """
    p = scenario.params
    v = np.asarray(values, dtype=float)
    if v.shape != (p.grid_n, p.grid_n):
        raise ValueError(f"values must have the grid's shape ({p.grid_n}, {p.grid_n}), got {v.shape}")
    v = np.where(np.isfinite(v), v, np.nan)
    im = ax.imshow(np.ma.masked_invalid(v.T), origin="lower", extent=(0, p.area_m, 0, p.area_m),
                   cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
    if colorbar:
        cb = ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        if label:
            cb.set_label(label)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return im


def plot_schedules(ax, schedules, labels=None):
    """Timeline of sensing schedules: one row per schedule, a filled box per sensing slot.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    schedules : sequence of (N,) int arrays, or a dict ``{label: psi}``
    labels : sequence of str, optional (ignored for a dict)

    Returns
    -------
    list of matplotlib.collections.BrokenBarHCollection-like artists
        One per schedule; artist i holds one rectangle per sensing slot of schedule i.
    """
    if isinstance(schedules, dict):
        labels, schedules = list(schedules.keys()), list(schedules.values())
    if len(schedules) == 0:
        raise ValueError("schedules: give at least one schedule")
    schedules = [np.asarray(s) for s in schedules]
    for i, a in enumerate(schedules):
        if a.ndim != 1 or a.size == 0 or not np.all((a == 0) | (a == 1)):
            raise ValueError(f"schedules[{i}] must be a nonempty 1-D sequence of 0 (no sensing) and 1 (sensing), "
                             f"got {a!r}")
    schedules = [a.astype(int) for a in schedules]
    labels = [f"schedule {i + 1}" for i in range(len(schedules))] if labels is None else list(labels)
    if len(labels) != len(schedules):
        raise ValueError(f"labels: {len(labels)} given for {len(schedules)} schedules; give one per schedule")
    n_max = max(s.size for s in schedules)
    artists = []
    for row, psi in enumerate(schedules):
        y = len(schedules) - 1 - row
        slots = np.flatnonzero(psi)
        ax.broken_barh([(0.5, psi.size)], (y - 0.4, 0.8), facecolors="0.94", edgecolors="none")
        artists.append(ax.broken_barh([(s + 0.5, 1.0) for s in slots], (y - 0.4, 0.8),
                                      facecolors="tab:orange", edgecolors="k", linewidths=0.5))
    ax.set_yticks(range(len(schedules))[::-1], labels)
    ax.set_xlim(0.5, n_max + 0.5)
    ax.set_xticks(range(1, n_max + 1, max(1, n_max // 20)))
    ax.set_xlabel("time slot n (sensing slots filled)")
    return artists


def markdown_table(headers, rows) -> str:
    """A Markdown (pipe) table as text, e.g. for ``IPython.display.Markdown``.

    Cells are converted with ``str``; a ``|`` inside a cell is escaped.
    """
    def cell(x):
        return str(x).replace("|", r"\|")

    headers = [cell(h) for h in headers]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(" --- " for _ in headers) + "|"]
    for r in rows:
        r = [cell(x) for x in r]
        if len(r) != len(headers):
            raise ValueError(f"every row needs {len(headers)} cells, got {len(r)}: {r}")
        lines.append("| " + " | ".join(r) + " |")
    return "\n".join(lines)
