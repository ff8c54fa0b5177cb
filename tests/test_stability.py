"""benchmarks/stability.py: fast at a cell centre and at nanometre moves of it, and the spread it reports."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_beamforming as bb  # noqa: E402
import stability as st  # noqa: E402


def test_the_worker_moves_the_uav_by_the_shift_and_only_then():
    ns: dict = {"__name__": "t"}
    exec(bb.WORKER, ns)
    s = bb.make_slots(1, 4)[0]
    sc, q = ns["make"](s)
    _, q2 = ns["make"]({**s, "shift_m": 1e-7})
    assert np.array_equal(q, sc.position_of(*s["cell"]))
    assert q2[0] == pytest.approx(q[0] + 1e-7, abs=1e-12) and q2[1] == q[1]


def test_spread_row_by_hand():
    r = st.spread_row([10.0, 9.0, None, 10.5, 8.0])
    assert (r["centre"], r["min"], r["median"], r["max"], r["feasible"]) == (10.0, 8.0, 9.5, 10.5, 4)
    assert r["spread"] == pytest.approx(2.5 / 10.5)
    none = st.spread_row([None, None])
    assert none["feasible"] == 0 and np.isnan(none["spread"])


def test_a_checkout_against_itself_gives_the_same_values_at_every_position(tmp_path):
    out = tmp_path / "stab.md"
    argv = ["--slots", "4", "--seed", "2", "--psi", "0", "--ul-qos", "both", "--shifts-m=1e-9,-1e-7",
            "--main", str(ROOT), "--out", str(out)]
    assert st.main(argv) == 0
    data = json.loads(out.with_suffix(".json").read_text())
    a, b = data["throughput"]["fast"], data["throughput"]["main fast"]
    assert len(a) == 4 and all(len(row) == 3 for row in a) and a == b
    text = out.read_text()
    assert "0 lower, 0 higher of" in text and "moved along x by 1e-09, -1e-07 m" in text


@pytest.mark.parametrize("shifts", ["0", "1e-2", "nan", "a,b", ""])
def test_bad_shifts_are_refused(shifts):
    with pytest.raises(SystemExit):
        st.main([f"--shifts-m={shifts}"])
