"""The one resumable executor (aisac_teach.reproduce.cells): a failed cell, or a worker that dies, costs that cell only.

A rate map and a figure run are computed with one cell that raises or kills its worker
process (``os._exit``); every other cell must be on disk afterwards and a rerun must
compute exactly the missing cell.  Workers are forked, so they see the environment and
the registries of the test process; each call is logged to a file (one line per cell).
"""

import math
import os

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach import beamforming as bf
from aisac_teach.beamforming.fast import solve_fast
from aisac_teach.reproduce import cells
from aisac_teach.reproduce import experiments as E
from aisac_teach.reproduce import ratemap as rm


def small_scenario(grid_n=4):
    cell = 50.0
    p = at.SystemParams.paper(area_m=cell * grid_n, grid_n=grid_n, N=6, q_start=(25.0, 75.0),
                              q_end=(cell * grid_n - 25.0, 75.0), sensing_locations=((75.0, 75.0),))
    return at.Scenario(p, at.drop_ues(p, 0))


def _log_call(tag):
    with open(os.environ["AISAC_TEST_CALL_LOG"], "a") as f:  # one short append per call: safe across processes
        f.write(f"{tag}\n")


def _fail_here():
    """Fail once: the first caller that renames the marker file fails (raises, or kills its process)."""
    marker = os.environ.get("AISAC_TEST_FAIL_MARKER")
    if not marker:
        return
    try:
        os.rename(marker, marker + ".used")
    except FileNotFoundError:
        return
    if os.environ["AISAC_TEST_FAIL_HOW"] == "exit":
        os._exit(3)
    raise RuntimeError("the solver blew up")


def killing_backend(scenario, q, psi, method):
    """A synthetic rate backend (module level: picklable) that fails at cell centre (125, 75)."""
    x, y = float(q[0]), float(q[1])
    if (x, y) == (125.0, 75.0):
        _fail_here()
    _log_call(f"{x:g},{y:g}")
    return 1.0 + x / 1000 + y / 2000 + 0.25 * psi


def killing_method(prob, *, rng, **options):
    """The fast method, registered under another name, that fails at the first psi = 1 slot."""
    if prob.psi == 1:
        _fail_here()
    _log_call(f"psi={prob.psi}")
    return solve_fast(prob, rng=rng, **options)


@pytest.fixture
def failing(tmp_path, monkeypatch):
    """Arm one failure; returns (arm(how), calls()) where calls() reads and clears the call log."""
    log = tmp_path / "calls.log"
    marker = tmp_path / "fail.marker"
    monkeypatch.setenv("AISAC_TEST_CALL_LOG", str(log))
    monkeypatch.setenv("AISAC_TEST_FAIL_MARKER", str(marker))

    def arm(how):
        monkeypatch.setenv("AISAC_TEST_FAIL_HOW", how)
        marker.write_text("fail once")

    def calls():
        lines = log.read_text().split() if log.exists() else []
        log.unlink(missing_ok=True)
        return lines

    return arm, calls


def _done(path):
    with np.load(path) as data:
        return np.array(data["done"])


@pytest.mark.parametrize("how, match", [("raise", "the solver blew up"), ("exit", "worker process died")])
def test_a_rate_map_keeps_every_other_cell_and_a_rerun_computes_only_the_failed_one(tmp_path, failing, how, match):
    arm, calls = failing
    sc = small_scenario()
    n = sc.params.grid_n
    expected = rm.rate_map(sc, 0, cache_dir=None, jobs=1, progress=False, backend=killing_backend)
    calls()
    arm(how)
    with pytest.raises(RuntimeError, match=match) as info:
        rm.rate_map(sc, 0, cache_dir=tmp_path, jobs=2, progress=False, backend=killing_backend, flush_s=3600.0)
    assert any("1 of 16 cells failed" in note for note in info.value.__notes__)
    assert len(calls()) == n * n - 1  # the other cells all ran, also those queued after the failure
    done = _done(rm.rate_map_path(sc, 0, "fast", tmp_path, killing_backend))
    failed_cell = (2, 1)  # centre (125, 75)
    assert not done[failed_cell] and done.sum() == n * n - 1
    again = rm.rate_map(sc, 0, cache_dir=tmp_path, jobs=2, progress=False, backend=killing_backend)
    assert calls() == ["125,75"]  # only the missing cell
    assert np.array_equal(again, expected)


@pytest.mark.parametrize("how, match", [("raise", "the solver blew up"), ("exit", "worker process died")])
def test_a_figure_run_keeps_every_other_cell_and_a_rerun_computes_only_the_failed_one(tmp_path, failing,
                                                                                       monkeypatch, how, match):
    arm, calls = failing
    monkeypatch.setitem(bf.METHODS, "killing", killing_method)
    s = E.Settings.tiny(method="killing")
    with E.Executor(jobs=1, cache_dir=None, progress=False) as ex:
        expected = E.figure_data("fig5", s, ex)
    calls()
    arm(how)
    with E.Executor(jobs=2, cache_dir=tmp_path, progress=False, flush_s=3600.0) as ex:
        with pytest.raises(RuntimeError, match=match):
            E.run_figure("fig5", s, ex)
    n = s.grid_n
    log = calls()
    assert log.count("psi=0") == n * n and log.count("psi=1") == n * n - 1
    sc = E.scenario_for(s, s.ue_seed, T=1)  # rate maps do not depend on N
    assert _done(rm.rate_map_path(sc, 0, "killing", tmp_path)).all()
    done1 = _done(rm.rate_map_path(sc, 1, "killing", tmp_path))
    assert done1.sum() == n * n - 1
    with E.Executor(jobs=2, cache_dir=tmp_path, progress=False) as ex:
        data = E.run_figure("fig5", s, ex)
    assert calls() == ["psi=1"]  # only the missing cell
    np.testing.assert_array_equal(np.array(data["maps"]["1"], float), np.array(expected["maps"]["1"], float))
    assert np.isfinite(np.array(data["maps"]["1"], float)).any()
    assert [t["cells"] for t in data["trajectories"]] == [t["cells"] for t in expected["trajectories"]]


def test_ctrl_c_stops_at_once_and_keeps_what_finished(tmp_path):
    shape = (3, 3)
    m = cells.CellMap(shape, '{"k": 1}', tmp_path / "m.npz")
    seen = []

    def compute(ix, iy):
        if len(seen) == 4:
            raise KeyboardInterrupt
        seen.append((ix, iy))
        return [ix + 10 * iy]

    with pytest.raises(KeyboardInterrupt):
        cells.fill_cells([m], compute, progress=False, flush_s=3600.0)
    again = cells.CellMap(shape, '{"k": 1}', tmp_path / "m.npz")
    assert again.done.sum() == 4 and len(seen) == 4
    assert [again.values[c] for c in seen] == [ix + 10 * iy for ix, iy in seen]
    # a map for other inputs does not read that file
    with pytest.warns(RuntimeWarning, match="other inputs"):
        other = cells.CellMap(shape, '{"k": 2}', tmp_path / "m.npz")
    assert not other.done.any() and np.isnan(other.values).all()


def test_several_maps_fill_together_and_a_cell_missing_from_one_is_recomputed(tmp_path):
    shape = (2, 3)
    a = cells.CellMap(shape, "a", tmp_path / "a.npz")
    b = cells.CellMap(shape, "b", None)  # in memory only
    b.record((1, 2), -math.inf)
    computed = []

    def compute(ix, iy):
        computed.append((ix, iy))
        return [float(ix), float(iy)]

    cells.fill_cells([a, b], compute, progress=False)
    assert len(computed) == 6  # a lacked every cell
    assert a.values.tolist() == [[0.0] * 3, [1.0] * 3] and b.values[1, 2] == 2.0
    computed.clear()
    cells.fill_cells([cells.CellMap(shape, "a", tmp_path / "a.npz"), b], compute, progress=False)
    assert computed == []
