"""The surrogate W/R step of the fast optimiser handed to Clarabel directly, in a compact real form.

The same SOCP as :class:`aisac_teach.beamforming.socp.WStepSOCP` with ``mode="surrogate"``
(maximise the quadratic-transform surrogate of P5 under (12b), (12d), the echo QoS
(12c) and the linearised sensing QoS (12a)), written out by hand instead of through
cvxpy.  cvxpy splits every complex entry into its own 3-dimensional cone (775
variables, 1679 rows and 270 cones for K = 6, Q = 12, J = 3); here

* the variable is ``x = [Re z_c; Im z_c]`` for every column ``z_c`` of ``[w, r]``
  (2 Q (K + psi J) reals), so ``h^H z`` is two real rows;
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

That is about half the nonzeros, a tenth of the cones, and 3-5x less time per step (measured: 7-26 ms against 22-90 ms
through cvxpy, tests/test_socp_direct.py cases).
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


def _real_rows(h):
    """Rows giving ``Re(h^H z)`` and ``Im(h^H z)`` of a complex Q-vector z from ``[Re z; Im z]``."""
    hr, hi = h.real, h.imag
    return np.concatenate([hr, hi]), np.concatenate([-hi, hr])


def _rotated(y_rows, t_col, n):
    """Rows of the cone ``||(2 y, t - 1)|| <= t + 1`` (i.e. ``t >= ||y||^2``) for y = y_rows @ x."""
    m = y_rows.shape[0]
    A = np.zeros((m + 2, n))
    b = np.zeros(m + 2)
    A[0, t_col], b[0] = -1.0, 1.0  # s0 = t + 1
    A[1, t_col], b[1] = -1.0, -1.0  # s1 = t - 1
    A[2:] = -2.0 * y_rows
    return A, b


def _stack_csc(blocks, n):
    """The rows of ``blocks`` (dense arrays or triplets ``(rows, cols, values, number of rows)``) as one CSC matrix.

    The same matrix as ``csc_matrix(vstack(dense blocks))`` (sorted indices, no stored zeros), built
    from each block's nonzeros: the dense stack of every cone's rows was a third of a step's set-up.
    """
    rows, cols, vals, r0 = [], [], [], 0
    for blk in blocks:
        if isinstance(blk, tuple):
            i, j, v, m = blk
        else:
            i, j = np.nonzero(blk)
            v, m = blk[i, j], blk.shape[0]
        rows.append(i + r0), cols.append(j), vals.append(v)
        r0 += m
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, n))
    A.eliminate_zeros()
    A.sort_indices()
    return A


def solve_surrogate_step(prob, beta, Phi, F_weights=None, sensing_data=None):
    """One surrogate W (and R) step; returns ``(w (K, Q), r (J, Q), status, value, solve_time_s)``.

    ``F_weights`` (K, J): ``m_kj / budget_k`` of the echo QoS (None: no echo constraint);
    ``sensing_data``: ``(C, Cr, N, const, N2)`` of the linearised (12a) (``steps._sensing_data``), ``N2[j]`` the
    weights ``n_ji`` (J,) (None: no sensing constraint).  ``w`` is None when the solver
    found no solution (``status`` says why).
    """
    import clarabel

    K, Q, J, psi = prob.K, prob.Q, prob.J, prob.psi
    ncol = K + (J if psi else 0)
    nz = 2 * Q * ncol
    echo, sensing = F_weights is not None, sensing_data is not None
    n_e = J if echo else 0
    n_t = J if sensing else 0
    ny = nz  # y_c = L^H z_c with Phi = L L^H: the quadratic lives in equality rows, not in P
    n = nz + ny + n_e + n_t
    col = lambda c: slice(2 * Q * c, 2 * Q * (c + 1))  # noqa: E731
    ycol = lambda c: slice(nz + 2 * Q * c, nz + 2 * Q * (c + 1))  # noqa: E731
    e_col = lambda j: nz + ny + j  # noqa: E731
    t_col = lambda j: nz + ny + n_e + j  # noqa: E731

    # objective: min ||y||^2 + q^T x = -(2 Re sum_k beta_k^H w_k - sum_c z_c^H Phi z_c); writing the
    # quadratic through y (as cvxpy does) keeps the large echo-pricing eigenvalues of Phi (up to
    # ~1e10 under the printed alpha) out of P, where they stall the interior-point method
    P = sp.diags(np.concatenate([np.zeros(nz), 2.0 * np.ones(ny), np.zeros(n_e + n_t)]), format="csc")
    q = np.zeros(n)
    for k in range(K):
        q[col(k)] = -2.0 * np.concatenate([beta[k].real, beta[k].imag])
    ev, U = np.linalg.eigh(0.5 * (Phi + Phi.conj().T))
    LH = (U * np.sqrt(ev.clip(min=0))[None, :]).conj().T
    LHr = np.block([[LH.real, -LH.imag], [LH.imag, LH.real]])
    # y_c - L^H z_c = 0 for every column: the same -LHr block on the diagonal blocks of z, I on y's
    # (as triplets (rows, cols, values, number of rows): scipy's block constructors cost more than the rest)
    i_blk, j_blk = (ix.ravel() for ix in np.indices((2 * Q, 2 * Q)))
    offs = np.repeat(2 * Q * np.arange(ncol), i_blk.size)
    Aeq = (np.concatenate([offs + np.tile(i_blk, ncol), np.arange(ny)]),
           np.concatenate([offs + np.tile(j_blk, ncol), nz + np.arange(ny)]),
           np.concatenate([np.tile(-LHr.ravel(), ncol), np.ones(ny)]), ny)

    A_blocks, b_blocks, cones = [Aeq], [np.zeros(ny)], [clarabel.ZeroConeT(ny)]
    gam = np.sqrt(prob.gamma_dl)
    # (12b): ||sqrt(gamma) [hd_k^H w_i (i != k), hd_k^H r_j, 1]|| <= Re(hd_k^H w_k)
    for k in range(K):
        re, im = _real_rows(prob.hd[k])
        others = [c for c in range(ncol) if c != k]
        A = np.zeros((2 + 2 * len(others), n))
        b = np.zeros(A.shape[0])
        A[0, col(k)] = -re
        for i, c in enumerate(others):
            A[1 + 2 * i, col(c)] = -gam * re
            A[2 + 2 * i, col(c)] = -gam * im
        b[-1] = gam
        A_blocks.append(A)
        b_blocks.append(b)
        cones.append(clarabel.SecondOrderConeT(A.shape[0]))
    # (12d): ||z|| <= 1
    A = (1 + np.arange(nz), np.arange(nz), -np.ones(nz), 1 + nz)
    b = np.zeros(1 + nz)
    b[0] = 1.0
    A_blocks.append(A)
    b_blocks.append(b)
    cones.append(clarabel.SecondOrderConeT(1 + nz))
    lin_A, lin_b = [], []
    if echo or sensing:
        rows_b = [_real_rows(prob.b[j]) for j in range(J)]
    if echo:
        # e_j is stored scaled by the largest weight of its column, g_j = max_k m_kj / budget_k, so
        # the linear rows have coefficients <= 1 and the cones carry sqrt(g_j) (as cvxpy's form
        # does): under the printed alpha the weights reach 1e10, and unscaled rows stall Clarabel
        g = np.maximum(F_weights.max(axis=0), 1e-300)
        for j in range(J):
            re, im = rows_b[j]
            Y = np.zeros((2 * ncol, n))
            for c in range(ncol):
                Y[2 * c, col(c)], Y[2 * c + 1, col(c)] = re, im
            A, b = _rotated(np.sqrt(g[j]) * Y, e_col(j), n)
            A_blocks.append(A)
            b_blocks.append(b)
            cones.append(clarabel.SecondOrderConeT(A.shape[0]))
        for k in range(K):  # sum_j m_kj / budget_k e_j <= 1
            row = np.zeros(n)
            row[nz + ny:nz + ny + J] = F_weights[k] / g
            lin_A.append(row)
            lin_b.append(1.0)
    if sensing:
        C, Cr, _, const, N2 = sensing_data
        N2 = np.asarray(N2)
        gt = np.maximum(N2.max(axis=0), 1e-300)  # the same scaling for t_j
        for j in range(J):
            re, im = rows_b[j]
            cols = list(range(K)) + ([K + j] if psi else [])
            Y = np.zeros((2 * len(cols), n))
            for i, c in enumerate(cols):
                Y[2 * i, col(c)], Y[2 * i + 1, col(c)] = re, im
            A, b = _rotated(np.sqrt(gt[j]) * Y, t_col(j), n)
            A_blocks.append(A)
            b_blocks.append(b)
            cones.append(clarabel.SecondOrderConeT(A.shape[0]))
        for j in range(J):  # sum_i n_ji t_i - 2 Re(sum_k C_j[k] w_k + Cr_j r_j) <= const_j
            row = np.zeros(n)
            row[nz + ny + n_e:nz + ny + n_e + J] = N2[j] / gt
            for k in range(K):
                # 2 Re(c^T z) with c = C_j[k] (no conjugate, as in socp.WStepSOCP): rows of Re(conj(c)^H z)
                re, _ = _real_rows(np.conj(C[j][k]))
                row[col(k)] -= 2.0 * re
            if psi:
                re, _ = _real_rows(np.conj(Cr[j]))
                row[col(K + j)] -= 2.0 * re
            lin_A.append(row)
            lin_b.append(const[j])
    if lin_A:
        A_blocks.insert(1, np.array(lin_A))
        b_blocks.insert(1, np.array(lin_b))
        cones.insert(1, clarabel.NonnegativeConeT(len(lin_A)))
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
    x = np.asarray(sol.x)
    Z = np.array([x[col(c)][:Q] + 1j * x[col(c)][Q:] for c in range(ncol)])
    w = Z[:K].copy()
    r = Z[K:].copy() if psi else np.zeros((J, Q), complex)
    value = -float(sol.obj_val)
    return w, r, "optimal" if status == "Solved" else "optimal_inaccurate", value, t
