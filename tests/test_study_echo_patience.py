"""benchmarks/study_echo_patience.py: the stopping rules replayed on a traced SLSQP round, by hand."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import study_echo_patience as sep  # noqa: E402

# (new best?, least relative slack, best objective so far) per iterate: a gain at 3, an excursion
# out of the feasible set at 4-5, a second gain at 6, then three feasible iterates without a gain
TRACE = [(False, -1.0, 10.0), (False, -1e-5, 10.0), (True, 0.0, 11.0), (False, -1.0, 11.0), (False, -1.0, 11.0),
         (True, 0.0, 12.0), (False, 0.0, 12.0), (False, -1e-5, 12.0), (False, 0.0, 12.0)]


@pytest.mark.parametrize("rule,patience,stop", [
    ("from the start", 2, 2), ("from the first gain", 2, 5), ("from the first gain, near", 2, 8),
    ("from the first gain, near", 3, 9), ("from the first gain", 9, 9), ("from the start", 1, 1)])
def test_each_rule_stops_where_its_count_reaches_the_patience(rule, patience, stop):
    assert sep.stop_at(TRACE, patience, rule, near=1e-4) == stop


def test_the_near_rule_leaves_out_iterates_further_from_the_feasible_set_than_near():
    # with near = 1e-6 the iterate at 8 (slack -1e-5) does not count either: the round runs out
    assert sep.stop_at(TRACE, 2, "from the first gain, near", near=1e-6) == 9


def test_shortfall_is_relative_to_the_rounds_best_and_the_start_where_nothing_ran():
    assert sep.shortfall(TRACE, 9.0, 2) == pytest.approx(2.0 / 12.0)
    assert sep.shortfall(TRACE, 9.0, 5) == pytest.approx(1.0 / 12.0)
    assert sep.shortfall(TRACE, 9.0, 8) == 0.0
    assert sep.shortfall(TRACE, 9.0, 0) == pytest.approx(3.0 / 12.0)
    assert sep.shortfall([], 9.0, 0) == 0.0


def test_replay_counts_the_iterations_left_out_and_the_rounds_below_their_best():
    rounds = [{"start": 9.0, "trace": TRACE}, {"start": 5.0, "trace": [(False, 0.0, 5.0)] * 3}]
    rows = {(r["rule"], r["patience"]): r for r in sep.replay(rounds, [2], 1e-4)}
    near = rows[("from the first gain, near", 2)]
    # the first round runs 8 of 9, the second (no gain: nothing counts) all 3
    assert near["left_out"] == pytest.approx(1.0 - 11.0 / 12.0)
    assert near["rounds_below"] == 0 and near["worst"] == 0.0
    start = rows[("from the start", 2)]
    assert start["left_out"] == pytest.approx(1.0 - 4.0 / 12.0)
    assert start["rounds_below"] == 1 and start["worst"] == pytest.approx(2.0 / 12.0)
