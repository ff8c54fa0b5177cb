"""Read an otter-grader master notebook (``otter assign`` format) into questions, tests and context.

The grader needs three things from a master, and takes them from the master itself
(not from the student's notebook, which the student controls):

* the **test cases** of every question (code, points, hidden, expected output);
* which names are the **student's answers**: every name bound at top level in a
  solution cell (between ``# BEGIN SOLUTION`` / ``# END SOLUTION`` raw cells, or a
  code cell holding ``# BEGIN SOLUTION`` lines). Their values come from the sandbox;
* the **context**: the master's other code cells (set-up, given code). The grader
  runs the ones the tests need, in its own process, with the submission's
  ``STUDENT_ID``: a student who edits the set-up cell cannot change what the tests
  compare with.

Names are found with :mod:`symtable` (the compiler's own scopes), so a name that is
only a parameter or a local of a helper function is not mistaken for an answer.
"""

from __future__ import annotations

import ast
import builtins
import json
import re
import symtable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

_ID_LINE = re.compile(r'^STUDENT_ID = "[^"\n]*"$', re.M)
_CONFIG = re.compile(r'^\s*"""\s*#\s*BEGIN TEST CONFIG\s*\n(.*?)"""\s*#\s*END TEST CONFIG\s*\n?', re.S)
_SOLUTION_MARK = re.compile(r"#\s*(BEGIN SOLUTION|SOLUTION\s*$)", re.M)
_BUILTINS = set(dir(builtins))


@dataclass
class Case:
    """One test case of a question (one test cell of the master)."""

    question: str
    index: int  # 0-based within the question
    code: str  # the test's code without its config block
    points: float
    hidden: bool
    needs: set  # free names the code reads
    expected_output: str | None = None  # otter's doctest-style expected output, if the cell had one
    success_message: str | None = None
    failure_message: str | None = None


@dataclass
class Question:
    name: str
    cases: list = field(default_factory=list)
    manual: bool = False
    all_or_nothing: bool = False

    @property
    def points(self) -> float:
        return float(sum(c.points for c in self.cases))


@dataclass
class Cell:
    index: int  # position among the master's cells
    source: str
    binds: set
    needs: set
    mutates: set


@dataclass
class Master:
    """A parsed master notebook."""

    name: str
    path: Path
    questions: list
    context: list  # Cells run by the grader
    solution: list  # Cells whose bound names are the student's answers
    owner: dict  # name -> "student" | "context" (the last cell binding it decides)
    default_student_id: str | None

    @property
    def max_score(self) -> float:
        return sum(q.points for q in self.questions if not q.manual)

    def plan(self) -> tuple[list, set]:
        """(context cells to run in order, student names needed): only what the tests read, transitively."""
        need = set()
        for q in self.questions:
            for c in q.cases:
                need |= c.needs
        student = {n for n in need if self.owner.get(n) == "student"}
        ctx_need = {n for n in need if self.owner.get(n) == "context"}
        chosen = []
        for cell in reversed(self.context):
            if cell.binds & ctx_need or cell.mutates & ctx_need:
                chosen.append(cell)
                ctx_need |= {n for n in cell.needs if self.owner.get(n) == "context"}
                student |= {n for n in cell.needs if self.owner.get(n) == "student"}
        return chosen[::-1], student

    def context_source(self, cell: Cell, student_id: str | None) -> str:
        """The cell's code with the submission's STUDENT_ID in place of the master's."""
        if student_id is None:
            return cell.source
        return _ID_LINE.sub(lambda _m: f"STUDENT_ID = {student_id!r}", cell.source)


def _src(cell) -> str:
    s = cell.get("source", "")
    return "".join(s) if isinstance(s, list) else str(s)


def _python(src: str) -> str:
    """IPython magics and shell escapes blanked out (the line numbers stay)."""
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in src.splitlines())


def names_of(src: str) -> tuple[set, set, set]:
    """(names bound at top level, free names read, names mutated in place) of a piece of code."""
    code = _python(src)
    top = symtable.symtable(code, "<cell>", "exec")
    binds = {s.get_name() for s in top.get_symbols() if s.is_assigned() or s.is_imported() or s.is_namespace()}
    needs = {s.get_name() for s in top.get_symbols() if s.is_referenced() and s.get_name() not in binds}

    def walk(t):
        for child in t.get_children():
            for s in child.get_symbols():
                if s.is_global() and s.get_name() not in binds:
                    needs.add(s.get_name())
            walk(child)

    walk(top)
    mutates = set()
    for node in ast.walk(ast.parse(code)):
        targets = []
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Call) and isinstance(node.value.func, ast.Attribute):
            targets = [node.value.func.value]  # x.append(...), x.update(...): may change x
        for t in targets:
            while isinstance(t, (ast.Attribute, ast.Subscript)):
                t = t.value
                if isinstance(t, ast.Name):
                    mutates.add(t.id)
    return binds, needs - _BUILTINS, mutates


def _yaml(text: str, where: str) -> dict:
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{where}: bad YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{where}: the configuration must be a mapping")
    return data


def _expected_output(cell) -> str | None:
    texts = []
    for out in cell.get("outputs", []) or []:
        if out.get("output_type") == "stream":
            texts.append(_src({"source": out.get("text", "")}))
        elif out.get("output_type") == "execute_result":
            texts.append(_src({"source": out.get("data", {}).get("text/plain", "")}))
    return "".join(texts) if texts else None


def parse(path: Path, name: str | None = None) -> Master:
    """Parse the master notebook at ``path``."""
    path = Path(path)
    nb = json.loads(path.read_text())
    questions, context, solution = [], [], []
    q = None
    in_solution = in_tests = False
    q_points = None
    default_id = None
    for i, cell in enumerate(nb.get("cells", [])):
        src = _src(cell)
        kind = cell.get("cell_type")
        if kind == "raw":
            head = src.strip().split("\n", 1)
            first = head[0].strip().upper()
            rest = head[1] if len(head) > 1 else ""
            if first == "# BEGIN QUESTION":
                cfg = _yaml(rest, f"{path.name} cell {i} (question config)")
                if "name" not in cfg:
                    raise ValueError(f"{path.name} cell {i}: a question needs a name")
                q = Question(str(cfg["name"]), manual=bool(cfg.get("manual", False)),
                             all_or_nothing=bool(cfg.get("all_or_nothing", False)))
                q_points = cfg.get("points")
                questions.append(q)
            elif first == "# END QUESTION":
                if q is not None and q_points is not None:
                    _spread_points(q, q_points)
                q, q_points = None, None
            elif first == "# BEGIN SOLUTION":
                in_solution = True
            elif first == "# END SOLUTION":
                in_solution = False
            elif first == "# BEGIN TESTS":
                in_tests = True
            elif first == "# END TESTS":
                in_tests = False
            continue
        if kind != "code":
            continue
        if in_tests:
            if q is None:
                raise ValueError(f"{path.name} cell {i}: a test cell outside a question")
            m = _CONFIG.match(src)
            cfg = _yaml(m.group(1), f"{path.name} cell {i} (test config)") if m else {}
            body = src[m.end():] if m else src
            _, needs, _ = names_of(body)
            q.cases.append(Case(q.name, len(q.cases), body, float(cfg["points"]) if "points" in cfg else None,
                                bool(cfg.get("hidden", False)), needs, _expected_output(cell),
                                cfg.get("success_message"), cfg.get("failure_message")))
            continue
        binds, needs, mutates = names_of(src)
        c = Cell(i, src, binds, needs, mutates)
        if default_id is None and _ID_LINE.search(src):
            default_id = _ID_LINE.search(src).group(0).split('"')[1]
        if in_solution or _SOLUTION_MARK.search(src):
            solution.append(c)
        else:
            context.append(c)
    for qq in questions:
        if any(c.points is None for c in qq.cases):
            _spread_points(qq, 1.0 if not qq.cases else None)
    owner = {}
    sol_idx = {c.index for c in solution}
    for c in sorted(context + solution, key=lambda c: c.index):
        for n in c.binds:
            owner[n] = "student" if c.index in sol_idx else "context"
    return Master(name or path.stem, path, questions, context, solution, owner, default_id)


def _spread_points(q: Question, total) -> None:
    """Otter's rule: a question's points are split evenly over the cases that give none."""
    free = [c for c in q.cases if c.points is None]
    if not free:
        return
    given = sum(c.points for c in q.cases if c.points is not None)
    if total is None:
        total = given + len(free)  # no question total: one point per case without points
    share = max(float(total) - given, 0.0) / len(free)
    for c in free:
        c.points = share
