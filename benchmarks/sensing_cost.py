"""psi = 1 vs psi = 0 fast throughput on 12 random cells, printed vs radar sensing: how often (P1a) binds, what it costs.

    PYTHONPATH=$PWD python benchmarks/sensing_cost.py
"""
import numpy as np, aisac_teach as at, statistics, sys
rng = np.random.default_rng(11)
cells = [tuple(int(c) for c in rng.integers(0, 20, 2)) for _ in range(12)]
for model in ("paper", "radar"):
    sc = at.Scenario.paper(params=at.SystemParams.paper(sensing_model=model))
    ratios, binds, rs, steer = [], 0, [], 0
    for c in cells:
        q = sc.position_of(*c)
        r0 = at.optimize_beamforming(sc, q, 0, "fast"); r1 = at.optimize_beamforming(sc, q, 1, "fast")
        ratios.append(r1.throughput / r0.throughput)
        b = np.min(r1.metrics.sinr_sens) <= sc.params.sinr_sens_min * 1.05
        binds += b
        rs.append(float(np.trace(r1.beams.R, axis1=1, axis2=2).real.sum()))
        from aisac_teach.beamforming.receivers import sensing_combiners
        R0 = np.zeros((sc.params.J, sc.params.Q, sc.params.Q))
        u = sensing_combiners(sc.params, at.channels(sc, q), r0.beams.W.sum(0), R0, 1)
        m = at.evaluate(sc, q, at.Beams(W=r0.beams.W, V=r0.beams.V, R=R0, U=u[:, :, None] * u[:, None, :].conj()), 1)
        steer += bool(np.any(m.sinr_sens < sc.params.sinr_sens_min))
    print(f"{model}: cells {cells}")
    print(f"  psi1/psi0 throughput ratio median {statistics.median(ratios):.4f} min {min(ratios):.4f} max {max(ratios):.4f}; "
          f"(P1a) binds at {binds}/12 cells; psi=0 beams miss (P1a) at {steer}/12; max total R power {max(rs):.3g} W")
