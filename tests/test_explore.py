"""aisac_teach.explore: precomputed states in nested Stacks, jslinked controls, live mode."""

import itertools

import ipywidgets as widgets
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from aisac_teach.explore import CONTROL_CLASS, LIVE_CLASS, explore, pre, render  # noqa: E402


def tag(**values):
    """An explore function whose output says which values it was called with."""
    return "|".join(f"{k}={v}" for k, v in sorted(values.items()))


def leaf(ex, *indices):
    w = ex.view
    for i in indices:
        w = w.children[i]
    return w


def test_every_grid_point_is_computed_once_and_sits_where_its_indices_lead():
    calls = []

    def fn(x, mode, k):
        calls.append((x, mode, k))
        return tag(x=x, mode=mode, k=k)

    grid = {"x": [0.5, 1.0, 2.0], "mode": ["a", "b"], "k": [1, 2, 3, 4]}
    ex = explore(fn, **grid)
    assert ex.n_states == 24
    assert sorted(calls) == sorted(itertools.product(*grid.values()))
    for (i, x), (j, m), (l, k) in itertools.product(*(list(enumerate(v)) for v in grid.values())):
        assert leaf(ex, i, j, l).value == tag(x=x, mode=m, k=k)


def test_each_control_is_jslinked_to_every_stack_at_its_depth():
    ex = explore(tag, a=[1, 2, 3], b=["u", "v"], c=[10, 20])
    # depth 0: 1 stack, depth 1: 3 stacks, depth 2: 3 * 2 stacks
    assert [len(s) for s in ex._stacks] == [1, 3, 6]
    assert len(ex.links) == 1 + 3 + 6
    for name, stacks in zip(ex.grid, ex._stacks):
        linked = [l.target[0] for l in ex.links if l.source[0] is ex.controls[name]]
        assert {id(s) for s in linked} == {id(s) for s in stacks}
        for l in ex.links:
            if l.source[0] is ex.controls[name]:
                assert l.source[1] == "index" and l.target[1] == "selected_index"
    assert isinstance(ex.controls["a"], widgets.SelectionSlider)
    assert isinstance(ex.controls["b"], widgets.Dropdown)
    assert all(CONTROL_CLASS in c._dom_classes for c in ex.controls.values())
    assert LIVE_CLASS in ex.live._dom_classes


def test_initial_values_select_the_matching_children():
    ex = explore(tag, a=[1, 2, 3], b=["u", "v"], initial={"a": 3, "b": "v"})
    assert ex.values() == {"a": 3, "b": "v"}
    assert ex.controls["a"].index == 2 and ex.controls["b"].index == 1
    assert ex.view.selected_index == 2
    assert all(s.selected_index == 1 for s in ex._stacks[1])
    shown = ex.view.children[ex.view.selected_index]
    assert shown.children[shown.selected_index].value == tag(a=3, b="v")


def test_labelled_options_become_a_dropdown_with_those_labels():
    ex = explore(tag, scheme=[("Opt T1", "optt1"), ("DP", "dp")])
    c = ex.controls["scheme"]
    assert isinstance(c, widgets.Dropdown)
    assert [lab for lab, _ in c.options] == ["Opt T1", "DP"]
    assert leaf(ex, 1).value == tag(scheme="dp")
    ex2 = explore(tag, scheme={"Opt T1": "optt1", "DP": "dp"})
    assert leaf(ex2, 0).value == tag(scheme="optt1")


def test_a_figure_becomes_a_png_image_and_is_closed():
    def fn(f):
        fig, ax = plt.subplots(figsize=(2, 1.5))
        ax.plot([0, 1], [0, f])
        return fig, pre(f"f = {f} <ok>")

    plt.close("all")
    ex = explore(fn, f=[1, 2])
    assert plt.get_fignums() == []
    img, text = leaf(ex, 0).children
    assert isinstance(img, widgets.Image) and img.value[:8] == b"\x89PNG\r\n\x1a\n"
    assert "f = 1 &lt;ok&gt;" in text.value
    assert leaf(ex, 0).children[0].value != leaf(ex, 1).children[0].value
    parts = [w for i in range(2) for w in leaf(ex, i).children]
    assert ex.state_bytes == sum(len(w.value) if isinstance(w, widgets.Image) else len(w.value.encode()) for w in parts)


def test_live_mode_recomputes_any_value_and_returns_to_the_grid():
    calls = []

    def fn(x, mode):
        calls.append((x, mode))
        return tag(x=x, mode=mode)

    ex = explore(fn, x=[0.0, 1.0, 2.0], mode=["a", "b"])
    n = len(calls)
    assert isinstance(ex.live_controls["x"], widgets.FloatSlider)
    assert ex.live_controls["mode"] is ex.controls["mode"]
    ex.live.value = True
    assert ex._controls_box.children[0] is ex.live_controls["x"]
    ex.live_controls["x"].value = 1.37  # off the grid
    assert calls[-1] == (pytest.approx(1.37), "a")
    assert ex._view_box.children[0].value == tag(x=ex.live_controls["x"].value, mode="a")
    assert len(calls) > n
    ex.live.value = False
    assert ex._view_box.children[0] is ex.view
    assert ex._controls_box.children[0] is ex.controls["x"]


def test_integer_grids_get_an_integer_live_slider():
    ex = explore(tag, n=[2, 4, 8])
    s = ex.live_controls["n"]
    assert isinstance(s, widgets.IntSlider) and (s.min, s.max, s.step) == (2, 8, 1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({}, "at least one control"),
        ({"x": []}, "control x has no values"),
        ({"x": [1, 2, 1]}, "control x repeats"),
        ({"x": [1.0, float("nan")]}, "non-finite"),
        ({"x": "abc"}, "control x must be a sequence"),
        ({"x": range(15), "y": range(15)}, "225 states .*max_states=200"),
        ({"x": [1, 2], "initial": {"x": 3}}, "initial x=3 is not one of"),
        ({"x": [1, 2], "initial": {"z": 3}}, "initial names controls that do not exist"),
        ({"x": [1, 2], "descriptions": {"z": "?"}}, "descriptions names controls"),
        ({"x": [1, 2], "dpi": 0}, "dpi must be an integer in 10..300"),
        ({"x": [1, 2], "max_states": 0}, "max_states must be"),
    ],
)
def test_bad_input_is_a_clear_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        explore(tag, **kwargs)


def test_bad_function_or_return_value_is_a_type_error():
    with pytest.raises(TypeError, match="callable"):
        explore(42, x=[1])
    with pytest.raises(TypeError, match="must return a matplotlib Figure"):
        explore(lambda x: 3.0, x=[1])
    with pytest.raises(TypeError):
        render(object())
