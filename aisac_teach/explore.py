"""Explore widgets that respond on the static book page as well as with a kernel.

A chapter writes one call::

    from aisac_teach.explore import explore
    explore(draw, ix=[0, 5, 10, 15, 19], psi=[0, 1], descriptions={"ix": "cell x"})

where ``draw(**values)`` returns a matplotlib ``Figure`` (or an HTML string, or a
tuple of those). :func:`explore` calls ``draw`` once for every point of the grid of
control values (the Cartesian product) while the notebook executes, stores each
result as a child widget (a PNG ``Image``, an ``HTML``), and puts them in nested
``Stack`` widgets: the stack at depth ``i`` holds one child per value of control
``i``. Each control's ``index`` is ``jslink``-ed to the ``selected_index`` of every
stack at its depth. ``jslink`` runs in the browser, so on the rendered page, with no
kernel, moving a control switches the displayed picture (the widget state, with
every precomputed picture, is embedded in the page by the book build).

Numeric controls are ``SelectionSlider`` widgets over the grid values, other ones
``Dropdown`` widgets. With a running kernel the "live" toggle below the controls
swaps every numeric slider for an ordinary ``IntSlider``/``FloatSlider`` over the
grid's range (any value, also between grid points) and recomputes ``draw`` in
Python at each change; toggling it off returns to the precomputed grid. On the
static page the toggle has no effect (it is labelled so): Python callbacks do not
run without a kernel.

Book layer: this module may import anything; nothing in the package imports it.
"""

from __future__ import annotations

import html
import io
import itertools
import math
import numbers
from collections.abc import Callable, Mapping, Sequence

import ipywidgets as widgets
import numpy as np

__all__ = ["Explorer", "explore", "pre", "render"]

#: Upper bound on the number of precomputed states (the grid's size) by default.
MAX_STATES = 200
#: CSS class of the live toggle (the browser test leaves it alone: it needs a kernel).
LIVE_CLASS = "aisac-explore-live"
#: CSS class of every precomputing control (what the browser test moves).
CONTROL_CLASS = "aisac-explore-control"


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def render(result, dpi: int = 60) -> widgets.Widget:
    """One child widget for what an explore function returned.

    Parameters
    ----------
    result : matplotlib.figure.Figure, str, widgets.Widget or tuple/list of these
        A figure becomes a PNG :class:`ipywidgets.Image` (the figure is closed), a
        string an :class:`ipywidgets.HTML` (put text in ``<pre>`` for fixed width),
        a widget is used as is, and a tuple or list a ``VBox`` of its items.
    dpi : int
        Resolution of the PNG. 60 keeps a 9 x 4 inch figure near 20-40 kB.

    Returns
    -------
    ipywidgets.Widget

    Raises
    ------
    TypeError
        For any other type.
    """
    from matplotlib.figure import Figure

    if isinstance(result, Figure):
        buf = io.BytesIO()
        # The figure's own (white) background, like the chapter's inline figures: the
        # book theme shows images on a light card in dark mode, so both stay readable.
        result.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
        import matplotlib.pyplot as plt

        plt.close(result)
        png = buf.getvalue()
        return widgets.Image(value=png, format="png", layout=widgets.Layout(max_width="100%", height="auto"))
    if isinstance(result, str):
        return widgets.HTML(result)
    if isinstance(result, widgets.Widget):
        return result
    if isinstance(result, (tuple, list)):
        return widgets.VBox([render(r, dpi) for r in result])
    raise TypeError(
        "an explore function must return a matplotlib Figure, an HTML str, a widget "
        f"or a tuple of these, got {type(result).__name__}"
    )


def pre(text: str) -> str:
    """``text`` as fixed-width HTML (what ``print`` would show), for explore functions."""
    return f"<pre style='margin:0; font-size:0.85em'>{html.escape(text)}</pre>"


def _state_bytes(w: widgets.Widget) -> int:
    if isinstance(w, widgets.Image):
        return len(w.value)
    if isinstance(w, widgets.HTML):
        return len(w.value.encode())
    return sum(_state_bytes(c) for c in getattr(w, "children", ()))


class Explorer(widgets.VBox):
    """The widget that :func:`explore` returns (a ``VBox``: controls, live toggle, view).

    Attributes
    ----------
    grid : dict
        Control name -> tuple of grid values, in the order of the controls.
    controls : dict
        Control name -> the precomputing ``SelectionSlider`` or ``Dropdown``.
    n_states : int
        Number of precomputed pictures (the product of the grid sizes).
    state_bytes : int
        Bytes of the precomputed pictures (PNG, HTML); the page grows by about
        4/3 of this (base64) plus a few kB of widget models.
    """

    def __init__(self, fn, grid, labels, descriptions, initial, dpi, max_states):
        self.fn = fn
        self.dpi = dpi
        self.grid = grid
        names = list(grid)
        self.n_states = math.prod(len(v) for v in grid.values())
        if self.n_states > max_states:
            sizes = " x ".join(f"{n}={len(v)}" for n, v in grid.items())
            raise ValueError(f"the grid has {self.n_states} states ({sizes}); allowed at most max_states={max_states}")
        index0 = {}
        for name in names:
            if name in initial:
                try:
                    index0[name] = [_key(v) for v in grid[name]].index(_key(initial[name]))
                except ValueError:
                    raise ValueError(f"initial {name}={initial[name]!r} is not one of the grid values {grid[name]}") from None
            else:
                index0[name] = 0

        # The precomputing controls.
        self.controls = {}
        for name in names:
            desc = descriptions.get(name, name)
            options = list(zip(labels[name], range(len(grid[name]))))
            style = {"description_width": "initial"}
            if all(_is_number(v) for v in grid[name]) and len(grid[name]) > 1:
                c = widgets.SelectionSlider(options=options, index=index0[name], description=desc,
                                            continuous_update=True, style=style)
            else:
                c = widgets.Dropdown(options=options, index=index0[name], description=desc, style=style)
            c.add_class(CONTROL_CLASS)
            self.controls[name] = c

        # Nested stacks; stacks[i] are the stacks switched by control i.
        self._stacks: list[list[widgets.Stack]] = [[] for _ in names]
        self.state_bytes = 0

        def build(level: int, values: dict):
            if level == len(names):
                child = render(fn(**values), dpi)
                self.state_bytes += _state_bytes(child)
                return child
            name = names[level]
            children = [build(level + 1, {**values, name: v}) for v in grid[name]]
            stack = widgets.Stack(children, selected_index=index0[name])
            self._stacks[level].append(stack)
            return stack

        self.view = build(0, {})
        self.links = [
            widgets.jslink((self.controls[name], "index"), (stack, "selected_index"))
            for i, name in enumerate(names)
            for stack in self._stacks[i]
        ]

        # Live mode (kernel only): ordinary sliders over the grid's range.
        self.live_controls = {}
        for name in names:
            vals = grid[name]
            desc = descriptions.get(name, name)
            if not all(_is_number(v) for v in vals) or len(vals) < 2:
                self.live_controls[name] = self.controls[name]  # categorical: the grid is all there is
                continue
            lo, hi = min(vals), max(vals)
            v0 = vals[index0[name]]
            if all(isinstance(v, numbers.Integral) for v in vals):
                self.live_controls[name] = widgets.IntSlider(value=int(v0), min=int(lo), max=int(hi), step=1,
                                                             description=desc, continuous_update=False)
            else:
                self.live_controls[name] = widgets.FloatSlider(value=float(v0), min=float(lo), max=float(hi),
                                                               step=(hi - lo) / 100, description=desc,
                                                               continuous_update=False)
        self.live = widgets.ToggleButton(value=False, description="live (needs a kernel)",
                                         tooltip="With a running kernel: any value, recomputed in Python",
                                         layout=widgets.Layout(width="auto"))
        self.live.add_class(LIVE_CLASS)
        self.live.observe(self._on_live, "value")
        for c in self.live_controls.values():
            c.observe(self._recompute, "value")
        self._controls_box = widgets.VBox(list(self.controls.values()))
        self._view_box = widgets.Box([self.view])
        super().__init__([self._controls_box, self.live, self._view_box])
        self.add_class("aisac-explore")

    def values(self) -> dict:
        """The grid values the precomputing controls show now."""
        return {name: self.grid[name][c.index] for name, c in self.controls.items()}

    def live_values(self) -> dict:
        """The values of the live controls (categorical ones map their index to the grid)."""
        out = {}
        for name, c in self.live_controls.items():
            out[name] = self.grid[name][c.index] if c is self.controls[name] else c.value
        return out

    def show(self, **values) -> widgets.Widget:
        """Compute ``fn(**values)`` now (any values, on the grid or not) and display it."""
        child = render(self.fn(**values), self.dpi)
        self._view_box.children = [child]
        return child

    def _on_live(self, change):
        if change["new"]:
            self._controls_box.children = list(self.live_controls.values())
            self._recompute()
        else:
            self._controls_box.children = list(self.controls.values())
            self._view_box.children = [self.view]

    def _recompute(self, change=None):
        if self.live.value:
            self.show(**self.live_values())


def _key(v):
    return float(v) if _is_number(v) else v


def explore(
    fn: Callable[..., object],
    *,
    descriptions: Mapping[str, str] | None = None,
    initial: Mapping[str, object] | None = None,
    dpi: int = 60,
    max_states: int = MAX_STATES,
    **controls: Sequence,
) -> Explorer:
    """A control panel for ``fn`` that works on the static page (precomputed) and live.

    Parameters
    ----------
    fn : callable
        ``fn(**values)`` with one keyword per control; returns a matplotlib
        ``Figure``, an HTML ``str`` (see :func:`pre` for printed text), a widget, or a
        tuple of these (stacked vertically).
    descriptions : mapping, optional
        Control name -> label shown next to the control (default: the name).
    initial : mapping, optional
        Control name -> starting value; it must be one of that control's grid values
        (default: the first).
    dpi : int
        PNG resolution of the precomputed figures (page size grows with its square).
    max_states : int
        Refuse grids with more points than this (each is one call of ``fn`` and one
        picture in the page).
    **controls : sequence
        Control name -> its grid: a sequence of values (numbers give a slider, other
        values a dropdown) or a sequence of ``(label, value)`` pairs (a dropdown with
        those labels) or a mapping ``label -> value``. 1 to ``max_states`` values,
        no repeats.

    Returns
    -------
    Explorer
        Display it (last expression of a cell, or ``display(...)``).

    Raises
    ------
    ValueError
        No control, an empty or repeated grid, more than ``max_states`` grid points,
        an ``initial`` value off the grid, or ``dpi`` outside 10..300.
    TypeError
        ``fn`` is not callable or returns something :func:`render` cannot show.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> def draw(f):
    ...     fig, ax = plt.subplots(figsize=(3, 2))
    ...     ax.plot([0, 1], [0, f])
    ...     return fig
    >>> ex = explore(draw, f=[1, 2, 3])
    >>> ex.n_states
    3
    """
    if not callable(fn):
        raise TypeError(f"fn must be callable, got {type(fn).__name__}")
    if not controls:
        raise ValueError("explore needs at least one control, e.g. explore(fn, x=[1, 2, 3])")
    if not (isinstance(dpi, numbers.Integral) and 10 <= dpi <= 300):
        raise ValueError(f"dpi must be an integer in 10..300, got {dpi!r}")
    if not (isinstance(max_states, numbers.Integral) and max_states >= 1):
        raise ValueError(f"max_states must be an integer >= 1, got {max_states!r}")
    descriptions = dict(descriptions or {})
    initial = dict(initial or {})
    for field, given in (("descriptions", descriptions), ("initial", initial)):
        unknown = set(given) - set(controls)
        if unknown:
            raise ValueError(f"{field} names controls that do not exist: {sorted(unknown)}; controls: {list(controls)}")
    grid, labels = {}, {}
    for name, spec in controls.items():
        if isinstance(spec, Mapping):
            pairs = [(str(k), v) for k, v in spec.items()]
        else:
            if isinstance(spec, (str, bytes)) or not isinstance(spec, (Sequence, np.ndarray, range)):
                raise ValueError(f"control {name} must be a sequence of values, got {type(spec).__name__}")
            items = list(spec.tolist() if isinstance(spec, np.ndarray) else spec)
            if items and all(isinstance(i, tuple) and len(i) == 2 and isinstance(i[0], str) for i in items):
                pairs = items
            else:
                pairs = [(_label(v), v) for v in items]
        if not pairs:
            raise ValueError(f"control {name} has no values; give 1 to {max_states}")
        for _lab, v in pairs:
            if _is_number(v) and not math.isfinite(float(v)):
                raise ValueError(f"control {name} has a non-finite value {v!r}")
        keys = [_key(v) for _lab, v in pairs]
        if len(set(map(repr, keys))) != len(keys):
            raise ValueError(f"control {name} repeats a value: {[v for _l, v in pairs]}")
        grid[name] = tuple(v for _lab, v in pairs)
        labels[name] = [lab for lab, _v in pairs]
    return Explorer(fn, grid, labels, descriptions, initial, dpi, max_states)


def _label(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)
