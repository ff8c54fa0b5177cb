"""Find where the link budget breaks the numerics: NaN slots over a small grid, per parameter change.

Usage::

    python scripts/probe_link_budget.py noise_dbm=-160 noise_dbm=-170 rcs=1000 altitude_m=10,noise_dbm=-140

Each argument is a comma-separated list of ``field=value`` changes to ``SystemParams.paper(grid_n=6)``
(validation is bypassed, so settings beyond the limits can be probed).  For each, Alg. 4
(``method="fast"``) runs at the 36 cell centres and the K UE positions, psi = 0 and 1, and the
script prints the peak SNR, the peak echo SNR and how many slots came back NaN / raised.
The limits ``MAX_PEAK_SNR_DB`` and ``MAX_PEAK_ECHO_SNR_DB`` of :mod:`aisac_teach.params`
(and book/faults.md) were set from its output, with a margin below the last clean value.
"""

import dataclasses
import sys
import time
import warnings
from unittest import mock

import numpy as np

import aisac_teach as at
from aisac_teach import params as P


def probe(changes: dict) -> str:
    with mock.patch.object(P, "MAX_PEAK_SNR_DB", np.inf), mock.patch.object(P, "MAX_PEAK_ECHO_SNR_DB", np.inf):
        p = dataclasses.replace(at.SystemParams.paper(grid_n=6), **changes)
    sc = at.Scenario.paper(params=p)
    qs = [sc.position_of(i, j) for i in range(6) for j in range(6)] + list(sc.ue_positions)
    bad = feasible = 0
    t0 = time.perf_counter()
    for q in qs:
        for psi in (0, 1):
            try:
                res = at.optimize_beamforming(sc, q, psi, allow_infeasible=True)
            except ValueError:  # evaluate refuses NaN / inf metrics
                bad += 1
                continue
            bad += not np.isfinite(res.metrics.throughput)
            feasible += bool(res.feasible)
    return (f"peak SNR {p.peak_snr_db:.0f} dB, peak echo SNR {p.peak_echo_snr_db:.0f} dB: {bad} of {2 * len(qs)} "
            f"slots NaN, {feasible} feasible ({time.perf_counter() - t0:.0f} s)")


def main(argv) -> int:
    warnings.simplefilter("ignore")
    for arg in argv:
        changes = {k: float(v) for k, v in (kv.split("=") for kv in arg.split(","))}
        print(arg, probe(changes), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
