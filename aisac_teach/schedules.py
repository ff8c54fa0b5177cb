"""Sensing schedules: the policies of Section IV-D and the AISAC mechanism (Alg. 1, eq. (1)).

A schedule is an int array ``psi`` of length N with ``psi[n] = 1`` when the UAV
senses in slot n + 1 (slots are counted from 1 in the paper, from 0 in arrays).
Sensing always happens in the first slot.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "sensing_schedule",
    "aisac_schedule",
    "aisac_trace",
    "sensing_slots",
    "target_range_profile",
    "POLICY_NAMES",
]

#: Policy number (1..4, Section IV-D) -> its name in the figures.
POLICY_NAMES = {
    1: "Policy 1: no sensing",
    2: "Policy 2: AISAC intervals 1, 2, 4, 8, 8, ...",
    3: "Policy 3: fixed interval of 2 slots",
    4: "Policy 4: sensing in every slot",
}


def _check_positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def sensing_schedule(policy: int, N: int) -> np.ndarray:
    """Sensing indicators psi_n of the four policies of Section IV-D.

    Policy 1 never senses; policy 4 senses every slot; policy 3 every second
    slot (slots 1, 3, 5, ...); policy 2 uses the AISAC intervals 1, 2, 4, 8, 8,
    ... slots, i.e. senses at slots 1, 2, 4, 8, 16, 24, ... -- the output of
    Alg. 1 for a parameter that never changes, with Delta_min = 1 and
    Delta_max = 8.

    Returns
    -------
    ndarray of int, shape (N,)
    """
    N = _check_positive_int("N", N)
    if isinstance(policy, bool) or not isinstance(policy, numbers.Integral) or policy not in (1, 2, 3, 4):
        raise ValueError(f"policy must be one of 1, 2, 3, 4, got {policy!r}")
    psi = np.zeros(N, dtype=int)
    if policy == 2:
        return aisac_schedule(np.ones(N), f_th=0.0, delta_min=1, delta_max=8)
    if policy == 3:
        psi[0::2] = 1
    elif policy == 4:
        psi[:] = 1
    return psi


def aisac_trace(zeta, f_th: float, delta_min: int, delta_max: int) -> list[dict]:
    """Run Alg. 1 and return one record per sensing event.

    Each record has ``slot`` (0-based), ``f`` (eq. (1); ``None`` at the first
    sensing), ``decision`` (``"start"``, ``"increase"`` or ``"decrease"``) and
    ``interval`` (slots until the next sensing).

    The mechanism starts with interval ``delta_min``.  At each later sensing m
    it computes ``f_m = |zeta_m - zeta_{m-1}| / |zeta_{m-1}|`` (eq. (1)); at or
    below ``f_th`` the interval doubles, capped at ``delta_max``; above, it
    halves (integer division), floored at ``delta_min``.  "At" allows the rounding
    of f in double precision (a few ulps of the zeta values), so that zeta 1 -> 1.1 with
    ``f_th = 0.1`` doubles, as it does in exact arithmetic.
    """
    zeta = np.asarray(zeta, dtype=float)
    if zeta.ndim != 1 or zeta.size < 1 or not np.all(np.isfinite(zeta)):
        raise ValueError(f"zeta must be a 1-D array of finite values with at least one entry, got shape {zeta.shape}")
    if isinstance(f_th, bool) or not isinstance(f_th, numbers.Real) or not np.isfinite(f_th) or f_th < 0:
        raise ValueError(f"f_th must be a finite real number >= 0, got {f_th!r}")
    delta_min = _check_positive_int("delta_min", delta_min)
    delta_max = _check_positive_int("delta_max", delta_max)
    if delta_max < delta_min:
        raise ValueError(f"delta_max must be >= delta_min = {delta_min}, got {delta_max}")
    N = zeta.size
    interval = delta_min
    trace = [{"slot": 0, "f": None, "decision": "start", "interval": interval}]
    slot = 0
    while slot + interval < N:
        previous, slot = slot, slot + interval
        if zeta[previous] == 0.0:
            raise ValueError(
                f"zeta is 0 at sensing slot {previous}: the variation ratio f (eq. (1)) divides by it"
            )
        f = abs(zeta[slot] - zeta[previous]) / abs(zeta[previous])
        # "at or below f_th" in exact arithmetic: f carries the rounding of the difference and the division
        # (zeta 1 -> 1.1 gives 0.10000000000000009 for 0.1), so the test allows a few ulps of its operands
        rounding = 4.0 * np.finfo(float).eps * (abs(zeta[slot]) + abs(zeta[previous])) / abs(zeta[previous])
        if f <= f_th + rounding:
            interval, decision = min(2 * interval, delta_max), "increase"
        else:
            interval, decision = max(interval // 2, delta_min), "decrease"
        trace.append({"slot": slot, "f": float(f), "decision": decision, "interval": interval})
    return trace


def aisac_schedule(zeta, f_th: float, delta_min: int, delta_max: int) -> np.ndarray:
    """Sensing indicators chosen by the AISAC mechanism (Alg. 1).

    Parameters
    ----------
    zeta : array_like, shape (N,)
        The sensed parameter's value at each slot (e.g. a target's range);
        Alg. 1 reads it only at the slots where it senses.
    f_th : float >= 0
        Threshold on the variation ratio f_m of eq. (1).
    delta_min, delta_max : int >= 1
        Bounds Delta_min <= Delta_max on the sensing interval, in slots.

    Returns
    -------
    ndarray of int, shape (N,)

    Raises
    ------
    ValueError
        On invalid arguments, or when zeta is 0 at a sensing slot whose successor
        needs it as the denominator of eq. (1).

    Examples
    --------
    >>> aisac_schedule([1.0] * 10, f_th=0.1, delta_min=1, delta_max=8).nonzero()[0] + 1
    array([1, 2, 4, 8])
    """
    trace = aisac_trace(zeta, f_th, delta_min, delta_max)
    psi = np.zeros(len(np.asarray(zeta)), dtype=int)
    psi[[t["slot"] for t in trace]] = 1
    return psi


def sensing_slots(psi) -> np.ndarray:
    """1-based slot numbers where ``psi`` senses (the paper's counting)."""
    return np.flatnonzero(np.asarray(psi)) + 1


def target_range_profile(
    N: int,
    tau_s: float = 1.0,
    start_range_m: float = 400.0,
    slow_mps: float = 1.0,
    fast_mps: float = 40.0,
    switch_s: float | None = None,
    resume_s: float | None = None,
) -> np.ndarray:
    """Range of a target that moves slowly, then fast, then slowly again (a zeta sequence for Alg. 1).

    The target recedes from the UAV's reference point at ``slow_mps`` until
    ``switch_s``, at ``fast_mps`` until ``resume_s``, then at ``slow_mps``.
    Defaults: the fast phase spans the middle third of the period.

    Returns
    -------
    ndarray, shape (N,): range in metres at the start of each slot.
    """
    N = _check_positive_int("N", N)
    for name, value in (("tau_s", tau_s), ("start_range_m", start_range_m)):
        if not (isinstance(value, numbers.Real) and np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    for name, value in (("slow_mps", slow_mps), ("fast_mps", fast_mps)):
        if not (isinstance(value, numbers.Real) and np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    period = N * tau_s
    switch_s = period / 3 if switch_s is None else float(switch_s)
    resume_s = 2 * period / 3 if resume_s is None else float(resume_s)
    if not 0 <= switch_s <= resume_s:
        raise ValueError(f"need 0 <= switch_s <= resume_s, got switch_s={switch_s}, resume_s={resume_s}")
    t = np.arange(N) * tau_s
    speed_integral = (
        slow_mps * np.minimum(t, switch_s)
        + fast_mps * np.clip(t - switch_s, 0.0, resume_s - switch_s)
        + slow_mps * np.maximum(t - resume_s, 0.0)
    )
    return start_range_m + speed_integral
