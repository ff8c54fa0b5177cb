"""benchmarks/bench_beamforming.py: the paired workers and the report they feed."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_beamforming as bb  # noqa: E402


def test_paired_workers_time_every_slot_on_both_checkouts_in_turn(tmp_path):
    """This checkout against itself: the same throughput slot by slot, the least of the repeats as the time."""
    out = tmp_path / "bench.md"
    argv = ["--slots", "6", "--seed", "1", "--psi", "0", "--paper-slots", "0", "--main", str(ROOT),
            "--repeats", "2", "--ul-qos", "clean", "--out", str(out)]
    assert bb.main(argv) == 0
    text = out.read_text()
    assert "`ul_qos=clean` only" in text and "each of 2 repeats in turn" in text
    rows = json.loads(out.with_suffix(".json").read_text())
    clean = [s for s in bb.make_slots(6, 1) if s["ul_qos"] == "clean"]
    assert rows["slots"] == clean
    fast, main = rows["rows"]["0"]["fast"], rows["rows"]["0"]["main fast"]
    assert len(fast) == len(main) == len(clean)
    for a, b in zip(fast, main):
        assert a["throughput"] == b["throughput"] and a["feasible"] == b["feasible"]
        assert 0 < a["cpu_s"] and 0 < a["wall_s"]
    assert "0 lower, 0 higher" in text


def test_the_radar_model_reaches_the_workers_and_the_report(tmp_path):
    out = tmp_path / "bench.md"
    argv = ["--slots", "3", "--seed", "2", "--psi", "0", "--paper-slots", "0", "--main", str(ROOT),
            "--sensing-model", "radar", "--out", str(out)]
    assert bb.main(argv) == 0
    text = out.read_text()
    assert "--sensing-model radar" in text and "the radar sensing model" in text
    rows = json.loads(out.with_suffix(".json").read_text())
    assert all(s["sensing_model"] == "radar" for s in rows["slots"])
    # the workers' scenario of a slot: the radar model where the slot names it, else the printed channel
    ns: dict = {"__name__": "t"}
    exec(bb.WORKER, ns)
    s = rows["slots"][0]
    printed = {k: v for k, v in s.items() if k != "sensing_model"}
    assert ns["make"](printed)[0].params.sensing_model == "paper" and ns["make"](s)[0].params.sensing_model == "radar"


def test_run_paired_keeps_the_least_time_and_reverses_the_order():
    calls = []

    class Fake:
        def __init__(self, name, times):
            self.name, self.times = name, iter(times)

        def run(self, slot, psi, method="fast"):
            calls.append(self.name)
            return {"wall_s": next(self.times), "cpu_s": 1.0, "throughput": 5.0, "feasible": True}

    rows = bb.run_paired({"a": Fake("a", [3.0, 1.0, 2.0]), "b": Fake("b", [2.0, 4.0, 9.0])}, [{}], 0, repeats=3)
    assert calls == ["a", "b", "b", "a", "a", "b"]
    assert rows["a"][0]["wall_s"] == 1.0 and rows["b"][0]["wall_s"] == 2.0


def test_bad_repeats_are_refused():
    with pytest.raises(SystemExit):
        bb.main(["--repeats", "0", "--main", str(ROOT)])
