"""The command line writes every artefact of a figure and the claims report."""

import json

import pytest

from aisac_teach.reproduce.cli import build_parser, main


def test_reproduce_one_tiny_figure_writes_png_pdf_csv_json(tmp_path, capsys):
    out, cache = tmp_path / "out", tmp_path / "cache"
    rc = main(["reproduce", "fig7", "--preset", "tiny", "--cache", str(cache), "--out", str(out), "--no-progress"])
    assert rc == 0
    for ext in ("png", "pdf", "csv", "json"):
        assert (out / f"fig7.{ext}").stat().st_size > 0
    assert (out / "fig7.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "fig7.pdf").read_bytes()[:4] == b"%PDF"
    rec = json.loads((out / "fig7.json").read_text())
    assert rec["settings"]["name"] == "tiny" and "numpy" in rec["versions"] and rec["params"]["K"] == 6
    header = (out / "fig7.csv").read_text().splitlines()[0]
    assert header.startswith("policy,scheme,kind,schedule,mean,ci95_lo,ci95_hi")
    claims = json.loads((out / "claims.json").read_text())
    assert {c["id"]: c["verdict"] for c in claims}["C6"] in ("PASS", "FAIL")
    assert "| C6 |" in (out / "claims.md").read_text()
    # second run: everything from the cache, same numbers
    main(["reproduce", "fig7", "--preset", "tiny", "--cache", str(cache), "--out", str(out / "again"),
          "--no-progress"])
    assert (out / "again" / "fig7.csv").read_text() == (out / "fig7.csv").read_text()


def test_parser_options():
    a = build_parser().parse_args(["reproduce", "all", "--quick", "--jobs", "2", "--drops", "3",
                                   "--scheduler", "tcp://x:1"])
    assert a.figures == ["all"] and a.quick and a.jobs == 2 and a.drops == 3 and a.scheduler == "tcp://x:1"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "fig9"])


def test_method_choices_come_from_the_registry(monkeypatch):
    from aisac_teach import beamforming as bf

    assert build_parser().parse_args(["reproduce", "fig7", "--method", "paper"]).method == "paper"
    assert build_parser().parse_args(["reproduce", "fig7"]).method is None  # Settings' default
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "fig7", "--method", "toy"])
    monkeypatch.setitem(bf.METHODS, "toy", bf.METHODS["fast"])
    assert build_parser().parse_args(["reproduce", "fig7", "--method", "toy"]).method == "toy"


def test_two_presets_are_a_usage_error(tmp_path, capsys):
    rc = main(["reproduce", "fig7", "--quick", "--preset", "tiny", "--out", str(tmp_path / "o"),
               "--cache", str(tmp_path / "c"), "--no-progress"])
    assert rc == 2
    assert "--quick and --preset tiny name two presets" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_psi0_only_method_is_refused_before_any_cell(tmp_path, capsys):
    rc = main(["reproduce", "fig5", "fig4", "--preset", "tiny", "--method", "global", "--out", str(tmp_path / "o"),
               "--cache", str(tmp_path / "c"), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--method global solves psi = 0 slots only, and fig5 need psi = 1" in err
    assert not (tmp_path / "c").exists()  # refused before the cache was made


def test_the_psi0_only_list_matches_the_methods():
    """Every registered method either solves a psi = 1 slot or refuses it with a ValueError naming psi."""
    import numpy as np

    import aisac_teach as at
    from aisac_teach.beamforming import METHODS
    from aisac_teach.reproduce.cli import PSI0_ONLY_METHODS

    sc = at.Scenario(at.SystemParams(K=1, Q=2, sensing_locations=((500.0, 500.0),)), np.array([[300.0, 400.0]]))
    refused = []
    for name in METHODS:
        try:
            at.optimize_beamforming(sc, (500.0, 520.0), 1, method=name, allow_infeasible=True)
        except ValueError as exc:
            assert "psi" in str(exc), (name, exc)
            refused.append(name)
    assert tuple(refused) == PSI0_ONLY_METHODS


def _reproduce_with(setting, tmp_path, capsys):
    """``reproduce fig7 --preset tiny --set SETTING``: its exit status and standard error."""
    from aisac_teach.reproduce.cli import main

    rc = main(["reproduce", "fig7", "--preset", "tiny", "--set", setting, "--out", str(tmp_path / "o"),
               "--cache", str(tmp_path / "c"), "--no-progress"])
    return rc, capsys.readouterr().err


def test_a_grid_of_zero_cells_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    rc, err = _reproduce_with("grid_n=0", tmp_path, capsys)
    assert rc == 2 and "grid_n" in err


def test_an_unhashable_literal_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    rc, err = _reproduce_with("q_start={[1]:2}", tmp_path, capsys)
    assert rc == 2 and "q_start" in err
