"""One slot's beamforming problem (P1/P2) in well-scaled units, shared by the optimisers.

The raw data span ~25 orders of magnitude (noise 1e-14 W, power 5 W, echo
gains ~35 dB above the UE channels).  Here every power is measured in units of
the noise power and every transmit covariance in units of P_max:

* ``hd = h sqrt(P_max) / sigma``: DL SINR ``|hd_k^H w_k|^2 / (sum_{i!=k} |hd_k^H w_i|^2 + psi sum_j |hd_k^H r_j|^2 + 1)``
  with ``sum ||w_k||^2 + psi sum ||r_j||^2 <= 1`` (P1d);
* ``hu = h sqrt(p) / sigma``: UL SINR with unit noise per unit-norm combiner;
* ``alpha_s = alpha sqrt(P_max) / sigma``: echo and sensing gains.

SINRs are invariant to this scaling, so the optimisers' answers convert back
exactly (``W = P_max w w^H``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..channels import Channels, channels
from ..metrics import Beams
from ..params import SystemParams, _check_psi

__all__ = ["SlotProblem", "VectorBeams"]


@dataclass
class VectorBeams:
    """Beamforming vectors in scaled units: w (K, Q), r (J, Q) with power in units of P_max; v, u unit norm."""

    w: np.ndarray
    v: np.ndarray
    r: np.ndarray
    u: np.ndarray

    def copy(self) -> "VectorBeams":
        return VectorBeams(self.w.copy(), self.v.copy(), self.r.copy(), self.u.copy())


@dataclass
class SlotState:
    """SINRs and objective of a :class:`VectorBeams` (scaled units, natural logs)."""

    sinr_dl: np.ndarray
    sinr_ul_echo: np.ndarray
    sinr_ul_clean: np.ndarray
    sinr_sens: np.ndarray
    power: float  # in units of P_max
    objective_nats: float
    slack: np.ndarray  # constraint values, >= 0 when met (relative form)

    @property
    def feasible(self) -> bool:
        return bool(np.all(self.slack >= -1e-7))

    # ``slack`` is laid out as [(P1b) DL, K | (P1c) UL, K | (P1d) budget, 1 | (P1a) sensing, J (psi = 1)]
    @property
    def slack_dl(self) -> np.ndarray:
        """(P1b) relative slack per UE."""
        return self.slack[:self.sinr_dl.size]

    @property
    def slack_ul(self) -> np.ndarray:
        """(P1c) relative slack per UE (the UL SINR that ``ul_qos`` names)."""
        k = self.sinr_dl.size
        return self.slack[k:2 * k]

    @property
    def slack_budget(self) -> float:
        """(P1d) ``1 - power`` (units of P_max)."""
        return float(self.slack[2 * self.sinr_dl.size])

    @property
    def slack_sens(self) -> np.ndarray:
        """(P1a) relative slack per sensing location (empty when psi = 0)."""
        return self.slack[2 * self.sinr_dl.size + 1:]


class SlotProblem:
    """Scaled data of one slot: ``SlotProblem(params, channels, psi)``."""

    def __init__(self, params: SystemParams, ch: Channels, psi: int):
        self.params = params
        self.ch = ch
        self.psi = psi = _check_psi(psi)
        sigma = np.sqrt(params.noise_w)
        self.hd = ch.h * np.sqrt(params.pmax_w) / sigma
        self.hu = ch.h * np.sqrt(params.ue_power_w) / sigma
        self.b = ch.b
        self.alpha_s = ch.alpha * np.sqrt(params.pmax_w) / sigma
        self.weights = params.rate_weights(psi)  # (DL, UL1, UL2), used with natural logs
        self.gamma_dl = params.sinr_dl_min
        self.gamma_ul = params.sinr_ul_min
        self.gamma_sens = params.sinr_sens_min
        self.gp = params.processing_gain
        self.echo_qos = bool(psi and params.ul_qos == "echo")
        self.K, self.Q, self.J = params.K, params.Q, params.J

    @classmethod
    def at(cls, scenario, q, psi) -> "SlotProblem":
        return cls(scenario.params, channels(scenario, q), psi)

    # ----- quantities in scaled units ------------------------------------
    def transmit_cov(self, w, r) -> np.ndarray:
        """``S = sum_k w_k w_k^H + psi sum_j r_j r_j^H`` (units of P_max)."""
        S = w.T @ w.conj()
        if self.psi:
            S = S + r.T @ r.conj()
        return S

    def echo_weights(self, v) -> np.ndarray:
        """``m[k, j] = |alpha_s_j|^2 |v_k^H b_j|^2``: echo of location j in UE k's combiner."""
        return self.alpha_s[None, :] ** 2 * np.abs(v.conj() @ self.b.T) ** 2

    def ul_clean_terms(self, v) -> tuple[np.ndarray, np.ndarray]:
        """UE k's UL signal ``s_k = |v_k^H hu_k|^2`` and echo-free interference plus noise ``clean_k`` (eq. (7))."""
        vu = np.abs(v.conj() @ self.hu.T) ** 2  # |v_k^H hu_i|^2
        s = np.diag(vu).copy()
        return s, vu.sum(axis=1) - s + np.sum(np.abs(v) ** 2, axis=1)

    def _ul_sinrs(self, v, bSb):
        """UL SINRs with and without the echo (eq. (7)) of combiners v, the echo sources ``bSb = b_i^H S b_i`` (None: psi = 0)."""
        s, clean = self.ul_clean_terms(v)
        sinr_ulc = s / clean
        if bSb is None:
            return sinr_ulc.copy(), sinr_ulc
        return s / (clean + self.echo_weights(v) @ bSb), sinr_ulc

    def ul_sinrs(self, x: VectorBeams, v=None):
        """``(sinr_ul_echo, sinr_ul_clean)`` of ``state(x)`` with x's combiners replaced by ``v``, without the rest of the state."""
        v = x.v if v is None else v
        if not self.psi:
            return self._ul_sinrs(v, None)
        bSb = np.sum(np.abs(self.b.conj() @ x.w.T) ** 2, axis=1) + np.sum(np.abs(self.b.conj() @ x.r.T) ** 2, axis=1)
        return self._ul_sinrs(v, bSb)

    def state(self, x: VectorBeams) -> SlotState:
        """All SINRs, the objective (natural log) and the constraint slacks of (P1a)-(P1d)."""
        psi = self.psi
        w, v, r, u = x.w, x.v, x.r, x.u
        g = np.abs(self.hd.conj() @ w.T) ** 2  # g[k, i] = |hd_k^H w_i|^2
        gr = np.abs(self.hd.conj() @ r.T) ** 2 if psi else np.zeros((self.K, 0))
        sig = np.diag(g)
        sinr_dl = sig / (g.sum(axis=1) - sig + gr.sum(axis=1) + 1.0)
        # b_i^H S b_i = sum_k |b_i^H w_k|^2 + psi sum_l |b_i^H r_l|^2, without forming S
        bw = np.sum(np.abs(self.b.conj() @ w.T) ** 2, axis=1)  # sum_k |b_i^H w_k|^2
        if psi:
            brl = np.abs(self.b.conj() @ r.T) ** 2  # |b_i^H r_l|^2
            bSb = bw + brl.sum(axis=1)
            br = np.diag(brl).copy()
        else:
            bSb, br = None, np.zeros(self.J)
        sinr_ule, sinr_ulc = self._ul_sinrs(v, bSb)
        # sensing: Phi_{j,i} = |alpha_s_i|^2 |u_j^H b_i|^2 b_i^H (psi r_i r_i^H + sum_k w_k w_k^H) b_i
        ub = np.abs(u.conj() @ self.b.T) ** 2  # |u_j^H b_i|^2
        phi = ub * (self.alpha_s**2 * (bw + br))[None, :]
        un = np.sum(np.abs(u) ** 2, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            sinr_s = self.gp * np.diag(phi) / (phi.sum(axis=1) - np.diag(phi) + un)
        a0, a1, a2 = self.weights
        obj = float(np.sum(a0 * np.log1p(sinr_dl) + a1 * np.log1p(sinr_ule) + a2 * np.log1p(sinr_ulc)))
        power = float(np.sum(np.abs(w) ** 2) + psi * np.sum(np.abs(r) ** 2))
        ul_c = sinr_ule if self.echo_qos else sinr_ulc
        slack = [sinr_dl / self.gamma_dl - 1.0, ul_c / self.gamma_ul - 1.0, [1.0 - power]]
        if psi:
            slack.append(sinr_s / self.gamma_sens - 1.0)
        return SlotState(sinr_dl, sinr_ule, sinr_ulc, sinr_s, power, obj, np.concatenate(slack))

    def to_beams(self, x: VectorBeams) -> Beams:
        """Covariances in watts for :func:`aisac_teach.evaluate` (R = 0 when psi = 0)."""
        P = self.params.pmax_w
        r = x.r if self.psi else np.zeros_like(x.r)
        return Beams.from_vectors(np.sqrt(P) * x.w, x.v, np.sqrt(P) * r, x.u)

    def transmit_cov_w(self, x: VectorBeams) -> np.ndarray:
        """Transmit covariance in watts (for the closed-form receivers)."""
        return self.params.pmax_w * self.transmit_cov(x.w, x.r)
