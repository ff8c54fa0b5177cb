"""Runs INSIDE the sandbox: execute a student's notebook, then answer the grader's requests as data.

Usage (started by :mod:`safegrade.sandbox`, never by hand)::

    python runner.py NOTEBOOK [--uid UID]

With ``--uid`` (the sandbox was started by root) the process first drops to that
user id, which owns nothing on the machine, before it reads the notebook.
fd 0 / fd 1 carry the protocol (:mod:`safegrade.wire`); the student's prints go to
fd 2, which the grader keeps as the log. The student's code runs in this process,
so it can forge anything this process sends: the grader treats every message as
untrusted data, and the tests themselves never come here.
"""

from __future__ import annotations

import os
import sys


def _drop_privileges(uid: int) -> None:
    os.setgroups([])
    os.setgid(uid)
    os.setuid(uid)
    if os.getuid() != uid or os.geteuid() != uid:
        raise SystemExit("could not drop privileges")


def _fake_otter():
    """``import otter`` / ``otter.Notebook(...).check(...)`` without the tests (they are not here)."""
    import types

    class Notebook:
        def __init__(self, *args, **kwargs):
            pass

        def check(self, *args, **kwargs):
            print("(the tests run in the grader, not in this notebook)")

        def __getattr__(self, name):
            return lambda *a, **k: None

    mod = types.ModuleType("otter")
    mod.Notebook = Notebook
    sys.modules["otter"] = mod


def main(argv: list[str]) -> int:
    nb_path = argv[0]
    if "--uid" in argv:
        _drop_privileges(int(argv[argv.index("--uid") + 1]))
    # the protocol keeps private copies of fd 0 and fd 1; the student's stdout goes to the log
    proto_in, proto_out = os.dup(0), os.dup(1)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.dup2(2, 1)
    sys.stdout = os.fdopen(1, "w", buffering=1, closefd=False)

    import json
    import time
    import traceback

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from safegrade import wire

    t0 = time.monotonic()
    with open(nb_path, encoding="utf-8") as f:
        nb = json.load(f)
    cells = [c for c in nb.get("cells", []) if isinstance(c, dict) and c.get("cell_type") == "code"]
    _fake_otter()
    try:
        from IPython.core.interactiveshell import InteractiveShell

        shell = InteractiveShell.instance()
        ns = shell.user_ns
    except Exception:  # plain exec when IPython is not there (magics then fail per cell)
        shell, ns = None, {"__name__": "__main__"}

    errors = []
    for i, cell in enumerate(cells):
        print(f"--- cell {i}", flush=True)
        try:
            src = cell.get("source", "")
            src = "".join(src) if isinstance(src, list) else str(src)
            if shell is not None:
                res = shell.run_cell(src, store_history=False, silent=False)
                err = res.error_before_exec or res.error_in_exec
                if err is not None:
                    errors.append([i, f"{type(err).__name__}: {str(err)[:300]}"])
            else:
                exec(compile(src, f"<cell {i}>", "exec"), ns)
        except BaseException as exc:  # SystemExit, KeyboardInterrupt, ... : the next cell still runs
            traceback.print_exc()
            errors.append([i, f"{type(exc).__name__}: {str(exc)[:300]}"])
        sys.stdout.flush()

    def fn_name_of(obj):
        name = getattr(obj, "__name__", None)
        return name if isinstance(name, str) and ns.get(name) is obj else None

    def send(msg):
        try:
            payload = wire.encode(msg, fn_name_of=fn_name_of)
        except wire.WireError as exc:
            payload = wire.encode({"err": f"WireError: {exc}"})
        wire.write_frame(proto_out, payload)

    send({"op": "ready", "cells": len(cells), "errors": errors, "seconds": time.monotonic() - t0})
    while True:
        try:
            req = wire.decode(wire.read_frame(proto_in), make_fn=lambda name: ns.get(name))
        except wire.Closed:
            return 0
        op = req.get("op") if isinstance(req, dict) else None
        if op == "bye":
            return 0
        if op == "get":
            out = {}
            for name in req["names"]:
                if name not in ns:
                    out[name] = {"missing": True}
                    continue
                v = ns[name]
                if callable(v):  # a def, a lambda, an alias, a class: the grader calls it by this name
                    out[name] = {"fn": True}
                    continue
                try:
                    wire.encode(v)
                    out[name] = {"ok": v}
                except wire.WireError as exc:
                    out[name] = {"err": str(exc)}
                except Exception as exc:
                    out[name] = {"err": f"{type(exc).__name__}: {str(exc)[:200]}"}
            send({"values": out})
        elif op == "call":
            fn = ns.get(req["name"])
            try:
                if fn is None or not callable(fn):
                    raise NameError(f"name {req['name']!r} is not defined")
                result = fn(*req["args"], **dict(req["kwargs"]))
                wire.encode(result, fn_name_of=fn_name_of)  # fails here, not in send, if not data
                send({"ok": result})
            except BaseException as exc:
                print(f"--- {req['name']}(...) raised:", flush=True)
                traceback.print_exc()
                send({"err": f"{type(exc).__name__}: {str(exc)[:500]}"})
        else:
            send({"err": "unknown request"})


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
