import numpy as np
import pytest

import aisac_teach as at


def test_policies():
    assert at.sensing_schedule(1, 5).tolist() == [0, 0, 0, 0, 0]
    assert at.sensing_schedule(4, 5).tolist() == [1, 1, 1, 1, 1]
    assert at.sensing_schedule(3, 6).tolist() == [1, 0, 1, 0, 1, 0]
    assert at.sensing_slots(at.sensing_schedule(2, 40)).tolist() == [1, 2, 4, 8, 16, 24, 32, 40]
    assert at.sensing_slots(at.sensing_schedule(2, 20)).tolist() == [1, 2, 4, 8, 16]
    assert at.sensing_schedule(2, 1).tolist() == [1]


def test_policy_sensing_shares_are_ordered():
    shares = [at.sensing_schedule(k, 20).mean() for k in (1, 2, 3, 4)]
    assert shares == sorted(shares) and shares[0] == 0 and shares[-1] == 1


@pytest.mark.parametrize("policy,N", [(0, 5), (5, 5), (2.0, 5), (True, 5), (1, 0), (1, 2.5)])
def test_policy_validation(policy, N):
    with pytest.raises(ValueError, match="policy|N"):
        at.sensing_schedule(policy, N)


def test_aisac_constant_parameter_gives_policy2():
    for N in (1, 7, 20, 50):
        np.testing.assert_array_equal(at.aisac_schedule(np.full(N, 3.0), 0.1, 1, 8), at.sensing_schedule(2, N))


def test_aisac_halves_on_fast_change_and_respects_bounds():
    # Constant, then a jump between slots 15 and 16 (0-based): the sensing at slot 15 sees it.
    zeta = np.r_[np.full(16, 10.0), np.full(14, 20.0)]
    trace = at.aisac_trace(zeta, f_th=0.05, delta_min=2, delta_max=8)
    slots = [t["slot"] for t in trace]
    assert slots[:4] == [0, 2, 6, 14]  # intervals 2, 4, 8
    # slot 14 -> 22 sees the jump (|20-10|/10 = 1 > 0.05): interval halves from 8 to 4
    assert trace[4]["slot"] == 22 and trace[4]["decision"] == "decrease" and trace[4]["interval"] == 4
    assert trace[4]["f"] == pytest.approx(1.0)
    intervals = np.diff(slots)
    assert intervals.min() >= 2 and intervals.max() <= 8


def test_aisac_interval_floor():
    zeta = np.cumprod(np.full(12, 2.0))  # doubles every slot: f = 1 always
    psi = at.aisac_schedule(zeta, f_th=0.5, delta_min=1, delta_max=4)
    assert psi.tolist() == [1] * 12  # never above delta_min = 1


def test_aisac_f_uses_previous_sensing_value():
    zeta = [100.0, 100.0, 50.0, 50.0, 50.0]
    tr = at.aisac_trace(zeta, f_th=0.4, delta_min=1, delta_max=4)
    assert [t["slot"] for t in tr] == [0, 1, 3, 4]
    assert tr[2]["f"] == pytest.approx(0.5) and tr[2]["decision"] == "decrease"


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(zeta=[1.0, 0.0, 1.0], f_th=0.1, delta_min=1, delta_max=2), "zeta is 0"),
        (dict(zeta=[], f_th=0.1, delta_min=1, delta_max=2), "zeta"),
        (dict(zeta=[[1.0]], f_th=0.1, delta_min=1, delta_max=2), "zeta"),
        (dict(zeta=[1.0, np.nan], f_th=0.1, delta_min=1, delta_max=2), "zeta"),
        (dict(zeta=[1.0, 2.0], f_th=-0.1, delta_min=1, delta_max=2), "f_th"),
        (dict(zeta=[1.0, 2.0], f_th=0.1, delta_min=0, delta_max=2), "delta_min"),
        (dict(zeta=[1.0, 2.0], f_th=0.1, delta_min=3, delta_max=2), "delta_max"),
        (dict(zeta=[1.0, 2.0], f_th=0.1, delta_min=1, delta_max=1.5), "delta_max"),
    ],
)
def test_aisac_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        at.aisac_schedule(**kwargs)


def test_target_profile_slow_fast_slow():
    z = at.target_range_profile(30, tau_s=1.0, start_range_m=400.0, slow_mps=1.0, fast_mps=40.0)
    steps = np.diff(z)
    assert z[0] == 400.0
    assert steps[0] == pytest.approx(1.0) and steps[15] == pytest.approx(40.0) and steps[-1] == pytest.approx(1.0)
    # over 60 slots: slow for 20, fast for 20, slow for 20
    z = at.target_range_profile(60, start_range_m=400.0, slow_mps=1.0, fast_mps=40.0)
    psi = at.aisac_schedule(z, f_th=0.03, delta_min=1, delta_max=8)
    counts = [psi[:20].sum(), psi[20:40].sum(), psi[40:].sum()]
    assert counts[1] > counts[0] and counts[1] > counts[2]  # senses more often while the target moves fast
    decisions = {t["slot"]: t["decision"] for t in at.aisac_trace(z, 0.03, 1, 8)}
    assert all(d != "decrease" for s, d in decisions.items() if s < 20)
    assert any(d == "decrease" for s, d in decisions.items() if 20 <= s < 40)
    with pytest.raises(ValueError, match="fast_mps"):
        at.target_range_profile(10, fast_mps=-1.0)


def test_alg1_doubles_the_interval_at_f_equal_to_the_threshold():
    trace = at.aisac_trace([1.0, 1.1, 1.0, 1.0, 1.0], 0.1, 1, 8)
    assert trace[1]["decision"] == "increase"


def test_alg1_halves_the_interval_just_above_the_threshold():
    """The rounding allowance of f = f_th is a few ulps, not a tolerance: 1e-9 above f_th decreases."""
    trace = at.aisac_trace([1.0, 1.1 + 1e-9, 1.0], 0.1, 1, 8)
    assert trace[1]["decision"] == "decrease"
    trace = at.aisac_trace([3.0, 3.3, 3.3], 0.1, 2, 8)  # 3 -> 3.3 is f = 0.1 as well, rounded above
    assert trace[1]["decision"] == "increase" and trace[1]["interval"] == 4
