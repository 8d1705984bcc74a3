"""The compiled banded Cholesky solve (envs.tissue.band) against SciPy's wrappers of the same
BLAS/LAPACK routines: bit-identical, since it calls the same dtbsv in the same order."""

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
    # the solver's two sweeps (lower, then the upper copy) and LAPACK dpbtrs (lower, transposed)
    np.testing.assert_array_equal(band_cholesky_solve(DTBSV, lu._c, lu._cu, b), lu._sweeps(b))
    np.testing.assert_array_equal(band_cholesky_solve(DTBSV, lu._c, lu._c, b),
                                  lapack.dpbtrs(lu._c, b, lower=1)[0])
    # and it solves: K x = b to round-off (the factor's condition number is ~3 here)
    x = band_cholesky_solve(DTBSV, lu._c, lu._cu, b)
    assert np.abs(lu.solve(b) - x).max() <= 1e-12 * np.abs(x).max()


def test_band_solve_rejects_c_ordered_factors():
    lu = _solver(60, 4)
    b = np.ones(lu.n)
    with pytest.raises(ValueError, match="Fortran-contiguous"):
        band_cholesky_solve(DTBSV, np.ascontiguousarray(lu._c), lu._cu, b)
