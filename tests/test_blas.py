"""Slot optimisations run one BLAS thread whatever the caller set, so their beams do not depend on the machine."""

import numpy as np
import pytest

threadpoolctl = pytest.importorskip("threadpoolctl")

import aisac_teach as at
import aisac_teach.beamforming as bf
import aisac_teach.beamforming.baselines as baselines
import aisac_teach.beamforming.dual as dual
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.beamforming.polish import beam_polish

from test_powers import slot


def _blas_threads():
    return [lib["num_threads"] for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"]


def _recording(fn, seen):
    def wrapper(*args, **kwargs):
        seen.append(_blas_threads())
        return fn(*args, **kwargs)

    return wrapper


def _run_under_two_threads(call):
    """``call()`` with the caller's BLAS limit at two threads; the limits seen before and after."""
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        out = call()
        after = _blas_threads()
    return out, before, after


def test_fast_runs_one_blas_thread_and_restores_the_callers_limit(monkeypatch):
    seen = []
    monkeypatch.setattr(dual, "search_dual", _recording(dual.search_dual, seen))
    _, _, prob = slot(psi=0)
    _, before, after = _run_under_two_threads(lambda: solve_fast(prob))
    assert seen and all(n == 1 for n in seen[0])
    assert after == before


@pytest.mark.parametrize("entry", ["optimize_beamforming", "baseline_beamforming"])
def test_the_public_entries_run_one_blas_thread(monkeypatch, entry):
    seen = []
    module = bf if entry == "optimize_beamforming" else baselines
    monkeypatch.setattr(module, "channels", _recording(module.channels, seen))
    sc, q, _ = slot(psi=0)
    if entry == "optimize_beamforming":
        call = lambda: at.optimize_beamforming(sc, q, 0, "fast")  # noqa: E731
    else:
        call = lambda: at.baseline_beamforming(sc, q, 0, "equal_split")  # noqa: E731
    _, before, after = _run_under_two_threads(call)
    assert seen and all(n == 1 for n in seen[0])
    assert after == before


def test_the_beam_polish_ends_at_the_same_point_whatever_the_callers_blas_threads():
    """The slot where two threads and one once differed: the polish ended without a gain with two
    (None) and at 35.35 nats with one, from the same start; now both are one thread's result."""
    _, _, prob = slot(sensing_model="paper", ul_qos="echo")
    x = solve_fast(prob, beam_rounds=0).x
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        one = beam_polish(prob, x, patience=10**9)
    two, _, _ = _run_under_two_threads(lambda: beam_polish(prob, x, patience=10**9))
    assert (one is None) == (two is None)
    if one is not None:
        assert one[1] == two[1]
        np.testing.assert_array_equal(one[0].w, two[0].w)
        np.testing.assert_array_equal(one[0].r, two[0].r)
