"""The qualitative claims of Section IV, evaluated on the figure data of :mod:`aisac_teach.reproduce.experiments`.

Each claim returns ``{"id", "claim", "figure", "verdict", "numbers", "reason"}``
with ``verdict`` in ``PASS`` / ``FAIL`` / ``N/A`` (no data, e.g. every drop
infeasible).  A claim that fails in this model is reported as failing, with
the points where it fails; nothing is tuned to make it pass.

Comparisons use the means over drops, each check over the drops where every value
it compares is finite (a drop where one scheme has no feasible trajectory leaves
both sides; the check's numbers then carry ``drops``, the drops it used), so two
means are never over different UE placements; "a >= b" allows a relative slack of
1e-9 (ties of exact optima), "a > b" is strict.  Fig. 4's convergence (C9) is
judged only at a feasible slot with a history of three or more values, all present.

Over UE drops (:func:`claims_over_drops`): every claim is also evaluated on each
drop alone (the figure data's per-drop ``values``) and reported with ``drops``
(drops where it could be judged), ``held``, ``share`` and ``ci95``, the Wilson 95 %
interval of the share (:func:`wilson_interval`); ``verdict`` is the verdict on
drop 0, ``verdict_mean`` the one on the means over drops.  A check that cannot be
made because a scheme has no feasible trajectory on that drop is counted in
``infeasible`` (checks) and ``infeasible_drops``; a drop where no check of a claim
can be made is not among its ``drops`` and is counted in ``na_drops``.
"""

from __future__ import annotations

import json
import math

from .claim_checks import _chain, _cmp, _gain, _means, _num, _over, _paired, _paired_gaps, _r

__all__ = ["evaluate_claims", "claims_markdown", "claims_json", "claims_over_drops", "claims_over_drops_markdown",
           "drop_view", "wilson_interval",
           "CLAIMS"]

CLAIMS = {
    "C1": "OptT1 >= OptT2 >= FixST (Figs. 6-8)",
    "C2": "psi = 0 gives a higher throughput than psi = 1 (Figs. 6, 8)",
    "C3": "throughput rises with the period T (Fig. 6a)",
    "C4": "throughput falls with the grid number at a long period (paper: T = 50 s) (Fig. 6b)",
    "C5": "the gap between OptT1 and the other schemes grows with T (Fig. 6a)",
    "C6": "policy 1 > policy 2 > policy 3 > policy 4 for every scheme (Fig. 7)",
    "C7": "optimised > equal power > random beamforming (Fig. 8)",
    "C8": "the gap between equal power and random grows with Q (Fig. 8)",
    "C9": "Alg. 4's throughput rises, then settles (Fig. 4)",
    "C10": "with psi = 0 the UAV flies over a larger region than with psi = 1 (Fig. 5, OptT1 and OptT2)",
    "C11": "the exact DP optimum bounds every heuristic (model check, not a paper claim)",
}


def _result(cid, figure, checks, reason_fail="", extra=None):
    """checks: list of (label, ok or None, numbers)."""
    valid = [c for c in checks if c[1] is not None]
    failed = [c for c in valid if not c[1]]
    if not valid:
        verdict = "N/A"
    else:
        verdict = "PASS" if not failed else "FAIL"
    numbers = {"checked": len(valid), "failed": len(failed), "infeasible": len(checks) - len(valid),
               "failures": [{"where": c[0], **c[2]} for c in failed][:12],
               "examples": [{"where": c[0], **c[2]} for c in valid[:4]]}
    if extra:
        numbers.update(extra)
    reason = ""
    if verdict == "FAIL":
        reason = reason_fail
    elif verdict == "N/A":
        reason = "no finite data (figure missing or every drop infeasible)"
    return {"id": cid, "claim": CLAIMS[cid], "figure": figure, "verdict": verdict, "numbers": numbers,
            "reason": reason}


def claim_scheme_order(figs):
    checks = []
    for name in ("fig6a", "fig6b", "fig7", "fig8"):
        d = figs.get(name)
        if not d:
            continue
        m = _means(d)
        for (x, scheme, kind, sched), s1 in m.items():
            if scheme != "optt1":
                continue
            (v1, v2, v3), n = _paired(s1, m.get((x, "optt2", kind, sched)), m.get((x, "fixst", kind, sched)))
            a, b = _cmp(v1, v2, False), _cmp(v2, v3, False)
            ok = None if a is None or b is None else (a and b)
            checks.append((f"{name} x={x} {kind} {sched}", ok,
                           {"optt1": _r(v1), "optt2": _r(v2), "fixst": _r(v3), **_over(n, m)}))
    return _result("C1", "fig6a, fig6b, fig7, fig8", checks,
                   "OptT1 >= OptT2 holds by construction (rollout of the greedy); OptT2 is a greedy walk and "
                   "can be trapped on a local maximum of the rate map below FixST's hovering cell")


def claim_psi_order(figs):
    checks = []
    for name in ("fig6a", "fig6b", "fig8"):
        d = figs.get(name)
        if not d:
            continue
        m = _means(d)
        for (x, scheme, kind, sched), s0 in m.items():
            if sched != "psi=0":
                continue
            (v0, v1), n = _paired(s0, m.get((x, scheme, kind, "psi=1")))
            checks.append((f"{name} x={x} {scheme} {kind}", _cmp(v0, v1, True),
                           {"psi0": _r(v0), "psi1": _r(v1), **_over(n, m)}))
    return _result("C2", "fig6a, fig6b, fig8", checks,
                   "where a heuristic fails, it is trapped on a local maximum of the psi = 0 map (Alg. 5/6 commit "
                   "greedily) while on the psi = 1 map it is not: the dp series, which compares the best paths, is "
                   "the model's answer; random beams are scored without QoS, so the echo can move them either way")


def _monotone(figname, figs, cid, increasing, reason):
    d = figs.get(figname)
    checks = []
    if d:
        xs = list(d["x"])
        m = _means(d)
        series = sorted({(s, k, sc) for (_, s, k, sc) in m})
        for s, k, sc in series:
            vals, n = _paired(*(m.get((x, s, k, sc)) for x in xs))
            ok = _chain(vals, increasing, True)
            checks.append((f"{s} {sc}", ok, {"x": xs, "mean": [_r(v) for v in vals], **_over(n, m)}))
    return _result(cid, figname, checks, reason)


def claim_rises_with_T(figs):
    return _monotone("fig6a", figs, "C3", True,
                     "a heuristic (OptT2, and OptT1 whose rollout uses OptT2) can lose with a longer period: with "
                     "free slots it walks to a local maximum of the rate map instead of the best area; the exact "
                     "optimum cannot fall with T, since the extra slots may hover at its best cell (check the dp "
                     "series)")


def claim_falls_with_grid(figs):
    return _monotone("fig6b", figs, "C4", False,
                     "a finer grid also offers cells closer to the best locations (finer resolution), which can "
                     "outweigh the slower V_max")


def claim_gap_grows_with_T(figs):
    d = figs.get("fig6a")
    checks = []
    if d:
        xs = list(d["x"])
        m = _means(d)
        for sc in ("psi=0", "psi=1"):
            for other in ("optt2", "fixst"):
                gaps, n = _paired_gaps([m.get((x, "optt1", "optimised", sc)) for x in xs],
                                       [m.get((x, other, "optimised", sc)) for x in xs])
                ok = _chain(gaps, True, False)
                checks.append((f"optt1 - {other} {sc}", ok,
                               {"x": xs, "gap": [_r(g) for g in gaps], **_over(n, m)}))
    return _result("C5", "fig6a", checks,
                   "with a longer period every scheme spends more of it hovering at the best cells it reaches, so "
                   "OptT1's lead can narrow; and its rollout can be trapped on a local maximum while FixST, which flies "
                   "straight to the best slot cell and hovers there, is not (then the gap to FixST is negative)")


def claim_policy_order(figs):
    d = figs.get("fig7")
    checks = []
    if d:
        m = _means(d)
        for s in sorted({k[1] for k in m}):
            vals, n = _paired(*(m.get((p, s, "optimised", f"policy {p}")) for p in (1, 2, 3, 4)))
            ok = _chain(vals, False, True)
            checks.append((s, ok, {"policy 1..4": [_r(v) for v in vals], **_over(n, m)}))
    return _result("C6", "fig7", checks,
                   "a greedy walk (OptT2) changes path with the schedule and may score higher with sensing (dp: the "
                   "model's order); policy 2 senses fewer slots than policy 3 for N = 7, N >= 9 (N = 20: 5 vs 10), "
                   "as many for N = 1, 3, 5, 6, 8, more for N = 2, 4: on short periods the two can tie or flip")


def claim_beamforming_order(figs):
    d = figs.get("fig8")
    checks = []
    if d:
        m = _means(d)
        for (x, s, k, sc), so in m.items():
            if k != "optimised":
                continue
            (vo, ve, vr), n = _paired(so, m.get((x, s, "equal_power", sc)), m.get((x, s, "random", sc)))
            a, b = _cmp(vo, ve, True), _cmp(ve, vr, True)
            ok = None if a is None or b is None else (a and b)
            checks.append((f"Q={x} {s} {sc}", ok,
                           {"optimised": _r(vo), "equal_power": _r(ve), "random": _r(vr), **_over(n, m)}))
    return _result("C7", "fig8", checks,
                   "the trajectories of OptT1 and OptT2 come from heuristics: on the equal-power map one can end on a "
                   "better path than on the optimised map (the trap of C1); the beams come from a local method; "
                   "random beams are scored without QoS (qos_miss)")


def claim_gap_grows_with_Q(figs):
    d = figs.get("fig8")
    checks = []
    if d:
        xs = list(d["x"])
        m = _means(d)
        for s in sorted({k[1] for k in m}):
            for sc in ("psi=0", "psi=1"):
                gaps, n = _paired_gaps([m.get((x, s, "equal_power", sc)) for x in xs],
                                       [m.get((x, s, "random", sc)) for x in xs])
                ok = _chain(gaps, True, True)
                checks.append((f"{s} {sc}", ok, {"Q": xs, "gap": [_r(g) for g in gaps], **_over(n, m)}))
    return _result("C8", "fig8", checks, "")


def claim_convergence(figs):
    d = figs.get("fig4")
    checks = []
    if d:
        for slot in d["slots"]:
            h = [_num(v) for v in slot["history"]]
            if slot.get("feasible") is False or len(h) < 3 or not all(math.isfinite(v) for v in h):
                # an infeasible slot has no throughput to converge; rising, then settling, needs two gains
                checks.append((f"cell {slot['cell']}", None, {"history": [_r(v) for v in h]}))
                continue
            mono = all(b >= a - 1e-6 * max(1.0, abs(a)) for a, b in zip(h, h[1:]))
            rises = h[-1] > h[0]
            last, first = _gain(h[-2], h[-1]), _gain(h[0], h[1])
            settles = last <= first
            checks.append((f"cell {slot['cell']}", mono and rises and settles,
                           {"history": [_r(v) for v in h], "first_gain": _r(first), "last_gain": _r(last)}))
    return _result("C9", "fig4", checks,
                   "the quadratic-transform W step is still climbing (it converges slowly: book, fractional "
                   "programming); an infeasible slot, or a history of fewer than 3 values or with a missing one, is not "
                   "judged (N/A)")


def claim_region(figs):
    d = figs.get("fig5")
    checks = []
    if d:
        by = {(t["psi"], t["scheme"]): t for t in d["trajectories"]}
        for s in ("optt1", "optt2"):
            a, b = by.get((0, s)), by.get((1, s))
            if not a or not b or a["cells"] is None or b["cells"] is None:
                checks.append((s, None, {}))
                continue
            ok = a["distinct_cells"] > b["distinct_cells"]
            checks.append((s, ok, {"distinct_cells_psi0": a["distinct_cells"],
                                   "distinct_cells_psi1": b["distinct_cells"]}))
    extra = {"feasible_cells": d.get("feasible_cells")} if d else None
    return _result("C10", "fig5", checks, extra=extra, reason_fail=
                   "psi = 1 limits the flying region only where (P1a) makes cells infeasible (see feasible_cells): "
                   "under the printed alpha_j (sensing_model='paper') (P1a) never binds, no cell is lost and "
                   "sensing costs only the echo-overlapped UL sub-slot (echo_fraction), so both trajectories "
                   "chase the same users")


def claim_dp_bound(figs):
    checks = []
    for name in ("fig6a", "fig6b", "fig7", "fig8"):
        d = figs.get(name)
        if not d:
            continue
        m = _means(d)
        for (x, s, k, sc), sv in m.items():
            if s == "dp":
                continue
            (vd, v), n = _paired(m.get((x, "dp", k, sc)), sv)
            checks.append((f"{name} x={x} {s} {k} {sc}", _cmp(vd, v, False), {"dp": _r(vd), s: _r(v), **_over(n, m)}))
    return _result("C11", "fig6a, fig6b, fig7, fig8", checks, "a bug: DP is exact over all grid paths")


_ALL = (claim_convergence, claim_region, claim_scheme_order, claim_psi_order, claim_rises_with_T,
        claim_falls_with_grid, claim_gap_grows_with_T, claim_policy_order, claim_beamforming_order,
        claim_gap_grows_with_Q, claim_dp_bound)


def evaluate_claims(figs: dict) -> list[dict]:
    """Every claim of :data:`CLAIMS` on ``figs`` ({"fig4": data, ...}; missing figures give N/A)."""
    out = [fn(figs) for fn in _ALL]
    return sorted(out, key=lambda c: int(c["id"][1:]))


def _short(numbers):
    ex = numbers["failures"][:2] if numbers["failures"] else numbers["examples"][:2]
    return "; ".join(f"{e['where']}: " + ", ".join(f"{k}={v}" for k, v in e.items() if k != "where") for e in ex)


def claims_markdown(claims: list[dict], title: str = "Claims of Section IV") -> str:
    """A Markdown report: one table row per claim, then the reasons of the failures."""
    lines = [f"# {title}", "", "| id | claim | figure | verdict | checked | failed | numbers |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in claims:
        n = c["numbers"]
        lines.append(f"| {c['id']} | {c['claim']} | {c['figure']} | **{c['verdict']}** | {n['checked']} | "
                     f"{n['failed']} | {_short(n).replace('|', '/')} |")
    fails = [c for c in claims if c["verdict"] != "PASS"]
    if fails:
        lines += ["", "## Why", ""]
        for c in fails:
            lines.append(f"- **{c['id']} {c['verdict']}**: {c['reason']}")
    return "\n".join(lines) + "\n"


def claims_json(claims: list[dict]) -> str:
    return json.dumps(claims, indent=2, allow_nan=False, default=str)


# ----------------------------------------------------------------------------
# Claims as statistics over UE drops
# ----------------------------------------------------------------------------
_Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def wilson_interval(held: int, n: int, z: float = _Z95) -> list:
    """Wilson score interval ``[low, high]`` of a share ``held / n`` (95 % for the default z).

    ``(p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)`` with ``p = held / n``;
    unlike the normal interval it stays inside [0, 1] and is not empty at p = 0 or 1.
    ``n = 0`` gives ``[0.0, 1.0]`` (nothing known).

    Raises
    ------
    ValueError
        ``n`` negative or ``held`` outside ``[0, n]``.
    """
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ValueError(f"n must be an integer >= 0, got {n!r}")
    if isinstance(held, bool) or int(held) != held or not 0 <= held <= n:
        raise ValueError(f"held must be an integer in [0, n = {n}], got {held!r}")
    if n == 0:
        return [0.0, 1.0]
    p = held / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _n_drops(figs) -> int:
    n = 0
    for d in figs.values():
        for r in (d or {}).get("rows", []):
            n = max(n, len(r.get("values", [])))
        n = max(n, len((d or {}).get("per_drop", [])))
    return max(n, 1)


def drop_view(figs: dict, d: int) -> dict:
    """The figure data of drop ``d`` alone: each curve row's mean is its drop-``d`` value.

    Fig. 5 uses its ``per_drop`` numbers (distinct cells per scheme and psi); Fig. 4 runs on
    drop 0 only, so it is left out for ``d > 0`` (its claim is judged on drop 0).
    """
    out = {}
    for name, data in figs.items():
        if not data:
            continue
        if name == "fig4":
            if d == 0:
                out[name] = data
            continue
        if name == "fig5":
            per = data.get("per_drop")
            if per is None:
                if d == 0:
                    out[name] = data
                continue
            if d >= len(per):
                continue
            drop = per[d]
            trajs = []
            for key, cells in drop["distinct_cells"].items():
                psi, scheme = key.split("/")
                trajs.append({"psi": int(psi), "scheme": scheme, "cells": None if cells is None else [],
                              "distinct_cells": 0 if cells is None else int(cells)})
            out[name] = {**data, "trajectories": trajs, "feasible_cells": drop["feasible_cells"]}
            continue
        rows = []
        for r in data.get("rows", []):
            vals = r.get("values", [])
            v = vals[d] if d < len(vals) else None
            v = None if v is None or not math.isfinite(_num(v)) else float(v)
            rows.append({**r, "mean": v, "values": [v]})
        out[name] = {**data, "rows": rows}
    return out


def claims_over_drops(figs: dict, settings: dict | None = None) -> list[dict]:
    """Every claim judged on the means (``verdict_mean``), on each drop, and summarised over drops.

    Returns the claims of :func:`evaluate_claims`, each with ``verdict``, ``numbers`` and
    ``reason`` of drop 0, ``verdict_mean`` and ``numbers_mean`` on the means over drops, ``drops``,
    ``held``, ``share`` (None if no drop could be judged), ``ci95``
    ([low, high], Wilson), ``na_drops``, ``infeasible`` (checks skipped for lack of a feasible
    trajectory, summed over drops), ``infeasible_drops``, ``per_drop`` (verdicts) and ``settings``.
    """
    on_means = {c["id"]: c for c in evaluate_claims(figs)}
    D = _n_drops(figs)
    per = [{c["id"]: c for c in evaluate_claims(drop_view(figs, d))} for d in range(D)]
    out = []
    for cid, c in sorted(on_means.items(), key=lambda kv: int(kv[0][1:])):
        verdicts = [p[cid]["verdict"] for p in per]
        judged = [v for v in verdicts if v != "N/A"]
        held = sum(v == "PASS" for v in judged)
        skipped = [p[cid]["numbers"].get("infeasible", 0) for p in per]
        first = per[0][cid]
        out.append({
            **c,
            "verdict": verdicts[0],
            "numbers": first["numbers"],
            "reason": first["reason"],
            "verdict_mean": c["verdict"],
            "numbers_mean": c["numbers"],
            "drops": len(judged),
            "held": int(held),
            "share": (held / len(judged)) if judged else None,
            "ci95": wilson_interval(held, len(judged)),
            "na_drops": len(verdicts) - len(judged),
            "infeasible": int(sum(skipped)),
            "infeasible_drops": int(sum(1 for k in skipped if k)),
            "per_drop": verdicts,
            "settings": settings or {},
        })
    return out


def claims_over_drops_markdown(claims: list[dict], title: str) -> str:
    """A Markdown table of :func:`claims_over_drops`: share of drops where each claim holds, with its interval."""
    lines = [f"# {title}", "", "| id | claim | drop 0 | on means | held / drops | share | Wilson 95 % | "
             "infeasible checks (drops) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in claims:
        share = "n/a" if c["share"] is None else f"{c['share']:.2f}"
        lo, hi = c["ci95"]
        lines.append(f"| {c['id']} | {c['claim']} | {c['verdict']} | {c['verdict_mean']} | {c['held']} / "
                     f"{c['drops']} | {share} | [{lo:.2f}, {hi:.2f}] | {c['infeasible']} ({c['infeasible_drops']}) |")
    return "\n".join(lines) + "\n"
