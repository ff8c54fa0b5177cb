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


def test_a_failing_step_stops_the_run_and_says_which(regen, monkeypatch, capsys, tmp_path):
    ok = [sys.executable, "-c", "pass"]
    fail = [sys.executable, "-c", "raise SystemExit(3)"]
    monkeypatch.setattr(regen, "plan", lambda everything, jobs: [("first.json", ok), ("second.json", fail)])
    monkeypatch.setattr(regen, "SCRIPTS", Path("/nonexistent"))  # the chapters' step would fail too: never reached
    monkeypatch.setattr(regen, "calibrate_ms", lambda: 10.0)
    monkeypatch.setattr(regen, "RECORD", tmp_path / "times.json")
    assert regen.main(["--jobs", "1"]) == 1
    err = capsys.readouterr().err
    assert "second.json failed (exit code 3); the steps before it are done: first.json" in err
    steps = json.loads((tmp_path / "times.json").read_text())["steps"]
    assert set(steps) == {"first.json"}  # the step that ended is recorded as it ended; the failed one is not


def test_a_run_that_ends_well_records_each_step_with_its_calibration(regen, monkeypatch, tmp_path):
    record = tmp_path / "times.json"
    record.write_text(json.dumps({"steps": {"old.json": {"seconds": 5.0, "calibration_ms": 1.0, "jobs": 2}}}))
    monkeypatch.setattr(regen, "plan", lambda everything, jobs: [("first.json", [sys.executable, "-c", "pass"])])
    monkeypatch.setattr(regen, "SCRIPTS", tmp_path)
    (tmp_path / "run_notebooks.py").write_text("")  # the chapters' step: a script that does nothing
    monkeypatch.setattr(regen, "calibrate_ms", lambda: 40.0)
    monkeypatch.setattr(regen, "RECORD", record)
    assert regen.main(["--jobs", "3"]) == 0
    steps = json.loads(record.read_text())["steps"]
    assert set(steps) == {"old.json", "first.json", regen.CHAPTERS}
    assert steps["old.json"] == {"seconds": 5.0, "calibration_ms": 1.0, "jobs": 2}  # a step not run keeps its entry
    for label in ("first.json", regen.CHAPTERS):
        assert steps[label]["calibration_ms"] == 40.0 and steps[label]["jobs"] == 3
        assert 0 < steps[label]["seconds"] < 60


def test_a_resumed_run_with_no_record_leaves_the_record_alone(regen, monkeypatch, tmp_path, capsys):
    record = tmp_path / "times.json"
    before = json.dumps({"steps": {"first.json": {"seconds": 5.0, "calibration_ms": 1.0, "jobs": 2}}})
    record.write_text(before)
    monkeypatch.setattr(regen, "plan", lambda everything, jobs: [("first.json", [sys.executable, "-c", "pass"])])
    monkeypatch.setattr(regen, "SCRIPTS", tmp_path)
    (tmp_path / "run_notebooks.py").write_text("")
    monkeypatch.setattr(regen, "calibrate_ms", lambda: 40.0)
    monkeypatch.setattr(regen, "RECORD", record)
    assert regen.main(["--jobs", "2", "--no-record"]) == 0
    assert record.read_text() == before
    assert "not recorded: --no-record" in capsys.readouterr().out


def test_the_chapters_run_with_the_default_cache_and_the_data_steps_with_the_one_set(regen, monkeypatch, tmp_path):
    # the reproduce chapter prints the cache it looked in: stored outputs from a run with a private
    # cache would fail strict nbval wherever the default one is used
    seen = tmp_path / "seen.txt"
    report = f"import os; open({str(seen)!r}, 'a').write(os.environ.get('AISAC_TEACH_CACHE', '-') + chr(10))"
    monkeypatch.setenv("AISAC_TEACH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(regen, "plan", lambda everything, jobs: [("first.json", [sys.executable, "-c", report])])
    monkeypatch.setattr(regen, "SCRIPTS", tmp_path)
    (tmp_path / "run_notebooks.py").write_text(report)
    monkeypatch.setattr(regen, "calibrate_ms", lambda: 40.0)
    monkeypatch.setattr(regen, "RECORD", tmp_path / "times.json")
    assert regen.main(["--jobs", "2"]) == 0
    assert seen.read_text().splitlines() == [str(tmp_path / "cache"), "-"]


def test_the_estimate_scales_each_recorded_step_by_its_own_calibration(regen):
    record = {"steps": {"a.json": {"seconds": 100.0, "calibration_ms": 20.0, "jobs": 2},
                        "b.json": {"seconds": 30.0, "calibration_ms": 60.0, "jobs": 2}}}
    rows = {label: sec for label, sec, _ in regen.estimate(["a.json", "b.json", "new.json"], record, 80.0)}
    assert rows == {"a.json": pytest.approx(400.0), "b.json": pytest.approx(40.0), "new.json": None}


def test_the_committed_record_covers_every_stored_file_and_the_chapters(regen):
    steps = regen.read_record()["steps"]
    assert set(steps) >= {regen.BOOK_MAPS.name, regen.CHAPTERS} | {p.name for p in regen.claims_files()}
    for label, entry in steps.items():
        assert entry["seconds"] > 0 and entry["calibration_ms"] > 0 and entry["jobs"] >= 1, label


def test_estimate_prints_the_time_here_of_every_step(regen, monkeypatch, capsys):
    monkeypatch.setattr(regen, "calibrate_ms", lambda: 45.0)
    assert regen.main(["--estimate"]) == 0  # nothing is stale on main
    out = capsys.readouterr().out
    assert "this machine: 45.0 ms by the calibration" in out
    assert "the stale files now, then the chapters: nothing to recompute" in out
    entry = regen.read_record()["steps"]["claims_quick_radar.json"]
    assert f"claims_quick_radar.json: {entry['seconds'] * 45.0 / entry['calibration_ms']:.0f} s" in out


def test_the_calibration_times_fast_on_the_benchmark_slots(regen):
    assert 0 < regen.calibrate_ms(slots=3) < 60_000


def test_rejudge_restores_the_verdicts_of_the_stored_figures_and_keeps_the_data(regen, tmp_path):
    from make_claims_data import rejudge

    src = ROOT / "book" / "data" / "claims_quick_printed.json"
    doc = json.loads(src.read_text())
    c2 = next(c for c in doc["claims"] if c["id"] == "C2")
    held = c2["held"]
    c2["verdict_mean"], c2["held"] = "FAIL", held - 1  # a verdict the figures do not give
    path = tmp_path / src.name
    path.write_text(json.dumps(doc))
    changed = rejudge(path)
    assert len(changed) == 1 and "C2" in changed[0]
    again = json.loads(path.read_text())
    assert again["figures"] == doc["figures"] and again["keys"] == doc["keys"]
    assert next(c for c in again["claims"] if c["id"] == "C2")["held"] == held
    assert rejudge(path) == []  # a second judgement changes nothing


def _stale_after_editing(regen, monkeypatch, module) -> set:
    real = cachekey.module_source
    monkeypatch.setattr(cachekey, "module_source", lambda mod: real(mod) + (
        "\nEXTRA_CONSTANT = 1\n" if mod == module else ""))
    return {label for label, _ in regen.plan(False, jobs=2)}


def test_a_change_to_a_module_only_fast_runs_leaves_the_alg4_file_fresh(regen, monkeypatch):
    # polish.py is imported by fast.py alone: the Alg. 4 run (method "paper") cannot run it
    labels = _stale_after_editing(regen, monkeypatch, "aisac_teach.beamforming.polish")
    fast_files = {p.name for p in regen.claims_files() if json.loads(p.read_text())["method"] == "fast"}
    assert labels == {regen.BOOK_MAPS.name} | fast_files
    assert "claims_quick_alg4.json" not in labels


def test_a_change_to_the_echo_qos_modules_stales_only_files_stored_with_that_qos(regen, monkeypatch):
    labels = _stale_after_editing(regen, monkeypatch, "aisac_teach.beamforming.dark")
    echo = {p.name for p in regen.claims_files()
            if json.loads(p.read_text())["model"].get("ul_qos") == "echo" and json.loads(p.read_text())["method"] == "fast"}
    assert labels == echo  # the default maps and every stored claims file use ul_qos = "clean"
