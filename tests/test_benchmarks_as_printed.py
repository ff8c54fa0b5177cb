"""The paper's benchmarks of Fig. 8 as the same problem (QoS floors), and figures that name their beamformer."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aisac_teach as at  # noqa: E402
from aisac_teach.reproduce import executor as X  # noqa: E402
from aisac_teach.reproduce import experiments as E  # noqa: E402
from aisac_teach.reproduce import figures as F  # noqa: E402


@pytest.fixture(scope="module")
def tiny_scenario():
    return E.scenario_for(E.Settings.tiny(), 0)


def test_equal_power_is_infeasible_exactly_where_its_beams_miss_a_floor(tiny_scenario):
    sc = tiny_scenario

    for ix in range(sc.params.grid_n):
        q = sc.position_of(ix, 1)
        for psi in (0, 1):
            ref = at.optimize_beamforming(sc, q, psi, method="fast", allow_infeasible=True)
            eq = at.baseline_beamforming(sc, q, psi, "equal_power", reference=ref.beams)
            # the powers are P_max / K each, whatever the floors say
            assert np.allclose(np.trace(eq.beams.W, axis1=1, axis2=2).real, sc.params.pmax_w / sc.params.K)
            v = X.equal_power_rate(sc, q, psi)
            if eq.feasible:
                assert v == pytest.approx(eq.metrics.throughput)
            else:
                assert v == -math.inf


def test_random_qos_rate_uses_the_random_rates_beams(tiny_scenario):
    sc = tiny_scenario
    for ix, iy in ((0, 0), (1, 2), (2, 1)):
        q = sc.position_of(ix, iy)
        for psi in (0, 1):
            r = X.random_rate(sc, q, psi)
            res = at.baseline_beamforming(sc, q, psi, "random", seed=X.random_seed(q))
            assert r == res.metrics.throughput
            assert X.random_qos_rate(sc, q, psi) == (r if res.feasible else -math.inf)


def test_miss_share_counts_slots_on_missing_cells():
    class T:
        cells = np.array([[0, 0], [1, 0], [1, 0], [2, 0]])

    qos = {0: np.array([[True], [False], [True]]), 1: np.array([[False], [True], [True]])}
    assert E._miss_share(T(), 0, qos) == pytest.approx(2 / 4)  # (1, 0) twice
    assert E._miss_share(T(), [1, 1, 0, 0], qos) == pytest.approx(2 / 4)  # (0,0)@1 and (1,0)@0
    assert E._miss_share(None, 0, qos) is None


def curve_data(method, drops, model=None, kinds=("optimised",), miss=None):
    rows = []
    for x in (4, 8):
        for k in kinds:
            for sched in ("psi=0", "psi=1"):
                for s in E.SCHEMES_SHOWN:
                    vals = [10.0 + x + d for d in range(drops)]
                    row = {"x": x, "scheme": s, "kind": k, "schedule": sched, **E.summarise(vals), "values": vals,
                           "drops": drops, "infeasible": 0}
                    if k == "random" and miss is not None:
                        row["qos_miss_mean"] = miss
                    rows.append(row)
    return {"figure": "fig8", "method": method, "model": model or {}, "x_name": "Q", "x": [4, 8], "T_s": 10,
            "rows": rows}


@pytest.mark.parametrize("method,text", [("fast", "fast method"), ("paper", "Alg. 4"), ("mine", "'mine'")])
def test_every_figure_names_its_beamformer(method, text):
    data = curve_data(method, 3, {"sensing_model": "radar"}, kinds=("optimised", "equal_power", "random"), miss=0.8)
    fig = F.draw("fig8", data)
    title = fig._suptitle.get_text()
    assert text in title and "sensing_model=radar" in title and "mean over 3 UE drops" in title
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("FixST (best path)" in lab for lab in labels) and any("misses QoS in 80 %" in lab for lab in labels)
    plt.close(fig)
    one = F.draw("fig6a", {**curve_data(method, 1), "figure": "fig6a", "x_name": "T_s"})
    assert text in one._suptitle.get_text() and "UE drops" not in one._suptitle.get_text()
    plt.close(one)
