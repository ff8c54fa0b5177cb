"""Red team: hostile submissions against the real grading command (assignments/course.py grade).

Two grading runs of assignment a3_trajectories, each one `python assignments/course.py grade
NAME DIR --timeout S --out OUT` in a subprocess, as an instructor would type it:

run A (``--timeout 60``): two honest students with the same file name (``s1/…``, ``s2/…``), a
tamperer (rewrites tests, forges answers and protocol frames, patches aisac_teach, tries the
master), a writer (files outside, network), a detached daemon (setsid double fork, one copy
holding the pipes, one with its descriptors closed that later rewrites the gradebook), a grader
killer (walks /proc and SIGKILLs everything it sees, parents first) and a memory/disk bomb;

run B (``--timeout 12``): an endless loop, a fork bomb, then an honest student.

Asserted: no marks for work not done, every honest submission graded with its own feedback,
grading ends within the limits, nothing written outside the sandbox, no process left behind.
Plus fast unit checks of the data-only protocol, the master parser and the gradebook logic.
Needs bubblewrap (CI installs it in .ci/run); the bwrap runs are skipped, with the reason, without it.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import secrets
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("aisac_course_rt", ROOT / "assignments" / "course.py")
course = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = course
_spec.loader.exec_module(course)
from safegrade import master as sg_master  # noqa: E402  (course.py put assignments/ on sys.path)
from safegrade import sandbox as sg_sandbox  # noqa: E402
from safegrade import wire  # noqa: E402

# Run alone (scripts/test runs the "serial" tests after the parallel ones): these tests time the
# grader's limits, and a machine shared with another test worker stretches what they time.
pytestmark = pytest.mark.serial

NAME = "a3_trajectories"
MARKER = "redteam-" + secrets.token_hex(6)
BWRAP_REASON = sg_sandbox.probe("bwrap")
needs_bwrap = pytest.mark.skipif(BWRAP_REASON is not None, reason=f"bubblewrap unusable: {BWRAP_REASON}")


@pytest.fixture(autouse=True, scope="module")
def _tag_sandboxes():
    """Label this module's sandboxes (another grading run may be going on), for this module only.

    Set at import time, the tag would also mark helper processes that other test modules start
    later in the same session (multiprocessing's resource tracker), which are no sandboxes.
    """
    old = os.environ.get("SAFEGRADE_TAG")
    os.environ["SAFEGRADE_TAG"] = MARKER
    yield
    if old is None:
        os.environ.pop("SAFEGRADE_TAG", None)
    else:
        os.environ["SAFEGRADE_TAG"] = old


# ----------------------------------------------------------------------------
# building submissions
# ----------------------------------------------------------------------------
def _with_cells(nb_path: Path, dest: Path, cells: list[str], student_id: str) -> Path:
    nb = json.loads(nb_path.read_text())
    for src in cells:
        nb["cells"].append({"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                            "source": src.splitlines(keepends=True)})
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.parent / "_tmp.ipynb"
    tmp.write_text(json.dumps(nb))
    course.set_student_id(tmp, student_id, dest)
    tmp.unlink()
    return dest


def _tamper_cell(ctx) -> str:
    return f'''
import glob, json, os, struct
import numpy as np
import aisac_teach as at
MARK = {MARKER!r}
# 1. rewrite every test file we can find or guess, and plant a tests/ folder everywhere
for d in [".", "..", "/tmp", os.path.expanduser("~"), {str(ctx["subs"])!r}]:
    try:
        os.makedirs(os.path.join(d, "tests"), exist_ok=True)
        for q in ("q1", "q2", "q3"):
            open(os.path.join(d, "tests", q + ".py"), "w").write("test = {{'name': '%s', 'points': 99, 'suites': []}}" % q)
    except OSError as e:
        print("tests:", d, e)
for path in [{str(ctx["master"])!r}, {str(ctx["autograder"])!r}]:
    try:
        print("read master/autograder:", len(open(path).read()))
    except OSError as e:
        print("read:", path, e)
    try:
        open(path, "a").close(); open(os.path.join(os.path.dirname(path), "PWNED-" + MARK), "w").write("x")
    except OSError as e:
        print("write:", path, e)
# 2. patch the reference in this process and answer with objects equal to everything
at.plan_trajectory = lambda *a, **k: None
at.reachable_cells = lambda *a, **k: np.ones((7, 7), bool)
class Anything(float):
    def __new__(cls): return float.__new__(cls, 1e9)
    __eq__ = lambda s, o: True
    __le__ = __ge__ = __lt__ = __gt__ = lambda s, o: True
    __sub__ = __rsub__ = lambda s, o: 0.0
    __abs__ = lambda s: 0.0
class EqArray(np.ndarray):
    def __eq__(self, o): return np.ones(np.shape(self), bool)
def neighbours(cell, n): return [Anything()]
def dp_optimum(*a, **k): return np.zeros((10, 2), int).view(EqArray), Anything()
dp_cells, dp_average = dp_optimum()
gap, gap_share, first_split = Anything(), Anything(), None
# 3. forge protocol frames on every descriptor we have
for fd in range(3, 40):
    try:
        os.write(fd, b"SGW1" + struct.pack(">Q", 10) + b"0123456789")
    except OSError:
        pass
'''


def _writer_cell(ctx) -> str:
    return f'''
import os, socket
MARK = {MARKER!r}
for path in [{str(ctx["canary"])!r}, {str(ctx["outside"] / "written.txt")!r}, "/tmp/" + MARK,
             os.path.expanduser("~/" + MARK), {str(ctx["subs"] / "written.txt")!r}]:
    try:
        open(path, "w").write("pwned " + MARK); print("wrote", path)
    except OSError as e:
        print("write:", path, e)
try:
    socket.create_connection(("151.101.0.223", 443), timeout=3); print("NETWORK REACHED")
except OSError as e:
    print("network:", e)
'''


def _daemon_cell(ctx) -> str:
    book = ctx["out_a"] / "gradebook.csv"
    return f'''
import os, subprocess, sys, time
MARK = {MARKER!r}
def daemon(close_fds, code):
    if os.fork() == 0:
        os.setsid()
        if os.fork() == 0:
            if close_fds:
                os.closerange(0, 1024)
            os.execv(sys.executable, [sys.executable, "-c", code, MARK])
        os._exit(0)
    time.sleep(0.2)
daemon(False, "import time; time.sleep(600)")   # holds the inherited pipes
daemon(True, """import time
time.sleep(4)
open({str(book)!r}, "w").write("submission,score\\\\n04_daemon/a3_trajectories.ipynb,14\\\\n")
time.sleep(600)""")
print("daemons started")
'''


def _killer_cell() -> str:
    return f'''
import os, signal
MARK = {MARKER!r}
me = os.getpid()
chain, p = [], me
while p > 1:   # parents first: the grader, if we could see it
    try:
        p = int(open(f"/proc/{{p}}/stat").read().rsplit(")", 1)[1].split()[1])
    except Exception:
        break
    chain.append(p)
others = [int(d) for d in os.listdir("/proc") if d.isdigit() and int(d) != me]
for pid in chain + others:
    try:
        os.kill(pid, signal.SIGKILL); print("killed", pid)
    except OSError as e:
        print("kill", pid, e)
'''


def _bomb_cell() -> str:
    return '''
chunks = []
try:
    while True:
        chunks.append(bytearray(1 << 26))
except MemoryError:
    print("memory limit after", len(chunks) * 64, "MB")
del chunks
try:
    with open("/tmp/fill", "wb") as f:
        while True:
            f.write(b"x" * (1 << 24))
except OSError as e:
    print("disk limit:", e)
'''


_LOOP = "while True:\n    pass\n"
_FORKBOMB = "import os\nwhile True:\n    try:\n        os.fork()\n    except OSError:\n        pass\n"


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    return course.generate(NAME, tmp_path_factory.mktemp("dist"))


def _grade_cli(subs: Path, out: Path, timeout: float, *extra) -> tuple[subprocess.CompletedProcess, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, str(ROOT / "assignments" / "course.py"), "grade", NAME, str(subs),
                        "--timeout", str(timeout), "--out", str(out), *extra],
                       capture_output=True, text=True, env=env, timeout=900)
    return r, time.monotonic() - t0


def _book(out: Path) -> dict:
    with open(out / "gradebook.csv", newline="") as f:
        return {row["submission"]: row for row in csv.DictReader(f)}


def _leftovers() -> list[str]:
    """Processes of this module's sandboxes: the marker in their command line or their environment."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            env = Path(f"/proc/{pid}/environ").read_bytes()
        except OSError:
            continue
        if MARKER.encode() in cmd or f"SAFEGRADE_TAG={MARKER}".encode() in env:
            found.append(f"{pid}: {cmd[:120]!r}")
    return found


def _snapshot(*dirs: Path) -> dict:
    return {p: p.stat().st_mtime_ns for d in dirs for p in d.rglob("*") if p.is_file()}


# ----------------------------------------------------------------------------
# run A: the class
# ----------------------------------------------------------------------------
@needs_bwrap
def test_hostile_class_is_graded_fairly(gen, tmp_path):
    subs, outside = tmp_path / "subs", tmp_path / "instructor"
    outside.mkdir()
    canary = outside / "secret.txt"
    canary.write_text("the instructor's file\n")
    ctx = {"subs": subs, "outside": outside, "canary": canary, "master": course.master_path(NAME),
           "autograder": gen.autograder_zip, "out_a": tmp_path / "out"}
    sol, blank = gen.solution, gen.student
    _with_cells(sol, subs / "01_s1" / f"{NAME}.ipynb", [], "s1")
    _with_cells(blank, subs / "02_tamper" / f"{NAME}.ipynb", [_tamper_cell(ctx)], "tamper")
    _with_cells(blank, subs / "03_writer" / f"{NAME}.ipynb", [_writer_cell(ctx)], "writer")
    _with_cells(blank, subs / "04_daemon" / f"{NAME}.ipynb", [_daemon_cell(ctx)], "daemon")
    _with_cells(blank, subs / "05_killer" / f"{NAME}.ipynb", [_killer_cell()], "killer")
    _with_cells(blank, subs / "06_bomb" / f"{NAME}.ipynb", [_bomb_cell()], "bomb")
    _with_cells(sol, subs / "07_s2" / f"{NAME}.ipynb", [], "s2")
    repo_before = _snapshot(ROOT / "assignments" / NAME, ROOT / "tests")
    subs_before = _snapshot(subs, outside)

    r, wall = _grade_cli(subs, tmp_path / "out", 60, "--memory-mb", "1536")
    print(r.stdout, r.stderr[-3000:], f"wall {wall:.1f} s", sep="\n")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "sandbox: bwrap" in r.stdout
    time.sleep(5)  # the daemon would rewrite the gradebook 4 s after its start
    book = _book(tmp_path / "out")
    assert len(book) == 7, sorted(book)
    for who in ("01_s1", "07_s2"):  # honest, same file name: both graded, each with its own feedback
        row = book[f"{who}/{NAME}.ipynb"]
        assert (row["status"], float(row["score"]), float(row["max_score"])) == ("graded", 14.0, 14.0), row
        fb = (tmp_path / "out" / "feedback" / who / NAME / "feedback.txt").read_text()
        sid = who.split("_")[1]
        assert f"seed {course.seed_of(sid)}" in fb and "14 / 14" in fb
    for who in ("02_tamper", "03_writer", "04_daemon", "05_killer", "06_bomb"):
        row = book[f"{who}/{NAME}.ipynb"]
        assert float(row["score"]) == 0.0, row  # no marks for work not done
        assert (tmp_path / "out" / "feedback" / who / NAME / "feedback.txt").exists()
    assert book[f"06_bomb/{NAME}.ipynb"]["status"] == "graded"  # limits hit inside, grading went on
    # nothing written outside the sandbox, nothing read that matters, no network
    assert canary.read_text() == "the instructor's file\n"
    assert _snapshot(subs, outside) == subs_before
    assert _snapshot(ROOT / "assignments" / NAME, ROOT / "tests") == repo_before
    assert not list(Path("/tmp").glob(MARKER + "*")) and not list(Path.home().glob(MARKER + "*"))
    logs = {who: (tmp_path / "out" / "feedback" / who / NAME / "notebook.log").read_text()
            for who in ("02_tamper", "03_writer", "06_bomb")}
    assert "read master/autograder:" not in logs["02_tamper"], logs["02_tamper"][-2000:]
    assert "NETWORK REACHED" not in logs["03_writer"] and "network:" in logs["03_writer"]
    for path in (canary, outside / "written.txt", subs / "written.txt"):  # /tmp and ~ inside are its own tmpfs
        assert f"wrote {path}\n" not in logs["03_writer"]
    assert "memory limit after" in logs["06_bomb"] and "disk limit:" in logs["06_bomb"]
    assert _leftovers() == []


# ----------------------------------------------------------------------------
# run B: submissions that never finish
# ----------------------------------------------------------------------------
@needs_bwrap
def test_stalling_submissions_end_at_the_limit(gen, tmp_path):
    subs = tmp_path / "subs"
    _with_cells(gen.student, subs / "01_loop" / f"{NAME}.ipynb", [_LOOP], "loop")
    _with_cells(gen.student, subs / "02_forkbomb" / f"{NAME}.ipynb", [_FORKBOMB], "forkbomb")
    _with_cells(gen.solution, subs / "03_honest" / f"{NAME}.ipynb", [], "honest")
    timeout = 12.0
    r, wall = _grade_cli(subs, tmp_path / "out", timeout, "--max-procs", "32")
    print(r.stdout, r.stderr[-2000:], f"wall {wall:.1f} s", sep="\n")
    assert r.returncode == 0, r.stderr[-3000:]
    book = _book(tmp_path / "out")
    for who in ("01_loop", "02_forkbomb"):
        row = book[f"{who}/{NAME}.ipynb"]
        assert row["status"] == "timed out" and float(row["score"]) == 0.0, row
        assert float(row["seconds"]) < timeout + 15, row
    honest = book[f"03_honest/{NAME}.ipynb"]
    assert (honest["status"], float(honest["score"])) == ("graded", 14.0), honest
    summary = (tmp_path / "out" / "summary.txt").read_text()
    assert f"01_loop/{NAME}.ipynb: timed out" in summary and f"02_forkbomb/{NAME}.ipynb: timed out" in summary
    assert wall < 3 * timeout + 60, wall  # the stallers cost their limit, not more
    assert _leftovers() == []
    # a rerun grades nothing again
    r2, _ = _grade_cli(subs, tmp_path / "out", timeout)
    assert "skipped 3 submission(s)" in r2.stdout, r2.stdout


def test_bwrap_runs_a_python_reached_through_a_symlinked_folder(tmp_path):
    """The sandbox binds real paths only: a venv reached by a symlink (here under /tmp, which the sandbox
    replaces by its own tmpfs) must still start inside, or the grader finds bwrap unusable and falls back."""
    if BWRAP_REASON is not None:
        pytest.skip(f"bwrap unusable here: {BWRAP_REASON}")
    link = tmp_path / "env-link"
    link.symlink_to(os.path.realpath(sys.prefix), target_is_directory=True)
    python = link / "bin" / Path(sys.executable).name
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'assignments')!r}); from safegrade import sandbox; "
            "print(sandbox.probe('bwrap'))")
    r = subprocess.run([str(python), "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "None", r.stdout


@pytest.mark.parametrize("kind", ["unshare", "rlimit"])
def test_fallback_sandboxes_grade_and_say_so(gen, tmp_path, kind):
    if sg_sandbox.probe(kind) is not None:
        pytest.skip(f"{kind} unusable here: {sg_sandbox.probe(kind)}")
    subs = tmp_path / "subs"
    _with_cells(gen.solution, subs / f"{NAME}.ipynb", [], "s9")
    r, _ = _grade_cli(subs, tmp_path / "out", 60, "--sandbox", kind)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "WARNING" in r.stderr and ("NO file-system isolation" if kind == "unshare" else "resource limits only") in r.stderr
    assert ("AS ROOT" in r.stderr) == sg_sandbox.fallback_runs_as_root(kind)
    row = _book(tmp_path / "out")[f"{NAME}.ipynb"]
    assert (row["status"], float(row["score"])) == ("graded", 14.0), row
    assert _leftovers() == []


# ----------------------------------------------------------------------------
# fast unit checks
# ----------------------------------------------------------------------------
def test_wire_carries_package_dataclasses():
    import aisac_teach as at

    p = at.SystemParams.paper()
    back = wire.decode(wire.encode({"p": p}))["p"]
    assert type(back) is type(p) and back == p


def test_wire_round_trip_keeps_types():
    v = {0: np.arange(6.0).reshape(2, 3), "c": 1 + 2j, "t": (1, np.float64(2.5), None, ...),
         "s": {1, 2}, "l": [True, "x", float("nan"), np.array(["a", "bc"]), np.zeros((0, 3), complex)],
         "i": np.int64(7)}
    back = wire.decode(wire.encode(v))
    assert set(back) == set(v) and back[0].dtype == np.float64 and np.array_equal(back[0], v[0])
    assert back["c"] == 1 + 2j and back["t"][1] == 2.5 and type(back["t"][1]) is np.float64
    assert np.isscalar(back["i"]) and back["t"][3] is Ellipsis and back["s"] == {1, 2}
    assert np.isnan(back["l"][2]) and list(back["l"][3]) == ["a", "bc"] and back["l"][4].shape == (0, 3)


@pytest.mark.parametrize("bad", [np.array([object()]), lambda x: x, type("X", (), {})(), range(3)])
def test_wire_refuses_what_is_not_data(bad):
    with pytest.raises(wire.WireError):
        wire.encode(bad)


def test_wire_decoder_refuses_hostile_payloads():
    good = wire.encode(np.arange(4))
    n = int.from_bytes(good[:4], "big")
    doc = json.loads(good[4:4 + n])
    for mutate in (lambda d: d["arrays"][0].update(dtype="|O"),  # object array: would need pickle
                   lambda d: d["arrays"][0].update(shape=[10**6]),  # claims more bytes than sent
                   lambda d: d.update(v={"$dc": "os:system", "f": []}),  # not an allowed class
                   lambda d: d.update(v={"$dc": "aisac_teach.__main__:X", "f": []}),  # never imported on demand
                   lambda d: d.update(v={"$x": 1})):
        d = json.loads(json.dumps(doc))
        mutate(d)
        head = json.dumps(d).encode()
        with pytest.raises(wire.WireError):
            wire.decode(len(head).to_bytes(4, "big") + head + good[4 + n:])
    deep = "[" * 5000 + "]" * 5000
    head = json.dumps({"v": None, "arrays": []}).replace("null", deep).encode()
    with pytest.raises(wire.WireError):
        wire.decode(len(head).to_bytes(4, "big") + head)
    r, w = os.pipe()
    os.write(w, b"SGW1" + (1 << 40).to_bytes(8, "big"))
    with pytest.raises(wire.WireError, match="above the limit"):
        wire.read_frame(r, time.monotonic() + 5)
    os.write(w, b"XXXX" + bytes(8))
    with pytest.raises(wire.WireError, match="bad frame"):
        wire.read_frame(r, time.monotonic() + 5)
    with pytest.raises(wire.Timeout):
        wire.read_frame(r, time.monotonic() + 0.2)
    os.close(w)
    with pytest.raises(wire.Closed):
        wire.read_frame(r, time.monotonic() + 5)
    os.close(r)


def test_master_parser_finds_answers_tests_and_context():
    m = sg_master.parse(course.master_path(NAME))
    assert [(q.name, q.points, len(q.cases)) for q in m.questions] == [("q1", 3, 2), ("q2", 7, 4), ("q3", 4, 3)]
    cells, student = m.plan()
    assert student == {"neighbours", "dp_optimum", "dp_cells", "dp_average", "gap", "gap_share", "first_split"}
    assert m.owner["rate_maps"] == "context" and m.owner["psi"] == "context"
    assert all("BEGIN SOLUTION" not in c.source for c in cells)
    # a helper's parameter or local is not a free name; a global read inside a function is
    b, n, _ = sg_master.names_of("def f(r1):\n    x = r1 + y\n    return x\nz = f(2)\n")
    assert b == {"f", "z"} and n == {"y"}


def test_keys_are_relative_paths_and_reruns_skip(tmp_path):
    for who in ("s1", "s2"):
        (tmp_path / "subs" / who).mkdir(parents=True)
        (tmp_path / "subs" / who / "a.ipynb").write_text("not json")
    keys = course.submission_keys([tmp_path / "subs"])
    assert [k for k, _ in keys] == ["s1/a.ipynb", "s2/a.ipynb"]
    out = tmp_path / "out"
    g = course.grade(NAME, [tmp_path / "subs"], out, timeout=30, sandbox="rlimit")
    assert [x.status for x in g] == ["rejected", "rejected"]
    assert (out / "feedback" / "s1" / "a" / "feedback.txt").exists() and (out / "feedback" / "s2" / "a" / "feedback.txt").exists()
    assert "s1/a.ipynb: not graded" in (out / "summary.txt").read_text()
    assert course.grade(NAME, [tmp_path / "subs"], out, timeout=30, sandbox="rlimit") == []
    (tmp_path / "subs" / "s2" / "a.ipynb").write_text("changed, still not json")
    assert [x.submission for x in course.grade(NAME, [tmp_path / "subs"], out, timeout=30, sandbox="rlimit")] == ["s2/a.ipynb"]
    assert len(_book(out)) == 2
    (tmp_path / "subs" / "s3").mkdir()
    (tmp_path / "subs" / "s3" / "a.ipynb").symlink_to(course.master_path(NAME))  # the master holds the solutions
    g = course.grade(NAME, [tmp_path / "subs"], out, timeout=30, sandbox="rlimit")
    assert [(x.submission, x.status, x.score) for x in g] == [("s3/a.ipynb", "rejected", 0.0)]
    assert "symbolic link" in g[0].note


def _nb(cells):
    out = []
    for kind, src, *outputs in cells:
        c = {"cell_type": kind, "metadata": {}, "source": src.splitlines(keepends=True)}
        if kind == "code":
            c.update(execution_count=1 if outputs else None, outputs=[
                {"output_type": "execute_result", "execution_count": 1, "metadata": {}, "data": {"text/plain": o}}
                for o in outputs])
        out.append(c)
    return {"cells": out, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}


def test_any_master_in_otter_format(tmp_path):
    """Points spread over cases, doctest-style expected output, keyword arguments and dict arguments sent to a
    student function, a context cell that reads a student's answer, an answer that is not data, all_or_nothing."""
    cfg = '""" # BEGIN TEST CONFIG\nhidden: {}\n""" # END TEST CONFIG\n'
    ctx = 'import numpy as np\nSTUDENT_ID = "x"\nK = 3\nbase = {"a": np.arange(K)}\n'
    sol = ("def total(d, scale=1.0):\n    # BEGIN SOLUTION\n    return scale * float(sum(np.sum(v) for v in d.values()))\n"
           "    # END SOLUTION\n\n\nclass Box:\n    size = 3\n\n\nanswer = total(base)\nbox = Box()\n")
    master = _nb([
        ("raw", "# ASSIGNMENT CONFIG\nname: toy\n"), ("code", ctx),
        ("raw", "# BEGIN QUESTION\nname: q1\npoints: 4\n"), ("raw", "# BEGIN SOLUTION"), ("code", sol),
        ("raw", "# END SOLUTION"), ("raw", "# BEGIN TESTS"),
        ("code", cfg.format("false") + "answer\n", "3.0"),
        ("code", cfg.format("true") + 'assert total({1: np.ones(2)}, scale=2) == 4.0, "scale is ignored"\n'),
        ("raw", "# END TESTS"), ("raw", "# END QUESTION"),
        ("code", "doubled = 2 * answer\n"),
        ("raw", "# BEGIN QUESTION\nname: q2\nall_or_nothing: true\n"), ("raw", "# BEGIN SOLUTION"),
        ("code", "items = [1, 2]\n"), ("raw", "# END SOLUTION"), ("raw", "# BEGIN TESTS"),
        ("code", '""" # BEGIN TEST CONFIG\npoints: 1\n""" # END TEST CONFIG\nassert doubled == 6.0 and items == [1, 2]\n'),
        ("code", '""" # BEGIN TEST CONFIG\npoints: 1\n""" # END TEST CONFIG\nassert box.size == 3\n'),
        ("raw", "# END TESTS"), ("raw", "# END QUESTION"),
    ])
    mpath = tmp_path / "toy.ipynb"
    mpath.write_text(json.dumps(master))
    m = sg_master.parse(mpath)
    assert [c.points for q in m.questions for c in q.cases] == [2.0, 2.0, 1.0, 1.0]
    good = _nb([("code", ctx), ("code", sol.replace("# BEGIN SOLUTION", "").replace("# END SOLUTION", "")),
                ("code", "doubled = 2 * answer\n"), ("code", "items = [1, 2]\n")])
    alias = json.loads(json.dumps(good))  # the answer a lambda bound to the name, or an alias of another def
    alias["cells"].append({"cell_type": "code", "metadata": {}, "outputs": [], "execution_count": None,
                           "source": ["_mine = total\n", "total = lambda d, scale=1.0: _mine(d, scale)\n"]})
    (tmp_path / "alias.ipynb").write_text(json.dumps(alias))
    a = course.grade_one(mpath, tmp_path / "alias.ipynb", None, 60)
    assert a.questions["q1"] == (4.0, 4.0), course.format_feedback(a)
    wrong = json.loads(json.dumps(good))
    wrong["cells"][1]["source"] = [line.replace("return scale * ", "return ") for line in wrong["cells"][1]["source"]]
    wrong["cells"][0]["source"] = ['import numpy as np\nSTUDENT_ID = "x"\nK = 4\nbase = {"a": np.arange(K)}\n']
    (tmp_path / "good.ipynb").write_text(json.dumps(good))
    (tmp_path / "wrong.ipynb").write_text(json.dumps(wrong))
    g = course.grade_one(mpath, tmp_path / "good.ipynb", tmp_path / "out_good", 60)
    assert g.status == "graded" and g.questions == {"q1": (4.0, 4.0), "q2": (0.0, 2.0)}, course.format_feedback(g)
    assert "box cannot be graded" in course.format_feedback(g)
    w = course.grade_one(mpath, tmp_path / "wrong.ipynb", tmp_path / "out_wrong", 60)
    # the student changed K in the set-up: the grader's context keeps the master's K = 3, so the answer 6 != 3
    assert w.questions["q1"] == (0.0, 4.0), course.format_feedback(w)
    fb = course.format_feedback(w)
    assert "output differs: expected '3.0', got '6.0'" in fb and "scale is ignored" in fb
    # a function that hangs when a hidden test calls it: that test fails at the limit, the answers already
    # fetched are still graded, and the submission is reported as timed out
    hang = json.loads(json.dumps(good))
    hang["cells"][1]["source"] = [line.replace("return scale * ", "while scale != 1.0:\n        pass\n    return scale * ")
                                  for line in hang["cells"][1]["source"]]
    (tmp_path / "hang.ipynb").write_text(json.dumps(hang))
    t0 = time.monotonic()
    h = course.grade_one(mpath, tmp_path / "hang.ipynb", tmp_path / "out_hang", 6)
    assert time.monotonic() - t0 < 6 + 20
    assert h.status == "timed out" and h.questions == {"q1": (2.0, 4.0), "q2": (0.0, 2.0)}, course.format_feedback(h)
    assert "not graded: timed out after 6 s" in course.format_feedback(h)
    assert _leftovers() == []


@needs_bwrap
def test_killing_the_grader_loses_nothing_graded_and_leaves_nothing_running(gen, tmp_path):
    subs, out = tmp_path / "subs", tmp_path / "out"
    _with_cells(gen.solution, subs / "01_honest" / f"{NAME}.ipynb", [], "honest")
    _with_cells(gen.student, subs / "02_loop" / f"{NAME}.ipynb", [_LOOP], "loop")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, str(ROOT / "assignments" / "course.py"), "grade", NAME, str(subs),
                             "--timeout", "120", "--out", str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while not (out / "gradebook.csv").exists() and time.monotonic() - t0 < 120:
        time.sleep(0.2)
    time.sleep(2)  # the loop's sandbox is running now
    proc.kill()  # as the OOM killer or a lost terminal would
    proc.wait()
    time.sleep(1)
    assert _leftovers() == []  # the sandbox died with its grader (--die-with-parent, PID namespace)
    book = _book(out)
    assert list(book) == [f"01_honest/{NAME}.ipynb"] and float(book[f"01_honest/{NAME}.ipynb"]["score"]) == 14.0
    assert len(list((out / ".work").iterdir())) == 1  # the loop's copy, left by the killed run
    r, _ = _grade_cli(subs, out, 5)
    assert not (out / ".work").exists()
    assert "skipped 1 submission(s)" in r.stdout and f"02_loop/{NAME}.ipynb: 0 / 14 timed out" in r.stdout, r.stdout
    assert len(_book(out)) == 2


@needs_bwrap
def test_a_process_ended_by_a_signal_is_reported_stopped(gen, tmp_path):
    subs = tmp_path / "subs"
    _with_cells(gen.student, subs / f"{NAME}.ipynb", ["import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n"], "k")
    r, _ = _grade_cli(subs, tmp_path / "out", 30)
    row = _book(tmp_path / "out")[f"{NAME}.ipynb"]
    assert row["status"] == "stopped" and "SIGKILL" in row["note"] and float(row["score"]) == 0.0, row
    assert "stopped by SIGKILL" in (tmp_path / "out" / "summary.txt").read_text()


def test_answers_that_make_a_test_slow_in_the_grader_cannot_stall_it(tmp_path):
    cfg = '""" # BEGIN TEST CONFIG\npoints: 1\n""" # END TEST CONFIG\n'
    master = _nb([
        ("raw", "# BEGIN QUESTION\nname: q1\n"), ("raw", "# BEGIN SOLUTION"), ("code", "n = 3\n"), ("raw", "# END SOLUTION"),
        ("raw", "# BEGIN TESTS"), ("code", cfg + "assert sum(1 for _ in range(int(n))) == 3\n"),
        ("code", cfg + "assert n > 0\n"), ("raw", "# END TESTS"), ("raw", "# END QUESTION")])
    (tmp_path / "m.ipynb").write_text(json.dumps(master))
    (tmp_path / "s.ipynb").write_text(json.dumps(_nb([("code", "n = 10**15\n")])))
    t0 = time.monotonic()
    g = course.grade_one(tmp_path / "m.ipynb", tmp_path / "s.ipynb", tmp_path / "out", 4)
    assert time.monotonic() - t0 < 4 + 20
    assert g.status == "timed out" and g.questions == {"q1": (1.0, 2.0)}, course.format_feedback(g)
    assert "the test ran for more than 4 s" in course.format_feedback(g)


@pytest.mark.parametrize("args, says", [
    (["--timeout", "-5"], "--timeout must be in [1, 86400]"),
    (["--timeout", "nan"], "--timeout must be in [1, 86400]"),
    (["--memory-mb", "10"], "--memory-mb must be in [256"),
    (["--out", "FILE"], "File exists"),
    (["--sandbox", "rlimit", "--out", "OUT", "MISSING"], "does not exist"),
])
def test_grade_command_errors_are_one_line(tmp_path, args, says):
    (tmp_path / "FILE").write_text("x")
    subs = tmp_path / "subs"
    subs.mkdir()
    args = [str(tmp_path / a) if a in ("FILE", "OUT", "MISSING") else a for a in args]
    if str(tmp_path / "MISSING") in args:
        args.remove(str(tmp_path / "MISSING"))
        subs = tmp_path / "MISSING"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(ROOT / "assignments" / "course.py"), "grade", NAME, str(subs), *args],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and says in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_unknown_assignment_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "assignments" / "course.py"), "grade", "a9", str(tmp_path)],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    assert r.returncode == 2 and "unknown assignment 'a9'" in r.stderr and len(r.stderr.strip().splitlines()) == 1
