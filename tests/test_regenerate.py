"""scripts/regenerate.py: it finds the stale stored files by the chapters' own keys and recomputes them as stored."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from aisac_teach.reproduce import cachekey
from aisac_teach.reproduce.settings import parse_set

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def regen():
    path = ROOT / "scripts" / "regenerate.py"  # it puts scripts/ on sys.path for its sibling make_claims_data
    spec = importlib.util.spec_from_file_location("regenerate_for_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _option(cmd, name):
    return [cmd[i + 1] for i, c in enumerate(cmd) if c == name]


def test_each_claims_command_recomputes_the_settings_the_file_was_stored_with(regen):
    from make_claims_data import settings_for  # on sys.path since regenerate.py was imported

    files = regen.claims_files()
    assert {p.name for p in files} >= {"claims_quick_printed.json", "claims_quick_radar.json"}
    assert files[0].name.endswith("_printed.json")  # the chapter's reference model first
    for path in files:
        doc = json.loads(path.read_text())
        cmd = regen.claims_command(path, jobs=3)
        (preset,), (drops,), (method,) = _option(cmd, "--preset"), _option(cmd, "--drops"), _option(cmd, "--method")
        settings = settings_for(preset, int(drops), method, parse_set(_option(cmd, "--set")))
        assert settings.to_dict() == doc["settings"], path.name
        assert _option(cmd, "--name") == [doc["name"]] and _option(cmd, "--jobs") == ["3"]


def test_check_finds_every_stored_file_stale_after_a_code_change_and_none_after_a_comment(regen, monkeypatch):
    cachekey.source_digest.cache_clear()
    steps = regen.plan(False, jobs=2)
    assert steps == [], f"stored files are stale on main: {[label for label, _ in steps]}"
    real = cachekey.module_source
    monkeypatch.setattr(cachekey, "module_source", lambda mod: real(mod) + (
        "\n# a comment only\n" if mod == "aisac_teach.beamforming.dual" else ""))
    assert regen.plan(False, jobs=2) == []
    monkeypatch.setattr(cachekey, "module_source", lambda mod: real(mod) + (
        "\nEXTRA_CONSTANT = 1\n" if mod == "aisac_teach.beamforming.dual" else ""))
    labels = [label for label, _ in regen.plan(False, jobs=2)]
    assert labels == [regen.BOOK_MAPS.name] + [p.name for p in regen.claims_files()]
    assert [label for label, _ in regen.plan(True, jobs=2)] == labels  # --all: the same list, stale or not


def test_jobs_must_be_positive(regen, capsys):
    with pytest.raises(SystemExit):
        regen.main(["--check", "--jobs", "0"])
    assert "--jobs must be a positive integer, got 0" in capsys.readouterr().err


def test_a_failing_step_stops_the_run_and_says_which(regen, monkeypatch, capsys):
    ok = [sys.executable, "-c", "pass"]
    fail = [sys.executable, "-c", "raise SystemExit(3)"]
    monkeypatch.setattr(regen, "plan", lambda everything, jobs: [("first.json", ok), ("second.json", fail)])
    monkeypatch.setattr(regen, "SCRIPTS", Path("/nonexistent"))  # the chapters' step would fail too: never reached
    assert regen.main(["--jobs", "1"]) == 1
    err = capsys.readouterr().err
    assert "second.json failed (exit code 3); the steps before it are done: first.json" in err
