"""Cache keys that cannot go stale: a hash of the code that computes a result, not a hand-bumped revision.

A stored rate map or figure is valid only for the code that computed it.  Instead of a
revision string that someone must remember to bump, :func:`code_key` hashes the *code*
of every module the computation runs: the model modules, the algorithm packages and the
module of each callable involved (a method you registered in
:data:`aisac_teach.beamforming.METHODS`, a rate backend).  Docstrings and comments are
left out (the hash is over the syntax tree), so editing an explanation keeps the caches;
any change to code, defaults or constants misses them.

A key covers the modules its computation can run: those named, and every module they
import, directly or not (static imports, read from the source like the digests).  A result
computed by one method does not depend on the code of another: the package ``__init__``
imports every method registered in :data:`aisac_teach.beamforming.METHODS` only to fill the
table, so those imports are not followed to a method that is not among the key's callables
(a module the key covers that imports it still brings it in).  So a change to ``fast.py`` or
to a module only it imports (``dark.py``, ``polish.py``, ``powers.py``) keeps the results of
``method="paper"``, and the other way round; a module both import (``steps.py``,
``dual.py``, ...) is in both keys.  A module that only one model setting runs
(:data:`CONDITIONAL_MODULES`: ``dark.py``, the echo QoS of ``ul_qos="echo"``) is left out of the
keys of computations with another setting.  ``tests/test_cachekey_reach.py`` checks, by tracing every
Python call of a run, that a key covers every module the run executed.  Library versions that shape the
numbers (numpy, scipy, cvxpy, clarabel, numba) are part of the key too.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib
import importlib.util
import inspect
import sys

__all__ = ["MODEL_MODULES", "code_key", "json_checksum", "code_modules", "library_versions", "module_source", "source_digest",
           "module_imports"]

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
def _source_facts(source: str) -> tuple[str, tuple]:
    """``(digest, imports)`` of ``source`` from one parse: see :func:`source_digest`; imports as
    ``(level, module, names)`` of every import statement anywhere in it (``module`` None for
    ``from . import x``; ``level`` -1 for a plain ``import``)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:  # not Python we can parse: hash the text itself, no imports
        return hashlib.sha256(source.encode()).hexdigest(), ()
    imports = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imports.append((node.level, node.module, tuple(a.name for a in node.names)))
        elif isinstance(node, ast.Import):
            imports.extend((-1, a.name, ()) for a in node.names)
    text = ast.dump(_strip_docstrings(tree))
    return hashlib.sha256(text.encode()).hexdigest(), tuple(imports)


def source_digest(source: str) -> str:
    """sha256 of the code of ``source`` without docstrings, comments and layout (its syntax tree).

    Memoised by the source text: every cache key of a run re-reads the same modules (76 keys
    and 2276 module digests in ``reproduce all --quick``), and parsing and dumping the syntax
    tree was most of a warm run's time.  A changed source is a new text, so a new digest.
    """
    return _source_facts(source)[0]


source_digest.cache_clear = _source_facts.cache_clear  # the memo is the parse's (digest and imports together)


def _callable_module(fn) -> str | None:
    target = fn if inspect.isfunction(fn) or inspect.ismethod(fn) or inspect.isclass(fn) else type(fn)
    return getattr(target, "__module__", None)


#: The package whose ``__init__`` holds the method registry (its imports of the methods only fill it).
_REGISTRY_PACKAGE = "aisac_teach.beamforming"

#: Modules that run only under one model setting, ``{module: (SystemParams field, value)}``: left
#: out of the key of a computation whose parameters have another value (with the modules only
#: they import).  ``dark.py`` is imported by ``fast.py`` inside ``if ... prob.echo_qos``: only
#: the echo QoS of ``ul_qos="echo"`` runs it.  ``tests/test_cachekey_reach.py`` traces runs with the
#: other value and checks that none of these modules ran.
CONDITIONAL_MODULES = {"aisac_teach.beamforming.dark": ("ul_qos", "echo")}


@functools.lru_cache(maxsize=1024)
def _imports_of_source(name: str, is_package: bool, source: str) -> frozenset:
    """The ``aisac_teach`` modules that ``source`` (module ``name``) names in its imports, anywhere in its code."""
    here = name if is_package else name.rpartition(".")[0]
    out = set()
    for level, module, names in _source_facts(source)[1]:
        if level > 0:
            parts = here.split(".")
            base = ".".join(parts[:len(parts) - (level - 1)])
            target = f"{base}.{module}" if module else base
        else:
            target = module or ""
        if target.split(".")[0] == "aisac_teach":
            out.add(target)
            out.update(f"{target}.{n}" for n in names)  # "from . import dual_jit" names a module
    return frozenset(out)


def module_imports(name: str) -> frozenset:
    """The ``aisac_teach`` modules that module ``name`` imports (statically, anywhere in its code; existing modules only)."""
    try:
        mod = importlib.import_module(name)
        source = module_source(name)
    except (OSError, TypeError, ImportError):
        return frozenset()
    found = _imports_of_source(name, hasattr(mod, "__path__"), source)
    return frozenset(m for m in found if _is_module(m))


@functools.lru_cache(maxsize=4096)
def _is_module(name: str) -> bool:
    """Whether ``name`` is an importable module (``from .result import MethodOutput`` names a class, not one)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError, AttributeError):
        return False


def _registered_method_modules() -> set:
    """The modules of the methods registered in :data:`aisac_teach.beamforming.METHODS`."""
    from ..beamforming import METHODS

    return {m for m in (_callable_module(fn) for fn in METHODS.values()) if m is not None}


def _reached(starts, cut: set, skip=frozenset()) -> set:
    """Every module reachable from ``starts`` by static imports, except the registry's edges to ``cut`` and ``skip``.

    This module is never among them: it computes the keys, not the results (a change to it that
    changes what keys cover changes the keys anyway).
    """
    seen, todo = {__name__}, list(starts)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for dep in module_imports(name):
            if (name == _REGISTRY_PACKAGE and dep in cut) or dep in skip:
                continue
            todo.append(dep)
    return seen - {__name__}


def _skipped(params) -> frozenset:
    """The :data:`CONDITIONAL_MODULES` that ``params`` (SystemParams, a dict of fields, or None: none skipped) cannot run."""
    if params is None:
        return frozenset()
    get = params.get if isinstance(params, dict) else lambda f, d=None: getattr(params, f, d)
    return frozenset(m for m, (field, value) in CONDITIONAL_MODULES.items() if get(field, value) != value)


def code_modules(callables=(), packages=("aisac_teach.beamforming",), modules=MODEL_MODULES, params=None) -> list[str]:
    """Sorted names of the modules whose code a key covers.

    ``modules``, each callable's module and each package's ``__init__``, and every module these
    import, directly or not (static imports anywhere in a module's code, :func:`module_imports`),
    except that the registry's imports of the methods (in ``aisac_teach.beamforming``) are not
    followed to a method that is not among the callables: a result depends on the code its
    computation can run, and a module that nothing covered imports cannot run.  With ``params``
    (the computation's :class:`~aisac_teach.params.SystemParams`), a module of
    :data:`CONDITIONAL_MODULES` whose setting they do not have is not followed either.
    """
    starts = set(modules) | set(packages)
    own = set()
    for fn in callables:
        if fn is not None:
            mod = _callable_module(fn)
            if mod is not None:
                starts.add(mod)
                own.add(mod)
    return sorted(_reached(starts, cut=_registered_method_modules() - own, skip=_skipped(params)))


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


def code_key(callables=(), packages=("aisac_teach.beamforming",), modules=MODEL_MODULES, params=None) -> dict:
    """What a cached result's key holds about the code: a digest per module, and the library versions.

    Parameters
    ----------
    callables : iterable of callables
        The functions the computation calls (a beamforming method, a rate backend); the code of
        each one's module is covered (for a module without a source file, e.g. a notebook, the
        callable's own source).
    packages, modules : iterables of str
        Packages (their ``__init__`` and every module it imports, directly or not, the registry's
        imports of unused methods aside) and single modules (and their imports) whose code is covered.
    params : SystemParams, dict or None
        The computation's parameters: the :data:`CONDITIONAL_MODULES` they cannot run are left out.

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
    for name in code_modules(callables, packages, modules, params):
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
