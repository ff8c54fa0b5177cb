"""benchmarks/audit_fast.py: its echo-scaled coordinates change the coordinates, not the problem."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import audit_fast as af  # noqa: E402

from aisac_teach.beamforming import SlotProblem  # noqa: E402
from aisac_teach.beamforming.feasibility import phase_one  # noqa: E402
from test_powers import beams_with_sensing  # noqa: E402


def _prob(ul_qos):
    sc, q = af.scenario({"altitude_m": 350.0, "ue_seed": 6174, "cell": [5, 18], "sensing_model": "paper",
                         "ul_qos": ul_qos})
    return SlotProblem.at(sc, q, 1)


def test_echo_scaling_is_a_change_of_coordinates_that_evens_out_the_echo_curvature():
    prob = _prob("echo")
    x, ok = phase_one(prob)  # a point that meets the echo QoS: every UE has an echo budget
    assert ok
    T = af.echo_scaling(prob, x)
    np.testing.assert_allclose(T, T.conj().T, atol=1e-14)  # Hermitian
    ev = np.linalg.eigvalsh(T)
    assert ev.max() <= 1.0 + 1e-9 and ev.min() > 0.0  # (I + H)^(-1/2), H >= 0 (to the rounding of H ~ 1e6)
    assert ev.min() < 1e-2  # the printed alpha's echo weights: some direction is shrunk a lot
    assert af.echo_scaling(_prob("clean"), beams_with_sensing(_prob("clean"))) is None


def test_scaled_slsqp_keeps_a_feasible_start_feasible_and_not_lower():
    prob = _prob("echo")
    x, _ = phase_one(prob)
    st = prob.state(x)
    y = af.slsqp(prob, x, max_iter=15, scaled=True)
    sy = prob.state(y)
    assert st.feasible and sy.feasible and sy.objective_nats >= st.objective_nats
