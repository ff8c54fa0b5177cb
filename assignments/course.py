"""Generate, distribute and grade the aisac-teach course assignments (otter-grader format, no Docker).

Each assignment is one master notebook ``assignments/<name>/<name>.ipynb`` in
otter-grader's ``otter assign`` format (solutions and hidden tests in one file).

Commands (run from the repository root with the project's venv)::

    python assignments/course.py generate                      # -> assignments/dist/<name>/{student,autograder}
    python assignments/course.py variants a1_system_model roster.csv   # one notebook per student id
    python assignments/course.py grade a1_system_model submissions/ --timeout 300 --out graded/
    python assignments/course.py list

Grading runs student code, so ``grade`` keeps it away from the grades
(``assignments/safegrade``): each submission's notebook executes in a sandbox
(bubblewrap where it works: no network, its own PID namespace, no view of the
repository, the tests or the instructor's folders; CPU, memory, process and wall-time
limits; the whole tree killed at the limit); the master's tests run in this process
against the student's answers, which come out of the sandbox as data (JSON and raw
arrays, never pickle). ``gradebook.csv`` is rewritten atomically after every
submission and a rerun skips what is already graded. See ``book/instructors.md``
for what this protects and what it does not.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import csv
import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the grader's own modules live next to this file (assignments/safegrade)
    sys.path.insert(0, str(HERE))

from safegrade.grading import Outcome, grade_submission  # noqa: E402
from safegrade.master import Master  # noqa: E402
from safegrade.master import parse as parse_master  # noqa: E402
from safegrade.sandbox import KINDS, Limits, SandboxUnavailable, choose, fallback_runs_as_root  # noqa: E402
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
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:  # a process outside the group still holds the pipe
            out = ""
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


_ID_RULE = "1-64 characters of [A-Za-z0-9_.@+-]"


def _valid_id(student_id: str) -> bool:
    # also a folder name of the variants: no "/", no "..", nothing a shell or a file system reads specially
    return bool(re.fullmatch(r"[A-Za-z0-9_.@+-]{1,64}", student_id)) and student_id not in (".", "..")


def set_student_id(notebook: Path, student_id: str, dest: Path) -> Path:
    """Copy ``notebook`` to ``dest`` with its ``STUDENT_ID = "..."`` line set to ``student_id``."""
    if not _valid_id(student_id):
        raise ValueError(f"student id must be {_ID_RULE}, got {student_id!r}")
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


def check_roster(roster: list[str], where=None) -> None:
    """Raise ValueError naming every bad entry of ``roster``: an id that breaks the rule, or a repeat.

    A repeated id would give two students one notebook (the second copy overwrites the first).
    ``where``: the label of each entry (default its position, from 1), e.g. a roster file's line numbers.
    """
    where = list(where) if where is not None else [f"entry {i}" for i in range(1, len(roster) + 1)]
    problems, first = [], {}
    for sid, label in zip(roster, where):
        if not _valid_id(sid):
            problems.append(f"{label}: {sid!r} is not a student id ({_ID_RULE})")
        elif sid in first:
            problems.append(f"{label}: {sid!r} repeats {first[sid]}")
        else:
            first[sid] = label
    if not roster:
        problems.append("no student ids")
    if problems:
        raise ValueError("; ".join(problems))


def read_roster(path: Path) -> list[str]:
    """The student ids of a roster file: one per line, or a CSV's first column; blank lines skipped.

    Every id is checked (:func:`check_roster`) before anything is written; the error names each bad
    line of ``path``.  The file has no header line: a first line ``id,name`` would be a student ``id``.
    """
    ids, lines = [], []
    for no, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        if line.strip():
            ids.append(line.split(",")[0].strip())
            lines.append(f"{path} line {no}")
    check_roster(ids, lines)
    return ids


def variants(name: str, roster: list[str], out_dir: Path | None = None, generated: Generated | None = None) -> list[Path]:
    """One student notebook per id in ``roster``: ``<out>/<name>/students/<id>/<name>.ipynb``.

    The whole roster is checked first (:func:`check_roster`): a bad id writes nothing.
    """
    check_roster(roster)
    gen = generated or generate(name, out_dir)
    base = gen.student.parent.parent / "students"
    return [set_student_id(gen.student, sid, base / sid / f"{name}.ipynb") for sid in roster]


# ----------------------------------------------------------------------------
# grade
# ----------------------------------------------------------------------------
@dataclass
class Grade:
    """The result of grading one submission."""

    submission: str  # its key: the path relative to the submissions folder
    student_id: str | None
    score: float
    max_score: float
    questions: dict = field(default_factory=dict)  # name -> (score, max_score)
    feedback: dict = field(default_factory=dict)  # name -> the messages of its failed test cases
    note: str = ""
    seconds: float = 0.0
    status: str = "graded"  # graded | timed out | stopped | crashed | error | rejected
    sha256: str = ""


MAX_NOTEBOOK_BYTES = 50 << 20


def _read_student_id(raw: str) -> str | None:
    """The value of a ``STUDENT_ID = "..."`` line as Python reads it (escapes included), or None."""
    m = _ID_LINE.search(raw)
    if not m:
        return None
    try:
        value = ast.literal_eval(m.group(0).split("=", 1)[1].strip())
    except (ValueError, SyntaxError):
        return None
    return value if isinstance(value, str) else None


def grade_one(master, submission: Path, out_dir: Path | None = None, timeout: float = DEFAULT_TIMEOUT_S,
              sandbox: str = "auto", limits: Limits | None = None, key: str | None = None,
              work_dir: Path | None = None) -> Grade:
    """Grade one notebook: it runs in a sandbox, the tests of ``master`` run in this process.

    ``master`` is an assignment name, a master path or a parsed :class:`safegrade.master.Master`.
    With ``out_dir``, writes ``feedback.txt``, ``results.json`` and ``notebook.log`` there.
    """
    m = _master(master)
    submission = Path(submission)
    key = key or submission.name
    limits = limits or Limits(wall_s=timeout)
    kind, _ = choose(sandbox)
    t0 = time.perf_counter()
    raw = b""
    try:
        raw = submission.read_bytes()
        if len(raw) > MAX_NOTEBOOK_BYTES:
            raise ValueError(f"larger than {MAX_NOTEBOOK_BYTES >> 20} MB")
        nb = json.loads(raw)
        if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
            raise ValueError("not a notebook (no list of cells)")
    except (OSError, ValueError, RecursionError, MemoryError) as exc:  # a JSON bomb is not a notebook either
        g = Grade(key, None, 0.0, m.max_score, {q.name: (0.0, q.points) for q in m.questions if not q.manual},
                  note=f"not graded: {exc}", status="rejected", sha256=hashlib.sha256(raw).hexdigest())
        _write_feedback(g, None, out_dir)
        return g
    sha = hashlib.sha256(raw).hexdigest()
    code = "\n".join(_cell_text(c) for c in nb["cells"] if isinstance(c, dict) and c.get("cell_type") == "code")
    sid = _read_student_id(code)
    try:
        res = grade_submission(m, submission, sid if sid is not None else m.default_student_id, kind, limits,
                               work_dir)
    except Exception as exc:  # the grader's own failure on this submission (e.g. the sandbox would not start)
        res = Outcome("error", f"the grader failed on this submission: {type(exc).__name__}: {str(exc)[:300]}",
                      sandbox=kind)
    questions, feedback = {}, {}
    for q in m.questions:
        if q.manual:
            continue
        rs = [r for r in res.cases if r.question == q.name]
        questions[q.name] = (float(sum(r.points for r in rs)), float(q.points))
        feedback[q.name] = [f"{'hidden' if r.hidden else 'public'} test {r.index + 1}: {r.message}" for r in rs if not r.passed]
    notes = []
    if res.status != "graded":
        notes.append(f"{res.status}: {res.reason}")
    if sid is None:
        notes.append("no STUDENT_ID line found: graded with the master's default id")
    else:
        notes.append(f"seed {seed_of(sid)}")
        if not _SAFE_ID.fullmatch(sid):
            notes.append("STUDENT_ID is not of the roster form [A-Za-z0-9_.@+-]{1,64}")
    g = Grade(key, sid, sum(s for s, _ in questions.values()), m.max_score, questions, feedback, "; ".join(notes),
              time.perf_counter() - t0, res.status, sha)
    _write_feedback(g, res, out_dir)
    return g


def _cell_text(cell: dict) -> str:
    src = cell.get("source", "")
    if isinstance(src, list):
        return "".join(x for x in src if isinstance(x, str))
    return src if isinstance(src, str) else ""


def _csv_safe(text: str) -> str:
    """An id that is not of the roster form is written so that a spreadsheet shows it as text."""
    if _SAFE_ID.fullmatch(text):
        return text
    return "'" + text.replace("\n", " ") if text[:1] in ("=", "+", "-", "@", "\t", "\r") else text.replace("\n", " ")


_SAFE_ID = re.compile(r"[A-Za-z0-9_.@+-]{1,64}")


def _master(master) -> Master:
    if isinstance(master, Master):
        return master
    if isinstance(master, str) and (master in ASSIGNMENTS or not Path(master).is_file()):
        return parse_master(master_path(master), master)  # (a ValueError naming the choices if unknown)
    return parse_master(Path(master))  # any master notebook in otter's format


def _write_feedback(g: Grade, res, out_dir: Path | None) -> None:
    if out_dir is None:
        return
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _atomic_write(out_dir / "feedback.txt", format_feedback(g, res))
    doc = {"submission": g.submission, "student_id": g.student_id, "score": g.score, "max_score": g.max_score,
           "status": g.status, "note": g.note, "sha256": g.sha256, "seconds": round(g.seconds, 3),
           "questions": {q: {"score": s, "max_score": mx, "failed": g.feedback.get(q, [])}
                         for q, (s, mx) in g.questions.items()},
           "sandbox": res.sandbox if res else None,
           "cell_errors": res.cell_errors if res else []}
    _atomic_write(out_dir / "results.json", json.dumps(doc, indent=1))
    if res is not None:
        _atomic_write(out_dir / "notebook.log", res.log)


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half a file on disk."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def submission_keys(paths: list[Path]) -> list[tuple[str, Path]]:
    """(key, path) for every notebook under ``paths``: the key is the path relative to the common folder.

    Two students' ``<id>/<name>.ipynb`` get different keys (``s1/a1.ipynb``, ``s2/a1.ipynb``): outputs are
    never keyed by the file stem alone.
    """
    return [(k, p) for k, p, _ in _collect(paths)]


def _collect(paths: list[Path]) -> list[tuple[str, Path, Path]]:
    """(key, absolute path, the folder or file it was found under) for every notebook under ``paths``."""
    found = []
    roots = []
    for p in paths:
        p = Path(p).absolute()
        if p.is_dir():
            roots.append(p)
            found += [(f, p) for f in sorted(p.glob("**/*.ipynb")) if ".ipynb_checkpoints" not in f.parts]
        elif p.exists():
            roots.append(p.parent)
            found.append((p, p))
        else:
            raise ValueError(f"submissions: {p} does not exist")
    if not found:
        return []
    base = Path(os.path.commonpath([str(r) for r in roots]))
    seen, out = set(), []
    for f, root in found:
        if f not in seen:
            seen.add(f)
            out.append((f.relative_to(base).as_posix(), f, root))
    return out


def _escapes(path: Path, root: Path) -> str | None:
    """Why ``path`` must not be graded (a link, or it leads out of ``root``), or None."""
    if path.is_symlink():
        return "it is a symbolic link"
    real, top = os.path.realpath(path), os.path.realpath(root)
    if real != top and not real.startswith(top.rstrip("/") + "/"):
        return "it leads outside the submissions folder"
    if not os.path.isfile(real):
        return "it is not a regular file"
    return None


def _feedback_dir(out_dir: Path, key: str) -> Path:
    rel = key[: -len(".ipynb")] if key.endswith(".ipynb") else key
    return out_dir / "feedback" / rel


GRADEBOOK_FIXED = ["submission", "student_id", "seed", "score", "max_score"]
GRADEBOOK_TAIL = ["status", "note", "seconds", "sha256"]


def _read_gradebook(path: Path) -> dict:
    if not path.exists():
        return {}
    with open(path, newline="") as f:
        return {row["submission"]: row for row in csv.DictReader(f) if row.get("submission")}


def _gradebook_row(g: Grade, qnames: list[str]) -> dict:
    row = {"submission": g.submission, "student_id": _csv_safe(g.student_id or ""),
           "seed": seed_of(g.student_id) if g.student_id is not None else "", "score": g.score,
           "max_score": g.max_score, "status": g.status, "note": g.note, "seconds": f"{g.seconds:.1f}",
           "sha256": g.sha256}
    row.update({q: g.questions.get(q, (0.0, 0.0))[0] for q in qnames})
    return row


def _write_gradebook(path: Path, rows: dict, qnames: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=GRADEBOOK_FIXED + qnames + GRADEBOOK_TAIL, extrasaction="ignore")
    w.writeheader()
    for key in sorted(rows):
        w.writerow(rows[key])
    _atomic_write(path, buf.getvalue())


def grade(name: str, submissions: list[Path], out_dir: Path, generated: Generated | None = None,
          timeout: float = DEFAULT_TIMEOUT_S, sandbox: str = "auto", limits: Limits | None = None,
          regrade: bool = False) -> list[Grade]:
    """Grade every submission of assignment ``name`` into ``out_dir``.

    ``out_dir/gradebook.csv`` is rewritten (atomically) after every submission, so a crash or a kill of
    the grader loses nothing graded; a rerun skips the submissions already in it with the same content
    (``regrade=True`` grades them again). Per submission: ``out_dir/feedback/<key without .ipynb>/``
    holds ``feedback.txt``, ``results.json`` and ``notebook.log``. ``out_dir/summary.txt`` lists every
    submission that timed out, crashed or could not be graded, with the reason. ``generated`` is
    accepted for backward compatibility and not needed: the tests come from the master.
    """
    m = _master(name)
    collected = _collect(submissions)  # bad paths are reported before anything starts
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kind, warning = choose(sandbox)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    if fallback_runs_as_root(kind):
        print(f"WARNING: with --sandbox {kind} the submissions run AS ROOT here: the Python installation "
              f"({sys.base_prefix}) or the package is not readable by another user id, so the grader cannot drop "
              "to a fresh one. Install bubblewrap.", file=sys.stderr, flush=True)
    print(f"sandbox: {kind}", flush=True)
    book = out_dir / "gradebook.csv"
    qnames = [q.name for q in m.questions if not q.manual]
    rows = _read_gradebook(book)
    grades, skipped = [], 0
    limits = limits or Limits(wall_s=timeout)
    # the sandboxes' temporary folders (each a copy of one notebook) live here; a killed run leaves its
    # copy behind, the next run removes it
    work = out_dir / ".work"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    os.chmod(work, 0o755)
    for key, path, root in collected:
        why = _escapes(path, root)
        try:
            sha = hashlib.sha256(Path(path).read_bytes()).hexdigest() if why is None else ""
        except OSError:
            sha = ""
        old = rows.get(key)
        if old is not None and not regrade and old.get("sha256") == sha and sha:
            skipped += 1
            continue
        if why is not None:  # e.g. a link to the master: never graded, never copied
            g = Grade(key, None, 0.0, m.max_score, {q.name: (0.0, q.points) for q in m.questions if not q.manual},
                      note=f"not graded: {why}", status="rejected")
            _write_feedback(g, None, _feedback_dir(out_dir, key))
        else:
            g = grade_one(m, path, _feedback_dir(out_dir, key), timeout, kind, limits, key, work)
        rows[key] = _gradebook_row(g, qnames)
        _write_gradebook(book, rows, qnames)  # row by row: what is graded stays graded
        grades.append(g)
        print(f"{g.submission}: {g.score:g} / {g.max_score:g} {g.note}".rstrip(), flush=True)
    if skipped:
        print(f"skipped {skipped} submission(s) already in {book} (unchanged; --regrade grades them again)")
    bad = {k: r for k, r in rows.items() if r.get("status") not in ("graded", None)}
    lines = [f"{k}: {r['note']}" for k, r in sorted(bad.items())]
    _atomic_write(out_dir / "summary.txt",
                  f"{len(rows)} submission(s) in the gradebook, {len(bad)} not graded normally\n" + "\n".join(lines) + "\n")
    if lines:
        print("not graded normally:\n  " + "\n  ".join(lines), flush=True)
    if not book.exists():
        _write_gradebook(book, rows, qnames)
    shutil.rmtree(work, ignore_errors=True)
    return grades


def format_feedback(g: Grade, res=None) -> str:
    """A plain-text report for the student: score per question and the message of every failed test."""
    lines = [f"{g.submission}: {g.score:g} / {g.max_score:g} points", g.note, ""]
    for q, (s, mx) in g.questions.items():
        lines.append(f"== {q}: {s:g} / {mx:g}")
        lines += [f"  - {msg}" for msg in g.feedback.get(q, [])] or ["  all tests passed"]
    if res is not None and res.cell_errors:
        lines += ["", "Cells of your notebook that raised an error (counted among code cells, from 0):"]
        lines += [f"  cell {i}: {e}" for i, e in res.cell_errors]
    return "\n".join(lines) + "\n"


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
    r = sub.add_parser("grade", help="grade a folder (or list) of submitted notebooks, each in a sandbox")
    r.add_argument("name", help="an assignment name, or the path of any master notebook in otter's format")
    r.add_argument("submissions", nargs="+", type=Path)
    r.add_argument("--out", type=Path, default=None, help="default: assignments/dist/<name>/graded")
    r.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                   help="wall-time seconds per submission (notebook and tests); also its CPU-time limit")
    r.add_argument("--sandbox", choices=KINDS, default="auto",
                   help="bwrap (bubblewrap), unshare, rlimit (limits only); auto: the best that works here")
    r.add_argument("--memory-mb", type=int, default=Limits.memory_mb, help="address space per process")
    r.add_argument("--max-procs", type=int, default=Limits.max_procs, help="processes and threads per submission")
    r.add_argument("--regrade", action="store_true", help="grade again what the gradebook already holds")
    sub.add_parser("list")
    a = ap.parse_args(argv)
    if a.cmd == "list":
        print("\n".join(ASSIGNMENTS))
    elif a.cmd == "generate":
        for name in a.names:
            gen = generate(name, a.out)
            print(f"{name}: student {gen.student}\n{' ' * len(name)}  autograder {gen.autograder_zip}")
    elif a.cmd == "variants":
        try:
            master_path(a.name)  # its check of the name, before the roster is read
            roster = read_roster(a.roster)
        except UnicodeDecodeError:
            print(f"variants: {a.roster} is not UTF-8 text (one student id per line)", file=sys.stderr)
            return 2
        except (OSError, ValueError) as exc:
            print(f"variants: {getattr(exc, 'strerror', None) or exc}"
                  + (f": {exc.filename}" if getattr(exc, "filename", None) else ""), file=sys.stderr)
            return 2
        for path in variants(a.name, roster, a.out):
            print(path)
    elif a.cmd == "grade":
        out = a.out or HERE / "dist" / Path(a.name).stem / "graded"
        try:
            limits = Limits(wall_s=a.timeout, memory_mb=a.memory_mb, max_procs=a.max_procs)
        except ValueError as exc:  # name the option, not the field
            msg = str(exc).replace("Limits.wall_s", "--timeout").replace("Limits.memory_mb", "--memory-mb")
            print(f"grade: {msg.replace('Limits.max_procs', '--max-procs')}", file=sys.stderr)
            return 2
        try:
            grade(a.name, a.submissions, out, None, a.timeout, a.sandbox, limits, a.regrade)
        except (ValueError, SandboxUnavailable) as exc:
            print(f"grade: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:  # --out on a file, an unwritable folder, ...
            print(f"grade: {exc.strerror or exc}: {exc.filename or ''} (check --out and the submissions)", file=sys.stderr)
            return 2
        print(f"gradebook: {out / 'gradebook.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
