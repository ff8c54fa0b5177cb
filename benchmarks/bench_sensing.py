"""psi = 1 with (P1a) as a constraint: fast vs an independent solver, both sensing models, both ul_qos.

Usage:
    PYTHONPATH=$PWD python benchmarks/bench_sensing.py [--slots 3] [--seed 0] [--altitudes 100,200,300]
                                                       [--outer 4] [--baseline /work/main]

For each (sensing_model, ul_qos) and each random slot (a random cell, a random UE drop and
an altitude from the list), runs ``method="fast"`` and, as the independent solver, the
paper's Alg. 4 (``method="paper"``, SDP subproblems) with ``--outer`` outer iterations,
and reports the ratio fast / paper of the slot throughput (feasible results only), which
one found a feasible point, and the wall time of each.  ``--baseline DIR`` also times
that checkout's fast method on the same slots in a subprocess (e.g. main's), so the
ratio of median times is measured in the same run.  Speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np

import aisac_teach as at


def slots(n, seed, altitudes):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append((int(rng.integers(0, 20)), int(rng.integers(0, 20)), int(rng.integers(0, 1000)),
                    float(altitudes[int(rng.integers(0, len(altitudes)))])))
    return out


def one(model, qos, slot, method, **options):
    ix, iy, drop, h = slot
    kw = dict(altitude_m=h, ul_qos=qos)
    if model != "paper":
        kw["sensing_model"] = model
    p = at.SystemParams.paper(**kw)
    sc = at.Scenario.paper(seed=drop, params=p)
    q = sc.position_of(ix, iy)
    t0 = time.perf_counter()
    try:
        res = at.optimize_beamforming(sc, q, 1, method, **options)
        m = at.evaluate(sc, q, res.beams, 1)  # independent re-check of (P1a)-(P1d)
        return dict(feasible=bool(m.feasible), throughput=m.throughput, time_s=time.perf_counter() - t0,
                    min_sens_db=float(10 * np.log10(m.sinr_sens.min())),
                    r_power_w=float(np.trace(res.beams.R, axis1=1, axis2=2).real.sum()))
    except at.InfeasibleError as e:
        return dict(feasible=False, throughput=float("nan"), time_s=time.perf_counter() - t0,
                    certified=getattr(e, "certified", None), error=str(e)[:160])


def _baseline_times(directory, cases):
    code = (
        "import json,sys,time\n"
        "import aisac_teach as at\n"
        "cases=json.loads(sys.argv[1]); out=[]\n"
        "for qos,(ix,iy,drop,h) in cases:\n"
        "    p=at.SystemParams.paper(altitude_m=h, ul_qos=qos)\n"
        "    sc=at.Scenario.paper(seed=drop, params=p); t=time.perf_counter()\n"
        "    r=at.optimize_beamforming(sc, sc.position_of(ix,iy), 1, 'fast', allow_infeasible=True)\n"
        "    out.append([time.perf_counter()-t, r.feasible, r.throughput])\n"
        "print(json.dumps(out))\n"
    )
    env = {"PYTHONPATH": directory, "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-c", code, json.dumps(cases)], capture_output=True, text=True, env=env,
                         check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--slots", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--altitudes", default="100,200,300")
    ap.add_argument("--outer", type=int, default=4)
    ap.add_argument("--models", default="paper,radar")
    ap.add_argument("--qos", default="clean,echo")
    ap.add_argument("--baseline", default=None)
    a = ap.parse_args()
    cases = slots(a.slots, a.seed, [float(x) for x in a.altitudes.split(",")])
    at.optimize_beamforming(at.Scenario.paper(), (525.0, 525.0), 1, "fast")  # compile outside the timings
    print(f"slots (ix, iy, UE seed, altitude_m): {cases}")
    ratios, fast_t = [], []
    for model in a.models.split(","):
        for qos in a.qos.split(","):
            for slot in cases:
                f = one(model, qos, slot, "fast")
                pp = one(model, qos, slot, "paper", outer_iter=a.outer, w_iter=3, r_iter=2)
                fast_t.append(f["time_s"])
                ratio = f["throughput"] / pp["throughput"] if (f["feasible"] and pp["feasible"]) else float("nan")
                if np.isfinite(ratio):
                    ratios.append(ratio)
                print(f"{model:5s} {qos:5s} {slot}: fast {'feasible' if f['feasible'] else 'INFEASIBLE'} "
                      f"{f['throughput']:.3f} ({f['time_s']:.2f} s, min sens {f.get('min_sens_db', float('nan')):.2f} dB, "
                      f"R {f.get('r_power_w', 0):.3g} W) | paper {'feasible' if pp['feasible'] else 'INFEASIBLE'} "
                      f"{pp['throughput']:.3f} ({pp['time_s']:.1f} s) | fast/paper {ratio:.4f}"
                      + (f" | fast error: {f['error']}" if "error" in f else "")
                      + (f" | paper error: {pp['error']}" if "error" in pp else ""), flush=True)
    if ratios:
        print(f"fast/paper over {len(ratios)} slots where both are feasible: min {min(ratios):.4f}, "
              f"median {statistics.median(ratios):.4f}")
    print(f"fast psi = 1 median time {statistics.median(fast_t):.3f} s over {len(fast_t)} slots")
    if a.baseline:
        for qos in a.qos.split(","):
            here = [one("paper", qos, s, "fast")["time_s"] for s in cases]
            base = _baseline_times(a.baseline, [[qos, list(s)] for s in cases])
            bt = [b[0] for b in base]
            print(f"sensing_model=paper ul_qos={qos}: median fast time here {statistics.median(here):.3f} s, "
                  f"{a.baseline} {statistics.median(bt):.3f} s, ratio here/baseline "
                  f"{statistics.median(here) / statistics.median(bt):.2f}")


if __name__ == "__main__":
    main()
