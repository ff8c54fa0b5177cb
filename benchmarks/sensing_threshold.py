"""Where does sensing restrict the flight?  Certified psi = 1 infeasible cells vs threshold and carrier.

Under ``sensing_model="radar"`` the clutter-free bound of (P1a) (every watt of P_max
on ``b_j``, the combiner matched to it, no clutter: ``G_p |alpha_j|^2 Q^2 P_max / sigma^2``,
:func:`aisac_teach.beamforming.feasibility.sensing_bound_certificate`) certifies a cell
infeasible for psi = 1 when it is below ``gamma_th^Sens`` for some location.  This
script counts those cells over the default grid for several thresholds and carrier
frequencies (alpha_j scales with lambda = c / f_c), so it gives a lower bound on how
many cells psi = 1 takes away from the flight; phase 1 (``sensing_radar.py --feasibility``)
gives the measured share.

    PYTHONPATH=$PWD python benchmarks/sensing_threshold.py [--altitude-m 100] [--thresholds-db 3,6,9,12,15]
        [--carriers-ghz 2.4,5.8,28]
"""

import argparse

import numpy as np

import aisac_teach as at
from aisac_teach.beamforming import SlotProblem
from aisac_teach.beamforming.feasibility import sensing_bound_certificate


def certified_cells(params) -> int:
    sc = at.Scenario.paper(params=params)
    n = params.grid_n
    return sum(bool(sensing_bound_certificate(SlotProblem.at(sc, sc.position_of(ix, iy), 1)))
               for ix in range(n) for iy in range(n))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--altitude-m", type=float, default=None)
    ap.add_argument("--thresholds-db", default="3,6,9,12,15")
    ap.add_argument("--carriers-ghz", default="2.4,5.8,28")
    a = ap.parse_args()
    ths = [float(t) for t in a.thresholds_db.split(",")]
    fcs = [float(f) for f in a.carriers_ghz.split(",")]
    kw = {} if a.altitude_m is None else {"altitude_m": a.altitude_m}
    base = at.SystemParams.paper(sensing_model="radar", **kw)
    cells = base.grid_n**2
    print(f"radar, altitude {base.altitude_m:g} m: cells certified infeasible for psi = 1 "
          f"(clutter-free bound below the threshold) of {cells}\n")
    print("| f_c \\ threshold | " + " | ".join(f"{t:g} dB" for t in ths) + " |")
    print("| --- | " + " | ".join("---" for _ in ths) + " |")
    for fc in fcs:
        row = [certified_cells(at.SystemParams.paper(sensing_model="radar", carrier_hz=fc * 1e9,
                                                     sinr_sens_min_db=t, **kw)) for t in ths]
        print(f"| {fc:g} GHz | " + " | ".join(str(r) for r in row) + " |")


if __name__ == "__main__":
    main()
