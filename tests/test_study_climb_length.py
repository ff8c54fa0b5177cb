"""benchmarks/study_climb_length.py: the echo slots it names and the climbs it runs."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import study_climb_length as scl  # noqa: E402
from bench_beamforming import make_slots  # noqa: E402


def test_echo_slot_is_the_benchmark_draw_it_names():
    sc, q, s = scl.echo_slot(1, 9)
    echo = [x for x in make_slots(60, 1) if x["ul_qos"] == "echo"]
    assert {k: s[k] for k in echo[9]} == echo[9] and sc.params.ul_qos == "echo"
    assert sc.params.altitude_m == s["altitude_m"]
    assert tuple(q) == tuple(sc.position_of(*s["cell"]))
    with pytest.raises(ValueError, match="slot index"):
        scl.echo_slot(1, len(echo))


def test_a_longer_climb_never_ends_lower_and_the_report_is_written(tmp_path):
    # slot 15 (h = 100 m): phase 1's climb decides fast's result; 60 and 61 steps keep it cheap
    out = tmp_path / "climb.md"
    assert scl.main(["--slots", "15", "--steps", "60,61", "--out", str(out)]) == 0
    assert "| 15 | 100 | (4, 2) |" in out.read_text()
    rows = json.loads(out.with_suffix(".json").read_text())["slots"][0]["climbs"]
    assert [r["steps"] for r in rows] == [60, 61] and all(r["throughput"] is not None for r in rows)
    assert rows[1]["throughput"] >= rows[0]["throughput"] * (1 - 1e-9)
