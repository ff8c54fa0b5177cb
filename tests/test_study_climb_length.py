"""benchmarks/study_climb_length.py: the echo slots it names and the climbs it runs."""

import json
import sys
from pathlib import Path

import pytest

from aisac_teach.beamforming import SlotProblem
from aisac_teach.beamforming.echo_polish import echo_polish
from aisac_teach.beamforming.feasibility import phase_one

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import study_climb_length as scl  # noqa: E402
from bench_beamforming import make_slots  # noqa: E402
from nanometre import median_over_moves  # noqa: E402


def test_echo_slot_is_the_benchmark_draw_it_names():
    sc, q, s = scl.echo_slot(1, 9)
    echo = [x for x in make_slots(60, 1) if x["ul_qos"] == "echo"]
    assert {k: s[k] for k in echo[9]} == echo[9] and sc.params.ul_qos == "echo"
    assert sc.params.altitude_m == s["altitude_m"]
    assert tuple(q) == tuple(sc.position_of(*s["cell"]))
    with pytest.raises(ValueError, match="slot index"):
        scl.echo_slot(1, len(echo))


def test_climbs_polish_and_fast_from_phase_one_and_the_report_is_written(tmp_path):
    # slot 15 (h = 100 m): no dark or priced start is feasible there; 60 and 61 steps keep it cheap
    out = tmp_path / "climb.md"
    assert scl.main(["--slots", "15", "--steps", "60,61", "--out", str(out)]) == 0
    assert "| 15 | 100 | (4, 2) |" in out.read_text()
    row = json.loads(out.with_suffix(".json").read_text())["slots"][0]
    climbs = row["climbs"]
    assert [r["steps"] for r in climbs] == [60, 61] and all(r["throughput"] is not None for r in climbs)
    assert climbs[1]["throughput"] >= climbs[0]["throughput"] * (1 - 1e-9) >= row["phase_one"] * (1 - 1e-9)
    # fast polishes phase 1's point in echo-scaled coordinates too, and only keeps what gains
    assert row["fast"]["throughput"] >= row["echo_polish"]["throughput"] * (1 - 1e-9)
    # the echo polish from phase 1 typically ends above the 61-step climb: at one of stability.py's six
    # positions it stops at its start (93.0 against 141.4 at the other five), so the claim is on the median
    sc, q, _ = scl.echo_slot(1, 15)

    def polished(p):
        prob = SlotProblem.at(sc, p, 1)
        y, _ = echo_polish(prob, phase_one(prob)[0])
        return scl._throughput(sc, p, prob, y) or 0.0

    assert median_over_moves(polished, q) > climbs[1]["throughput"]
