"""Exact QoS feasibility of a psi = 0 slot: the least DL power for SINR targets, and the certified verdict.

For fixed SINR targets gamma the least DL sum power equals that of the dual uplink with MMSE
receivers (Schubert and Boche 2004); its power vector is the least fixed point of Yates' standard
interference function (Yates 1995; Rashid-Farrokhi, Liu and Tassiulas 1998).  Any ``lam >= 0`` with
``lam <= T(lam)`` and ``sum lam > 1`` proves infeasibility; beams that meet every target within the
budget prove feasibility.  With psi = 0 the UL floors (P1c) are decided by the MVDR combiners, which
maximise every UL SINR at once.  :func:`psi0_rescue` uses both, so an ``InfeasibleError`` for psi = 0
is certified (see :mod:`aisac_teach.beamforming.global_opt` for the references and the optimum).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .problem import SlotProblem, VectorBeams
from .receivers import sensing_combiners, ul_combiners
from .result import MethodOutput
from .steps import ascend

__all__ = ["MinPower", "dl_min_power", "dl_qos_feasible", "psi0_rescue"]

# Relative slack of the certificates: floating-point noise of a 12 x 12 solve is ~1e-13.
_CERT_RTOL = 1e-9

# ----------------------------------------------------------------------------
# exact feasibility of SINR targets under the sum-power budget


@dataclass
class MinPower:
    """Certified bracket of the least DL sum power that meets SINR targets (units of P_max).

    ``lower <= P_min(gamma) <= upper`` for every row; ``w`` (B, K, Q) holds beams that
    meet the targets with power ``upper`` (NaN rows where none was found).
    ``feasible``: certified ``P_min <= 1``; ``infeasible``: certified ``P_min > 1``.
    """

    lower: np.ndarray
    upper: np.ndarray
    w: np.ndarray
    lam_lower: np.ndarray
    iterations: int

    @property
    def feasible(self) -> np.ndarray:
        return self.upper <= 1.0

    @property
    def infeasible(self) -> np.ndarray:
        return self.lower > 1.0

    @property
    def undecided(self) -> np.ndarray:
        return ~(self.feasible | self.infeasible)


def _interference_function(hd, lam, gamma):
    """``T(lam)`` (Yates) and the MMSE receive directions of the dual uplink, batched over rows.

    ``h_k^H C_{-k}^{-1} h_k = q_k / (1 - lam_k q_k)`` with ``q_k = h_k^H A^{-1} h_k``,
    ``A = I + sum_i lam_i h_i h_i^H`` (matrix inversion lemma), so one solve per row serves all k.
    """
    Q = hd.shape[1]
    A = np.eye(Q) + np.einsum("bk,ka,kc->bac", lam, hd, hd.conj())
    X = np.linalg.solve(A, np.broadcast_to(hd.T, (lam.shape[0],) + hd.T.shape))  # (B, Q, K)
    q = np.einsum("ka,bak->bk", hd.conj(), X).real
    snr_unit = q / np.clip(1.0 - lam * q, 1e-300, None)  # h^H C_{-k}^{-1} h >= 0
    return gamma / snr_unit, np.swapaxes(X, 1, 2)


def _dl_powers_batched(hd, U, gamma):
    """DL powers for unit beams U (B, K, Q) meeting ``gamma`` exactly: ``(D - diag(gamma) Psi) p = gamma``."""
    G = np.abs(np.einsum("ka,bia->bki", hd.conj(), U)) ** 2  # G[b, k, i] = |hd_k^H u_i|^2
    D = np.einsum("bkk->bk", G)
    M = -gamma[:, :, None] * G
    idx = np.arange(G.shape[1])
    M[:, idx, idx] = D
    with np.errstate(all="ignore"):
        try:
            p = np.linalg.solve(M, gamma[:, :, None])[..., 0]
        except np.linalg.LinAlgError:
            p = np.stack([_safe_solve(Mi, gi) for Mi, gi in zip(M, gamma)])
    return p, G


def _safe_solve(M, g):
    try:
        return np.linalg.solve(M, g)
    except np.linalg.LinAlgError:
        return np.full_like(g, np.nan)


def _sinr_dl(G, p):
    sig = np.einsum("bkk->bk", G) * p
    return sig / (np.einsum("bki,bi->bk", G, p) - sig + 1.0)


def dl_min_power(prob: SlotProblem, gamma, max_iter: int = 400, stop_at_budget: bool = True) -> MinPower:
    """Certified bracket of the least DL sum power meeting SINR targets ``gamma`` (B, K) or (K,).

    Two sequences run together (Schubert and Boche 2004, Sec. IV; Yates 1995):

    * lower: ``lam <- T(lam)`` from ``lam = 0`` increases monotonically to the least
      fixed point; every iterate satisfies ``lam <= T(lam)`` (a dual-feasible point of
      the min-power SDP), so ``sum lam`` is a certified lower bound (+inf if the
      targets are unreachable at any power);
    * upper: MMSE receivers of the current powers, then the powers that meet the
      targets exactly for them (a linear system; valid when its solution is
      positive); the DL beams with those directions and the DL powers of
      :func:`aisac_teach.beamforming.dual.dl_powers` meet every target: a feasible certificate.

    Once the upper sequence has converged, ``alpha lam_up`` for alpha slightly
    below 1 is tried as a lower certificate (checked: ``alpha lam <= T(alpha lam)``),
    which closes the bracket without waiting for the slow fixed-point iteration.
    With ``stop_at_budget`` a row stops as soon as it is decided against the budget
    ``P_max`` (upper <= 1 or lower > 1).

    Returns
    -------
    MinPower
    """
    hd = prob.hd
    gamma = np.atleast_2d(np.asarray(gamma, float))
    if gamma.shape[1] != prob.K or np.any(~np.isfinite(gamma)) or np.any(gamma < 0):
        raise ValueError(f"gamma must be finite, >= 0, with K = {prob.K} columns; got shape {gamma.shape}")
    B, K, Q = gamma.shape[0], prob.K, prob.Q
    lower = np.zeros(B)
    upper = np.full(B, np.inf)
    w_best = np.full((B, K, Q), np.nan, complex)
    lam_lower = np.zeros((B, K))
    lam_lo = np.zeros((B, K))
    lam_up = np.full((B, K), np.nan)
    active = np.arange(B)
    it = 0
    for it in range(1, max_iter + 1):
        if active.size == 0:
            break
        g = gamma[active]
        # one batched solve for the lower iterates and one for the upper ones
        lu = lam_up[active]
        has_up = np.all(np.isfinite(lu), axis=1)
        stack = np.concatenate([lam_lo[active], np.where(has_up[:, None], lu, 0.0)])
        Tl, X = _interference_function(hd, stack, np.concatenate([g, g]))
        n = active.size
        T_lo, X_lo = Tl[:n], X[:n]
        X_up = X[n:]
        # lower certificate: lam_lo <= T(lam_lo) holds by monotonicity; its sum bounds P_min
        lam_lower[active] = lam_lo[active]
        lower[active] = np.maximum(lower[active], lam_lo[active].sum(axis=1))
        lam_lo[active] = T_lo
        # try alpha * lam_up as a sharper lower certificate
        if np.any(has_up):
            for alpha in (1 - 1e-10, 1 - 1e-7, 1 - 1e-4):
                rows = active[has_up]
                cand = alpha * lam_up[rows]
                Tc, _ = _interference_function(hd, cand, gamma[rows])
                ok = np.all(cand <= Tc * (1 - _CERT_RTOL), axis=1) & (cand.sum(axis=1) > lower[rows])
                lower[rows[ok]] = cand[ok].sum(axis=1)
                lam_lower[rows[ok]] = cand[ok]
                if np.all(ok):
                    break
        # upper certificates from both sets of receivers
        for X_, valid in ((X_lo, np.ones(n, bool)), (X_up, has_up)):
            U = X_ / np.linalg.norm(X_, axis=2, keepdims=True)
            p, G = _dl_powers_batched(hd, U, g)
            ok = valid & np.all(np.isfinite(p), axis=1) & np.all(p > 0, axis=1)
            if np.any(ok):
                sinr = _sinr_dl(G[ok], p[ok])
                ok_idx = np.flatnonzero(ok)
                good = np.all(sinr >= g[ok] * (1 - _CERT_RTOL), axis=1)
                ok_idx = ok_idx[good]
                tot = p[ok_idx].sum(axis=1)
                rows = active[ok_idx]
                better = tot < upper[rows]
                rows, ok_idx, tot = rows[better], ok_idx[better], tot[better]
                upper[rows] = tot
                w_best[rows] = np.sqrt(p[ok_idx])[:, :, None] * U[ok_idx]
                # dual-uplink powers with these receivers: the Schubert-Boche descent
                Gu = np.swapaxes(G[ok_idx], 1, 2)  # UL gains |u_k^H hd_i|^2
                lam_up[rows] = _ul_powers(Gu, g[ok_idx])
        # unreachable targets: the lower iterate blows up
        lower[active[~np.all(np.isfinite(lam_lo[active]), axis=1)]] = np.inf
        a = active
        done = np.isfinite(upper[a]) & (upper[a] - lower[a] <= 1e-9 * upper[a])
        done |= ~np.isfinite(lower[a])
        if stop_at_budget:
            done |= (upper[a] <= 1.0) | (lower[a] > 1.0)
        active = a[~done]
    return MinPower(lower=lower, upper=upper, w=w_best, lam_lower=lam_lower, iterations=it)


def _ul_powers(Gu, gamma):
    """Dual-uplink powers meeting ``gamma`` with fixed receivers: ``(D - diag(gamma) Psi^T) lam = gamma``."""
    D = np.einsum("bkk->bk", Gu)
    M = -gamma[:, :, None] * Gu
    idx = np.arange(Gu.shape[1])
    M[:, idx, idx] = D
    with np.errstate(all="ignore"):
        lam = np.stack([_safe_solve(Mi, gi) for Mi, gi in zip(M, gamma)]) if len(M) else np.zeros_like(gamma)
    bad = ~np.all(np.isfinite(lam) & (lam > 0), axis=1)
    lam[bad] = np.nan
    return lam


def dl_qos_feasible(prob: SlotProblem):
    """Exact feasibility of the DL QoS (P1b) under the power budget (P1d) for psi = 0.

    Returns
    -------
    (True, w) : w (K, Q) DL beams in units of sqrt(P_max) meeting every DL floor with
        ``sum ||w_k||^2 <= 1`` (a certificate anyone can check with ``evaluate``);
    (False, lam) : lam (K,) dual-uplink powers with ``lam <= T(lam)`` (Yates'
        interference function at the floors) and ``sum lam > 1``, which proves that the
        least sum power meeting the floors exceeds P_max (``lam = inf`` entries: the floors
        are unreachable at any power).  See :func:`dl_min_power`.

    When the least power equals P_max to within 1e-9 (undecided in floating point), the
    beams found are returned as feasible if :func:`aisac_teach.evaluate`'s tolerance
    accepts them, else ``(False, lam)`` with ``sum lam`` as close to 1 as was proved.
    """
    gm = np.full((1, prob.K), prob.gamma_dl)
    mp = dl_min_power(prob, gm)
    if mp.feasible[0] or mp.upper[0] <= 1.0 + 1e-7:
        w = mp.w[0]
        w = w * min(1.0, 1.0 / np.sqrt(max(mp.upper[0], 1e-300)))  # guard rounding of the sum
        return True, w
    return False, mp.lam_lower[0] if np.isfinite(mp.lower[0]) else np.full(prob.K, np.inf)


def _ul_part(prob: SlotProblem):
    """UL objective (nats) and QoS of the MVDR combiners with psi = 0 (independent of W)."""
    v = ul_combiners(prob.params, prob.ch, np.zeros((prob.Q, prob.Q), complex), 0)
    vu = np.abs(np.einsum("ka,ia->ki", v.conj(), prob.hu)) ** 2
    s = np.diag(vu)
    sinr = s / (vu.sum(axis=1) - s + 1.0)
    a0, a1, a2 = prob.weights
    return v, sinr, float(np.sum((a1 + a2) * np.log1p(sinr)))


def _assemble(prob: SlotProblem, w, v):
    u = sensing_combiners(prob.params, prob.ch, prob.params.pmax_w * np.einsum("ka,kb->ab", w, w.conj()),
                          np.zeros((prob.J, prob.Q, prob.Q)), 1)
    return VectorBeams(w=w, v=v, r=np.zeros((prob.J, prob.Q), complex), u=u)


def psi0_rescue(prob: SlotProblem, out: MethodOutput) -> MethodOutput:
    """psi = 0 and no feasible point found: decide the QoS exactly; climb from the certified point if feasible.

    The DL floors are decided by :func:`dl_qos_feasible` and the UL floors by the MVDR combiners (they
    maximise every UL SINR), so an :class:`aisac_teach.InfeasibleError` after this is certified
    (``certified_infeasible``); otherwise the certified feasible point starts the constrained ascent.
    """
    log = out.log
    ok, cert = dl_qos_feasible(prob)
    v, sinr_ul, _ = _ul_part(prob)
    if not ok:
        log.notes.insert(0, "(P1b) certified infeasible: dual-uplink powers summing to "
                         f"{np.sum(cert):.6g} x P_max prove that the DL floors need more than P_max")
        return replace(out, x=None, certified_infeasible=True, certificate=log.notes[0])
    x0 = _assemble(prob, cert, v)
    if not np.all(sinr_ul >= prob.gamma_ul * (1 - 1e-9)):
        log.notes.insert(0, "(P1c) certified infeasible: the MVDR combiners maximise every UL SINR and miss the floor")
        return replace(out, x=None, closest=x0 if out.closest is None else out.closest, certified_infeasible=True,
                       certificate=log.notes[0])
    log.notes.append("the search found no feasible point; the exact psi = 0 test found one and the ascent starts there")
    if not prob.state(x0).feasible:  # rounding at the boundary: report, do not certify
        return replace(out, x=None, closest=x0)
    x, hist = ascend(prob, x0, log, 60, 1e-7, allow_socp=True)
    return replace(out, x=x, history_nats=hist, closest=None)
