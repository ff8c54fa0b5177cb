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
