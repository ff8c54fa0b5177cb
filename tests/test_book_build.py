"""The book's build helpers: parallel reading is allowed, and scripts/build_book.py passes -j to Sphinx."""

import importlib.util
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load(path: Path, name: str):
    if str(path.parent) not in sys.path:  # a script imports its sibling helpers (scripts/_args.py)
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_undeclared_extensions_are_marked_parallel_safe_and_declared_ones_kept():
    pytest.importorskip("sphinx")
    ext_mod = _load(ROOT / "book" / "_ext" / "aisac_book.py", "aisac_book_for_test")
    undeclared = types.SimpleNamespace(name="sphinx_multitoc_numbering", parallel_read_safe=None)
    unsafe = types.SimpleNamespace(name="sphinx_jupyterbook_latex", parallel_read_safe=False)
    other = types.SimpleNamespace(name="someone_else", parallel_read_safe=None)
    app = types.SimpleNamespace(extensions={e.name: e for e in (undeclared, unsafe, other)})
    ext_mod.declare_parallel_safe(app, None)
    assert undeclared.parallel_read_safe is True
    assert unsafe.parallel_read_safe is False  # a declared "not safe" is never overridden
    assert other.parallel_read_safe is None  # only the two named extensions


def test_build_book_passes_jobs_to_build_sphinx(monkeypatch):
    pytest.importorskip("jupyter_book")
    import jupyter_book.cli.main as jb_cli
    import jupyter_book.sphinx as jb_sphinx

    seen = {}

    def fake_cli(args, standalone_mode=True):
        seen["args"] = args
        # what the real CLI does: import build_sphinx at call time and call it without jobs
        from jupyter_book.sphinx import build_sphinx

        build_sphinx("src", "out", noconfig=True)

    def fake_build_sphinx(*args, **kwargs):
        seen["jobs"] = kwargs.get("jobs")
        return 0

    monkeypatch.setattr(jb_cli, "main", fake_cli)
    monkeypatch.setattr(jb_sphinx, "build_sphinx", fake_build_sphinx)
    mod = _load(ROOT / "scripts" / "build_book.py", "build_book_for_test")
    mod.main(["--jobs", "3", "-W", "."])
    assert seen == {"args": ["build", "-W", "."], "jobs": 3}
    assert jb_sphinx.build_sphinx is fake_build_sphinx  # restored afterwards
    with pytest.raises(SystemExit, match="positive integer"):
        mod.main(["--jobs", "zero", "."])


def test_run_notebooks_rejects_a_bad_job_count_and_a_missing_chapter():
    pytest.importorskip("nbclient")
    mod = _load(ROOT / "scripts" / "run_notebooks.py", "run_notebooks_for_test")
    for bad in (["--jobs"], ["--jobs", "0"], ["--jobs", "-2", "book/intro.md"]):
        with pytest.raises(SystemExit, match="positive integer"):
            mod.main(bad)
    with pytest.raises(SystemExit, match="no such notebook"):
        mod.main(["--jobs", "2", "book/no_such_chapter.ipynb"])
