"""Are the psi = 1 slots that fast leaves "not found" infeasible?  A certificate that can say so.

Usage::

    python benchmarks/certify_infeasible.py [AUDIT.json ...] [--out benchmarks/results/certify_infeasible.md]

Issue 10, item 5 asks that an infeasible psi = 1 slot say whether that is proven or only "not
found".  ``benchmarks/audit_infeasible.py`` left 10 of 40 hard radar-model slots (and 1 of 24
printed-model slots) "not found": fast found no feasible point, SLSQP on all beams found none
either, and fast's certificates (least DL power, the MVDR UL combiners, the sensing bound of one
location, the joint sensing SDP without the DL QoS) proved nothing.  This script runs a tighter
relaxation on every slot of those audits (by default both committed JSON files):
:func:`aisac_teach.beamforming.feasibility.least_power_bound`, which ``phase_one`` now tries
before it says "not found" (sensing floors with the clutter of the other locations, echo caps,
and the least-power SDP of the DL QoS and those floors, its dual verified by eigenvalues; see its
docstring).  Its bound above 1 (P_max) proves that no beams meet (12b), (P1a) and (P1d) (and the
echo QoS) together: **certified infeasible**.  The fast verdicts are those each audit recorded:
``benchmarks/results/certify_infeasible.md`` read audits run before the certificate was in fast
(10 and 1 "not found"); the audits rerun since (2026-12-17) carry fast's own certificates already
(1 and 1 "not found", the same two echo slots this report leaves open).

Controls: on every slot fast solved the bound must be <= 1 (a point meeting every constraint
exists); a bound above 1 there would be a bug in this script (the report counts them), and on
every slot fast certified, whether this bound certifies it too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from audit_infeasible import _thresholds, scenario, verdict  # noqa: E402  (the audits' slots, rebuilt the same way)
from bench_beamforming import cpu_model, write_report  # noqa: E402

from aisac_teach.beamforming.feasibility import least_power_bound  # noqa: E402
from aisac_teach.beamforming.problem import SlotProblem  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
AUDITS = (ROOT / "benchmarks" / "results" / "audit_infeasible_radar.json",
          ROOT / "benchmarks" / "results" / "audit_infeasible_paper.json")


def certify(prob: SlotProblem) -> dict:
    """The package's least-power bound on one psi = 1 slot: ``{"bound", "how", "certified", "certify_s"}``."""
    if not prob.psi:
        raise ValueError("certify: psi must be 1 (with psi = 0 the DL least-power SOCP decides exactly)")
    t0 = time.perf_counter()
    bound, how = least_power_bound(prob)
    return {"bound": bound, "how": how, "certified": bool(bound > 1.0 + 1e-6), "certify_s": time.perf_counter() - t0}


def run(paths) -> list[dict]:
    rows = []
    for path in paths:
        for r in json.loads(Path(path).read_text()):
            sc, q = scenario(r)
            out = certify(SlotProblem.at(sc, q, 1))
            rows.append({**r, "audit": Path(path).name, "fast_verdict": verdict(r),
                         **{f"relax_{k}": v for k, v in out.items()}})
            print(f"{Path(path).name} slot {r['index']}: fast {verdict(r)}, least power >= {out['bound']:.4f} P_max "
                  f"({out['how']})",
                  flush=True)
    return rows


def report(rows: list[dict], argv_shown: str, seconds: float) -> list[str]:
    lines = ["# Certifying the \"not found\" psi = 1 slots: DL QoS, sensing floors with clutter, least power", "",
             f"`python benchmarks/certify_infeasible.py{argv_shown}` on {platform.machine()}, {cpu_model()}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {seconds:.0f} s.  The bound is a verified "
             "lower bound on the least power (units of P_max) that meets every DL QoS floor (12b), every location's "
             "sensing floor with the clutter of the others and the echo caps of `ul_qos=\"echo\"` "
             "(`aisac_teach.beamforming.feasibility.least_power_bound`); above 1, no beams meet (12b), (P1a) and "
             "(P1d) together.  By: `floors` (the sensing floors alone need more than P_max on one direction), `echo "
             "caps` (the echo QoS caps a direction below its sensing floor), `sdp` (the verified dual of the "
             "least-power SDP; 10.0000 is its cap: at least that).", ""]
    for audit in dict.fromkeys(r["audit"] for r in rows):
        sub = [r for r in rows if r["audit"] == audit]
        by = {v: [r for r in sub if r["fast_verdict"] == v] for v in ("solved", "certified", "not found")}
        lines += [f"## {audit}", "",
                  f"- slots fast solved (the control: the bound must be <= 1): {len(by['solved'])}; bound above 1 "
                  f"on {sum(r['relax_certified'] for r in by['solved'])} (each would be a bug)",
                  f"- slots fast certified infeasible: {len(by['certified'])}; this bound certifies "
                  f"{sum(r['relax_certified'] for r in by['certified'])} of them",
                  f"- slots fast left \"not found\": {len(by['not found'])}; this bound certifies "
                  f"{sum(r['relax_certified'] for r in by['not found'])} of them", "",
                  "| slot | ul_qos | thresholds dB | altitude m | fast | SLSQP best margin | least power >= (x P_max) "
                  "| by | certified |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in sub:
            th = _thresholds(r)
            margin = "-" if r["slsqp_margin"] is None else f"{r['slsqp_margin']:.4f}"
            lines.append(f"| {r['index']} | {r['ul_qos']} | {th} | {r['altitude_m']:.0f} | {r['fast_verdict']} | {margin} | "
                         f"{r['relax_bound']:.4f} | {r['relax_how']} | {'yes' if r['relax_certified'] else 'no'} |")
        lines.append("")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("audits", nargs="*", help="audit JSON files of audit_infeasible.py (default: both committed ones)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "certify_infeasible.md"))
    a = ap.parse_args(argv)
    paths = [Path(p) for p in a.audits] or list(AUDITS)
    t0 = time.perf_counter()
    rows = run(paths)
    shown = "".join(f" {p}" for p in a.audits) + ("" if a.out == ap.get_default("out") else f" --out {a.out}")
    write_report(Path(a.out), report(rows, shown, time.perf_counter() - t0), rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
