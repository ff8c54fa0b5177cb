"""benchmarks/study_echo.py: its slots are the echo slots of the two draws it names, and its summary counts right."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import study_echo  # noqa: E402
from audit_fast import make_slots as radar_draw  # noqa: E402
from bench_beamforming import make_slots as bench_draw  # noqa: E402


def test_slots_are_the_echo_slots_of_both_draws():
    slots = study_echo.echo_slots(20, 1, 16, 11)
    printed = [s for s in slots if s["sensing_model"] == "paper"]
    radar = [s for s in slots if s["sensing_model"] == "radar"]
    assert [s["cell"] for s in printed] == [s["cell"] for s in bench_draw(20, 1) if s["ul_qos"] == "echo"]
    assert [s["cell"] for s in radar] == [s["cell"] for s in radar_draw(16, 11)
                                          if s["ul_qos"] == "echo" and s["sensing_model"] == "radar"]
    assert printed and radar and all(s["ul_qos"] == "echo" for s in slots)
    sc, _ = study_echo.scenario(radar[0])
    assert sc.params.sensing_model == "radar" and sc.params.ul_qos == "echo"
    sc, _ = study_echo.scenario(printed[0])
    assert sc.params.sensing_model == "paper" and sc.params.ul_qos == "echo"


def test_summary_counts_ratios_and_lost_slots_against_the_default():
    rows = [{"default": (2.0, 100.0), "v": (1.0, 99.95)},   # 0.9995: within 0.1 %
            {"default": (4.0, 50.0), "v": (1.0, 49.0)},     # 0.98: below 0.999 and 0.99
            {"default": (6.0, 10.0), "v": (3.0, None)},     # the variant lost a feasible point
            {"default": (8.0, None), "v": (1.0, 5.0)},      # the default found none: not compared
            {"default": (1.0, 20.0), "v": (1.0, 20.1)}]     # 1.005: above 1.001
    m = study_echo.summarise(rows, "v")
    assert m["median_s"] == 1.0 and m["time_ratio"] == pytest.approx(1.0 / 4.0)
    assert m["min_ratio"] == pytest.approx(0.98) and m["median_ratio"] == pytest.approx(0.9995)
    assert (m["below_0.1pct"], m["below_1pct"], m["above_0.1pct"]) == (1, 1, 1)
    assert (m["lost"], m["feasible_default"], m["slots"]) == (1, 4, 5)


def test_unknown_variant_is_a_usage_error(capsys):
    with pytest.raises(SystemExit):
        study_echo.main(["--variants", "no such"])
    assert "unknown ['no such']" in capsys.readouterr().err
