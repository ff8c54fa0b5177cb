"""Grade one submission: the notebook runs in a sandbox, the tests run here.

Sequence for one submission:

1. start the sandbox (:class:`~safegrade.sandbox.Session`): it executes the notebook's
   code cells, then waits for requests;
2. meanwhile run, in this process, the master's context cells that the tests need
   (with the submission's ``STUDENT_ID``);
3. fetch the student's answers the tests read, as data; a student *function* becomes
   a :class:`StudentFunction` whose calls send the arguments to the sandbox and
   bring the result back as data;
4. run every test case here, against context + answers, and score it.

The test code, the expected values and the scoring never enter the student's
process; what comes out of it is checked to be plain data before it is used.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import copy
import io
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import master as master_mod
from . import sandbox as sb
from . import wire


class StudentError(Exception):
    """A student's function raised, or returned something that is not data."""


class StudentFunction:
    """Stands for a function of the student's notebook: each call runs in the sandbox."""

    def __init__(self, session: sb.Session, name: str):
        self._session, self.__name__ = session, name

    def __call__(self, *args, **kwargs):
        try:
            reply = self._session.request({"op": "call", "name": self.__name__, "args": list(args),
                                           "kwargs": [[k, v] for k, v in kwargs.items()]},
                                          fn_name_of=_fn_name)
        except wire.WireError as exc:
            raise StudentError(f"{self.__name__}(...) cannot be called with these arguments here: {exc}") from None
        if not isinstance(reply, dict) or ("ok" not in reply and "err" not in reply):
            raise StudentError(f"{self.__name__}(...): the notebook's process sent a reply that is not an answer")
        if "err" in reply:
            raise StudentError(f"{self.__name__}(...) raised {str(reply['err'])[:600]}")
        return reply["ok"]

    def __repr__(self):
        return f"<student function {self.__name__}>"


def _fn_name(obj):
    return obj.__name__ if isinstance(obj, StudentFunction) else None


class Unavailable:
    """A student's answer that could not be brought out as data: any use of it fails with the reason."""

    def __init__(self, name, reason):
        object.__setattr__(self, "_msg", f"{name} cannot be graded: {reason}")

    def _fail(self, *a, **k):
        raise StudentError(object.__getattribute__(self, "_msg"))

    __getattr__ = __call__ = __getitem__ = __iter__ = __len__ = __bool__ = __float__ = __int__ = _fail
    __eq__ = __ne__ = __lt__ = __le__ = __gt__ = __ge__ = __add__ = __sub__ = __mul__ = __truediv__ = _fail
    __array__ = __index__ = __abs__ = __neg__ = __contains__ = _fail
    __hash__ = None


@dataclass
class CaseResult:
    question: str
    index: int
    points: float
    max_points: float
    hidden: bool
    passed: bool
    message: str = ""


@dataclass
class Outcome:
    """What grading one submission gave (before the gradebook's bookkeeping)."""

    status: str  # graded | timed out | stopped (by a signal: a limit) | crashed | error
    reason: str = ""
    cases: list = field(default_factory=list)
    cell_errors: list = field(default_factory=list)
    log: str = ""
    seconds: float = 0.0
    sandbox: str = ""


def _run_context(m: master_mod.Master, cells, student_id, fetch) -> dict:
    ns = {"__name__": "__main__", "__builtins__": builtins}
    for cell in cells:
        for n in cell.needs:
            if m.owner.get(n) == "student" and n not in ns:
                ns.update(fetch([n]))
        src = master_mod._python(m.context_source(cell, student_id))
        with contextlib.redirect_stdout(io.StringIO()):
            exec(compile(src, f"<{m.name} master cell {cell.index}>", "exec"), ns)
    return ns


class _CaseTimeout(BaseException):
    """A test case ran too long in the grader (a BaseException: a test's ``except Exception`` cannot eat it)."""


def _alarm(signum, frame):
    raise _CaseTimeout()


def _run_case(case: master_mod.Case, ns: dict, limit_s: float | None = None) -> tuple[bool, str]:
    """(passed, message) of one test case; a case running longer than ``limit_s`` in the grader fails."""
    timed = limit_s is not None and threading.current_thread() is threading.main_thread()
    if timed:  # answers crafted to make the grader's own code slow must not stall the run
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, limit_s)
    try:
        return _run_case_body(case, ns)
    except _CaseTimeout:
        raise CaseTooLong(f"the test ran for more than {limit_s:g} s on these answers") from None
    finally:
        if timed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)


class CaseTooLong(Exception):
    """Raised by :func:`_run_case` when a case hit its time limit."""


def _run_case_body(case: master_mod.Case, ns: dict) -> tuple[bool, str]:
    code = master_mod._python(case.code)
    out = io.StringIO()
    try:
        tree = ast.parse(code)
        last = tree.body.pop() if case.expected_output is not None and tree.body and isinstance(tree.body[-1], ast.Expr) else None
        with contextlib.redirect_stdout(out):
            exec(compile(tree, f"<test {case.question}.{case.index}>", "exec"), ns)
            if last is not None:
                val = eval(compile(ast.Expression(last.value), f"<test {case.question}.{case.index}>", "eval"), ns)
                if val is not None:
                    print(repr(val))
    except AssertionError as exc:
        return False, f"AssertionError: {str(exc)[:1000]}" if str(exc) else "AssertionError"
    except sb.SandboxGone as exc:
        return False, f"not graded: {exc}"
    except StudentError as exc:
        return False, str(exc)
    except Exception as exc:
        return False, f"{type(exc).__name__}: {str(exc)[:600]}"
    if case.expected_output is not None:
        norm = lambda s: "\n".join(line.rstrip() for line in s.strip().splitlines())
        if norm(out.getvalue()) != norm(case.expected_output):
            return False, f"output differs: expected {case.expected_output.strip()[:300]!r}, got {out.getvalue().strip()[:300]!r}"
    return True, ""


def grade_submission(m: master_mod.Master, notebook: Path, student_id: str | None, kind: str,
                     limits: sb.Limits, tmp_parent: Path | None = None) -> Outcome:
    """Run ``notebook`` in a sandbox of ``kind`` and the master's tests against its answers.

    ``tmp_parent``: where the sandbox's temporary folder (the notebook's copy) goes; default the system's.
    """
    t0 = time.monotonic()
    plan, student_names = m.plan()
    session = sb.Session(Path(notebook), kind, limits, nb_name=f"{m.name}.ipynb", tmp_parent=tmp_parent)
    session.make_fn = lambda name: StudentFunction(session, name)
    if session.note:
        outcome_note = f"{kind} ({session.note})"
    else:
        outcome_note = kind
    values: dict = {}
    ready: dict = {}
    outcome = Outcome("graded", sandbox=outcome_note)
    try:
        def wait_ready():
            if not ready:
                msg = session.receive()
                if not isinstance(msg, dict) or msg.get("op") != "ready":
                    raise sb.SandboxGone("the notebook's process sent something else than its 'ready' message")
                ready.update(msg)
                errs = msg.get("errors", [])
                outcome.cell_errors = [(int(i), str(e)[:300]) for i, e in errs][:50] if isinstance(errs, list) else []

        def fetch(names):
            wait_ready()
            want = [n for n in names if n not in values]
            if want:
                reply = session.request({"op": "get", "names": want})
                got = reply.get("values", {}) if isinstance(reply, dict) else {}
                for n in want:
                    r = got.get(n) if isinstance(got, dict) else None
                    if not isinstance(r, dict) or r.get("missing"):
                        values[n] = None  # not defined in the notebook: a NameError in the tests
                    elif r.get("fn"):
                        values[n] = ("fn",)
                    elif "ok" in r:
                        values[n] = ("ok", r["ok"])
                    else:
                        values[n] = ("err", str(r.get("err", "not data"))[:300])
            return {n: _materialise(session, n, values[n]) for n in names if values.get(n) is not None}

        try:
            ctx = _run_context(m, plan, student_id, fetch)
        except sb.SandboxGone as exc:  # a context cell needed an answer and the notebook never delivered
            outcome.status = _ended_status(session)
            outcome.reason, ctx = str(exc), None
        except Exception as exc:
            outcome.status, outcome.reason = "error", f"the grader's set-up (master context) failed: {type(exc).__name__}: {exc}"
            ctx = None
        try:
            if ctx is not None:
                fetch(sorted(student_names))
        except sb.SandboxGone as exc:  # the notebook never finished (or its process died): nothing to grade
            outcome.status = _ended_status(session)
            outcome.reason, ctx = str(exc), None
        # once the answers are here, every test runs, even if the process died later: a test that needs a
        # call into it then fails with the reason, the others are graded on the answers already fetched
        for q in m.questions:
            if q.manual:
                continue
            for case in q.cases:
                if ctx is None:
                    ok, msg = False, f"not graded: {outcome.reason}"
                else:
                    ns = dict(ctx)
                    for n in case.needs:
                        if m.owner.get(n) == "student" and values.get(n) is not None:
                            ns[n] = _materialise(session, n, values[n])
                    try:
                        ok, msg = _run_case(case, ns, limits.wall_s)
                    except CaseTooLong as exc:  # it may have stopped halfway through a message: end the sandbox
                        ok, msg = False, str(exc)
                        session.abandon(f"a test ran for more than {limits.wall_s:g} s")
                    if not ok and case.failure_message:
                        msg = f"{case.failure_message} ({msg})"
                outcome.cases.append(CaseResult(q.name, case.index, case.points if ok else 0.0, case.points,
                                                case.hidden, ok, msg))
            if q.all_or_nothing and not all(r.passed for r in outcome.cases if r.question == q.name):
                for r in outcome.cases:
                    if r.question == q.name:
                        r.points = 0.0
        if session.state == "timed out":
            outcome.status, outcome.reason = "timed out", session.reason
        elif session.state == "ended" and outcome.status == "graded":
            outcome.status, outcome.reason = _ended_status(session), session.reason
    finally:
        session.close()
        outcome.log = session.log
        outcome.seconds = time.monotonic() - t0
    return outcome


def _ended_status(session) -> str:
    if session.state == "timed out":
        return "timed out"
    return "stopped" if session.stopped else "crashed"


def _materialise(session, name, entry):
    if entry[0] == "fn":
        return StudentFunction(session, name)
    if entry[0] == "ok":
        return copy.deepcopy(entry[1])  # each test gets its own copy: one test cannot change another's data
    return Unavailable(name, entry[1])
