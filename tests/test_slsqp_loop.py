"""SLSQP's loop without minimize's wrappers: the same iterates as scipy.optimize.minimize, bit for bit."""

import numpy as np
import pytest
import scipy

import aisac_teach.beamforming.slsqp_loop as slsqp_loop
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.polish import beam_polish
from aisac_teach.beamforming.slsqp_loop import minimize_slsqp

from test_polish import beam_model  # noqa: F401  (fixture)


def _disk_problem():
    """min (x - 2)^2 + (y - 1)^2 + x y / 4 on the disc x^2 + y^2 <= 2 with x >= y / 3."""
    def fg(z):
        x, y = z
        return (x - 2) ** 2 + (y - 1) ** 2 + x * y / 4, np.array([2 * (x - 2) + y / 4, 2 * (y - 1) + x / 4])

    def cons(z):
        return np.array([2.0 - z @ z, z[0] - z[1] / 3])

    def jac(z):
        return np.array([-2.0 * z, [1.0, -1.0 / 3]])

    return fg, cons, jac


def _run(direct, stop_after=None, **problem):
    fg, cons, jac = problem.get("problem", _disk_problem())
    seen = []

    def callback(z):
        seen.append(z)
        if stop_after is not None and len(seen) >= stop_after:
            raise StopIteration

    x = minimize_slsqp(fg, problem.get("x0", np.array([-0.5, 0.2])), cons, jac, max_iter=100, ftol=1e-12,
                       callback=callback, direct=direct)
    return x, seen


def test_the_pinned_scipy_has_the_routine():
    """Where scipy >= 1.16, its C routine is found (a rename there would silently bring back the slow path)."""
    major, minor = (int(p) for p in scipy.__version__.split(".")[:2])
    if (major, minor) < (1, 16):
        pytest.skip("scipy < 1.16 has no C SLSQP routine")
    assert slsqp_loop._slsqp is not None


def test_direct_loop_gives_minimizes_iterates_and_the_optimum():
    x_ref, seen_ref = _run(direct=False)
    x, seen = _run(direct=True)
    assert len(seen) == len(seen_ref) > 2
    for a, b in zip(seen, seen_ref):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(x, x_ref)
    # the optimum by hand: on the disc's boundary (the unconstrained minimiser (1.905, 0.762) is outside)
    fg, cons, _ = _disk_problem()
    assert cons(x)[0] == pytest.approx(0.0, abs=1e-9)
    assert cons(x)[1] > 0
    rng = np.random.default_rng(0)
    for angle in rng.uniform(0, 2 * np.pi, 200):  # no feasible point of the boundary is lower
        z = np.sqrt(2.0) * np.array([np.cos(angle), np.sin(angle)])
        if cons(z)[1] >= 0:
            assert fg(z)[0] >= fg(x)[0] - 1e-9


def test_direct_loop_asked_for_without_the_routine_says_what_is_missing(monkeypatch):
    monkeypatch.setattr(slsqp_loop, "_slsqp", None)  # as on a scipy < 1.16
    with pytest.raises(ValueError, match=r"direct=True needs SLSQP's C routine \(scipy >= 1.16"):
        _run(direct=True)
    x, _ = _run(direct=None)  # the default falls back to minimize's loop
    np.testing.assert_array_equal(x, _run(direct=False)[0])


def test_stop_iteration_ends_both_loops_at_the_same_iterate():
    x_ref, seen_ref = _run(direct=False, stop_after=2)
    x, seen = _run(direct=True, stop_after=2)
    assert len(seen) == len(seen_ref) == 2
    np.testing.assert_array_equal(x, x_ref)
    np.testing.assert_array_equal(x, seen[-1])  # the run ended at the iterate the callback stopped


def test_beam_polish_returns_the_same_point_through_either_loop(beam_model, monkeypatch):  # noqa: F811
    prob, _, _ = beam_model
    x = solve_fast(prob, beam_rounds=0, constrained="socp").x  # the point step 6 polishes
    direct = beam_polish(prob, x)
    monkeypatch.setattr(slsqp_loop, "_slsqp", None)  # as on a scipy without the routine
    ref = beam_polish(prob, x)
    assert (direct is None) == (ref is None)
    if ref is not None:
        np.testing.assert_array_equal(direct[0].w, ref[0].w)
        np.testing.assert_array_equal(direct[0].r, ref[0].r)
        assert direct[1] == ref[1]
