"""Generate, distribute and grade the aisac-teach course assignments (otter-grader, no Docker).

Each assignment is one master notebook ``assignments/<name>/<name>.ipynb`` in
otter-grader's ``otter assign`` format (solutions and hidden tests in one file).

Commands (run from the repository root with the project's venv)::

    python assignments/course.py generate                      # -> assignments/dist/<name>/{student,autograder}
    python assignments/course.py variants a1_system_model roster.csv   # one notebook per student id
    python assignments/course.py grade a1_system_model submissions/    # -> gradebook.csv
    python assignments/course.py list

Grading runs student code. ``grade`` therefore runs every submission in its own
process group (``otter run``, which executes the notebook in a fresh kernel) with a
time limit, and kills the whole group when the limit is hit; a submission that
times out or crashes scores 0 with a note. Run it as an unprivileged user, on a
machine (or container) without secrets: a time limit is not a sandbox.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ASSIGNMENTS = ("a1_system_model", "a2_fractional_programming", "a3_trajectories")
DEFAULT_TIMEOUT_S = 300.0

_ID_LINE = re.compile(r'^STUDENT_ID = "[^"\n]*"$', re.M)


def master_path(name: str) -> Path:
    """The master notebook of assignment ``name``."""
    if name not in ASSIGNMENTS:
        raise ValueError(f"unknown assignment {name!r}; choose from {', '.join(ASSIGNMENTS)}")
    return HERE / name / f"{name}.ipynb"


def seed_of(student_id: str) -> int:
    """The seed a notebook derives from ``STUDENT_ID`` (the same formula as its first code cell)."""
    return int(hashlib.sha256(student_id.encode()).hexdigest()[:8], 16) % 100_000


def _otter(*args: str, timeout: float | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the otter CLI of this interpreter in its own process group; kill the group on timeout."""
    cmd = [sys.executable, "-m", "otter", *args]
    proc = subprocess.Popen(
        cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        raise subprocess.TimeoutExpired(cmd, timeout, output=out) from None
    return subprocess.CompletedProcess(cmd, proc.returncode, out, None)


# ----------------------------------------------------------------------------
# generate
# ----------------------------------------------------------------------------
@dataclass
class Generated:
    """Paths written by :func:`generate` for one assignment."""

    name: str
    student: Path  # the student notebook (solutions and hidden tests removed)
    solution: Path  # the autograder notebook (with solutions)
    autograder_zip: Path  # what ``otter run -a`` takes


def generate(name: str, out_dir: Path | None = None) -> Generated:
    """``otter assign`` the master notebook of ``name`` into ``out_dir/<name>``."""
    out_dir = Path(out_dir) if out_dir is not None else HERE / "dist"
    dest = out_dir / name
    res = _otter("assign", "--no-pdfs", str(master_path(name)), str(dest), timeout=600)
    if res.returncode != 0:
        raise RuntimeError(f"otter assign {name} failed:\n{res.stdout}")
    zips = sorted((dest / "autograder").glob(f"{name}-autograder_*.zip"))
    if not zips:
        raise RuntimeError(f"otter assign {name} wrote no autograder zip:\n{res.stdout}")
    for old in zips[:-1]:  # keep the newest when re-generating into the same folder
        old.unlink()
    return Generated(name, dest / "student" / f"{name}.ipynb", dest / "autograder" / f"{name}.ipynb", zips[-1])


def set_student_id(notebook: Path, student_id: str, dest: Path) -> Path:
    """Copy ``notebook`` to ``dest`` with its ``STUDENT_ID = "..."`` line set to ``student_id``."""
    if not re.fullmatch(r"[A-Za-z0-9_.@+-]{1,64}", student_id):
        raise ValueError(f"student id must be 1-64 characters of [A-Za-z0-9_.@+-], got {student_id!r}")
    nb = json.loads(Path(notebook).read_text())
    hits = 0
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        src = "".join(cell["source"])
        new, n = _ID_LINE.subn(f'STUDENT_ID = "{student_id}"', src)
        if n:
            cell["source"] = new.splitlines(keepends=True)
            hits += n
    if hits != 1:
        raise ValueError(f"{notebook} must hold exactly one line STUDENT_ID = \"...\", found {hits}")
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
    return dest


def student_id_of(notebook: Path) -> str | None:
    """The ``STUDENT_ID`` a (submitted) notebook holds, or None."""
    try:
        nb = json.loads(Path(notebook).read_text())
    except (OSError, ValueError):
        return None
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            m = _ID_LINE.search("".join(cell.get("source", "")))
            if m:
                return m.group(0).split('"')[1]
    return None


def variants(name: str, roster: list[str], out_dir: Path | None = None, generated: Generated | None = None) -> list[Path]:
    """One student notebook per id in ``roster``: ``<out>/<name>/students/<id>/<name>.ipynb``."""
    gen = generated or generate(name, out_dir)
    base = gen.student.parent.parent / "students"
    return [set_student_id(gen.student, sid, base / sid / f"{name}.ipynb") for sid in roster]


# ----------------------------------------------------------------------------
# grade
# ----------------------------------------------------------------------------
@dataclass
class Grade:
    """The result of grading one submission."""

    submission: str
    student_id: str | None
    score: float
    max_score: float
    questions: dict = field(default_factory=dict)  # name -> (score, max_score)
    feedback: dict = field(default_factory=dict)  # name -> otter's output text
    note: str = ""
    seconds: float = 0.0


def grade_one(autograder_zip: Path, submission: Path, out_dir: Path, timeout: float = DEFAULT_TIMEOUT_S) -> Grade:
    """Grade one notebook with ``otter run`` in a separate process group, killed after ``timeout`` s."""
    submission, out_dir = Path(submission), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sid = student_id_of(submission)
    t0 = time.perf_counter()
    try:
        res = _otter("run", "--no-logo", "-a", str(autograder_zip), "-o", str(out_dir), str(submission), timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        (out_dir / "otter.log").write_text(exc.output or "")
        return Grade(submission.name, sid, 0.0, float("nan"), note=f"timed out after {timeout:g} s",
                     seconds=time.perf_counter() - t0)
    (out_dir / "otter.log").write_text(res.stdout)
    results = out_dir / "results.json"
    if res.returncode != 0 or not results.exists():
        return Grade(submission.name, sid, 0.0, float("nan"), note=f"otter run failed (exit {res.returncode})",
                     seconds=time.perf_counter() - t0)
    data = json.loads(results.read_text())
    questions, feedback = {}, {}
    for t in data.get("tests", []):
        if "max_score" in t and t.get("name") != "Public Tests":
            questions[t["name"]] = (float(t.get("score", 0.0)), float(t["max_score"]))
            feedback[t["name"]] = t.get("output", "")
    score = sum(s for s, _ in questions.values())
    total = sum(m for _, m in questions.values())
    note = ""
    if sid is not None:
        note = f"seed {seed_of(sid)}"
    return Grade(submission.name, sid, score, total, questions, feedback, note, time.perf_counter() - t0)


def grade(name: str, submissions: list[Path], out_dir: Path, generated: Generated | None = None,
          timeout: float = DEFAULT_TIMEOUT_S) -> list[Grade]:
    """Grade every submission of assignment ``name``; write ``out_dir/gradebook.csv`` and per-submission feedback."""
    gen = generated or generate(name, Path(tempfile.mkdtemp(prefix="aisac-ag-")))
    out_dir = Path(out_dir)
    grades = []
    for sub in submissions:
        g = grade_one(gen.autograder_zip, sub, out_dir / Path(sub).stem, timeout)
        (out_dir / Path(sub).stem / "feedback.txt").write_text(format_feedback(g))
        grades.append(g)
        print(f"{g.submission}: {g.score:g} / {g.max_score:g} {g.note}".rstrip(), flush=True)
    qnames = sorted({q for g in grades for q in g.questions})
    with open(out_dir / "gradebook.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["submission", "student_id", "score", "max_score", *qnames, "note"])
        for g in grades:
            w.writerow([g.submission, g.student_id or "", g.score, g.max_score,
                        *[g.questions.get(q, (0.0, 0.0))[0] for q in qnames], g.note])
    return grades


def format_feedback(g: Grade) -> str:
    """A plain-text report for the student: score per question and the tests' messages."""
    lines = [f"{g.submission}: {g.score:g} / {g.max_score:g} points", g.note, ""]
    for q, (s, m) in g.questions.items():
        out = g.feedback.get(q, "")
        msgs = list(dict.fromkeys(m_.group(1) for m_ in _ERROR.finditer(out)))
        lines.append(f"== {q}: {s:g} / {m:g}")
        lines += [f"  - {msg}" for msg in msgs] or ["  all tests passed" if s == m else "  (see the details below)"]
    lines += ["", "Details (otter's output):", ""]
    for q in g.questions:
        lines += [f"== {q}", g.feedback.get(q, "").strip(), ""]
    return "\n".join(lines)


_ERROR = re.compile(r"^\s*((?:AssertionError|\w+Error|\w+Exception): .*)$", re.M)


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="student notebook + autograder for each assignment")
    g.add_argument("names", nargs="*", default=list(ASSIGNMENTS))
    g.add_argument("--out", type=Path, default=HERE / "dist")
    v = sub.add_parser("variants", help="one seeded student notebook per id of a roster (one id per line)")
    v.add_argument("name")
    v.add_argument("roster", type=Path)
    v.add_argument("--out", type=Path, default=HERE / "dist")
    r = sub.add_parser("grade", help="grade a folder (or list) of submitted notebooks")
    r.add_argument("name")
    r.add_argument("submissions", nargs="+", type=Path)
    r.add_argument("--out", type=Path, default=None, help="default: assignments/dist/<name>/graded")
    r.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, help="seconds per submission")
    sub.add_parser("list")
    a = ap.parse_args(argv)
    if a.cmd == "list":
        print("\n".join(ASSIGNMENTS))
    elif a.cmd == "generate":
        for name in a.names:
            gen = generate(name, a.out)
            print(f"{name}: student {gen.student}\n{' ' * len(name)}  autograder {gen.autograder_zip}")
    elif a.cmd == "variants":
        roster = [line.split(",")[0].strip() for line in a.roster.read_text().splitlines() if line.strip()]
        for path in variants(a.name, roster, a.out):
            print(path)
    elif a.cmd == "grade":
        subs = []
        for s in a.submissions:
            subs += sorted(s.glob("**/*.ipynb")) if s.is_dir() else [s]
        out = a.out or HERE / "dist" / a.name / "graded"
        gen = generate(a.name, HERE / "dist")
        grade(a.name, subs, out, gen, a.timeout)
        print(f"gradebook: {out / 'gradebook.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
