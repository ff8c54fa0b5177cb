"""Matplotlib rendering of the figures of Section IV from :mod:`aisac_teach.reproduce.experiments` data.

``draw(name, data)`` returns a Figure; :func:`save` writes PNG and PDF and
:func:`write_csv` the data behind it.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..drawing import BASELINE_STYLES, draw_area, draw_trajectory, style

__all__ = ["CAPTIONS", "METHOD_LABELS", "draw", "method_label", "save", "write_csv"]

#: The paper's captions.
CAPTIONS = {
    "fig4": "Fig. 4: Convergence of the proposed alternating optimization algorithm for beamforming designs.",
    "fig5": "Fig. 5: UAV trajectories of different schemes.",
    "fig6a": "Fig. 6(a): Average system throughput of different schemes under different periods.",
    "fig6b": "Fig. 6(b): Average system throughput of different schemes under different grid numbers.",
    "fig7": "Fig. 7: Average system throughput of different schemes versus different sensing policies.",
    "fig8": "Fig. 8: Average system throughput of different schemes versus different antenna numbers "
            "((a) psi = 0, (b) psi = 1).",
}
#: How a figure names the beamformer that computed it.
METHOD_LABELS = {"fast": "fast method (multi-start local search)", "paper": "Alg. 4 (method='paper')",
                 "global": "certified global optimum (method='global')"}
_SCHEDULE_LS = {"psi=0": "-", "psi=1": "--"}
_XLABEL = {"T_s": "period T (s)", "grid_n": "grid number (cells per side)", "Q": "antenna number Q",
           "policy": "sensing policy"}


def _f(x):
    return math.nan if x is None else float(x)


def method_label(data) -> str:
    """'beamforming: <method>' plus the model changes, for a figure's title (every figure names its beamformer)."""
    m = data.get("method", "fast")
    text = f"beamforming: {METHOD_LABELS.get(m, repr(m))}"
    model = data.get("model") or {}
    if model:
        text += "; " + ", ".join(f"{k}={v}" for k, v in sorted(model.items()))
    drops = None
    for r in data.get("rows", [])[:1]:
        drops = r.get("drops")
    if drops and drops > 1:
        text += f"; mean over {drops} UE drops, band: 95 % t-interval"
    return text


def _stamp(fig, data):
    fig.suptitle(method_label(data), fontsize=7, y=1.0, color="0.3")
    return fig


def _series(data, **match):
    rows = [r for r in data["rows"] if all(r[k] == v for k, v in match.items())]
    rows.sort(key=lambda r: r["x"])
    x = np.array([r["x"] for r in rows], float)
    m = np.array([_f(r["mean"]) for r in rows])
    lo = np.array([_f(r["lo"]) for r in rows])
    hi = np.array([_f(r["hi"]) for r in rows])
    return x, m, lo, hi


def _schemes(data):
    """The schemes of a figure's data, in the order the data lists them (the settings' order)."""
    rows = data["rows"] if "rows" in data else data["trajectories"]
    return list(dict.fromkeys(r["scheme"] for r in rows))


def _partial(data, **match):
    """(x, mean) of the points whose mean is over fewer drops than the run had (a drop without a feasible trajectory)."""
    rows = [r for r in data["rows"] if all(r[k] == v for k, v in match.items())
            and 0 < r.get("n", 0) < r.get("drops", 0) and math.isfinite(_f(r["mean"]))]
    return [r["x"] for r in rows], [_f(r["mean"]) for r in rows]


def _line(ax, data, label, ls="-", **match):
    """One curve with its band; a point whose mean misses some drops gets an open marker. Whether any did."""
    x, m, lo, hi = _series(data, **match)
    st = style(match["scheme"])
    ax.plot(x, m, ls=ls, marker=st.marker, color=st.color, label=label, ms=5)
    if np.any(hi > lo):
        ax.fill_between(x, lo, hi, color=st.color, alpha=0.15, lw=0)
    px, pm = _partial(data, **match)
    if px:
        ax.plot(px, pm, ls="none", marker=st.marker, ms=5, color=st.color, markerfacecolor="white", zorder=3)
    return bool(px)


#: The note under a figure with open markers.
PARTIAL_NOTE = "open markers: mean over fewer drops (drops without a feasible trajectory left out)"


def _note_partial(fig, any_partial: bool, y: float = -0.02, marks: str = "open markers"):
    """:data:`PARTIAL_NOTE` under the figure (at height ``y``, naming ``marks``) if any point is partial."""
    if any_partial:
        fig.text(0.5, y, PARTIAL_NOTE.replace("open markers", marks), ha="center", va="top", fontsize=7, color="0.3")


def _fig4(data):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for i, slot in enumerate(data["slots"]):
        h = [_f(v) for v in slot["history"]]
        ax.plot(range(len(h)), h, marker="o", label=f"slot {i + 1}: UAV over cell {tuple(slot['cell'])}")
    ax.set_xlabel("outer iteration of Alg. 4 (0: feasible start)")
    ax.set_ylabel("slot throughput (bit/s/Hz)")
    ax.set_title("Alg. 4 (method='paper'), psi = 1")
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def _fig5(data):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), sharey=True)
    a = data["area_m"]
    n = data["grid_n"]
    maps = {psi: np.array([[_f(v) for v in row] for row in data["maps"][str(psi)]]) for psi in (0, 1)}
    # one colour scale for both panels: the colour bar below is drawn from one image and must read for both
    finite = np.concatenate([m[np.isfinite(m)] for m in maps.values()])
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (None, None)
    for ax, psi in zip(axes, (0, 1)):
        im = ax.imshow(maps[psi].T, origin="lower", extent=(0, a, 0, a), cmap="Greys", alpha=0.45,
                       interpolation="nearest", vmin=vmin, vmax=vmax)
        draw_area(ax, area_m=a, grid_n=n, ue_positions=data["ue_positions"],
                  sensing_positions=data["sensing_positions"], q_start=data["q_start_m"], q_end=data["q_end_m"],
                  show_grid=False, annotate=False, legend=False)
        for t in data["trajectories"]:
            if t["psi"] != psi or t["positions"] is None:
                continue
            s = t["scheme"]
            draw_trajectory(ax, t["positions"], s, label=f"{style(s).label} ({t['average']:.1f})", markers=True,
                            lw=1.4)
        ax.set_title(f"psi = {psi}, T = {data['T']} s, {n} x {n} grid")
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[1:]:
        ax.set_ylabel("")
    axes[0].set_ylabel("y (m)")
    fig.colorbar(im, ax=axes, fraction=0.03, label="slot throughput (bit/s/Hz)")
    return fig


def _curves(data, title):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    partial = False
    for sched, ls in _SCHEDULE_LS.items():
        for s in _schemes(data):
            partial |= _line(ax, data, f"{style(s).label}, {sched.replace('=', ' = ')}", ls, scheme=s,
                             schedule=sched, kind="optimised")
    _note_partial(fig, partial)
    ax.set_xlabel(_XLABEL[data["x_name"]])
    ax.set_ylabel("average system throughput (bit/s/Hz)")
    ax.set_xticks(data["x"])
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    return fig


def _fig7(data):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    schemes = _schemes(data)
    width = 0.8 / len(schemes)
    partial = False
    for i, s in enumerate(schemes):
        x, m, lo, hi = _series(data, scheme=s)
        err = np.vstack([m - lo, hi - m])
        bars = ax.bar(x + (i - (len(schemes) - 1) / 2) * width, m, width, color=style(s).color,
                      label=style(s).label, yerr=err if np.any(err > 0) else None, capsize=2)
        px, _ = _partial(data, scheme=s)
        for bar, xi in zip(bars, x):
            if xi in px:  # a mean over fewer drops: hatched
                bar.set_hatch("//")
                partial = True
    ax.set_xticks([1, 2, 3, 4])
    ax.set_xticklabels([f"Policy {p}" for p in (1, 2, 3, 4)])
    ax.set_ylabel("average system throughput (bit/s/Hz)")
    ax.set_title(f"T = {data['T_s']} s")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    _note_partial(fig, partial, marks="hatched bars")
    return fig


def _fig8(data):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    partial = False
    for ax, sched in zip(axes, ("psi=0", "psi=1")):
        kinds = list(dict.fromkeys(r["kind"] for r in data["rows"]))
        for k in kinds:
            for s in _schemes(data):
                label = f"{style(s).label}-{style(k, BASELINE_STYLES).label}"
                miss = [r.get("qos_miss_mean") for r in data["rows"]
                        if r["scheme"] == s and r["kind"] == k and r["schedule"] == sched]
                miss = [m for m in miss if m is not None and math.isfinite(m)]
                if miss:  # random beams: how often they miss a QoS floor along the path
                    label += f" (misses QoS in {100 * max(miss):.0f} % of slots)"
                partial |= _line(ax, data, label, style(k, BASELINE_STYLES).ls, scheme=s, kind=k, schedule=sched)
        ax.set_xlabel(_XLABEL["Q"])
        ax.set_xticks(data["x"])
        ax.set_title(sched.replace("=", " = "))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("average system throughput (bit/s/Hz)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=4, loc="lower center", bbox_to_anchor=(0.5, -0.16))
    _note_partial(fig, partial, y=-0.30)  # below the legend
    return fig


def draw(name: str, data: dict):
    """The matplotlib Figure of figure ``name`` from its data."""
    if name == "fig4":
        return _stamp(_fig4(data), data)
    if name == "fig5":
        return _stamp(_fig5(data), data)
    if name == "fig6a":
        return _stamp(_curves(data, "vs period T"), data)
    if name == "fig6b":
        return _stamp(_curves(data, f"vs grid number, T = {data['T_s']} s"), data)
    if name == "fig7":
        return _stamp(_fig7(data), data)
    if name == "fig8":
        return _stamp(_fig8(data), data)
    raise ValueError(f"unknown figure {name!r}")


def save(fig, out_dir, name) -> list[Path]:
    """Write ``<out_dir>/<name>.png`` and ``.pdf``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=130, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight", metadata={"CreationDate": None})
    return paths


def write_csv(name: str, data: dict, path) -> Path:
    """The data of a figure as CSV (one row per point; fig4: per iteration; fig5: per waypoint)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        if name == "fig4":
            w.writerow(["slot", "cell_ix", "cell_iy", "iteration", "throughput_bps_hz"])
            for i, slot in enumerate(data["slots"]):
                for it, h in enumerate(slot["history"]):
                    w.writerow([i + 1, slot["cell"][0], slot["cell"][1], it, h])
        elif name == "fig5":
            w.writerow(["psi", "scheme", "slot", "ix", "iy", "x_m", "y_m", "average_bps_hz"])
            for t in data["trajectories"]:
                if t["cells"] is None:
                    w.writerow([t["psi"], t["scheme"], "", "", "", "", "", "infeasible"])
                    continue
                for n, (c, p) in enumerate(zip(t["cells"], t["positions"])):
                    w.writerow([t["psi"], t["scheme"], n + 1, c[0], c[1], p[0], p[1], t["average"]])
        else:
            w.writerow([data["x_name"], "scheme", "kind", "schedule", "mean", "ci95_lo", "ci95_hi", "n_drops",
                        "per_drop", "infeasible_drops", "qos_miss_share", "method"])
            for r in data["rows"]:
                w.writerow([r["x"], r["scheme"], r["kind"], r["schedule"], r["mean"], r["lo"], r["hi"], r["n"],
                            " ".join("nan" if v is None else repr(float(v)) for v in r["values"]),
                            r.get("infeasible", ""), "" if r.get("qos_miss_mean") is None else r["qos_miss_mean"],
                            data.get("method", "")])
    return path
