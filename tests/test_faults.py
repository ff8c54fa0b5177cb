"""Every bad input and fault of book/faults.md: what it gets, as one clear line.

Each row of the page's table has an id (first column); every id is a case below and
every case is a row (``test_the_page_lists_exactly_these_faults``).  API rows: the call
raises the exception type with the message fragment, on one line.  CLI rows: ``main``
returns 2 and prints one line ``aisac-teach: error: ...`` naming the option.  Cache rows:
a damaged entry is reported (one warning naming the file) and recomputed, never used.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import socket
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach.beamforming import baseline_beamforming
from aisac_teach.reproduce import cells, cli
from aisac_teach.reproduce import experiments as E
from aisac_teach.reproduce import ratemap as rm
from aisac_teach.trajectory.rates import beamforming_rate

PAGE = Path(__file__).resolve().parents[1] / "book" / "faults.md"


def small_params(**changes):
    """A 4 x 4 grid of 50 m cells, K = 2, Q = 4, one sensing location, N = 4 slots."""
    base = dict(K=2, Q=4, N=4, area_m=200.0, grid_n=4, q_start=(25.0, 75.0), q_end=(175.0, 75.0),
                sensing_locations=((75.0, 125.0),))
    return at.SystemParams.paper(**{**base, **changes})


def small_scenario():
    p = small_params()
    return at.Scenario(p, [(40.0, 60.0), (150.0, 170.0)])


def some_beams(sc):
    p = sc.params
    eye = np.broadcast_to(np.eye(p.Q), (p.K, p.Q, p.Q))
    return at.Beams(W=eye * p.pmax_w / (2 * p.K * p.Q), V=eye / p.Q,
                    R=np.broadcast_to(np.eye(p.Q), (p.J, p.Q, p.Q)) * p.pmax_w / (2 * p.J * p.Q),
                    U=np.broadcast_to(np.eye(p.Q), (p.J, p.Q, p.Q)) / p.Q)


def overflowing_beams(sc):
    """Finite beams so large that the SINRs overflow (inf / inf = NaN)."""
    p = sc.params
    big = np.broadcast_to(np.eye(p.Q) * 1e308, (p.K, p.Q, p.Q))
    return at.Beams(W=big, V=big, R=np.broadcast_to(np.eye(p.Q) * 1e308, (p.J, p.Q, p.Q)),
                    U=np.broadcast_to(np.eye(p.Q), (p.J, p.Q, p.Q)))


def zero_sensing_combiners(sc):
    b = some_beams(sc)
    return at.Beams(W=b.W, V=b.V, R=b.R, U=np.zeros_like(b.U))


OUTSIDE = (-10.0, 75.0)
AREA = r"q must lie inside the area \[0, 200.0\] x \[0, 200.0\] m"

#: id -> (call, exception type, message fragment (regex))
API_FAULTS = {
    "noise-too-low": (lambda: at.SystemParams.paper(noise_dbm=-250.0), ValueError,
                      r"link budget beyond double precision: peak SNR .* = 207.0 dB must be <= 110 dB"),
    "noise-out-of-range": (lambda: at.SystemParams.paper(noise_dbm=-300.0), ValueError,
                           r"noise_dbm must be in \[-250.0, 50.0\]"),
    "noise-nan": (lambda: at.SystemParams.paper(noise_dbm=math.nan), ValueError, r"noise_dbm must be a finite real"),
    "power-too-high": (lambda: at.SystemParams.paper(pmax_dbm=90.0), ValueError, r"peak SNR .* = 120.0 dB"),
    "altitude-too-low": (lambda: at.SystemParams.paper(altitude_m=0.01), ValueError, r"peak SNR .* = 147.0 dB"),
    "altitude-zero": (lambda: at.SystemParams.paper(altitude_m=0.0), ValueError, r"altitude_m must be in \(0.0, inf\), got 0.0"),
    "rcs-too-large": (lambda: at.SystemParams.paper(rcs=1000.0), ValueError,
                      r"peak echo SNR pmax_dbm \+ 20 log10\(rcs / \(2 altitude_m\)\) - noise_dbm = 161.0 dB must be <= 145 dB"),
    "beta0-positive": (lambda: at.SystemParams.paper(beta0_db=3.0), ValueError, r"beta0_db must be in \[-200.0, 0.0\]"),
    "threshold-out-of-range": (lambda: at.SystemParams.paper(sinr_sens_min_db=150.0), ValueError,
                               r"sinr_sens_min_db must be in \[-100.0, 100.0\]"),
    "q-start-outside": (lambda: at.SystemParams.paper(q_start=(-1.0, 5.0)), ValueError,
                        r"q_start must lie inside the area"),
    "ue-outside": (lambda: at.Scenario(small_params(), [(40.0, 60.0), (250.0, 10.0)]), ValueError,
                   r"ue_positions must lie inside the area"),
    "q-outside-optimize": (lambda: at.optimize_beamforming(small_scenario(), OUTSIDE, 0), ValueError, AREA),
    "q-outside-channels": (lambda: at.channels(small_scenario(), (50.0, 1e4)), ValueError, r"q must lie inside"),
    "q-outside-evaluate": (lambda: at.evaluate(small_scenario(), OUTSIDE, some_beams(small_scenario()), 1),
                           ValueError, AREA),
    "q-outside-rate": (lambda: beamforming_rate(small_scenario(), OUTSIDE, 0), ValueError, AREA),
    "q-outside-baseline": (lambda: baseline_beamforming(small_scenario(), OUTSIDE, 0, "random"), ValueError, AREA),
    "q-nan": (lambda: at.optimize_beamforming(small_scenario(), (math.nan, 5.0), 0), ValueError,
              r"q must be an \(x, y\) pair of finite metres"),
    "q-shape": (lambda: at.channels(small_scenario(), (1.0, 2.0, 3.0)), ValueError, r"q must be an \(x, y\) pair"),
    "beams-none": (lambda: at.evaluate(small_scenario(), (50.0, 50.0), None, 0), TypeError,
                   r"beams must be a Beams .*got NoneType"),
    "beams-overflow": (lambda: at.evaluate(small_scenario(), (50.0, 50.0), overflowing_beams(small_scenario()), 1),
                       ValueError, r"not finite \(NaN or inf\)"),
    "beams-zero-combiner": (lambda: at.evaluate(small_scenario(), (50.0, 50.0), zero_sensing_combiners(small_scenario()), 1),
                            ValueError, r"evaluate: sinr_sens not finite \(NaN or inf\): beams with huge entries or all-zero"),
    "psi-bad": (lambda: at.optimize_beamforming(small_scenario(), (50.0, 50.0), 2), ValueError,
                r"psi must be 0 or 1, got 2"),
    "psi-beams": (lambda: at.optimize_beamforming(small_scenario(), (50.0, 50.0), some_beams(small_scenario())),
                  ValueError, r"psi must be 0 or 1, got a Beams$"),
    "method-bad": (lambda: at.optimize_beamforming(small_scenario(), (50.0, 50.0), 0, method="nope"), ValueError,
                   r"method must be one of \('paper', 'fast'"),
    "method-option-bad": (lambda: at.optimize_beamforming(small_scenario(), (50.0, 50.0), 0, method="fast", n_explor=8),
                          TypeError, r"method 'fast' has no option 'n_explor'; its options are: n_explore, n_local, "),
    "dp-huge-rates": (lambda: at.plan_trajectory(small_scenario(), 1, "dp", rates=lambda ix, iy, psi: 1e308),
                      ValueError, r"must be within \[-1e\+300, 1e\+300\] bit/s/Hz .* cannot overflow, got 1e\+308"),
    "dp-huge-maps": (lambda: at.plan_trajectory(small_scenario(), 0, "dp", rates={0: np.full((4, 4), 1e305)}),
                     ValueError, r"maps\[0\] must hold throughputs within"),
    "rate-nan": (lambda: at.plan_trajectory(small_scenario(), 0, "dp", rates=lambda ix, iy, psi: math.nan),
                 ValueError, r"must be a finite throughput or -inf"),
    "scheme-bad": (lambda: at.plan_trajectory(small_scenario(), 0, "astar", rates=lambda ix, iy, psi: 1.0),
                   ValueError, r"scheme must be one of"),
    "rate-map-jobs": (lambda: at.rate_map(small_scenario(), 0, jobs=0, cache_dir=None), ValueError,
                      r"jobs must be None \(all cores\) or an integer >= 1"),
}


@pytest.mark.parametrize("case", sorted(API_FAULTS))
def test_api_fault_is_one_clear_line(case):
    call, exc_type, fragment = API_FAULTS[case]
    with pytest.raises(exc_type, match=fragment) as info:
        call()
    assert "\n" not in str(info.value)


def test_dp_sums_of_the_largest_allowed_rates_stay_finite():
    tr = at.plan_trajectory(small_scenario(), 1, "dp", rates=lambda ix, iy, psi: 1e300)
    assert tr.average == pytest.approx(1e300)


def test_q_on_the_area_border_is_accepted():
    sc = small_scenario()
    for q in ((0.0, 0.0), (200.0, 200.0)):
        assert at.channels(sc, q).h.shape == (2, 4)


@pytest.mark.parametrize("limit", ["peak", "echo"])
def test_the_link_budget_limits_keep_the_receivers_finite_at_their_edge(limit):
    """At MAX_PEAK_SNR_DB (noise lowered) or MAX_PEAK_ECHO_SNR_DB (rcs raised) every slot of a small grid is finite."""
    from aisac_teach.params import MAX_PEAK_ECHO_SNR_DB, MAX_PEAK_SNR_DB

    p0 = small_params()
    if limit == "peak":
        p = dataclasses.replace(p0, noise_dbm=p0.noise_dbm - (MAX_PEAK_SNR_DB - p0.peak_snr_db))
        assert p.peak_snr_db == pytest.approx(MAX_PEAK_SNR_DB) and p.peak_echo_snr_db <= MAX_PEAK_ECHO_SNR_DB
        beyond = dict(noise_dbm=p.noise_dbm - 0.5)
    else:
        p = dataclasses.replace(p0, rcs=p0.rcs * 10 ** ((MAX_PEAK_ECHO_SNR_DB - p0.peak_echo_snr_db) / 20))
        assert p.peak_echo_snr_db == pytest.approx(MAX_PEAK_ECHO_SNR_DB)
        beyond = dict(rcs=p.rcs * 1.1)
    sc = at.Scenario(p, [(40.0, 60.0), (150.0, 170.0)])
    for q in [sc.position_of(i, j) for i in range(4) for j in range(4)] + list(sc.ue_positions):
        for psi in (0, 1):
            res = at.optimize_beamforming(sc, q, psi, allow_infeasible=True)
            assert math.isfinite(res.metrics.throughput)
    with pytest.raises(ValueError, match="link budget beyond double precision"):
        dataclasses.replace(p, **beyond)


# ----------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------
def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _junk_server():
    """A TCP server that answers every connection with junk, then closes: not a dask scheduler."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    srv.settimeout(30)

    def serve():
        try:
            while True:
                conn, _ = srv.accept()
                with conn:
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 8)
        except OSError:
            pass

    threading.Thread(target=serve, daemon=True).start()
    return srv


def cli_case(case, tmp_path):
    """argv (after ``reproduce fig7 --preset tiny --no-progress``) and the expected message fragment."""
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    out, cache = ["--out", str(tmp_path / "out")], ["--cache", str(tmp_path / "cache")]
    return {
        "cli-out-file": (["--out", str(a_file)] + cache, r"--out .*a_file: is a file, not a folder"),
        "cli-out-unwritable": (["--out", str(a_file / "sub")] + cache, r"--out .*sub: cannot write there"),
        "cli-cache-file": (out + ["--cache", str(a_file)], r"--cache .*a_file: is a file, not a folder"),
        "cli-cache-unwritable": (out + ["--cache", str(a_file / "c")], r"--cache .*: cannot write there"),
        "cli-scheduler-malformed": (out + cache + ["--scheduler", "tcp//nohost"],
                                    r"--scheduler 'tcp//nohost': not a scheduler address; give tcp://HOST:PORT"),
        "cli-scheduler-bad-port": (out + cache + ["--scheduler", "tcp://127.0.0.1:99999"],
                                   r"not a scheduler address"),
        "cli-scheduler-refused": (out + cache + ["--scheduler", f"tcp://127.0.0.1:{_closed_port()}"],
                                  r"--scheduler tcp://127.0.0.1:\d+: cannot connect"),
        "cli-jobs-zero": (out + cache + ["--jobs", "0"], r"--jobs 0: must be >= 1"),
        "cli-drops-zero": (out + cache + ["--drops", "0"], r"--drops 0: must be >= 1"),
        # checked where the parameters are built: before, a traceback from the first figure
        "cli-set-out-of-range": (out + cache + ["--set", "Q=0"], r"Q must be an integer in \[1, 256\], got 0 \(--set"),
        "cli-set-out-of-range-model": (out + cache + ["--set", "altitude_m=-5"], r"altitude_m must be in \(0.0, "),
        "cli-set-unknown-field": (out + cache + ["--set", "nope=1"], r"unknown SystemParams field 'nope'"),
    }[case]


CLI_FAULTS = ("cli-out-file", "cli-out-unwritable", "cli-cache-file", "cli-cache-unwritable",
              "cli-scheduler-malformed", "cli-scheduler-bad-port", "cli-scheduler-refused", "cli-jobs-zero",
              "cli-drops-zero", "cli-set-out-of-range", "cli-set-out-of-range-model", "cli-set-unknown-field")


@pytest.mark.parametrize("case", CLI_FAULTS)
def test_cli_fault_is_one_line_exit_2(case, tmp_path, capsys):
    argv, fragment = cli_case(case, tmp_path)
    rc = cli.main(["reproduce", "fig7", "--preset", "tiny", "--no-progress"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aisac-teach: error: "), err
    assert re.search(fragment, lines[0]), lines[0]
    assert not (tmp_path / "out" / "fig7.png").exists()


def test_cli_scheduler_that_is_not_dask(tmp_path, capsys):
    """A port that accepts TCP but speaks no dask: one line after the 5 s connect timeout at most."""
    srv = _junk_server()
    try:
        port = srv.getsockname()[1]
        rc = cli.main(["reproduce", "fig7", "--preset", "tiny", "--no-progress", "--out", str(tmp_path / "o"),
                       "--cache", str(tmp_path / "c"), "--scheduler", f"tcp://127.0.0.1:{port}"])
    finally:
        srv.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1
    assert re.search(r"--scheduler tcp://127.0.0.1:\d+: no dask scheduler answers there", lines[0]), lines


def test_cli_jobs_above_the_cpu_count_are_capped_with_a_note(capsys, monkeypatch):
    monkeypatch.setattr(cli, "_cpu_count", lambda: 2)
    assert cli.check_jobs(1000) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["note: --jobs 1000 capped at 2, the CPU count of this machine "
                   "(more processes than cores only slow the run down)"]
    assert cli.check_jobs(2) == 2 and capsys.readouterr().err == ""


def test_check_folder_creates_a_missing_folder(tmp_path):
    assert cli.check_folder("--out", tmp_path / "a" / "b").is_dir()


# ----------------------------------------------------------------------------
# Cache entries: value checksum, non-finite finished cells
# ----------------------------------------------------------------------------
def toy_rate(scenario, q, psi, method):
    """A cheap, deterministic rate backend (module level: picklable)."""
    return float(q[0] + 2.0 * q[1] + psi)


def _fresh_and_path(tmp_path):
    sc = small_scenario()
    fresh = at.rate_map(sc, 1, cache_dir=tmp_path, jobs=1, progress=False, backend=toy_rate)
    path = at.rate_map_path(sc, 1, cache_dir=tmp_path, backend=toy_rate)
    assert path.exists()
    return sc, fresh, path


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: np.array(f[k]) for k in f.files}
    arrays.update(changes)
    np.savez(path, **arrays)  # plain savez: keeps the stored checksum unless told otherwise


def _damage(case, path):
    with np.load(path, allow_pickle=False) as f:
        rates, done, key = np.array(f["rates"]), np.array(f["done"]), np.array(f["key"])
    if case == "cache-values-edited":
        rates[1, 2] += 7.0  # plausible, wrong, under the old checksum
        _rewrite(path, rates=rates)
    elif case == "cache-no-checksum":
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: np.array(f[k]) for k in f.files if k != "checksum"}
        np.savez(path, **arrays)
    elif case == "cache-nan-finished":
        rates[0, 0], rates[3, 3] = np.nan, np.inf  # written with a valid checksum: a buggy backend's values
        _rewrite(path, rates=rates, checksum=np.array(cells._checksum(rates, done, key)))
    elif case == "cache-torn":
        path.write_bytes(path.read_bytes()[:50])


CACHE_FAULTS = {
    "cache-values-edited": r"fails its value checksum \(edited or corrupted\); recomputing it",
    "cache-no-checksum": r"has no value checksum; recomputing it",
    "cache-nan-finished": r"2 finished cells hold NaN or \+inf; recomputing them",
    "cache-torn": r"ignoring unreadable rate-map cache .*; recomputing it",
}


@pytest.mark.parametrize("case", sorted(CACHE_FAULTS))
def test_damaged_rate_map_entry_is_reported_and_recomputed(case, tmp_path):
    sc, fresh, path = _fresh_and_path(tmp_path)
    _damage(case, path)
    with pytest.warns(RuntimeWarning, match=CACHE_FAULTS[case]) as record:
        again = at.rate_map(sc, 1, cache_dir=tmp_path, jobs=1, progress=False, backend=toy_rate)
    msgs = [str(w.message) for w in record if issubclass(w.category, RuntimeWarning)]
    assert len(msgs) == 1 and str(path) in msgs[0] and "\n" not in msgs[0]
    np.testing.assert_array_equal(again, fresh)
    # the file is healed: the next run reads it without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(at.rate_map(sc, 1, cache_dir=tmp_path, jobs=1, progress=False,
                                                  backend=toy_rate), fresh)


def test_an_intact_entry_is_used_without_recomputing(tmp_path):
    sc, fresh, path = _fresh_and_path(tmp_path)
    calls = []

    def counting(scenario, q, psi, method):
        calls.append(q)
        return toy_rate(scenario, q, psi, method)

    counting.__qualname__ = toy_rate.__qualname__  # same cache key as toy_rate
    counting.__module__ = toy_rate.__module__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(at.rate_map(sc, 1, cache_dir=tmp_path, jobs=1, progress=False,
                                                  backend=counting), fresh)
    assert calls == []


def test_nan_finished_cells_only_are_recomputed(tmp_path):
    sc, fresh, path = _fresh_and_path(tmp_path)
    _damage("cache-nan-finished", path)
    calls = []

    def counting(scenario, q, psi, method):
        calls.append(tuple(np.round(q, 6)))
        return toy_rate(scenario, q, psi, method)

    counting.__qualname__, counting.__module__ = toy_rate.__qualname__, toy_rate.__module__
    with pytest.warns(RuntimeWarning, match="2 finished cells"):
        again = at.rate_map(sc, 1, cache_dir=tmp_path, jobs=1, progress=False, backend=counting)
    np.testing.assert_array_equal(again, fresh)
    assert sorted(calls) == sorted([tuple(sc.position_of(0, 0)), tuple(sc.position_of(3, 3))])


def test_figure_cache_entry_with_edited_values_is_reported_and_recomputed(tmp_path):
    doc = {"figure": "toy"}
    E._cache_put(tmp_path, "figures", doc, {"mean": [1.0, 2.0]})
    assert E._cache_get(tmp_path, "figures", doc) == {"mean": [1.0, 2.0]}
    path = E._cache_path(tmp_path, "figures", doc)
    entry = json.loads(path.read_text())
    entry["data"]["mean"][0] = 1.5
    path.write_text(json.dumps(entry))
    with pytest.warns(RuntimeWarning, match=r"ignoring figure cache .* fails its value checksum") as record:
        assert E._cache_get(tmp_path, "figures", doc) is None  # None: the caller recomputes
    assert str(path) in str(record[0].message)


FIGURE_CACHE_FAULTS = ("figure-cache-edited",)


# ----------------------------------------------------------------------------
# The page and the tests list the same faults
# ----------------------------------------------------------------------------
def test_the_page_lists_exactly_these_faults():
    ids = set(re.findall(r"^\| `([a-z0-9-]+)` \|", PAGE.read_text(), flags=re.M))
    tested = (set(API_FAULTS) | set(CLI_FAULTS) | set(CACHE_FAULTS) | set(FIGURE_CACHE_FAULTS)
              | {"cli-scheduler-not-dask", "cli-jobs-capped"})
    assert ids == tested
