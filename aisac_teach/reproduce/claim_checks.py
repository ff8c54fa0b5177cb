"""The comparisons behind the claims of :mod:`aisac_teach.reproduce.claims`: paired means over drops, ties, chains.

A claim compares means over UE drops.  Two means are only a comparison of the schemes if
they are over the same drops, so every check averages the series it compares over the drops
where all of them are finite (:func:`_paired`).  ``a >= b`` allows a relative slack of
:data:`_TOL` (ties of exact optima); ``a > b`` is strict.
"""

from __future__ import annotations

import math

_TOL = 1e-9


def _num(x) -> float:
    return math.nan if x is None else float(x)


def _means(data, **match):
    """{(x, scheme, kind, schedule): per-drop values} of the rows that match (``[mean]`` for a row without them)."""
    out = {}
    for r in data.get("rows", []):
        if all(r.get(k) == v for k, v in match.items()):
            vals = r.get("values")
            out[(r["x"], r["scheme"], r["kind"], r["schedule"])] = [_num(v) for v in (vals if vals else [r["mean"]])]
    return out


def _paired(*series):
    """The mean of each series over the drops where every series is finite, and how many drops that is.

    A comparison of means is only a comparison of the schemes if both means are over the same
    UE drops: a drop where one side has no feasible trajectory is left out of *both* sides.
    A series that is missing (``None``) gives no common drop.
    """
    if any(s is None for s in series):
        return [math.nan] * len(series), 0
    n = min(len(s) for s in series)
    common = [d for d in range(n) if all(math.isfinite(s[d]) for s in series)]
    if not common:
        return [math.nan] * len(series), 0
    return [sum(s[d] for d in common) / len(common) for s in series], len(common)


def _paired_gaps(firsts, seconds):
    """``(gaps, n)``: first minus second at each x, every mean over the drops common to all of both curves."""
    vals, n = _paired(*firsts, *seconds)
    return [a - b for a, b in zip(vals[:len(firsts)], vals[len(firsts):])], n


def _over(n_common: int, means: dict) -> dict:
    """``{"drops": n}`` when a check's means are over fewer drops than the figure has, else nothing (the usual case)."""
    return {"drops": n_common} if n_common < max(len(v) for v in means.values()) else {}


def _cmp(a, b, strict):
    if not (math.isfinite(a) and math.isfinite(b)):
        return None
    if strict:
        return a > b
    return a >= b - _TOL * max(1.0, abs(b))


def _chain(vals, increasing, strict):
    """Whether consecutive values rise (or fall) throughout; None if any value is missing or there is no pair."""
    oks = [_cmp(b, a, strict) if increasing else _cmp(a, b, strict) for a, b in zip(vals, vals[1:])]
    return None if not oks or any(o is None for o in oks) else all(oks)


def _r(x):
    return None if not math.isfinite(x) else round(x, 4)


def _gain(a: float, b: float) -> float:
    """The relative gain from ``a`` to ``b``; from 0 a rise is an infinite gain, no change none."""
    if a != 0:
        return (b - a) / abs(a)
    return math.inf if b > a else (0.0 if b == a else -math.inf)
