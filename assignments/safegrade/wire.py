"""Data-only messages between the grader and the sandboxed student process (never pickle).

A message is a JSON document plus a blob of raw array bytes. Arrays travel as
``{"$a": i}`` references to a table of ``(dtype, shape, offset, nbytes)`` entries;
only plain numeric, boolean and string dtypes are allowed (no object arrays, no
structured ones), so decoding never runs code of the sender. Every container is
tagged (``$t`` tuple, ``$d`` dict as key/value pairs, ``$s`` set, ``$c`` complex,
``$n`` numpy scalar, ``$dc`` dataclass of an allow-listed module, ``$fn`` a function
of the student's namespace, called by name), so a JSON object always means a tag.

The decoder treats its input as hostile: sizes, nesting depth and dtypes are checked
and every failure is a :class:`WireError` with one line saying what was wrong.

Framing on a byte stream: ``b"SGW1"`` + 8-byte big-endian length + payload, where the
payload is a 4-byte big-endian JSON length, the JSON, then the blob.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import select
import struct
import sys
import time

import numpy as np

MAGIC = b"SGW1"
MAX_FRAME_BYTES = 64 << 20  # one message; larger answers are refused, not truncated
MAX_DEPTH = 64
_ALLOWED_KINDS = set("biufcUS")  # bool, int, uint, float, complex, str, bytes
DATACLASS_MODULES = ("aisac_teach",)  # dataclasses that may cross the boundary


class WireError(ValueError):
    """A message that is not valid data (too big, too deep, a forbidden type, a bad frame)."""


class FunctionRef:
    """A function that lives in the student's namespace: the grader calls it by name."""

    def __init__(self, name: str):
        self.name = name

    def __repr__(self):
        return f"FunctionRef({self.name!r})"


# ----------------------------------------------------------------------------
# encode / decode
# ----------------------------------------------------------------------------
def encode(value, *, fn_name_of=None, max_bytes: int = MAX_FRAME_BYTES) -> bytes:
    """``value`` as a payload (JSON + blob). ``fn_name_of(obj)`` names callables that may be sent by reference."""
    arrays: list[dict] = []
    chunks: list[bytes] = []
    size = [0]

    def add_array(a: np.ndarray) -> int:
        if a.dtype.kind not in _ALLOWED_KINDS or a.dtype.fields is not None:
            raise WireError(f"arrays of dtype {a.dtype} are not data (allowed: numbers, booleans, strings)")
        a = np.array(a, order="C", copy=True)  # (ascontiguousarray would make a 0-d array 1-d)
        if a.dtype.byteorder == ">":
            a = a.astype(a.dtype.newbyteorder("<"))
        raw = a.tobytes()
        size[0] += len(raw)
        if size[0] > max_bytes:
            raise WireError(f"the value is larger than {max_bytes >> 20} MB")
        arrays.append({"dtype": a.dtype.str, "shape": list(a.shape), "offset": sum(len(c) for c in chunks),
                       "nbytes": len(raw)})
        chunks.append(raw)
        return len(arrays) - 1

    def enc(v, depth):
        if depth > MAX_DEPTH:
            raise WireError(f"the value is nested deeper than {MAX_DEPTH} levels")
        if v is None or type(v) in (bool, str):
            return v
        if v is Ellipsis:  # an unanswered ``x = ...`` of a student notebook
            return {"$e": 1}
        if type(v) is int:
            if abs(v) > 10**300:
                raise WireError("an integer with more than 300 digits is not accepted")
            return v
        if type(v) is float:
            return v if math.isfinite(v) else {"$f": repr(v)}
        if type(v) is complex:
            return {"$c": [enc(v.real, depth + 1), enc(v.imag, depth + 1)]}
        if isinstance(v, np.ndarray):
            return {"$a": add_array(np.asarray(v))}  # a subclass travels as its plain array
        if isinstance(v, np.generic):
            return {"$n": add_array(np.asarray(v))}
        if type(v) is list:
            return [enc(x, depth + 1) for x in v]
        if type(v) is tuple:
            return {"$t": [enc(x, depth + 1) for x in v]}
        if type(v) in (set, frozenset):
            return {"$s": [enc(x, depth + 1) for x in v]}
        if type(v) is dict:
            return {"$d": [[enc(k, depth + 1), enc(x, depth + 1)] for k, x in v.items()]}
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            cls = type(v)
            if not cls.__module__.split(".")[0] in DATACLASS_MODULES:
                raise WireError(f"{cls.__module__}.{cls.__qualname__} is not data")
            return {"$dc": f"{cls.__module__}:{cls.__qualname__}",
                    "f": [[f.name, enc(getattr(v, f.name), depth + 1)] for f in dataclasses.fields(v)]}
        if isinstance(v, FunctionRef):
            return {"$fn": v.name}
        if callable(v) and fn_name_of is not None:
            name = fn_name_of(v)
            if name is not None:
                return {"$fn": name}
        raise WireError(f"a value of type {type(v).__module__}.{type(v).__qualname__} is not data "
                        "(send numbers, strings, numpy arrays, lists, tuples, dicts)")

    tree = enc(value, 0)
    head = json.dumps({"v": tree, "arrays": arrays}, allow_nan=False).encode()
    if len(head) > max_bytes:
        raise WireError(f"the value is larger than {max_bytes >> 20} MB")
    return struct.pack(">I", len(head)) + head + b"".join(chunks)


def decode(payload: bytes, *, make_fn=None):
    """The value of a payload from :func:`encode`; ``make_fn(name)`` builds what a ``$fn`` tag stands for."""
    try:
        if len(payload) < 4:
            raise WireError("truncated message")
        (n,) = struct.unpack(">I", payload[:4])
        if n > len(payload) - 4:
            raise WireError("truncated message")
        doc = json.loads(payload[4:4 + n])
        blob = memoryview(payload)[4 + n:]
        if not isinstance(doc, dict) or "v" not in doc or not isinstance(doc.get("arrays"), list):
            raise WireError("not a data message")
        arrays = [_array(d, blob) for d in doc["arrays"]]
        return _dec(doc["v"], arrays, make_fn, 0)
    except WireError:
        raise
    except (RecursionError, ValueError, TypeError, KeyError, OverflowError, struct.error) as exc:
        raise WireError(f"malformed message ({type(exc).__name__}: {str(exc)[:200]})") from None


def _array(d, blob) -> np.ndarray:
    if not isinstance(d, dict):
        raise WireError("bad array entry")
    dt = np.dtype(str(d["dtype"]))
    if dt.kind not in _ALLOWED_KINDS or dt.fields is not None or dt.subdtype is not None:
        raise WireError(f"arrays of dtype {dt} are not data")
    shape = tuple(int(s) for s in d["shape"])
    if len(shape) > 32 or any(s < 0 for s in shape):
        raise WireError(f"bad array shape {shape}")
    off, nbytes = int(d["offset"]), int(d["nbytes"])
    count = math.prod(shape)
    if nbytes != count * dt.itemsize or off < 0 or off + nbytes > len(blob):
        raise WireError("array bytes do not match its shape and dtype")
    return np.frombuffer(blob, dtype=dt, count=count, offset=off).reshape(shape).copy()


def _dec(v, arrays, make_fn, depth):
    if depth > MAX_DEPTH:
        raise WireError(f"the value is nested deeper than {MAX_DEPTH} levels")
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, list):
        return [_dec(x, arrays, make_fn, depth + 1) for x in v]
    if not isinstance(v, dict) or len(v) not in (1, 2):
        raise WireError("bad tag")
    tag = next(iter(v))
    body = v[tag]
    if tag == "$e":
        return Ellipsis
    if tag == "$f" and body in ("nan", "inf", "-inf"):
        return float(body)
    if tag == "$c":
        re, im = (_dec(x, arrays, make_fn, depth + 1) for x in body)
        return complex(float(re), float(im))
    if tag == "$a":
        return arrays[int(body)]
    if tag == "$n":
        a = arrays[int(body)]
        if a.ndim != 0:
            raise WireError("a numpy scalar must be 0-dimensional")
        return a[()]
    if tag == "$t":
        return tuple(_dec(x, arrays, make_fn, depth + 1) for x in body)
    if tag == "$s":
        return set(_dec(x, arrays, make_fn, depth + 1) for x in body)
    if tag == "$d":
        out = {}
        for k, x in body:
            out[_dec(k, arrays, make_fn, depth + 1)] = _dec(x, arrays, make_fn, depth + 1)
        return out
    if tag == "$fn":
        if not isinstance(body, str) or not body.isidentifier():
            raise WireError("bad function name")
        return make_fn(body) if make_fn is not None else FunctionRef(body)
    if tag == "$dc":
        return _dataclass(body, v.get("f"), arrays, make_fn, depth)
    raise WireError(f"unknown tag {str(tag)[:20]!r}")


def _dataclass(path, fields, arrays, make_fn, depth):
    mod, _, qual = str(path).partition(":")
    if mod.split(".")[0] not in DATACLASS_MODULES or not qual.isidentifier():
        raise WireError(f"{path!r} is not an allowed data class")
    module = sys.modules.get(mod)  # never import a module a hostile sender names: only those already loaded
    cls = getattr(module, qual, None) if module is not None else None
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise WireError(f"{path!r} is not a data class")
    values = {str(k): _dec(x, arrays, make_fn, depth + 1) for k, x in fields}
    known = {f.name: f for f in dataclasses.fields(cls)}
    if set(values) != set(known):
        raise WireError(f"{path}: fields {sorted(values)} do not match {sorted(known)}")
    try:  # through __init__, so the class's own validation runs on what the sender claims
        obj = cls(**{k: x for k, x in values.items() if known[k].init})
    except Exception as exc:
        raise WireError(f"{path}: {type(exc).__name__}: {str(exc)[:200]}") from None
    for k, x in values.items():
        if not known[k].init:
            object.__setattr__(obj, k, x)
    return obj


# ----------------------------------------------------------------------------
# framing on file descriptors, with deadlines
# ----------------------------------------------------------------------------
class Timeout(Exception):
    """The peer did not answer before the deadline."""


class Closed(Exception):
    """The peer closed the stream (it exited or was killed)."""


def write_frame(fd: int, payload: bytes, deadline: float | None = None) -> None:
    """Write one frame to ``fd`` (blocking or not); raise :class:`Timeout` after ``deadline`` (monotonic)."""
    data = memoryview(MAGIC + struct.pack(">Q", len(payload)) + payload)
    while data:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise Timeout()
            _, w, _ = select.select([], [fd], [], left)
            if not w:
                continue
        try:
            n = os.write(fd, data[: 1 << 20])
        except BlockingIOError:
            continue
        except (BrokenPipeError, OSError) as exc:
            raise Closed(str(exc)) from None
        data = data[n:]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    parts, got = [], 0
    while got < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise Timeout()
            r, _, _ = select.select([fd], [], [], left)
            if not r:
                continue
        try:
            chunk = os.read(fd, min(n - got, 1 << 20))
        except BlockingIOError:
            continue
        except OSError as exc:
            raise Closed(str(exc)) from None
        if not chunk:
            raise Closed("end of stream")
        parts.append(chunk)
        got += len(chunk)
    return b"".join(parts)


def read_frame(fd: int, deadline: float | None = None, max_bytes: int = MAX_FRAME_BYTES) -> bytes:
    """Read one frame from ``fd``; :class:`WireError` on a bad header or one above ``max_bytes``."""
    head = _read_exact(fd, 12, deadline)
    if head[:4] != MAGIC:
        raise WireError("bad frame header")
    (n,) = struct.unpack(">Q", head[4:])
    if n > max_bytes:
        raise WireError(f"a message of {n} bytes is above the limit of {max_bytes} bytes")
    return _read_exact(fd, n, deadline)
