import dataclasses

import numpy as np

import aisac_teach as at
from aisac_teach.reproduce import calibration
from aisac_teach.params import CALIBRATED_ALTITUDE_M, CALIBRATED_UE_SEED, CALIBRATED_UL_QOS


def test_defaults_are_what_the_calibration_search_picks():
    """A reduced search around the defaults picks the defaults (the full search: calibrate_defaults())."""
    best, rows = calibration.calibrate_defaults(altitudes_m=(100.0, 150.0), seeds=range(2), step=5)
    assert best is not None
    p = at.SystemParams.paper()
    assert (best.altitude_m, best.seed, best.ul_qos) == (CALIBRATED_ALTITUDE_M, CALIBRATED_UE_SEED, CALIBRATED_UL_QOS)
    assert calibration.THRESHOLD_READINGS[best.reading] == p.sinr_ul_min_db == p.sinr_dl_min_db
    # the literal reading fails at the start or end cell for these drops
    assert not any(r.ends_feasible for r in rows if r.reading == "0.3 dB" and r.altitude_m == 100.0)


def test_slot_feasibility_agrees_with_the_optimiser():
    sc = at.Scenario.paper()
    for cell in [(0, 10), (19, 10), (9, 4)]:
        q = sc.position_of(*cell)
        for psi in (0, 1):
            ok, why = calibration.slot_feasibility(sc, q, psi)
            res = at.optimize_beamforming(sc, q, psi, allow_infeasible=True)
            assert ok == res.feasible and (ok or why)
    lit = at.Scenario.paper(params=at.SystemParams.literal())
    ok, why = calibration.slot_feasibility(lit, lit.position_of(*lit.start_cell), 0)
    assert not ok and all(v.startswith("(P1c)") for v in why)


def test_feasibility_map_shape():
    sc = at.Scenario.paper(params=dataclasses.replace(at.SystemParams.paper(), grid_n=4))
    m = calibration.feasibility_map(sc, 0)
    assert m.shape == (4, 4) and m.dtype == bool
