"""Known defects, each as the behaviour the design asks for, marked ``xfail(strict=True)`` until mended.

A pass of hostile inputs over the public API (session of 2026-12-17) found these. Each fix
belongs in a module that the cache keys cover (the model, ``trajectory/``, ``reproduce/settings``),
so it lands with a regeneration of the stored results (CONTRIBUTING, "Refreshing stored outputs"),
which that session could not afford. ``strict=True``: once the behaviour is right the test
passes, pytest reports XPASS as a failure, and the fix removes the mark. Each reproducer is the
smallest input seen to fail; the fix should hold for the general case, not this input alone.
"""

import numpy as np
import pytest

import aisac_teach as at

P = at.SystemParams.paper


def _known(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@_known("solve_fast's options are not checked: n_explore=-1 fails in numpy ('negative dimensions are not "
        "allowed'), tol=nan is accepted (fix at the top of solve_fast and solve_paper)")
def test_a_bad_option_of_a_method_is_a_value_error_naming_it():
    sc = at.Scenario.paper()
    with pytest.raises(ValueError, match="n_explore"):
        at.optimize_beamforming(sc, sc.position_of(10, 10), 0, method="fast", n_explore=-1)

