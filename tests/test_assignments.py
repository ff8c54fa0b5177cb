"""CI check of the course assignments (assignments/*): SLOW-ish, about 10 s per assignment.

For each master notebook: ``otter assign`` it into a temporary folder, then grade with
``course.grade_one`` (the notebook in the sandbox, the master's tests in the grader, as
``assignments/course.py grade`` does for real submissions):

(a) the solution notebook          -> full marks;
(b) the blank student notebook     -> zero on every graded question;
(c) a deliberately wrong submission (the solution with the mistakes below) -> strictly in
    between, with partial credit on the question the mistake touches.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("aisac_course", ROOT / "assignments" / "course.py")
course = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = course
_spec.loader.exec_module(course)

TIMEOUT_S = 180.0

# Typical student mistakes, as (text in the solution, replacement), and the questions they must cost points on.
MISTAKES = {
    "a1_system_model": (
        [
            ("return sig / (g.sum(axis=1) - sig + noise)", "return sig / (g.sum(axis=1) - sig)"),  # DL: no noise
            ("return np.exp(-1j * np.pi", "return np.exp(1j * np.pi"),  # steering: wrong sign
        ],
        {"q1", "q2", "q3"},
    ),
    "a2_fractional_programming": (
        [("np.einsum(\"k,ka,kb->ab\", np.abs(y) ** 2, hd, hd.conj())", "np.einsum(\"k,ka,kb->ab\", np.abs(y), hd, hd.conj())")],
        {"q1"},
    ),
    "a3_trajectories": (
        [("return np.array(cells, dtype=int), V[0][start] / N", "return np.array(cells, dtype=int), V[0][start] / (N - 1)")],
        {"q2", "q3"},
    ),
}


def _wrong_submission(solution: Path, dest: Path, edits) -> Path:
    """The solution notebook with ``edits`` applied to its code cells (each must match exactly once)."""
    nb = json.loads(solution.read_text())
    for old, new in edits:
        hits = 0
        for cell in nb["cells"]:
            if cell["cell_type"] == "code":
                src = "".join(cell["source"])
                hits += src.count(old)
                cell["source"] = src.replace(old, new)
        assert hits == 1, f"the mistake {old!r} must match the master's solution exactly once, found {hits}"
    dest.write_text(json.dumps(nb))
    return dest


@pytest.mark.parametrize("name", course.ASSIGNMENTS)
def test_assignment_autograder_scores(name, tmp_path):
    gen = course.generate(name, tmp_path / "dist")
    assert gen.student.exists() and gen.autograder_zip.exists()
    student_text = gen.student.read_text()
    assert "# BEGIN SOLUTION" not in student_text and "END TEST CONFIG" not in student_text

    sol = course.grade_one(name, gen.solution, tmp_path / "graded" / "solution", TIMEOUT_S)
    blank = course.grade_one(name, gen.student, tmp_path / "graded" / "blank", TIMEOUT_S)
    edits, touched = MISTAKES[name]
    wrong_nb = _wrong_submission(gen.solution, tmp_path / f"{name}.ipynb", edits)
    wrong = course.grade_one(name, wrong_nb, tmp_path / "graded" / "wrong", TIMEOUT_S)
    print(f"{name}: solution {sol.score:g}/{sol.max_score:g}, blank {blank.score:g}/{blank.max_score:g}, "
          f"wrong {wrong.score:g}/{wrong.max_score:g} {wrong.questions}")

    assert sol.status == "graded" and blank.status == "graded" and wrong.status == "graded", (sol.note, blank.note, wrong.note)
    assert sol.max_score >= 10 and len(sol.questions) >= 3
    assert sol.score == sol.max_score, course.format_feedback(sol)

    assert blank.max_score == sol.max_score
    assert all(s == 0 for s, _ in blank.questions.values()), course.format_feedback(blank)

    assert 0 < wrong.score < wrong.max_score, course.format_feedback(wrong)
    for q in touched:
        s, m = wrong.questions[q]
        assert s < m, f"the mistake should cost points on {q}: {course.format_feedback(wrong)}"
    # feedback names what went wrong, not just pass / fail
    report = course.format_feedback(wrong)
    assert "AssertionError:" in report


def test_a_roster_is_checked_whole_before_anything_is_written(tmp_path, capsys):
    roster = tmp_path / "roster.txt"
    roster.write_text("s1,Ada\n../evil\n\na/b\ns1\n  s2  \n.\n", encoding="utf-8")
    with pytest.raises(ValueError) as err:
        course.read_roster(roster)
    msg = str(err.value)
    for bad in (f"{roster} line 2: '../evil'", f"{roster} line 4: 'a/b'", f"{roster} line 5: 's1' repeats {roster} line 1",
                f"{roster} line 7: '.'"):
        assert bad in msg, msg
    assert "line 6" not in msg  # "  s2  " is the id s2
    out = tmp_path / "dist"
    assert course.main(["variants", "a1_system_model", str(roster), "--out", str(out)]) == 2
    assert "variants: " in capsys.readouterr().err and not out.exists()  # nothing generated, nothing written
    roster.write_text("s1, Ada\n  s2 \n\nb.c@d+e_f-g\n", encoding="utf-8")
    assert course.read_roster(roster) == ["s1", "s2", "b.c@d+e_f-g"]
    for text, expected in (("\n \n", "no student ids"), (b"\xff\xfe", "is not UTF-8 text")):
        (roster.write_bytes if isinstance(text, bytes) else roster.write_text)(text)
        assert course.main(["variants", "a1_system_model", str(roster), "--out", str(out)]) == 2
        assert expected in capsys.readouterr().err
    assert course.main(["variants", "a9_nothing", str(roster), "--out", str(out)]) == 2
    assert "unknown assignment 'a9_nothing'; choose from a1_system_model" in capsys.readouterr().err
    with pytest.raises(ValueError, match="repeats entry 1"):
        course.variants("a1_system_model", ["x", "x"], out)  # the function checks too, before generating
