"""One BLAS thread inside every slot optimisation: beams that do not depend on the number of cores.

A multi-threaded BLAS (OpenBLAS splits a large enough product across threads) sums in
another order than one thread, and the iterative methods amplify the last-bit
differences.  With two threads instead of one, SLSQP's beam polish
(:mod:`aisac_teach.beamforming.polish`) ended without a gain at a printed-model echo slot
where one thread found 35.35 nats (``tests/test_blas.py``), so the same call gave other
beams on a machine with other cores, or in a process where a rate map had limited BLAS
before (the cause of a test that failed in the full suite only).  Rate-map cells always
ran with one thread (:func:`aisac_teach.reproduce.cells.one_blas_thread`); now every call
of :func:`aisac_teach.optimize_beamforming`, :func:`aisac_teach.baseline_beamforming`,
:func:`~aisac_teach.beamforming.fast.solve_fast` and
:func:`~aisac_teach.beamforming.polish.beam_polish` does.  The slot problems are small
(Q = 12 antennas): a second thread mostly spins (with it, echo slots took 1.5-2.3 times the CPU
time of one thread, side by side under load).
"""

from __future__ import annotations

import contextlib
import functools
import sys

__all__ = ["one_blas_thread", "single_blas_thread"]

_CONTROLLERS: dict = {}


def _controller():
    """A ``threadpoolctl`` controller of every BLAS loaded so far (None without threadpoolctl).

    Made once (reading the loaded libraries takes ~25 ms) after scipy.linalg is loaded, and
    again once cvxpy has loaded its solvers' BLAS.
    """
    key = "cvxpy" in sys.modules
    if key not in _CONTROLLERS:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # then results may differ in the last bits between machines
            _CONTROLLERS[key] = None
        else:
            import scipy.linalg  # noqa: F401  -- load scipy's BLAS before reading the libraries

            _CONTROLLERS[key] = ThreadpoolController()
    return _CONTROLLERS[key]


@contextlib.contextmanager
def one_blas_thread():
    """Within the block every BLAS loaded by numpy, scipy (and cvxpy) runs one thread; restored after."""
    ctl = _controller()
    if ctl is None:
        yield
        return
    with ctl.limit(limits=1, user_api="blas"):
        yield


def single_blas_thread(fn):
    """Decorator: ``fn`` runs inside :func:`one_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
