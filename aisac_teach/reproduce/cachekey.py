"""Cache keys that cannot go stale: a hash of the code that computes a result, not a hand-bumped revision.

A stored rate map or figure is valid only for the code that computed it.  Instead of a
revision string that someone must remember to bump, :func:`code_key` hashes the *code*
of every module the computation runs: the model modules, the algorithm packages and the
module of each callable involved (a method you registered in
:data:`aisac_teach.beamforming.METHODS`, a rate backend).  Docstrings and comments are
left out (the hash is over the syntax tree), so editing an explanation keeps the caches;
any change to code, defaults or constants misses them.  Library versions that shape the
numbers (numpy, scipy, cvxpy, clarabel, numba) are part of the key too.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib
import inspect
import pkgutil
import sys

__all__ = ["MODEL_MODULES", "code_key", "json_checksum", "code_modules", "library_versions", "module_source", "source_digest"]

#: The model layer: every result depends on it.
MODEL_MODULES = ("aisac_teach.errors", "aisac_teach.params", "aisac_teach.geometry", "aisac_teach.channels",
                 "aisac_teach.metrics", "aisac_teach.schedules")

#: Libraries whose versions are part of every key (their numerics shape the results).
LIBRARIES = ("numpy", "scipy", "cvxpy", "clarabel", "numba")


def module_source(name: str) -> str:
    """The source text of module ``name`` (the one place keys read code from; tests replace it)."""
    return inspect.getsource(importlib.import_module(name))


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@functools.lru_cache(maxsize=4096)
def source_digest(source: str) -> str:
    """sha256 of the code of ``source`` without docstrings, comments and layout (its syntax tree).

    Memoised by the source text: every cache key of a run re-reads the same modules (76 keys
    and 2276 module digests in ``reproduce all --quick``), and parsing and dumping the syntax
    tree was most of a warm run's time.  A changed source is a new text, so a new digest.
    """
    try:
        text = ast.dump(_strip_docstrings(ast.parse(source)))
    except SyntaxError:  # not Python we can parse: hash the text itself
        text = source
    return hashlib.sha256(text.encode()).hexdigest()


def _package_modules(package: str) -> list[str]:
    pkg = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(pkg.__path__, prefix=package + "."):
        names.append(info.name)
    return names


def _callable_module(fn) -> str | None:
    target = fn if inspect.isfunction(fn) or inspect.ismethod(fn) or inspect.isclass(fn) else type(fn)
    return getattr(target, "__module__", None)


def code_modules(callables=(), packages=("aisac_teach.beamforming",), modules=MODEL_MODULES) -> list[str]:
    """Sorted names of the modules whose code a key covers: ``modules``, all of ``packages``, each callable's module."""
    names = set(modules)
    for package in packages:
        names.update(_package_modules(package))
    for fn in callables:
        if fn is not None:
            mod = _callable_module(fn)
            if mod is not None:
                names.add(mod)
    return sorted(names)


def _callable_source(fn) -> str:
    """The source of a callable whose module has none on disk (defined in a notebook or ``__main__``)."""
    target = fn if inspect.isfunction(fn) or inspect.ismethod(fn) or inspect.isclass(fn) else type(fn)
    try:
        return inspect.getsource(target)
    except (OSError, TypeError):
        raise ValueError(
            f"cannot read the source of {getattr(target, '__qualname__', target)!r} for the cache key: "
            "define it in a module file, or compute without a cache (cache_dir=None)"
        ) from None


def library_versions() -> dict:
    """Versions of :data:`LIBRARIES` (``"absent"`` for one that is not installed)."""
    out = {}
    for name in LIBRARIES:
        try:
            mod = sys.modules.get(name) or importlib.import_module(name)
            out[name] = str(getattr(mod, "__version__", "unknown"))
        except ImportError:
            out[name] = "absent"
    return out


def code_key(callables=(), packages=("aisac_teach.beamforming",), modules=MODEL_MODULES) -> dict:
    """What a cached result's key holds about the code: a digest per module, and the library versions.

    Parameters
    ----------
    callables : iterable of callables
        The functions the computation calls (a beamforming method, a rate backend); the code of
        each one's module is covered (for a module without a source file, e.g. a notebook, the
        callable's own source).
    packages, modules : iterables of str
        Packages (every submodule) and single modules whose code is covered.

    Returns
    -------
    dict
        ``{"code": sha256 over (module name, source digest) pairs, "libraries": {...}}``.

    Raises
    ------
    ValueError
        The source of a callable cannot be read.
    """
    callables = [fn for fn in callables if fn is not None]
    h = hashlib.sha256()
    for name in code_modules(callables, packages, modules):
        try:
            src = module_source(name)
        except (OSError, TypeError, ImportError):
            src = "\n".join(_callable_source(fn) for fn in callables if _callable_module(fn) == name)
        h.update(name.encode() + b"\0" + source_digest(src).encode() + b"\0")
    return {"code": h.hexdigest(), "libraries": library_versions()}


def json_checksum(data) -> str:
    """sha256 of the canonical JSON of ``data`` (sorted keys): the value checksum stored with a JSON cache entry."""
    import json

    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
