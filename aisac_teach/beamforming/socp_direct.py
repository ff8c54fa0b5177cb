"""The surrogate W/R step of the fast optimiser handed to Clarabel directly, in a compact real form.

The same SOCP as :class:`aisac_teach.beamforming.socp.WStepSOCP` with ``mode="surrogate"``
(maximise the quadratic-transform surrogate of P5 under (12b), (12d), the echo QoS
(12c) and the linearised sensing QoS (12a)), written out by hand instead of through
cvxpy.  cvxpy splits every complex entry into its own 3-dimensional cone (775
variables, 1679 rows and 270 cones for K = 6, Q = 12, J = 3); here

* the beams are written in an orthonormal basis B (Q, r) of span{hd_1..hd_K, b_1..b_J}
  (r = min(K + J, Q)), rotated to the eigenvectors of the surrogate's Phi there:
  ``z_c = B a_c`` (:func:`_span_basis`; the part of a beam outside that span only spends power);
  the variable is ``x = [Re a_c; Im a_c]`` for every column ``z_c`` of ``[w, r]``
  (2 r (K + psi J) reals), so ``h^H z = (B^H h)^H a`` is two real rows, ``||z|| = ||a||``, and
  the quadratic ``z^H Phi z = sum_i lambda_i |a_i|^2`` is a diagonal P, with no auxiliary rows;
* the two quadratic patterns every echo and sensing constraint uses are auxiliaries
  with one rotated cone each:
  ``e_j >= sum_c |b_j^H z_c|^2`` (the echo of location j: all beams, ``b_j^H S b_j``)
  and ``t_j >= sum_k |b_j^H w_k|^2 + |b_j^H r_j|^2`` (what location j reflects in
  (12a)); the echo QoS of UE k is then the linear row ``sum_j m_kj / budget_k e_j <= 1``
  and the linearised (12a) of location j the linear row
  ``sum_{i != j} n_ji t_i <= 2 Re(c_j^H z) + const_j``; both are exact rewritings
  (the weights are nonnegative, so the auxiliaries sit at their bounds where it matters);
* (12b) is one cone per UE, ``||sqrt(gamma) [hd_k^H w_i (i != k), hd_k^H r_j, 1]|| <=
  Re(hd_k^H w_k)`` (a common phase per beam is free), and (12d) one cone ``||x|| <= 1``.

For a printed-model echo step with the sensing rows (K = 6, Q = 12, J = 3, so r = 9) that is
168 variables, 388 rows, 14 cones and 4122 nonzeros, where the previous compact form (beams in
all Q coordinates, the quadratic through auxiliaries ``y_c = L^H z_c`` and their equality rows)
had 438, 658, 15 and 10056, and cvxpy's form 775 variables, 1679 rows and 270 cones; a step
takes 1.7-2.5x less time than in the previous form, which took 3-5x less than through cvxpy
(``benchmarks/results/socp_step_span.md``, ``socp_step.md``).
The DL cones are the costliest rows: each reads every beam, so together they couple all of them
in Clarabel's factorisation.  fast's steps start with the cones of the UEs near their floor only
(``dl_first``) and add those the optimum breaks, which is exact: the step is convex, and a
relaxation's optimum that meets the constraints left out is the optimum of the whole
(:func:`solve_surrogate_step`; 1.4-2.1x less time a step, ``benchmarks/results/socp_step_dl_cones.md``).
The phase-1 modes (rare: once per slot at most) stay in :mod:`aisac_teach.beamforming.socp`.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

__all__ = ["solve_surrogate_step"]

_SETTINGS = None


def _settings():
    global _SETTINGS
    if _SETTINGS is None:
        import clarabel

        s = clarabel.DefaultSettings()
        s.verbose = False
        # the rows are scaled by hand (the echo and sensing auxiliaries below): Clarabel's own
        # equilibration took 17 iterations where 10 do (median, printed-model echo steps), the
        # same optimum to 5e-9 relative (benchmarks/results/socp_step.md)
        s.equilibrate_enable = False
        _SETTINGS = s
    return _SETTINGS


def _span_basis(hd, b):
    """An orthonormal basis (Q, r) of span{hd_1..hd_K, b_1..b_J}, r <= min(K + J, Q).

    Every term of the step sees a beam only through ``c^H z`` for c in that span (beta_k is a
    multiple of hd_k, Phi a weighted sum of ``hd hd^H`` and ``b b^H``, the echo and sensing rows
    use the b_j) and through ``||z||``; the part of z outside the span only spends power, so the
    optimum lies in it and the step can be solved in r coordinates per beam (r = 9 against
    Q = 12 under the paper's K = 6, J = 3).
    """
    u, sv, _ = np.linalg.svd(np.vstack([hd, b]).T, full_matrices=False)
    return u[:, sv > sv[0] * 1e-12]


def _rows_of(vectors, cols, d):
    """Triplets of the rows ``Re(v^H z_c), Im(v^H z_c)`` for each vector v (one pair per (v, c) of ``cols``).

    ``vectors`` (m, r) complex, ``cols`` (m,) the beam column each vector reads; row ``2 i`` is
    the real part, ``2 i + 1`` the imaginary part; the columns of z_c are ``d c .. d c + d - 1``.
    """
    m = vectors.shape[0]
    re = np.hstack([vectors.real, vectors.imag])  # (m, d)
    im = np.hstack([-vectors.imag, vectors.real])
    rows = np.repeat(np.arange(2 * m), d)
    cols_ = (d * np.repeat(cols, 2)[:, None] + np.arange(d)[None, :]).ravel()
    vals = np.stack([re, im], axis=1).reshape(2 * m, d).ravel()
    return rows, cols_, vals


def _stack_csc(blocks, n):
    """The rows of ``blocks`` (triplets ``(rows, cols, values, number of rows)``) as one CSC matrix (sorted indices, no stored zeros)."""
    rows, cols, vals, r0 = [], [], [], 0
    for i, j, v, m in blocks:
        rows.append(i + r0), cols.append(j), vals.append(v)
        r0 += m
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, n))
    A.eliminate_zeros()
    A.sort_indices()
    return A


def _dense_rows(A):
    """A dense block as triplets."""
    i, j = np.nonzero(A)
    return i, j, A[i, j], A.shape[0]


def solve_surrogate_step(prob, beta, Phi, F_weights=None, sensing_data=None, dl_first=None):
    """One surrogate W (and R) step; returns ``(w (K, Q), r (J, Q), status, value, solve_time_s)``.

    ``F_weights`` (K, J): ``m_kj / budget_k`` of the echo QoS (None: no echo constraint);
    ``sensing_data``: ``(C, Cr, N, const, N2)`` of the linearised (12a) (``steps._sensing_data``), ``N2[j]`` the
    weights ``n_ji`` (J,) (None: no sensing constraint).  ``w`` is None when the solver
    found no solution (``status`` says why).  Solved in the coordinates of :func:`_span_basis`.

    ``dl_first`` (None: every UE): the UEs whose DL cone (12b) the first solve includes.  The
    step is a convex problem, and one with fewer constraints is a relaxation of it: where the
    relaxation's optimum meets the cones left out, it is the optimum of the whole step.  So the
    cones its optimum breaks are added and the step solved again, until none is broken (at most
    K + 1 solves; a failed solve of a relaxation falls back to every cone).  The DL cones are
    the costliest rows of the step: each reads every beam, so they couple all of them in
    Clarabel's factorisation.  Started with the cones fast asks for (``steps._DL_CONES_FIRST``),
    every constrained step of fast on ``benchmarks/bench_socp_step.py --slots 3 --seed 0``'s slots
    took 1.68x less time than with every cone under the printed model with the echo QoS (104
    steps), 1.43x under the radar model with the clean QoS (13) and 2.05x with the echo QoS (12),
    the optimum the same to 4e-9 (``benchmarks/results/socp_step_dl_cones.md``).
    """
    K = prob.K
    every = list(range(K))
    cones = every if dl_first is None else sorted({int(k) for k in dl_first})
    t_total = 0.0
    while True:
        w, r, status, value, t = _solve_step(prob, beta, Phi, F_weights, sensing_data, cones)
        t_total += t
        if len(cones) == K:
            return w, r, status, value, t_total
        if w is None:  # a relaxation that failed: the whole step, as without dl_first
            cones = every
            continue
        broken = [k for k in every if k not in cones and not _dl_cone_met(prob, w, r, k)]
        if not broken:
            return w, r, status, value, t_total
        cones = sorted(set(cones) | set(broken))


def _dl_cone_met(prob, w, r, k, rtol: float = 1e-9) -> bool:
    """Whether beams (w, r) meet UE k's DL cone of (12b): ``||sqrt(gamma) [hd_k^H w_i (i != k), hd_k^H r_j, 1]|| <= Re(hd_k^H w_k)``."""
    g = prob.hd[k].conj() @ w.T
    parts = np.delete(g, k)
    if prob.psi:
        parts = np.concatenate([parts, prob.hd[k].conj() @ r.T])
    rhs = np.sqrt(prob.gamma_dl) * np.sqrt(np.sum(np.abs(parts) ** 2) + 1.0)
    return bool(g[k].real >= rhs * (1.0 - rtol))


def _solve_step(prob, beta, Phi, F_weights, sensing_data, dl_cones):
    """One solve of the step with the DL cones of the UEs ``dl_cones`` only (the rest as in :func:`solve_surrogate_step`)."""
    import clarabel

    K, J, psi = prob.K, prob.J, prob.psi
    basis = _span_basis(prob.hd, prob.b)
    Phi_s = basis.conj().T @ Phi @ basis
    lam, U = np.linalg.eigh(0.5 * (Phi_s + Phi_s.conj().T))
    basis = basis @ U  # Phi is diagonal in these coordinates: z^H Phi z = sum_i lam_i |a_i|^2
    r_dim = basis.shape[1]
    d = 2 * r_dim  # reals per beam
    hd = prob.hd @ basis.conj()  # rows B^H hd_k, so hd_k^H z = hd[k]^H a
    bj = prob.b @ basis.conj()
    beta_a = beta @ basis.conj()
    ncol = K + (J if psi else 0)
    nz = d * ncol
    echo, sensing = F_weights is not None, sensing_data is not None
    n_e = J if echo else 0
    n_t = J if sensing else 0
    n = nz + n_e + n_t
    e0, t0_col = nz, nz + n_e  # the columns of the auxiliaries e_j and t_j

    # objective: min x^T P x / 2 + q^T x = -(2 Re sum_k beta_k^H w_k - sum_c z_c^H Phi z_c).  A
    # dense Phi in P, with the echo-pricing eigenvalues of up to ~1e10 under the printed alpha,
    # stalled the interior-point method; diagonal, as here, it does not (no unsolved step in
    # benchmarks/results/socp_step_span.md), and it needs neither the auxiliaries y_c = L^H z_c
    # nor their equality rows of the previous form
    P = sp.diags(np.concatenate([np.tile(2.0 * np.concatenate([lam, lam]).clip(min=0.0), ncol), np.zeros(n_e + n_t)]),
                 format="csc")
    q = np.zeros(n)
    q[:d * K] = -2.0 * np.hstack([beta_a.real, beta_a.imag]).ravel()
    A_blocks, b_blocks, cones = [], [], []
    gam = np.sqrt(prob.gamma_dl)
    # (12b): ||sqrt(gamma) [hd_k^H w_i (i != k), hd_k^H r_j, 1]|| <= Re(hd_k^H w_k)
    re_rows = np.hstack([hd.real, hd.imag])  # Re(hd_k^H a) = re_rows[k] . [Re a; Im a]
    for k in dl_cones:
        others = np.array([c for c in range(ncol) if c != k])
        m = 2 + 2 * others.size
        ri, ci, vi = _rows_of(np.repeat(hd[k][None, :], others.size, axis=0), others, d)
        rows = np.concatenate([np.zeros(d, int), 1 + ri])
        cols = np.concatenate([d * k + np.arange(d), ci])
        vals = np.concatenate([-re_rows[k], -gam * vi])
        b = np.zeros(m)
        b[-1] = gam
        A_blocks.append((rows, cols, vals, m))
        b_blocks.append(b)
        cones.append(clarabel.SecondOrderConeT(m))
    # (12d): ||z|| = ||a|| <= 1
    A_blocks.append((1 + np.arange(nz), np.arange(nz), -np.ones(nz), 1 + nz))
    b = np.zeros(1 + nz)
    b[0] = 1.0
    b_blocks.append(b)
    cones.append(clarabel.SecondOrderConeT(1 + nz))

    def rotated(vectors, cols, scale, aux_col):
        # ||(2 y, aux - 1)|| <= aux + 1, i.e. aux >= ||y||^2, for y the rows of (vectors, cols) times scale
        ri, ci, vi = _rows_of(vectors, cols, d)
        m = 2 + 2 * len(cols)
        rows = np.concatenate([[0, 1], 2 + ri])
        cc = np.concatenate([[aux_col, aux_col], ci])
        vals = np.concatenate([[-1.0, -1.0], -2.0 * scale * vi])
        b = np.zeros(m)
        b[0], b[1] = 1.0, -1.0
        return (rows, cc, vals, m), b

    lin_A, lin_b = [], []
    if echo:
        # e_j is stored scaled by the largest weight of its column, g_j = max_k m_kj / budget_k, so
        # the linear rows have coefficients <= 1 and the cones carry sqrt(g_j) (as cvxpy's form
        # does): under the printed alpha the weights reach 1e10, and unscaled rows stall Clarabel
        g = np.maximum(F_weights.max(axis=0), 1e-300)
        for j in range(J):
            blk, b = rotated(np.repeat(bj[j][None, :], ncol, axis=0), np.arange(ncol), np.sqrt(g[j]), e0 + j)
            A_blocks.append(blk)
            b_blocks.append(b)
            cones.append(clarabel.SecondOrderConeT(blk[3]))
        rows = np.zeros((K, n))  # sum_j m_kj / budget_k e_j <= 1
        rows[:, e0:e0 + J] = F_weights / g[None, :]
        lin_A.append(rows)
        lin_b.append(np.ones(K))
    if sensing:
        C, Cr, _, const, N2 = sensing_data
        N2 = np.asarray(N2)
        gt = np.maximum(N2.max(axis=0), 1e-300)  # the same scaling for t_j
        for j in range(J):
            cols = np.arange(K) if not psi else np.append(np.arange(K), K + j)
            blk, b = rotated(np.repeat(bj[j][None, :], cols.size, axis=0), cols, np.sqrt(gt[j]), t0_col + j)
            A_blocks.append(blk)
            b_blocks.append(b)
            cones.append(clarabel.SecondOrderConeT(blk[3]))
        # sum_i n_ji t_i - 2 Re(sum_k C_j[k] w_k + Cr_j r_j) <= const_j, with c^T z = (basis^T c)^T a
        rows = np.zeros((J, n))
        rows[:, t0_col:t0_col + J] = N2 / gt[None, :]
        for j in range(J):
            cz = np.asarray(C[j]) @ basis  # (K, r): c^T z = (c @ basis) a
            # 2 Re(c^T a) = 2 (Re c . Re a - Im c . Im a)
            rows[j, :d * K] -= 2.0 * np.hstack([cz.real, -cz.imag]).ravel()
            if psi:
                cr = np.asarray(Cr[j]) @ basis
                rows[j, d * (K + j):d * (K + j + 1)] -= 2.0 * np.concatenate([cr.real, -cr.imag])
        lin_A.append(rows)
        lin_b.append(np.asarray(const, dtype=float))
    if lin_A:
        A_blocks.insert(0, _dense_rows(np.vstack(lin_A)))
        b_blocks.insert(0, np.concatenate(lin_b))
        cones.insert(0, clarabel.NonnegativeConeT(sum(a.shape[0] for a in lin_A)))
    A = _stack_csc(A_blocks, n)
    b = np.concatenate(b_blocks)
    t0 = time.perf_counter()
    try:
        sol = clarabel.DefaultSolver(P, q, A, b, cones, _settings()).solve()
    except Exception as exc:  # noqa: BLE001 -- a solver failure is a status, recorded by the caller
        return None, None, f"solver_error: {exc}"[:80], None, time.perf_counter() - t0
    t = float(sol.solve_time)
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        return None, None, status, None, t
    x = np.asarray(sol.x)[:nz].reshape(ncol, d)
    Z = (x[:, :r_dim] + 1j * x[:, r_dim:]) @ basis.T
    w = Z[:K].copy()
    r = Z[K:].copy() if psi else np.zeros((J, prob.Q), complex)
    value = -float(sol.obj_val)
    return w, r, "optimal" if status == "Solved" else "optimal_inaccurate", value, t
