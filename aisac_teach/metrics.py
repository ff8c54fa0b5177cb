"""Beamformers in covariance form and every SINR, rate and constraint of problem P2.

The SINRs are the covariance (trace) forms of problem P2 (eq. (12)): symbols are
independent, so interference powers add (``sum_i tr(H_k W_i)``).  The
interference terms printed below eq. (5) (and in eq. (9)) are coherent
``|sum ...|^2`` forms; the book's errata page explains why the trace forms are
the right reading.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .channels import Channels, channels
from .errors import InfeasibleError
from .geometry import Scenario
from .params import _check_psi

__all__ = ["Beams", "Metrics", "evaluate", "evaluate_channels", "FEASIBILITY_RTOL"]

#: Relative tolerance of every constraint check in :func:`evaluate`.
FEASIBILITY_RTOL = 1e-6


def _as_stack(name, value, Q=None) -> np.ndarray:
    arr = np.asarray(value, dtype=complex)
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
        raise ValueError(f"{name} must have shape (n, Q, Q), got {arr.shape}")
    if Q is not None and arr.shape[1] != Q:
        raise ValueError(f"{name} must have Q = {Q} rows and columns, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.abs(arr).max(initial=0.0)), 1e-300)
    if np.abs(arr - arr.conj().transpose(0, 2, 1)).max(initial=0.0) > 1e-8 * scale:
        raise ValueError(f"{name} must be Hermitian (covariance matrices)")
    return arr


@dataclass(frozen=True)
class Beams:
    """Transmit and receive beamformers of one slot in covariance form (P2).

    Attributes
    ----------
    W : (K, Q, Q)  DL transmit covariances W_k = w_k w_k^H
    V : (K, Q, Q)  UL receive covariances V_k = v_k v_k^H
    R : (J, Q, Q)  sensing transmit covariances R_j = r_j r_j^H
    U : (J, Q, Q)  sensing receive covariances U_j = u_j u_j^H
    """

    W: np.ndarray
    V: np.ndarray
    R: np.ndarray
    U: np.ndarray

    def __post_init__(self):
        W = _as_stack("W", self.W)
        Q = W.shape[1]
        V = _as_stack("V", self.V, Q)
        R = _as_stack("R", self.R, Q)
        U = _as_stack("U", self.U, Q)
        if V.shape[0] != W.shape[0]:
            raise ValueError(f"V must hold K = {W.shape[0]} matrices like W, got {V.shape[0]}")
        if U.shape[0] != R.shape[0]:
            raise ValueError(f"U must hold J = {R.shape[0]} matrices like R, got {U.shape[0]}")
        for name, arr in (("W", W), ("V", V), ("R", R), ("U", U)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_vectors(cls, w, v, r, u) -> "Beams":
        """Covariances from beamforming vectors: rows w_k (K, Q), v_k (K, Q), r_j (J, Q), u_j (J, Q)."""
        mats = []
        for name, x in (("w", w), ("v", v), ("r", r), ("u", u)):
            x = np.asarray(x, dtype=complex)
            if x.ndim != 2:
                raise ValueError(f"{name} must have shape (n, Q), got {x.shape}")
            mats.append(x[:, :, None] * x[:, None, :].conj())
        return cls(*mats)

    @property
    def K(self) -> int:
        return self.W.shape[0]

    @property
    def J(self) -> int:
        return self.R.shape[0]

    @property
    def Q(self) -> int:
        return self.W.shape[1]


@dataclass(frozen=True)
class Metrics:
    """Every quantity of one slot, computed by :func:`evaluate`.

    SINRs are linear ratios; rates are bit/s/Hz per UE (eq. (6)); ``throughput``
    is the slot's sum rate ``sum_k (R_k^DL + R_k^UL)``.
    ``violations`` names every failed constraint; ``feasible`` is its emptiness.
    """

    psi: int
    sinr_dl: np.ndarray
    sinr_ul_echo: np.ndarray
    sinr_ul_clean: np.ndarray
    sinr_sens: np.ndarray
    rate_dl: np.ndarray
    rate_ul: np.ndarray
    throughput: float
    power_w: float
    violations: tuple = field(default=())

    @property
    def feasible(self) -> bool:
        return not self.violations

    def raise_if_infeasible(self):
        """Raise :class:`InfeasibleError` naming the failed constraints."""
        if self.violations:
            raise InfeasibleError(self.violations)


def _ratio_db(x):
    with np.errstate(divide="ignore", invalid="ignore"):
        return 10 * np.log10(x)


def evaluate(scenario: Scenario, q, beams: Beams, psi: int) -> Metrics:
    """SINRs (eqs. (5) and (9) in the trace forms of P2), rates (eq. (6)) and constraints (P1a)-(P1d), i.e. (11a)-(11d).

    Parameters
    ----------
    scenario : Scenario
    q : (2,) UAV horizontal position in metres.
    beams : Beams
        Receive covariances need not have unit trace: the noise term is
        ``sigma^2 tr(V_k)`` (resp. ``tr(U_j)``), so scaling v or u changes no SINR.
    psi : 0 or 1
        Sensing indicator.  With psi = 0 the sensing covariances R_j are not
        transmitted, no echo overlaps the UL (so ``sinr_ul_echo == sinr_ul_clean``)
        and the sensing QoS is not required.

    Returns
    -------
    Metrics

    Raises
    ------
    ValueError
        ``q`` not a finite point inside the area, beams of the wrong shape, or metrics that
        come out NaN or infinite (never returned silently).
    TypeError
        ``beams`` is not a :class:`Beams`.
    """
    return evaluate_channels(scenario.params, channels(scenario, q), beams, psi)


def evaluate_channels(params, ch: Channels, beams: Beams, psi: int) -> Metrics:
    """:func:`evaluate` on precomputed channels (used inside the optimisers)."""
    p = params
    psi = _check_psi(psi)
    if not isinstance(beams, Beams):
        raise TypeError(f"beams must be a Beams (e.g. optimize_beamforming(...).beams), got {type(beams).__name__}")
    if beams.K != p.K or beams.J != p.J or beams.Q != p.Q:
        raise ValueError(
            f"beams have K={beams.K}, J={beams.J}, Q={beams.Q}; the scenario needs K={p.K}, J={p.J}, Q={p.Q}"
        )
    h, G = ch.h, ch.G
    W, V, R, U = beams.W, beams.V, beams.R, beams.U
    noise = p.noise_w
    pk = p.ue_power_w

    # DL (P1_1b): tr(H_k W_i) = h_k^H W_i h_k.
    hWh = np.einsum("kq,iqp,kp->ki", h.conj(), W, h, optimize=True).real
    hRh = np.einsum("kq,jqp,kp->kj", h.conj(), R, h, optimize=True).real
    dl_signal = np.diag(hWh)
    dl_interference = hWh.sum(axis=1) - dl_signal + psi * hRh.sum(axis=1)
    sinr_dl = dl_signal / (dl_interference + noise)

    # UL (P1_1c): tr(H_i V_k) = h_i^H V_k h_i.
    hVh = np.einsum("iq,kqp,ip->ki", h.conj(), V, h, optimize=True).real
    ul_signal = pk * np.diag(hVh)
    ul_noise = noise * np.einsum("kqq->k", V).real
    ul_clean_den = pk * (hVh.sum(axis=1) - np.diag(hVh)) + ul_noise
    sinr_ul_clean = ul_signal / ul_clean_den
    if psi:
        # Echo term of Phi_k^UL|xi=1: sum_j tr(G_j^H V_k G_j (sum_i R_i + sum_i W_i)).
        S = W.sum(axis=0) + R.sum(axis=0)
        echo = np.einsum("jpq,kpr,jrs,sq->k", G.conj(), V, G, S, optimize=True).real
        sinr_ul_echo = ul_signal / (ul_clean_den + echo)
    else:
        sinr_ul_echo = sinr_ul_clean.copy()

    # Sensing (P1_1a): Phi_{j,i} = tr(U_j G_i (R_i + sum_k W_k) G_i^H).
    T = W.sum(axis=0)[None] + psi * R
    phi = np.einsum("jab,ibc,icd,iad->ji", U, G, T, G.conj(), optimize=True).real
    sens_signal = p.processing_gain * np.diag(phi)
    sens_den = phi.sum(axis=1) - np.diag(phi) + noise * np.einsum("jqq->j", U).real
    with np.errstate(invalid="ignore", divide="ignore"):
        sinr_sens = sens_signal / sens_den

    weights = p.rate_weights(psi)
    rate_dl = weights[0] * np.log2(1.0 + sinr_dl)
    rate_ul = weights[1] * np.log2(1.0 + sinr_ul_echo) + weights[2] * np.log2(1.0 + sinr_ul_clean)
    power = float(np.einsum("kqq->", W).real + psi * np.einsum("jqq->", R).real)

    _check_finite(p, psi, sinr_dl, sinr_ul_echo, sinr_ul_clean, sinr_sens, rate_dl, rate_ul, power)
    violations = _violations(p, psi, sinr_dl, sinr_ul_echo, sinr_ul_clean, sinr_sens, power)
    return Metrics(
        psi=psi,
        sinr_dl=sinr_dl,
        sinr_ul_echo=sinr_ul_echo,
        sinr_ul_clean=sinr_ul_clean,
        sinr_sens=sinr_sens,
        rate_dl=rate_dl,
        rate_ul=rate_ul,
        throughput=float(rate_dl.sum() + rate_ul.sum()),
        power_w=power,
        violations=tuple(violations),
    )


def _check_finite(p, psi, sinr_dl, sinr_ul_echo, sinr_ul_clean, sinr_sens, rate_dl, rate_ul, power):
    """Raise a ``ValueError`` instead of returning NaN / inf metrics (no public function returns NaN silently).

    Inside the validated parameter ranges this never fires; it guards custom channels or beams
    and link budgets whose covariances double precision cannot resolve.
    """
    parts = {"sinr_dl": sinr_dl, "sinr_ul_echo": sinr_ul_echo, "sinr_ul_clean": sinr_ul_clean,
             "rate_dl": rate_dl, "rate_ul": rate_ul, "power_w": np.asarray(power)}
    if psi:
        parts["sinr_sens"] = sinr_sens
    bad = [name for name, arr in parts.items() if not np.all(np.isfinite(arr))]
    if bad:
        raise ValueError(
            f"evaluate: {', '.join(bad)} not finite (NaN or inf): beams with huge entries or all-zero "
            f"combiners, or a link budget beyond double precision (peak SNR {p.peak_snr_db:.1f} dB, "
            f"peak echo SNR {p.peak_echo_snr_db:.1f} dB); check the beams, or raise noise_dbm"
        )


def ul_qos_sinr(params, psi: int, sinr_ul_echo, sinr_ul_clean):
    """The UL SINR that (P1c) constrains: the echo-overlapped one iff psi = 1 and ``ul_qos == 'echo'``."""
    return sinr_ul_echo if (psi and params.ul_qos == "echo") else sinr_ul_clean


def _violations(p, psi, sinr_dl, sinr_ul_echo, sinr_ul_clean, sinr_sens, power):
    lo = 1.0 - FEASIBILITY_RTOL
    out = []
    for k in np.flatnonzero(~(sinr_dl >= p.sinr_dl_min * lo)):
        out.append(f"(P1b) DL SINR of UE {k}: {_ratio_db(sinr_dl[k]):.2f} dB < {p.sinr_dl_min_db:.2f} dB")
    ul = ul_qos_sinr(p, psi, sinr_ul_echo, sinr_ul_clean)
    which = "echo-overlapped" if (psi and p.ul_qos == "echo") else "echo-free"
    for k in np.flatnonzero(~(ul >= p.sinr_ul_min * lo)):
        out.append(f"(P1c) {which} UL SINR of UE {k}: {_ratio_db(ul[k]):.2f} dB < {p.sinr_ul_min_db:.2f} dB")
    if psi:
        for j in np.flatnonzero(~(sinr_sens >= p.sinr_sens_min * lo)):
            out.append(
                f"(P1a) sensing SINR of location {j}: {_ratio_db(sinr_sens[j]):.2f} dB < {p.sinr_sens_min_db:.2f} dB"
            )
    if not power <= p.pmax_w * (1.0 + FEASIBILITY_RTOL):
        out.append(f"(P1d) transmit power {power:.4g} W > P_max = {p.pmax_w:.4g} W")
    return out
