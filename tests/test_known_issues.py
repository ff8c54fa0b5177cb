"""Known defects, each as the behaviour the design asks for, marked ``xfail(strict=True)`` until mended.

A pass of hostile inputs over the public API (session of 2026-12-17) found twelve, mended since
(each is a test beside its module's); a longer climb on echo slots found the one below. Its fix
belongs in a module that the cache keys cover (``fast.py`` or ``steps.py``), so it lands with a
regeneration of the stored results (CONTRIBUTING, "Refreshing stored outputs"). ``strict=True``:
once the behaviour is right the test passes, pytest reports XPASS as a failure, and the fix
removes the mark. Each reproducer is the smallest input seen to fail; the fix should hold for
the general case, not this input alone.
"""

import pytest

import aisac_teach as at

P = at.SystemParams.paper


def _known(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@_known("fast's constrained climb from phase 1 stops at fallback_iter = 60 SOCP steps while it still gains: "
        "at this printed echo slot (slot 9 of the echo slots of benchmarks/bench_beamforming.py --seed 1) "
        "fast returns 68.03 bit/s/Hz, and the same climb reaches 70.17 with 120 steps, 73.29 with 240, "
        "76.73 with 500 and 78.90 with 1000 (socp_tol 1e-7), still rising (fix in fast.py or steps.py: "
        "a climb that converges, not a longer cap)")
def test_fast_is_within_2_percent_of_its_own_climb_run_longer_on_an_echo_slot():
    sc = at.Scenario.paper(seed=6174, params=P(altitude_m=350.0, ul_qos="echo"))
    res = at.optimize_beamforming(sc, sc.position_of(5, 18), 1, method="fast")
    # 78.90: fast(fallback_iter=1000, socp_tol=1e-7) here, a feasible point (evaluate re-checks every result)
    assert res.feasible and res.metrics.throughput >= 0.98 * 78.90
