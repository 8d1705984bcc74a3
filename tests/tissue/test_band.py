"""The compiled banded Cholesky solve (envs.tissue.band) against SciPy's wrappers of the same
BLAS/LAPACK routines: bit-identical to the same dtbsv called in the same order, equal to
round-off to LAPACK's dpbtrs (whose order is the LAPACK build's)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import lapack

from envs.tissue.band import DTBSV, band_cholesky_solve
from envs.tissue.solver import SPDSolver


def _solver(n: int, bw: int) -> SPDSolver:
    """An SPD band matrix (n, n) of half bandwidth bw, factored by SPDSolver (banded kind)."""
    rng = np.random.default_rng(n + bw)
    A = sp.diags([rng.uniform(-1.0, 1.0, n - d) for d in range(1, bw + 1)],
                 list(range(1, bw + 1)), shape=(n, n))
    K = (A + A.T + sp.eye(n) * (2.0 * bw + 1.0)).tocsr()
    lu = SPDSolver(K)
    assert lu.kind == "banded" and lu._cu is not None
    return lu


@pytest.mark.parametrize("n, bw", [(250, 20), (135, 10), (883, 30), (40, 1)])
def test_band_solve_is_scipy_dtbsv_bit_for_bit(n, bw):
    lu = _solver(n, bw)
    b = np.random.default_rng(1).standard_normal(lu.n)
    # the solver's two sweeps (lower, then the upper copy): the same dtbsv of the same library
    # in the same order, so bit-identical on any machine
    np.testing.assert_array_equal(band_cholesky_solve(DTBSV, lu._c, lu._cu, b), lu._sweeps(b))
    # LAPACK dpbtrs (lower, transposed) is reference LAPACK's two dtbsv calls in OpenBLAS, but
    # another LAPACK (Accelerate, MKL) may sweep in its own order: equal to round-off, each
    # entry a sum of <= bw + 1 terms per sweep with a factor of condition ~3, so a few
    # (bw + 1) eps of the solution's size (a wrong sweep errs by O(1))
    dpbtrs = lapack.dpbtrs(lu._c, b, lower=1)[0]
    np.testing.assert_allclose(band_cholesky_solve(DTBSV, lu._c, lu._c, b), dpbtrs, rtol=0,
                               atol=8 * (bw + 1) * np.finfo(float).eps * np.abs(dpbtrs).max())
    # and it solves: K x = b to round-off (the factor's condition number is ~3 here)
    x = band_cholesky_solve(DTBSV, lu._c, lu._cu, b)
    assert np.abs(lu.solve(b) - x).max() <= 1e-12 * np.abs(x).max()


def test_band_solve_rejects_c_ordered_factors():
    lu = _solver(60, 4)
    b = np.ones(lu.n)
    with pytest.raises(ValueError, match="Fortran-contiguous"):
        band_cholesky_solve(DTBSV, np.ascontiguousarray(lu._c), lu._cu, b)
