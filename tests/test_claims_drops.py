"""Claims as statistics over UE drops, and the model changes of a run (--set / --config).

Hand-made figure data with per-drop values; the Wilson interval against values computed by hand;
settings parsed by each SystemParams field's type; the settings in every record and cache key.
"""

import dataclasses
import json
import math

import pytest

import aisac_teach as at
from aisac_teach.reproduce import claims as cl
from aisac_teach.reproduce import experiments as E
from aisac_teach.reproduce.cli import main
from aisac_teach.reproduce.settings import Settings, load_model_toml, parse_model_value, parse_set, scenario_for


# ----------------------------------------------------------------------------
# Wilson interval
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("held,n,expected", [
    (5, 10, (0.2366, 0.7634)),   # p = 1/2: centre 1/2, half = 1.96 sqrt(0.025 + 0.0096) / 1.3842
    (0, 20, (0.0, 0.1611)),      # (z^2 / 2n) / (1 + z^2 / n) +- the same: low exactly 0
    (20, 20, (0.8389, 1.0)),
    (1, 1, (0.2065, 1.0)),       # centre (1 + 1.9207) / 4.8415 = 0.6033, half 0.3968
    (7, 20, (0.1812, 0.5671)),
])
def test_wilson_interval_hand_computed(held, n, expected):
    lo, hi = cl.wilson_interval(held, n)
    assert lo == pytest.approx(expected[0], abs=5e-5) and hi == pytest.approx(expected[1], abs=5e-5)
    assert 0.0 <= lo <= held / n <= hi <= 1.0


def test_wilson_interval_edges_and_errors():
    assert cl.wilson_interval(0, 0) == [0.0, 1.0]
    widths = [cl.wilson_interval(k // 2, k)[1] - cl.wilson_interval(k // 2, k)[0] for k in (2, 8, 32, 128)]
    assert widths == sorted(widths, reverse=True)  # more drops, a narrower interval
    for held, n in ((3, 2), (-1, 4), (1, -1), (0.5, 2)):
        with pytest.raises(ValueError, match="held|n must"):
            cl.wilson_interval(held, n)


# ----------------------------------------------------------------------------
# claims over drops on hand-made data
# ----------------------------------------------------------------------------
SCHEMES = ("optt1", "optt2", "fixst", "fixst_best", "dp")


def fig6a_drops(per_drop):
    """per_drop: list over drops of fn(T, scheme, psi) -> value (None: infeasible)."""
    rows = []
    for T in (10, 20):
        for psi in (0, 1):
            for s in SCHEMES:
                vals = [f(T, s, psi) for f in per_drop]
                vals = [math.nan if v is None else float(v) for v in vals]
                rows.append({"x": T, "scheme": s, "kind": "optimised", "schedule": f"psi={psi}",
                             **E.summarise(vals), "values": vals, "drops": len(vals)})
    return {"figure": "fig6a", "x_name": "T_s", "x": [10, 20], "rows": rows}


BONUS = {"dp": 3.0, "optt1": 2.0, "fixst_best": 1.5, "optt2": 1.0, "fixst": 0.0}


def good(T, s, psi):
    return T + BONUS[s] * T / 10 - 5 * psi


def psi1_wins(T, s, psi):
    return T + BONUS[s] * T / 10 + 5 * psi


def test_share_and_interval_over_drops():
    figs = {"fig6a": fig6a_drops([good, psi1_wins, good, good])}
    c = {x["id"]: x for x in cl.claims_over_drops(figs, {"preset": "hand"})}
    c2 = c["C2"]  # psi = 0 above psi = 1: holds on drops 0, 2, 3
    assert (c2["drops"], c2["held"], c2["per_drop"]) == (4, 3, ["PASS", "FAIL", "PASS", "PASS"])
    assert c2["share"] == pytest.approx(0.75) and c2["ci95"] == pytest.approx(cl.wilson_interval(3, 4))
    assert c2["verdict"] == "PASS" and c2["settings"] == {"preset": "hand"}
    assert c["C3"]["held"] == 4 and c["C3"]["share"] == 1.0
    assert c["C6"]["drops"] == 0 and c["C6"]["share"] is None and c["C6"]["na_drops"] == 4  # no Fig. 7
    json.loads(cl.claims_json(list(c.values())))  # strict JSON (no NaN)
    md = cl.claims_over_drops_markdown(list(c.values()), "t")
    assert "| C2 |" in md and "3 / 4" in md


def test_verdict_is_drop_zero_and_verdict_mean_the_means():
    figs = {"fig6a": fig6a_drops([psi1_wins, good, good])}
    c2 = {x["id"]: x for x in cl.claims_over_drops(figs)}["C2"]
    assert c2["verdict"] == "FAIL" and c2["verdict_mean"] == "PASS" and c2["held"] == 2
    assert c2["numbers"]["failed"] > 0 and c2["numbers_mean"]["failed"] == 0


def test_infeasible_scheme_on_a_drop_is_counted_not_dropped():
    def fixst_none(T, s, psi):
        return None if s == "fixst" and psi == 1 else good(T, s, psi)

    figs = {"fig6a": fig6a_drops([good, fixst_none, good])}
    row = next(r for r in figs["fig6a"]["rows"] if r["scheme"] == "fixst" and r["schedule"] == "psi=1")
    assert row["n"] == 2 and row["drops"] == 3
    c = {x["id"]: x for x in cl.claims_over_drops(figs)}
    assert c["C1"]["infeasible"] == 2 and c["C1"]["infeasible_drops"] == 1  # T = 10 and 20 at psi = 1
    assert c["C1"]["drops"] == 3  # the other checks of that drop still judge it
    assert c["C2"]["infeasible"] == 2 and c["C2"]["held"] == 3


def test_rows_count_infeasible_drops():
    rows = E._curve_rows([{"x": 1, "scheme": "dp", "kind": "optimised", "schedule": "psi=0",
                           "values": [1.0, None, 3.0]}])
    assert rows[0]["infeasible"] == 1 and rows[0]["drops"] == 3 and rows[0]["n"] == 2 and rows[0]["mean"] == 2.0


def test_drop_view_of_fig5_and_fig4():
    fig5 = {"figure": "fig5", "trajectories": [], "feasible_cells": {"0": 9, "1": 9},
            "per_drop": [{"seed": 0, "feasible_cells": {"0": 9, "1": 9},
                          "distinct_cells": {"0/optt1": 5, "1/optt1": 3, "0/optt2": 4, "1/optt2": 4}},
                         {"seed": 1, "feasible_cells": {"0": 9, "1": 2},
                          "distinct_cells": {"0/optt1": 5, "1/optt1": None, "0/optt2": 6, "1/optt2": 2}}]}
    fig4 = {"figure": "fig4", "slots": [{"cell": [0, 0], "history": [1.0, 2.0, 2.5]}]}
    c = {x["id"]: x for x in cl.claims_over_drops({"fig5": fig5, "fig4": fig4})}
    assert c["C10"]["per_drop"] == ["FAIL", "PASS"] and c["C10"]["infeasible"] == 1  # optt1 psi=1 on drop 1
    assert c["C9"]["drops"] == 1 and c["C9"]["held"] == 1  # Fig. 4 runs on drop 0 only


# ----------------------------------------------------------------------------
# --set / --config
# ----------------------------------------------------------------------------
def test_values_are_parsed_by_the_fields_type():
    assert parse_model_value("echo_fraction", "0.1") == 0.1
    assert parse_model_value("K", "4") == 4 and isinstance(parse_model_value("K", "4"), int)
    assert parse_model_value("ul_qos", "echo") == "echo"
    assert parse_model_value("q_start", "[25, 525]") == (25, 525)
    assert parse_model_value("sensing_locations", "((375, 175), (775, 275))") == ((375, 175), (775, 275))
    assert parse_model_value("pmax_dbm", 30) == 30.0  # TOML integer for a float field
    assert parse_set(["echo_fraction=0.1", "K=4", "echo_fraction=0.2"]) == {"echo_fraction": 0.2, "K": 4}


@pytest.mark.parametrize("item,match", [
    ("nonesuch=1", "unknown SystemParams field 'nonesuch'"),
    ("K=4.5", "K must be an integer literal"),
    ("K=true", "K must be an integer literal"),
    ("echo_fraction=abc", "echo_fraction must be a real-number literal"),
    ("echo_fraction=nan", "echo_fraction must be a finite"),
    ("q_start=25", "q_start must be a sequence"),
    ("q_start=[25,", "q_start must be a tuple literal"),
    ("echo_fraction", "--set takes FIELD=VALUE"),
])
def test_bad_set_items(item, match):
    with pytest.raises(ValueError, match=match):
        parse_set([item])


def test_ranges_are_checked_by_the_dataclass():
    with pytest.raises(ValueError, match="echo_fraction"):
        Settings.tiny().with_model({"echo_fraction": 1.5})
    with pytest.raises(ValueError, match="ul_qos"):
        Settings.tiny().with_model({"ul_qos": "loud"})


def test_config_toml(tmp_path):
    top = tmp_path / "a.toml"
    top.write_text('echo_fraction = 0.1\nul_qos = "echo"\nq_end = [975, 525]\n')
    assert load_model_toml(top) == {"echo_fraction": 0.1, "ul_qos": "echo", "q_end": (975, 525)}
    table = tmp_path / "b.toml"
    table.write_text("[model]\npmax_dbm = 30\n")
    assert load_model_toml(table) == {"pmax_dbm": 30.0}
    for text, match in (("[model]\nx = 1\n[other]\ny = 2\n", "one \\[model\\] table"),
                        ("nonesuch = 1\n", "unknown SystemParams field"), ("K = 'four'\n", "K must be an integer"),
                        ("echo_fraction = = 1", "not valid TOML")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_model_toml(bad)
    with pytest.raises(ValueError, match="cannot read"):
        load_model_toml(tmp_path / "missing.toml")


def test_preset_fields_move_into_the_settings():
    s = Settings.quick().with_model({"Q": 4, "N": 12, "grid_n": 5, "echo_fraction": 0.1})
    assert (s.Q, s.T, s.grid_n) == (4, 12, 5) and dict(s.model) == {"echo_fraction": 0.1}
    with pytest.raises(ValueError, match="belong to the preset"):
        Settings.quick(model=(("Q", 4),))


def test_model_reaches_the_scenario_and_every_key():
    base = Settings.tiny()
    changed = base.with_model({"echo_fraction": 0.1, "vmax_mps": 1000.0})
    p0, p1 = scenario_for(base, 0).params, scenario_for(changed, 0).params
    assert p1.echo_fraction == 0.1 and p0.echo_fraction == at.SystemParams.paper().echo_fraction
    assert p1.vmax_mps == 1000.0  # a model value wins over the grid's derived V_max
    assert dataclasses.replace(p1, echo_fraction=p0.echo_fraction, vmax_mps=p0.vmax_mps) == p0
    # rate-map cache key (through the scenario's params) and figure cache key (through the settings)
    assert at.rate_map_key(scenario_for(base, 0), 1) != at.rate_map_key(scenario_for(changed, 0), 1)
    assert E._figure_key_doc("fig7", base) != E._figure_key_doc("fig7", changed)
    assert E._figure_key_doc("fig7", changed)["params"]["echo_fraction"] == 0.1
    assert changed.to_dict()["model"] == {"echo_fraction": 0.1, "vmax_mps": 1000.0}
    assert changed == base.with_model({"vmax_mps": 1000.0, "echo_fraction": 0.1})  # order does not matter


@pytest.mark.parametrize("argv,match", [
    (["--set", "nonesuch=1"], "unknown SystemParams field"),
    (["--set", "echo_fraction=2"], "echo_fraction"),
    (["--config", "/nonexistent/x.toml"], "cannot read"),
])
def test_cli_bad_model_is_one_line_and_exit_2(tmp_path, capsys, argv, match):
    rc = main(["reproduce", "fig7", "--preset", "tiny", "--out", str(tmp_path / "o"), "--no-progress", *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and match in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_records_carry_the_model_and_claims_the_statistics(tmp_path):
    cfg = tmp_path / "m.toml"
    cfg.write_text("echo_fraction = 0.3\n")
    out = tmp_path / "out"
    rc = main(["reproduce", "fig7", "--preset", "tiny", "--drops", "2", "--config", str(cfg),
               "--set", "echo_fraction=0.25", "--cache", str(tmp_path / "c"), "--out", str(out), "--no-progress"])
    assert rc == 0
    rec = json.loads((out / "fig7.json").read_text())
    assert rec["model"] == {"echo_fraction": 0.25} and rec["params"]["echo_fraction"] == 0.25
    assert rec["settings"]["model"] == {"echo_fraction": 0.25} and rec["method"] == "fast"
    assert {r["scheme"] for r in rec["data"]["rows"]} == set(E.SCHEMES_SHOWN)
    claims = json.loads((out / "claims.json").read_text())
    for c in claims:
        assert {"id", "claim", "verdict", "drops", "held", "share", "ci95", "settings"} <= set(c)
        assert c["settings"]["model"] == {"echo_fraction": 0.25} and c["settings"]["seeds"] == [0, 1]
    c6 = next(c for c in claims if c["id"] == "C6")
    assert c6["drops"] + c6["na_drops"] == 2


def test_a_model_where_nothing_is_feasible_is_reported_not_a_crash(tmp_path):
    """Hostile setting: a 60 dB DL floor that no beam meets; every scheme is infeasible on every drop."""
    out = tmp_path / "out"
    rc = main(["reproduce", "fig5", "fig6a", "--preset", "tiny", "--drops", "2", "--set", "sinr_dl_min_db=60",
               "--cache", str(tmp_path / "c"), "--out", str(out), "--no-progress"])
    assert rc == 0
    rows = json.loads((out / "fig6a.json").read_text())["data"]["rows"]
    assert rows and all(r["infeasible"] == 2 and r["n"] == 0 and r["mean"] is None for r in rows)
    fig5 = json.loads((out / "fig5.json").read_text())["data"]
    assert fig5["feasible_cells"] == {"0": 0, "1": 0} and all(t["cells"] is None for t in fig5["trajectories"])
    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())}
    for cid in ("C1", "C2", "C3", "C5", "C10", "C11"):
        assert claims[cid]["verdict"] == "N/A" and claims[cid]["drops"] == 0 and claims[cid]["na_drops"] == 2
        assert claims[cid]["infeasible"] > 0 and claims[cid]["share"] is None
    assert "infeasible" in (out / "fig6a.csv").read_text().splitlines()[0]
