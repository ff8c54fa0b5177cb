"""The issue-11 estimate under sensing_model="radar": best-case sensing SINR over the grid.

Best case for location j at a cell: every watt of P_max on the sensing direction b_j
(S = P_max b_j b_j^H / ||b_j||^2), no DL beams elsewhere, MVDR combiner u_j ~ C_j^{-1} b_j
against the clutter of the other locations and the noise (eq. (9) in the P2 trace form).

    PYTHONPATH=$PWD python benchmarks/sensing_radar.py [--model radar|paper] [--altitude-m H] [--ul-qos Q] [--feasibility] [--set FIELD=VALUE]
"""

import argparse
import dataclasses

import numpy as np

import aisac_teach as at
from aisac_teach.beamforming.receivers import sensing_combiners


def best_case_sensing_db(sc):
    p = sc.params
    n = p.grid_n
    out = np.zeros((n, n, p.J))
    for ix in range(n):
        for iy in range(n):
            q = sc.position_of(ix, iy)
            ch = at.channels(sc, q)
            for j in range(p.J):
                bj = ch.b[j] / np.linalg.norm(ch.b[j])
                S = p.pmax_w * np.outer(bj, bj.conj())
                R = np.zeros((p.J, p.Q, p.Q), complex)
                u = sensing_combiners(p, ch, S, R, 1)
                W = np.zeros((p.K, p.Q, p.Q), complex)
                W[0] = S
                bm = at.Beams(W=W, V=np.tile(np.eye(p.Q) / p.Q, (p.K, 1, 1)), R=R,
                              U=u[:, :, None] * u[:, None, :].conj())
                out[ix, iy, j] = 10 * np.log10(at.evaluate(sc, q, bm, 1).sinr_sens[j])
    return out


def feasibility_map(sc, psi):
    """Per cell: 1 feasible (phase 1 found a point), 0 certified infeasible, -1 not found."""
    from aisac_teach.beamforming import Log, phase_one
    from aisac_teach.beamforming import SlotProblem

    n = sc.params.grid_n
    out = np.zeros((n, n), int)
    for ix in range(n):
        for iy in range(n):
            prob = SlotProblem.at(sc, sc.position_of(ix, iy), psi)
            log = Log()
            _, ok = phase_one(prob, log)
            out[ix, iy] = 1 if ok else (0 if log.certified else -1)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="radar")
    ap.add_argument("--altitude-m", type=float, default=None)
    ap.add_argument("--ul-qos", default=None)
    ap.add_argument("--feasibility", action="store_true", help="also the share of feasible cells, psi = 0 vs 1")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="any other numeric SystemParams field, e.g. sinr_sens_min_db=6")
    a = ap.parse_args()
    p = at.SystemParams.paper(sensing_model=a.model)
    if a.altitude_m is not None:
        p = dataclasses.replace(p, altitude_m=a.altitude_m)
    if a.ul_qos is not None:
        p = dataclasses.replace(p, ul_qos=a.ul_qos)
    for item in a.set:
        name, value = item.split("=", 1)
        p = dataclasses.replace(p, **{name: type(getattr(p, name))(value)})
    sc = at.Scenario.paper(params=p)
    s = best_case_sensing_db(sc)
    worst = s.min(axis=2)
    print(f"sensing_model={a.model} altitude_m={p.altitude_m} ul_qos={p.ul_qos} {' '.join(a.set)} threshold {p.sinr_sens_min_db} dB")
    for j in range(p.J):
        print(f"  location {j} {p.sensing_locations[j]}: best-case SINR {s[..., j].min():.1f} .. {s[..., j].max():.1f} dB")
    print(f"  all locations: {s.min():.1f} .. {s.max():.1f} dB; cells where some location's best case < threshold: "
          f"{int(np.sum(worst < p.sinr_sens_min_db))} / {worst.size}")
    if a.feasibility:
        for psi in (0, 1):
            f = feasibility_map(sc, psi)
            print(f"  psi = {psi}: feasible {np.mean(f == 1):.1%} of cells ({int(np.sum(f == 1))}), "
                  f"certified infeasible {int(np.sum(f == 0))}, not found {int(np.sum(f == -1))}")
