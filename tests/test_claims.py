"""Claims logic on hand-made figure data: each claim passes on data that satisfy it and fails otherwise."""

import json

import pytest

from aisac_teach.reproduce import claims as cl


def rows(table, kind="optimised"):
    """table: {(x, scheme, schedule): mean} -> figure rows."""
    return [{"x": x, "scheme": s, "kind": kind, "schedule": sc, "mean": v, "lo": v, "hi": v, "n": 1, "values": [v]}
            for (x, s, sc), v in table.items()]


def curve_fig(name, xs, fn, x_name="T_s"):
    table = {(x, s, f"psi={p}"): fn(x, s, p) for x in xs for s in ("optt1", "optt2", "fixst", "dp") for p in (0, 1)}
    return {"figure": name, "x_name": x_name, "x": list(xs), "rows": rows(table)}


BONUS = {"dp": 3.0, "optt1": 2.0, "optt2": 1.0, "fixst": 0.0}


def by_id(claims):
    return {c["id"]: c for c in claims}


def test_good_fig6a_passes_and_reversed_fails():
    good = curve_fig("fig6a", (20, 30, 40), lambda x, s, p: x + BONUS[s] * x / 10 - 5 * p)
    c = by_id(cl.evaluate_claims({"fig6a": good}))
    assert c["C1"]["verdict"] == c["C2"]["verdict"] == c["C3"]["verdict"] == c["C5"]["verdict"] == "PASS"
    assert c["C11"]["verdict"] == "PASS"
    bad = curve_fig("fig6a", (20, 30, 40), lambda x, s, p: 100 - x + BONUS[s] + 5 * p)
    c = by_id(cl.evaluate_claims({"fig6a": bad}))
    assert c["C2"]["verdict"] == "FAIL" and c["C3"]["verdict"] == "FAIL"
    assert c["C3"]["numbers"]["failed"] == 8 and c["C3"]["reason"]
    assert c["C6"]["verdict"] == "N/A"  # no Fig. 7 data


def test_scheme_order_failure_names_the_point():
    d = curve_fig("fig6b", (10, 20), lambda x, s, p: 50 - x + (5 if s == "fixst" and x == 20 else BONUS[s]),
                  "grid_n")
    c = by_id(cl.evaluate_claims({"fig6b": d}))
    assert c["C4"]["verdict"] == "PASS"
    assert c["C1"]["verdict"] == "FAIL"
    assert {f["where"] for f in c["C1"]["numbers"]["failures"]} == {"fig6b x=20 optimised psi=0",
                                                                  "fig6b x=20 optimised psi=1"}
    assert c["C11"]["verdict"] == "FAIL"  # FixST above the DP optimum would be a bug


@pytest.mark.parametrize("vals,verdict", [((40, 35, 33, 30), "PASS"), ((40, 33, 35, 30), "FAIL")])
def test_policy_order(vals, verdict):
    table = {(p, s, f"policy {p}"): vals[p - 1] + BONUS[s] for p in (1, 2, 3, 4) for s in BONUS}
    c = by_id(cl.evaluate_claims({"fig7": {"figure": "fig7", "x": [1, 2, 3, 4], "rows": rows(table)}}))
    assert c["C6"]["verdict"] == verdict


def fig8(opt, eq, rnd):
    r = []
    for kind, f in (("optimised", opt), ("equal_power", eq), ("random", rnd)):
        r += rows({(q, s, f"psi={p}"): f(q) - p + BONUS[s] for q in (4, 8, 12) for s in BONUS for p in (0, 1)}, kind)
    return {"figure": "fig8", "x_name": "Q", "x": [4, 8, 12], "rows": r}


def test_beamforming_order_and_growing_gap():
    c = by_id(cl.evaluate_claims({"fig8": fig8(lambda q: 3 * q, lambda q: 2 * q, lambda q: 5)}))
    assert c["C7"]["verdict"] == "PASS" and c["C8"]["verdict"] == "PASS" and c["C2"]["verdict"] == "PASS"
    c = by_id(cl.evaluate_claims({"fig8": fig8(lambda q: 2 * q, lambda q: 2 * q + 1, lambda q: 2 * q - 3)}))
    assert c["C7"]["verdict"] == "FAIL"  # equal power above the optimum
    assert c["C8"]["verdict"] == "FAIL"  # the equal-power / random gap stays at 4
    assert c["C8"]["numbers"]["checked"] == 8


def test_convergence_and_region():
    fig4 = {"slots": [{"cell": [0, 10], "history": [10, 15, 16, 16.1]}]}
    fig5 = {"trajectories": [{"psi": p, "scheme": s, "cells": [[0, 0]], "distinct_cells": 10 - 3 * p}
                             for p in (0, 1) for s in ("optt1", "optt2")]}
    c = by_id(cl.evaluate_claims({"fig4": fig4, "fig5": fig5}))
    assert c["C9"]["verdict"] == "PASS" and c["C10"]["verdict"] == "PASS"
    fig4["slots"][0]["history"] = [10, 9, 12]
    fig5["trajectories"][0]["distinct_cells"] = 7
    c = by_id(cl.evaluate_claims({"fig4": fig4, "fig5": fig5}))
    assert c["C9"]["verdict"] == "FAIL" and c["C10"]["verdict"] == "FAIL"


def test_report_formats():
    claims = cl.evaluate_claims({"fig6a": curve_fig("fig6a", (20, 30), lambda x, s, p: x - p + BONUS[s])})
    md = cl.claims_markdown(claims)
    assert md.startswith("# Claims") and "| C3 |" in md and "**PASS**" in md and "N/A" in md
    back = json.loads(cl.claims_json(claims))
    assert [c["id"] for c in back] == [f"C{i}" for i in range(1, 12)]
    assert all(c["verdict"] in ("PASS", "FAIL", "N/A") for c in back)


def test_a_sweep_of_one_value_judges_no_trend():
    """C3 and C5 compare consecutive periods: with one period there is nothing to compare, so N/A, not PASS."""
    one = curve_fig("fig6a", (20,), lambda x, s, p: x + BONUS[s] - 5 * p)
    c = by_id(cl.evaluate_claims({"fig6a": one}))
    assert c["C3"]["verdict"] == c["C5"]["verdict"] == "N/A"
    assert c["C1"]["verdict"] == c["C2"]["verdict"] == "PASS"  # orderings at a point are still judged


# ----------------------------------------------------------------------------
# Means over the same drops, and C9 only where a history can show convergence
# ----------------------------------------------------------------------------
def _fig6a(points):
    from aisac_teach.reproduce.experiments import _curve_rows

    return {"fig6a": {"figure": "fig6a", "x_name": "T_s", "x": sorted({p["x"] for p in points}),
                      "rows": _curve_rows(points)}}


def test_a_verdict_on_means_compares_the_same_drops():
    # psi = 1 has no trajectory on drop 0: its mean (8.5) is over drop 1 only, psi = 0's plain mean (7.0) over
    # both, so the unpaired means say psi = 1 wins; on the one drop both have, psi = 0 does (9.0 > 8.5)
    pts = [{"x": T, "scheme": "optt1", "kind": "optimised", "schedule": f"psi={psi}", "values": v}
           for T in (10, 20) for psi, v in ((0, [5.0, 9.0]), (1, [None, 8.5]))]
    c2 = {c["id"]: c for c in cl.claims_over_drops(_fig6a(pts))}["C2"]
    assert c2["held"] == 1 and c2["drops"] == 1
    assert c2["verdict_mean"] == "PASS"
    ex = c2["numbers_mean"]["examples"][0]
    assert ex["psi0"] == 9.0 and ex["psi1"] == 8.5 and ex["drops"] == 1


def test_paired_means_fail_where_the_common_drops_say_so():
    # the same figure with psi = 1 ahead on the common drop: FAIL, although psi = 0's plain mean (7.5) is higher
    pts = [{"x": 10, "scheme": "optt1", "kind": "optimised", "schedule": f"psi={psi}", "values": v}
           for psi, v in ((0, [10.0, 5.0]), (1, [None, 6.0]))]
    c2 = {c["id"]: c for c in cl.claims_over_drops(_fig6a(pts))}["C2"]
    assert c2["verdict_mean"] == "FAIL"
    assert c2["numbers_mean"]["failures"][0]["psi0"] == 5.0


def test_a_chain_uses_the_drops_common_to_every_point():
    # throughput rises with T on each drop, but the drop missing at T = 20 is the one with the high values:
    # unpaired means (55 -> 11) fall, paired ones (10 -> 11) rise
    pts = [{"x": T, "scheme": "optt1", "kind": "optimised", "schedule": "psi=0", "values": v}
           for T, v in ((10, [10.0, 100.0]), (20, [11.0, None]))]
    c3 = {c["id"]: c for c in cl.claims_over_drops(_fig6a(pts))}["C3"]
    assert c3["verdict_mean"] == "PASS"
    assert c3["numbers_mean"]["examples"][0]["mean"] == [10.0, 11.0]


def test_no_common_drop_is_not_a_check():
    pts = [{"x": 10, "scheme": "optt1", "kind": "optimised", "schedule": f"psi={psi}", "values": v}
           for psi, v in ((0, [10.0, None]), (1, [None, 6.0]))]
    c2 = {c["id"]: c for c in cl.evaluate_claims(_fig6a(pts))}["C2"]
    assert c2["verdict"] == "N/A" and c2["numbers"]["infeasible"] == 1


def test_means_of_complete_drops_are_the_plain_means():
    pts = [{"x": 10, "scheme": "optt1", "kind": "optimised", "schedule": f"psi={psi}", "values": v}
           for psi, v in ((0, [10.0, 6.0]), (1, [7.0, 5.0]))]
    ex = {c["id"]: c for c in cl.evaluate_claims(_fig6a(pts))}["C2"]["numbers"]["examples"][0]
    assert ex == {"where": "fig6a x=10 optt1 optimised", "psi0": 8.0, "psi1": 6.0}  # no "drops": all were used


@pytest.mark.parametrize("history", [[1.0], [1.0, 2.0], [1.0, 2.0, None, 2.5], [], [None, None, None]])
def test_convergence_is_not_judged_on_a_history_too_short_to_show_it(history):
    fig4 = {"figure": "fig4", "slots": [{"cell": [0, 0], "history": history, "feasible": True}]}
    c9 = {c["id"]: c for c in cl.evaluate_claims({"fig4": fig4})}["C9"]
    assert c9["verdict"] == "N/A"


@pytest.mark.parametrize("history, verdict", [([0.0, 1.0, 1.5, 1.6], "PASS"), ([0.0, 0.0, 0.0], "FAIL"),
                                              ([1.0, 1.1, 1.5], "FAIL"), ([2.0, 1.0, 1.5], "FAIL"),
                                              ([1.0, 2.0, 2.1], "PASS")])
def test_convergence_from_zero_and_the_usual_cases(history, verdict):
    fig4 = {"figure": "fig4", "slots": [{"cell": [0, 0], "history": history, "feasible": True}]}
    c9 = {c["id"]: c for c in cl.evaluate_claims({"fig4": fig4})}["C9"]
    assert c9["verdict"] == verdict


def test_a_short_history_beside_a_long_one_leaves_the_long_one_judged():
    slots = [{"cell": [0, 0], "history": [9.85], "feasible": True},
             {"cell": [1, 1], "history": [29.6, 36.5, 41.3, 41.9], "feasible": True}]
    c9 = {c["id"]: c for c in cl.evaluate_claims({"fig4": {"figure": "fig4", "slots": slots}})}["C9"]
    assert c9["verdict"] == "PASS" and c9["numbers"]["checked"] == 1 and c9["numbers"]["infeasible"] == 1


def test_an_infeasible_slot_is_not_judged_for_convergence():
    slots = [{"cell": [0, 5], "history": [9.85, 9.0, 8.0], "feasible": False},
             {"cell": [5, 5], "history": [29.6, 36.5, 41.3, 41.9], "feasible": True}]
    c9 = {c["id"]: c for c in cl.evaluate_claims({"fig4": {"figure": "fig4", "slots": slots}})}["C9"]
    assert c9["verdict"] == "PASS" and c9["numbers"]["infeasible"] == 1
