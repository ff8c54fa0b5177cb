"""Experiments of Section IV on tiny settings: settings, grid mapping, rate-map reuse, resume, dask == local."""

import math
import os

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.reproduce import experiments as E
from aisac_teach.reproduce.ratemap import beamforming_rate

CALLS = {"n": 0, "limit": math.inf}


def flaky_rate(scenario, q, psi, method="fast"):
    """Alg. 4 that 'gets killed' after CALLS['limit'] cells (module level: picklable)."""
    CALLS["n"] += 1
    if CALLS["n"] > CALLS["limit"]:
        raise KeyboardInterrupt("simulated kill")
    return beamforming_rate(scenario, q, psi, method)


def test_settings_presets_are_consistent():
    full, quick = E.Settings.full(), E.Settings.quick()
    assert (full.grid_n, full.Q, full.T) == (20, 12, 20)
    assert full.grid_T == 50 and 20 in full.grid_numbers and 12 in full.antennas
    assert quick.grid_n < full.grid_n and quick.drops == 1
    assert E.Settings.full(drops=3).seeds() == [full.ue_seed, full.ue_seed + 1, full.ue_seed + 2]


@pytest.mark.parametrize("g", [5, 10, 20, 25])
def test_grid_params_keep_uav_on_centres_and_one_cell_per_slot(g):
    p = E.grid_params(at.SystemParams.paper(), g)
    cell = p.area_m / g
    assert p.vmax_mps * p.tau_s == pytest.approx(cell * math.sqrt(2))
    for q in (p.q_start, p.q_end):
        assert np.allclose((np.asarray(q) / cell) % 1.0, 0.5)
    moves = at.grid_moves(p)
    assert len(moves) == 9  # hover + 8 neighbours, diagonals included
    if g == 20:  # the paper's grid is unchanged
        assert p == at.SystemParams.paper()


def test_summarise_mean_and_interval():
    s = E.summarise([1.0, 2.0, 3.0, float("nan")])
    assert s["n"] == 3 and s["mean"] == pytest.approx(2.0)
    assert s["lo"] < 2.0 < s["hi"]
    assert E.summarise([float("nan")])["n"] == 0
    one = E.summarise([4.0])
    assert one["lo"] == one["hi"] == 4.0


def test_fig7_tiny_shares_maps_and_dp_bounds(tmp_path):
    s = E.Settings.tiny()
    with E.Executor(jobs=1, cache_dir=tmp_path, progress=False) as ex:
        d7 = E.run_figure("fig7", s, ex)
        d6 = E.run_figure("fig6a", s, ex)  # same maps: no new rate-map file
    files = list((tmp_path / "ratemaps").glob("*.npz"))
    assert len(files) == 2  # psi = 0 and psi = 1, shared by every scheme, policy and period
    m = {(r["x"], r["scheme"]): r["mean"] for r in d7["rows"]}
    for pol in (1, 2, 3, 4):
        for s_ in ("optt1", "optt2", "fixst"):
            assert m[(pol, "dp")] >= m[(pol, s_)] - 1e-9
    # policy 1 is psi = 0 everywhere and policy 4 psi = 1: they match Fig. 6a at the same T
    m6 = {(r["x"], r["scheme"], r["schedule"]): r["mean"] for r in d6["rows"]}
    assert m[(1, "dp")] == pytest.approx(m6[(s.T, "dp", "psi=0")])
    assert m[(4, "dp")] == pytest.approx(m6[(s.T, "dp", "psi=1")])
    assert E.load_cached_figure("fig7", s, tmp_path)["rows"][0]["mean"] == pytest.approx(d7["rows"][0]["mean"])
    assert E.load_cached_figure("fig7", E.Settings.quick(), tmp_path) is None


def test_interrupted_rate_map_resumes(tmp_path):
    sc = E.scenario_for(E.Settings.tiny(), 0)
    CALLS.update(n=0, limit=5)
    # closed by ``with``: an open Executor keeps the whole process at one BLAS thread
    with E.Executor(jobs=1, cache_dir=tmp_path, progress=False, flush_s=0.0) as ex:
        with pytest.raises(KeyboardInterrupt):
            ex.rate_map(sc, 0, backend=flaky_rate)
        CALLS.update(n=0, limit=math.inf)
        resumed = ex.rate_map(sc, 0, backend=flaky_rate)
    n = sc.params.grid_n
    assert CALLS["n"] == n * n - 5  # the five finished cells were not recomputed
    with E.Executor(jobs=1, cache_dir=None, progress=False) as ex:
        fresh = ex.rate_map(sc, 0)
    np.testing.assert_array_equal(resumed, fresh)


def test_dask_cluster_gives_the_local_numbers(tmp_path):
    distributed = pytest.importorskip("distributed")
    s = E.Settings.tiny(grid_n=3, T=4, periods=(4,))
    with E.Executor(jobs=1, cache_dir=tmp_path / "local", progress=False) as ex:
        local = E.figure_data("fig6a", s, ex)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with E.Executor(scheduler=client, cache_dir=tmp_path / "dask", progress=False) as ex:
            remote = E.figure_data("fig6a", s, ex)
    assert [r["mean"] for r in remote["rows"]] == [r["mean"] for r in local["rows"]]
    # the dask run wrote the same cache files a local run reads
    names = sorted(p.name for p in (tmp_path / "dask" / "ratemaps").glob("*.npz"))
    assert names == sorted(p.name for p in (tmp_path / "local" / "ratemaps").glob("*.npz"))


def test_paired_optimised_and_equal_power_maps_match_separate_runs(tmp_path):
    sc = E.scenario_for(E.Settings.tiny(grid_n=2), 0)
    for jobs in (1, 2):
        with E.Executor(jobs=jobs, cache_dir=tmp_path / str(jobs), progress=False) as ex:
            opt, eq = ex.optimised_and_equal_power(sc, 1)
            # the files are those rate_map reads: no recomputation, same values
            np.testing.assert_array_equal(ex.rate_map(sc, 1), opt)
            np.testing.assert_array_equal(ex.rate_map(sc, 1, backend=E.equal_power_rate), eq)
    with E.Executor(jobs=1, cache_dir=None, progress=False) as ex:
        np.testing.assert_array_equal(ex.rate_map(sc, 1, backend=E.equal_power_rate), eq)
        np.testing.assert_array_equal(ex.rate_map(sc, 1), opt)


def _power(x, y):
    return x**y, os.getpid()


def test_executor_map_keeps_order_on_processes_and_dask():
    args = [(2, 3), (3, 2), (5, 1)]
    with E.Executor(jobs=1, progress=False) as ex:
        here = ex.map(_power, args)
    with E.Executor(jobs=2, progress=False) as ex:
        procs = ex.map(_power, args)
    assert [v for v, _ in here] == [v for v, _ in procs] == [8, 9, 5]
    assert {pid for _, pid in here} == {os.getpid()}
    assert os.getpid() not in {pid for _, pid in procs}  # the calls ran in worker processes
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with E.Executor(scheduler=client, progress=False) as ex:
            assert [v for v, _ in ex.map(_power, args)] == [8, 9, 5]


def test_fig4_on_two_workers_is_cached_and_monotone(tmp_path):
    # (Alg. 4's SDP path amplifies last-bit differences between a first and a re-used cvxpy
    # compilation, so runs in different processes are compared through the cache, not bit by bit.)
    s = E.Settings.tiny(grid_n=3, fig4_outer_iter=2)
    with E.Executor(jobs=2, cache_dir=tmp_path, progress=False) as ex:
        two = E.figure_data("fig4", s, ex)
    assert len(two["slots"]) == 2 and [sl["cell"] for sl in two["slots"]] == [[0, 1], [1, 1]]
    for sl in two["slots"]:
        h = np.array(sl["history"])
        assert np.all(np.diff(h) >= -1e-9 * np.abs(h[:-1]))  # Alg. 4 accepts only steps that do not lose
    with E.Executor(jobs=1, cache_dir=tmp_path, progress=False) as ex:
        assert E.figure_data("fig4", s, ex)["slots"] == two["slots"]  # read back, not recomputed
