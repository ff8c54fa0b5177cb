"""``method="paper"``: Alg. 4 as printed, alternating the SDP subproblems of :mod:`.sdp_steps`.

* W by Alg. 2 (:func:`~aisac_teach.beamforming.sdp_steps.w_step`), V by the QT-SDR of P6
  (:func:`~aisac_teach.beamforming.sdp_steps.v_step`), R by Alg. 3
  (:func:`~aisac_teach.beamforming.sdp_steps.r_step`), U by P10
  (:func:`~aisac_teach.beamforming.sdp_steps.u_step`), from a feasible phase-1 start.

After each SDP the rank-one ratio ``lambda_max / tr`` of every matrix is recorded, the
rank-one vectors are recovered (matched vectors, see
:func:`aisac_teach.beamforming.sdr.matched_vector`), and the step is accepted only if the
recovered beams meet every constraint and the true objective does not decrease.
"""

from __future__ import annotations

import time

import numpy as np

from .problem import SlotProblem
from .result import MethodOutput, certification
from .sdr import matched_vector
from .feasibility import phase_one
from .steps import Log, initial_beams, update_receivers

__all__ = ["solve_paper"]


def _accept(prob, x, y, log, name):
    """Keep y if it meets every constraint and does not lower the objective."""
    if y is None:
        return x, False
    sx, sy = prob.state(x), prob.state(y)
    if sy.feasible and sy.objective_nats >= sx.objective_nats - 1e-9 * abs(sx.objective_nats):
        return y, True
    log.notes.append(f"{name}: step rejected ({'infeasible' if not sy.feasible else 'objective fell'})")
    return x, False


def _try(prob, x, log, ratios, name, value, ratio):
    """Record the SDP's rank-one ratios and accept the recovered ``v``, ``r`` or ``u`` if it is no worse."""
    if value is None:
        return x, False
    ratios[name].append(ratio)
    y = x.copy()
    setattr(y, name.lower(), value)
    return _accept(prob, x, y, log, name)


def _accept_w(prob, x, W_new, log):
    """Accept the P5 step, backtracking along the segment from the current W if needed.

    The relaxed constraints (12a)-(12d) are convex in W, so ``(1 - t) W_old + t W_new``
    stays inside them; the matched-vector recovery keeps each UE's signal and
    lowers every interference term.  Halving t absorbs the solver's inaccuracy.
    """
    W_old = x.w[:, :, None] * x.w[:, None, :].conj()
    base = prob.state(x).objective_nats
    for t in (1.0, 0.5, 0.25, 0.125):
        y = x.copy()
        y.w = matched_vector((1 - t) * W_old + t * W_new, prob.hd)
        st = prob.state(y)
        if st.feasible and st.objective_nats >= base - 1e-12 * abs(base):
            if t < 1.0:
                log.notes.append(f"W: step shortened to t = {t}")
            return y, st.objective_nats > base + 1e-9 * abs(base)
    log.notes.append("W: step rejected (no point on the segment improved)")
    return x, False


#: How ``"paper"`` turns each SDP's matrices into beamforming vectors.
RECOVERY = "matched vectors: w_k = W_k h_k / sqrt(h_k^H W_k h_k), v_k likewise with h_k, r_j and u_j with b_j"


def solve_paper(prob: SlotProblem, *, rng=None, outer_iter: int = 3, w_iter: int = 3, r_iter: int = 2,
                tol: float = 1e-4, time_budget_s: float | None = None) -> MethodOutput:
    """Alg. 4 from a feasible start, as a :class:`MethodOutput` (``rank_one``: every SDP's ratios).

    The start is the better feasible one of the equal-power regularised-ZF beams
    and the phase-1 point (least power meeting every QoS), with closed-form
    receivers.  Outer iterations stop at ``outer_iter``, when the objective gains
    less than ``tol`` (relative), or, only if the caller sets ``time_budget_s``, when
    that much wall time has passed (noted in the log).  Without a budget the result
    does not depend on the machine's speed, which caches and stored outputs need.
    ``rng`` is accepted for the common method signature and unused: Alg. 4 is deterministic.
    """
    from .sdp_steps import r_step, u_step, v_step, w_step  # at first use: cvxpy takes seconds to import

    log = Log()
    t0 = time.perf_counter()
    ratios = {"W": [], "V": [], "R": [], "U": []}
    x, ok = phase_one(prob, log)
    rzf = update_receivers(prob, initial_beams(prob, "rzf"))
    if prob.state(rzf).feasible and (not ok or prob.state(rzf).objective_nats > prob.state(x).objective_nats):
        x, ok = rzf, True
    if not ok:
        log.wall_time_s = time.perf_counter() - t0
        return MethodOutput(x=None, log=log, closest=x, rank_one=ratios, recovery=RECOVERY,
                            **certification(prob, log, None))
    history = [prob.state(x).objective_nats]

    def over():
        return time_budget_s is not None and time.perf_counter() - t0 > time_budget_s

    for _ in range(outer_iter):
        # W via Alg. 2
        for _ in range(w_iter):
            if over():
                break
            W, rat = w_step(prob, x, log)
            if W is None:
                break
            ratios["W"].append(rat)
            x, improved = _accept_w(prob, x, W, log)
            if not improved:
                break
        # V via the quadratic transform (SDR)
        v, rat = v_step(prob, x, log) if not over() else (None, None)
        x, _ = _try(prob, x, log, ratios, "V", v, rat)
        if prob.psi and not over():
            hd = prob.hd
            vu = np.abs(np.einsum("ka,ia->ki", x.v.conj(), prob.hu)) ** 2

            def chi_phi(z):
                st = prob.state(z)
                g = np.abs(hd.conj() @ z.w.T) ** 2
                chi = (st.sinr_dl, st.sinr_ul_echo)
                return chi, (np.diag(g) / np.maximum(chi[0], 1e-300), np.diag(vu) / np.maximum(chi[1], 1e-300))

            chi, phi = chi_phi(x)
            for _ in range(r_iter):
                out = r_step(prob, x, log, chi, phi)
                if out is None:
                    break
                r, rat, _ = out
                x, took = _try(prob, x, log, ratios, "R", r, rat)
                chi, phi = chi_phi(x)
                if not took:
                    break
            u, rat = u_step(prob, x, log) if not over() else (None, None)
            x, _ = _try(prob, x, log, ratios, "U", u, rat)
        history.append(prob.state(x).objective_nats)
        if history[-1] - history[-2] <= tol * abs(history[-2]) and len(history) > 2:
            break
        if over():
            log.notes.append(f"stopped after {len(history) - 1} outer iterations: time budget {time_budget_s} s")
            break
    log.wall_time_s = time.perf_counter() - t0
    return MethodOutput(x=x, history_nats=history, log=log, rank_one=ratios, recovery=RECOVERY)
