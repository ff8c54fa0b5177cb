"""benchmarks/profile_fast.py: the stages of fast it reports, under either sensing model."""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import profile_fast as pf  # noqa: E402


def test_a_radar_profile_names_its_model_and_the_stages_that_ran(tmp_path):
    out = tmp_path / "profile.md"
    assert pf.main(["--slots", "1", "--seed", "2", "--kinds", "clean", "--sensing-model", "radar", "--out", str(out)]) == 0
    text = out.read_text()
    assert "the radar sensing model" in text and "## clean: psi = 1, ul_qos = clean" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "%" in line]
    assert rows[0].startswith("| solve_fast (all) | 1.0 |") and rows[0].endswith("| 100 % |")
    assert any(r.startswith("| receivers (V, U closed forms) |") for r in rows)  # every psi = 1 slot updates them


def test_bad_kinds_and_models_are_refused():
    with pytest.raises(SystemExit):
        pf.main(["--kinds", "psi2"])
    with pytest.raises(SystemExit):
        pf.main(["--sensing-model", "sonar"])


def test_every_stage_names_a_function_its_module_defines():
    """A stage whose function moved would silently drop out of every report (a stage that never ran is not shown)."""
    for label, path, name in pf.STAGES:
        if not path:  # a solver's builtin, matched by name
            continue
        tree = ast.parse((ROOT / "aisac_teach" / path).read_text())
        defined = {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
        assert name in defined, f"{label}: aisac_teach/{path} defines no {name}"
