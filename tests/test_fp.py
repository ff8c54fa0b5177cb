import numpy as np
import pytest

from aisac_teach.beamforming import fp


def test_ldt_equals_original_at_optimal_delta_and_lies_below_elsewhere():
    rng = np.random.default_rng(0)
    A, B, t = rng.uniform(0.1, 10, 5), rng.uniform(0.1, 3, 5), rng.uniform(0.2, 1, 5)
    f = fp.log_ratio_objective(A, B, t)
    d_star = fp.ldt_optimal_delta(A, B)
    assert fp.ldt_objective(A, B, d_star, t) == pytest.approx(f, rel=1e-12)
    for _ in range(50):
        d = d_star * rng.uniform(0.1, 3, 5)
        assert fp.ldt_objective(A, B, d, t) <= f + 1e-12


def test_qt_equals_ratio_sum_at_optimal_eps_and_lies_below_elsewhere():
    rng = np.random.default_rng(1)
    C, D = rng.uniform(0.1, 5, 4), rng.uniform(0.5, 4, 4)
    e_star = fp.qt_optimal_eps(C, D)
    assert fp.qt_objective(C, D, e_star) == pytest.approx(np.sum(C / D), rel=1e-12)
    for _ in range(50):
        assert fp.qt_objective(C, D, e_star * rng.uniform(0, 2, 4)) <= np.sum(C / D) + 1e-12


def test_p5_objective_equals_p3_at_closed_form_auxiliaries():
    """P3 -> P4 -> P5 (eqs. (13)-(17)): at delta*, eps* the transformed objective is the original."""
    rng = np.random.default_rng(2)
    A, B, t = rng.uniform(1, 100, 6), rng.uniform(1, 10, 6), np.full(6, 0.5)
    d = fp.ldt_optimal_delta(A, B)
    eps = fp.qt_optimal_eps(t * (1 + d) * A, A + B)
    assert fp.ldt_qt_objective(A, B, d, eps, t) == pytest.approx(fp.log_ratio_objective(A, B, t), rel=1e-12)
