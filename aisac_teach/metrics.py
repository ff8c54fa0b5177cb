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


#: Most negative eigenvalue a covariance may have, relative to the largest eigenvalue
#: magnitude of its stack (rounding of e.g. an SDP solution), before it is rejected.
PSD_RTOL = 1e-6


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


def _psd_factor(name, arr) -> np.ndarray:
    """``L`` (n, Q, Q) with ``arr[i] = L[i] L[i]^H``; a ValueError if ``arr`` is not PSD.

    Every power in :func:`evaluate` is then a squared norm (``x^H A x = ||L^H x||^2``,
    ``tr(A B) = ||L_A^H L_B||_F^2``), so no SINR can come out negative from the
    cancellation of rounding errors in a product of covariances.  Eigenvalues
    below zero by at most ``PSD_RTOL`` of the stack's largest are rounding and
    count as zero; larger negative ones make the input invalid.  Eigenvalues below
    the rounding floor of the entries (``8 Q eps`` of the matrix's largest) are zero too.
    """
    if arr.shape[0] == 0:
        return np.zeros_like(arr)
    herm = 0.5 * (arr + arr.conj().transpose(0, 2, 1))
    lam, vecs = np.linalg.eigh(herm)
    top = max(float(np.abs(lam).max(initial=0.0)), 1e-300)
    if lam.min() < -PSD_RTOL * top:
        i = int(np.argmin(lam.min(axis=1)))
        raise ValueError(
            f"{name} must be positive semidefinite (covariance matrices): {name}[{i}] has eigenvalue "
            f"{lam.min():.3g}, below -{PSD_RTOL:g} x the largest {top:.3g}"
        )
    # Eigenvalues within rounding of the entries (~Q eps of the largest) carry no information;
    # keeping them would add ~eps ||A|| to every quadratic form, which matters where a beam
    # nulls a direction (e.g. a UL combiner against a 35 dB echo).
    floor = 8.0 * arr.shape[1] * np.finfo(float).eps * np.abs(lam).max(axis=1, keepdims=True)
    return vecs * np.sqrt(np.where(lam > floor, lam, 0.0))[:, None, :]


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
        factors = {}
        for name, arr in (("W", W), ("V", V), ("R", R), ("U", U)):
            factors[name] = _psd_factor(name, arr)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_factors", factors)

    def factor(self, name: str) -> np.ndarray:
        """PSD square-root factors ``L`` of ``W``, ``V``, ``R`` or ``U``: ``X[i] = L[i] L[i]^H``."""
        return self._factors[name]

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
    h = ch.h
    LW, LV, LR, LU = (beams.factor(n) for n in "WVRU")
    noise = p.noise_w
    pk = p.ue_power_w
    # Every power below is a squared norm of a factor product (x^H A x = ||L_A^H x||^2,
    # tr(A G B G^H) = ||L_A^H G L_B||_F^2), never a difference that rounding can push below zero.

    # DL (P1_1b): tr(H_k W_i) = h_k^H W_i h_k.
    hWh = _sq(np.einsum("iqr,kq->kir", LW.conj(), h))
    hRh = _sq(np.einsum("jqr,kq->kjr", LR.conj(), h))
    dl_signal = np.diag(hWh)
    sinr_dl = dl_signal / (_offdiag_sum(hWh) + psi * hRh.sum(axis=1) + noise)

    # UL (P1_1c): tr(H_i V_k) = h_i^H V_k h_i.
    hVh = _sq(np.einsum("kqr,iq->kir", LV.conj(), h))
    ul_signal = pk * np.diag(hVh)
    ul_noise = noise * np.sum(np.abs(LV) ** 2, axis=(1, 2))
    ul_clean_den = pk * _offdiag_sum(hVh) + ul_noise
    sinr_ul_clean = ul_signal / ul_clean_den
    # The sensing channels are rank one, G_j = alpha_j b_j b_j^H e^{-j 2 pi f_c tau_j} (eq. (7)), so
    # tr(A G_j B G_j^H) = alpha_j^2 (b_j^H A b_j)(b_j^H B b_j): the phase cancels, and each factor is
    # computed from b_j directly (forming G_j first would round its entries and lose the nulls).
    alpha2 = np.abs(ch.alpha) ** 2
    bW = _sq(np.einsum("kqr,jq->jkr", LW.conj(), ch.b)).sum(axis=1)  # b_j^H (sum_k W_k) b_j
    bR = _sq(np.einsum("jqr,jq->jr", LR.conj(), ch.b))  # b_j^H R_j b_j
    bRall = _sq(np.einsum("iqr,jq->jir", LR.conj(), ch.b)).sum(axis=1)  # b_j^H (sum_i R_i) b_j
    if psi:
        # Echo term of Phi_k^UL|xi=1: sum_j tr(G_j^H V_k G_j S), S = sum_i W_i + sum_i R_i.
        bVb = _sq(np.einsum("kqr,jq->kjr", LV.conj(), ch.b))  # b_j^H V_k b_j
        echo = bVb @ (alpha2 * (bW + bRall))
        sinr_ul_echo = ul_signal / (ul_clean_den + echo)
    else:
        sinr_ul_echo = sinr_ul_clean.copy()

    # Sensing (P1_1a): Phi_{j,i} = tr(U_j G_i (psi R_i + sum_k W_k) G_i^H).
    bUb = _sq(np.einsum("jqr,iq->jir", LU.conj(), ch.b))  # b_i^H U_j b_i
    phi = bUb * (alpha2 * (bW + psi * bR))[None, :]
    sens_signal = p.processing_gain * np.diag(phi)
    sens_den = _offdiag_sum(phi) + noise * np.sum(np.abs(LU) ** 2, axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        sinr_sens = sens_signal / sens_den
    if not psi:
        # a psi = 0 slot senses nothing and needs no sensing combiner: an all-zero U_j collects no echo
        # (0 / 0), read as SINR 0, not NaN; with psi = 1 (P1a) needs it, and _check_finite says so
        sinr_sens = np.where((sens_signal == 0) & (sens_den == 0), 0.0, sinr_sens)

    weights = p.rate_weights(psi)
    rate_dl = weights[0] * np.log2(1.0 + sinr_dl)
    rate_ul = weights[1] * np.log2(1.0 + sinr_ul_echo) + weights[2] * np.log2(1.0 + sinr_ul_clean)
    power = float(np.sum(np.abs(LW) ** 2) + psi * np.sum(np.abs(LR) ** 2))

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


def _sq(x):
    """Sum of squared magnitudes over the last axis."""
    return np.sum(np.abs(x) ** 2, axis=-1)


def _offdiag_sum(A):
    """Row sums of a square matrix without its diagonal, summed term by term (no cancellation)."""
    n = A.shape[0]
    return np.where(np.eye(n, dtype=bool), 0.0, A).sum(axis=1)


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
