"""Rate functions and the on-disk rate map: cache keys, atomic writes, resume, parallel runs.

A fake backend stands in for Alg. 4, so nothing here runs the beamforming
optimiser; ``beamforming_rate`` itself is checked against a fake
``aisac_teach.beamforming`` module with the agreed signature.
"""

import math
import os
import sys
import types

import numpy as np
import pytest

import aisac_teach as at
import aisac_teach.reproduce.cells as cells
import aisac_teach.reproduce.ratemap as rm

CELL_M = 50.0


def small_scenario(grid_n=5, **changes):
    p = at.SystemParams.paper(
        area_m=CELL_M * grid_n,
        grid_n=grid_n,
        N=6,
        q_start=(25.0, 125.0),
        q_end=(CELL_M * grid_n - 25.0, 125.0),
        sensing_locations=((75.0, 75.0),),
        **changes,
    )
    return at.Scenario(p, at.drop_ues(p, 0))


def fake_backend(scenario, q, psi, method):
    """Deterministic synthetic 'Alg. 4': a smooth map with infeasible holes (module level: picklable)."""
    x, y = float(q[0]), float(q[1])
    if os.environ.get("AISAC_TEST_FAIL_AT") == f"{x:g},{y:g}":
        raise RuntimeError(f"solver failed at {x:g},{y:g}")
    if (x + 2 * y) % 350 == 75:
        return -math.inf
    return 1.0 + x / 1000 + y / 2000 + 0.25 * psi + 0.01 * scenario.params.pmax_dbm


def expected_map(sc, psi):
    n = sc.params.grid_n
    return np.array([[fake_backend(sc, sc.position_of(ix, iy), psi, "fast") for iy in range(n)] for ix in range(n)])


class Counting:
    """A backend that counts its calls and can stop the run after some of them."""

    def __init__(self, stop_after=None, exc=KeyboardInterrupt):
        self.calls, self.stop_after, self.exc = [], stop_after, exc

    def __call__(self, scenario, q, psi, method):
        if self.stop_after is not None and len(self.calls) >= self.stop_after:
            raise self.exc("interrupted")
        self.calls.append(tuple(np.round(q, 6)))
        return fake_backend(scenario, q, psi, method)


def run(sc, psi, tmp_path, backend, **kw):
    """rate_map with the counting backend, keyed as the module-level fake (so runs share a cache)."""
    kw = {"jobs": 1, "progress": False, "flush_s": 0.0} | kw
    return rm.rate_map(sc, psi, cache_dir=tmp_path, backend=_Keyed(backend), **kw)


class _Keyed:
    """Wraps a backend but reports the fake's qualified name, so the cache key stays the same."""

    __module__ = fake_backend.__module__
    __qualname__ = fake_backend.__qualname__

    def __init__(self, inner):
        self.inner = inner

    def __call__(self, *args):
        return self.inner(*args)


# ----------------------------------------------------------------------------
# the map and its cache
# ----------------------------------------------------------------------------
def test_rate_map_holds_the_backend_values_with_minus_inf_holes(tmp_path):
    sc = small_scenario()
    m = run(sc, 1, tmp_path, Counting())
    assert m.shape == (5, 5)
    assert np.array_equal(m, expected_map(sc, 1))
    assert np.isneginf(m).any() and np.isfinite(m).any()


def test_second_run_is_served_from_the_cache(tmp_path):
    sc = small_scenario()
    first, second = Counting(), Counting()
    a = run(sc, 0, tmp_path, first)
    b = run(sc, 0, tmp_path, second)
    assert len(first.calls) == 25 and second.calls == []
    assert np.array_equal(a, b)
    expected = rm.rate_map_path(sc, 0, "fast", tmp_path, fake_backend)
    assert list((tmp_path / "ratemaps").iterdir()) == [expected]


@pytest.mark.parametrize(
    "change",
    [
        lambda sc: (small_scenario(pmax_dbm=36.0), 0, "fast"),
        lambda sc: (small_scenario(altitude_m=150.0), 0, "fast"),
        lambda sc: (small_scenario(ul_qos="echo"), 0, "fast"),
        lambda sc: (at.Scenario(sc.params, sc.ue_positions + 1.0), 0, "fast"),
        lambda sc: (at.Scenario(sc.params, sc.ue_positions, [[80.0, 75.0]]), 0, "fast"),
        lambda sc: (sc, 1, "fast"),
        lambda sc: (sc, 0, "paper"),
    ],
    ids=["pmax", "altitude", "ul_qos", "ue_positions", "sensing_positions", "psi", "method"],
)
def test_a_changed_input_misses_the_cache(tmp_path, change):
    sc = small_scenario()
    run(sc, 0, tmp_path, Counting())
    sc2, psi2, method2 = change(sc)
    again = Counting()
    run(sc2, psi2, tmp_path, again, method=method2)
    assert len(again.calls) == 25
    assert rm.rate_map_key(sc2, psi2, method2) != rm.rate_map_key(sc, 0, "fast")


def test_cache_key_covers_version_and_backend_and_is_stable(monkeypatch):
    sc = small_scenario()
    key = rm.rate_map_key(sc, 1)
    assert len(key) == 64 and key == rm.rate_map_key(small_scenario(), 1)  # same inputs, same key
    assert rm.rate_map_key(sc, 1, backend=fake_backend) != key
    monkeypatch.setattr(at, "__version__", "9.9.9")
    assert rm.rate_map_key(sc, 1) != key


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    sc = small_scenario()
    path = rm.rate_map_path(sc, 0, "fast", tmp_path, fake_backend)

    def crash(f, arrays):  # the process dies half way through writing the file
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(cells, "_write_npz", crash)
    with pytest.raises(OSError, match="disk full"):
        run(sc, 0, tmp_path, Counting())
    assert not path.exists()
    assert list(path.parent.iterdir()) == []  # no temporary file left behind either

    monkeypatch.undo()
    good = run(sc, 0, tmp_path, Counting())
    before = path.read_bytes()
    monkeypatch.setattr(cells, "_write_npz", crash)
    with pytest.raises(OSError):
        cells.atomic_write(path, lambda f: cells._write_npz(f, {"rates": np.zeros((5, 5))}))
    assert path.read_bytes() == before  # the old complete file is untouched
    assert [p.name for p in path.parent.iterdir()] == [path.name]
    monkeypatch.undo()
    assert np.array_equal(run(sc, 0, tmp_path, Counting()), good)


def test_a_torn_or_foreign_cache_file_is_recomputed_not_trusted(tmp_path):
    sc = small_scenario()
    path = rm.rate_map_path(sc, 0, "fast", tmp_path, fake_backend)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a zip file")
    counter = Counting()
    with pytest.warns(RuntimeWarning, match="unreadable"):
        m = run(sc, 0, tmp_path, counter)
    assert len(counter.calls) == 25 and np.array_equal(m, expected_map(sc, 0))
    other = rm.rate_map_path(sc, 1, "fast", tmp_path, fake_backend)
    os.replace(path, other)  # a file whose stored key is for psi = 0
    with pytest.warns(RuntimeWarning, match="other inputs"):
        run(sc, 1, tmp_path, Counting())


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupted_run_resumes_computing_only_the_missing_cells(tmp_path, exc):
    sc = small_scenario()
    path = rm.rate_map_path(sc, 1, "fast", tmp_path, fake_backend)
    with pytest.raises(exc):
        run(sc, 1, tmp_path, Counting(stop_after=9, exc=exc))
    with np.load(path) as data:
        assert int(data["done"].sum()) == 9  # finished cells were flushed before dying
    resumed = Counting()
    m = run(sc, 1, tmp_path, resumed)
    assert len(resumed.calls) == 25 - 9
    assert np.array_equal(m, expected_map(sc, 1))


def test_periodic_flush_keeps_unflushed_work_on_exit(tmp_path):
    sc = small_scenario()
    path = rm.rate_map_path(sc, 0, "fast", tmp_path, fake_backend)
    with pytest.raises(KeyboardInterrupt):
        run(sc, 0, tmp_path, Counting(stop_after=5), flush_s=3600.0)  # no periodic flush: only the final one
    with np.load(path) as data:
        assert int(data["done"].sum()) == 5


def test_parallel_run_equals_serial_and_resumes_after_a_worker_failure(tmp_path, monkeypatch):
    sc = small_scenario()
    serial = rm.rate_map(sc, 0, cache_dir=None, jobs=1, progress=False, backend=fake_backend)
    monkeypatch.setenv("AISAC_TEST_FAIL_AT", "225,225")  # the last cell fails in a worker
    with pytest.raises(RuntimeError, match="solver failed"):
        rm.rate_map(sc, 0, cache_dir=tmp_path, jobs=2, progress=False, backend=fake_backend, flush_s=0.0)
    path = rm.rate_map_path(sc, 0, "fast", tmp_path, fake_backend)
    with np.load(path) as data:
        done = data["done"]
        assert 0 < done.sum() < 25 and not done[4, 4]
    monkeypatch.delenv("AISAC_TEST_FAIL_AT")
    parallel = rm.rate_map(sc, 0, cache_dir=tmp_path, jobs=2, progress=False, backend=fake_backend)
    assert np.array_equal(parallel, serial)


def test_no_cache_dir_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("AISAC_TEST_CACHE_PROBE", "1")
    monkeypatch.setattr(cells, "atomic_write", lambda *a: pytest.fail("wrote a cache file"))
    rm.rate_map(small_scenario(), 0, cache_dir=None, jobs=1, progress=False, backend=fake_backend)


def test_default_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("AISAC_TEACH_CACHE", str(tmp_path / "c"))
    assert rm.default_cache_dir() == tmp_path / "c"
    assert rm.rate_map_path(small_scenario(), 0).parent == tmp_path / "c" / "ratemaps"


def test_progress_bar_counts_cached_and_new_cells(tmp_path, monkeypatch):
    bars = []

    class FakeTqdm:
        def __init__(self, total, initial, **kw):
            self.total, self.n = total, initial
            bars.append(self)

        def update(self, k=1):
            self.n += k

        def close(self):
            self.closed = True

    fake = types.ModuleType("tqdm.auto")
    fake.tqdm = FakeTqdm
    monkeypatch.setitem(sys.modules, "tqdm", types.ModuleType("tqdm"))
    monkeypatch.setitem(sys.modules, "tqdm.auto", fake)
    sc = small_scenario()
    with pytest.raises(KeyboardInterrupt):
        run(sc, 0, tmp_path, Counting(stop_after=10), progress=True)
    run(sc, 0, tmp_path, Counting(), progress=True)
    run(sc, 0, tmp_path, Counting(), progress=False)
    assert [(b.total, b.n) for b in bars] == [(25, 10), (25, 25)]
    assert all(b.closed for b in bars)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"psi": 2}, "psi must be 0 or 1"),
        ({"method": "slow"}, r"method must be one of \('paper', 'fast'"),
        ({"jobs": 0}, "jobs must be None"),
        ({"flush_s": -1}, "flush_s must be"),
        ({"jobs": 2, "backend": lambda scenario, q, psi, method: 1.0}, "backend must be picklable"),
    ],
)
def test_rate_map_rejects_bad_input(kwargs, match):
    args = {"psi": 0, "backend": fake_backend} | kwargs
    psi = args.pop("psi")
    with pytest.raises(ValueError, match=match):
        rm.rate_map(small_scenario(), psi, cache_dir=None, progress=False, **args)


# ----------------------------------------------------------------------------
# rate functions
# ----------------------------------------------------------------------------
def test_beamforming_rates_cache_by_cell_and_psi():
    sc = small_scenario()
    counter = Counting()
    r = at.BeamformingRates(sc, backend=counter)
    values = [r(1, 2, 0), r(1, 2, 0), r(1, 2, 1), r(3, 0, 1), r(1, 2, 1)]
    assert r.evaluations == len(counter.calls) == 3
    assert values[0] == values[1] == fake_backend(sc, sc.position_of(1, 2), 0, "fast")
    with pytest.raises(ValueError, match="finite throughput or -inf"):
        at.BeamformingRates(sc, backend=lambda *a: math.nan)(0, 0, 0)
    with pytest.raises(ValueError, match="method must be one of"):
        at.BeamformingRates(sc, method="exact")


def test_map_rates_read_maps_and_name_a_missing_psi():
    m = np.arange(25.0).reshape(5, 5)
    r = at.rates_from_maps({0: m})
    assert r(2, 3, 0) == 13.0 and r.evaluations == 0
    with pytest.raises(ValueError, match=r"no rate map for psi=1"):
        r(2, 3, 1)
    with pytest.raises(ValueError, match="square"):
        at.rates_from_maps({0: np.ones((2, 3))})
    with pytest.raises(ValueError, match="NaN"):
        at.rates_from_maps({1: np.full((2, 2), np.nan)})


def test_beamforming_rate_uses_the_agreed_optimizer_contract(monkeypatch):
    seen = []

    def optimize_beamforming(scenario, q, psi, method="fast", allow_infeasible=False):
        seen.append((tuple(q), psi, method, allow_infeasible))
        ok = not (q[0] == 175 and q[1] == 25)  # one infeasible cell
        return types.SimpleNamespace(feasible=ok, metrics=types.SimpleNamespace(throughput=7.5 if ok else 0.1))

    fake = types.ModuleType("aisac_teach.beamforming")
    fake.optimize_beamforming = optimize_beamforming
    monkeypatch.setitem(sys.modules, "aisac_teach.beamforming", fake)
    sc = small_scenario()
    assert rm.beamforming_rate(sc, (75.0, 25.0), 1, "paper") == 7.5
    assert rm.beamforming_rate(sc, (175.0, 25.0), 0) == -math.inf
    assert seen == [((75.0, 25.0), 1, "paper", True), ((175.0, 25.0), 0, "fast", True)]
    tr = at.plan_trajectory(sc, 0, "optt2")  # rates=None: Alg. 4 through this contract, lazily
    assert tr.evaluations == len(seen) - 2 > 0
    assert [3, 0] not in tr.cells.tolist()
