"""Banded Cholesky solves from compiled code: BLAS ``dtbsv`` called inside numba kernels.

:class:`envs.tissue.solver.SPDSolver` solves L L^T x = b with two BLAS banded triangular sweeps
(``scipy.linalg.blas.dtbsv``). A numba kernel cannot call that Python wrapper, so
:func:`band_cholesky_solve` calls the same BLAS routine through SciPy's Cython BLAS table
(``scipy.linalg.cython_blas``, the library the wrapper calls): the same arithmetic, hence
bit-identical results, without the wrapper's ~2 us per call. The routine's address is passed to
the kernel as an integer and called through a pointer of its Fortran signature (the intrinsic
below), so compiled code holds no absolute address and can be cached on disk.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import get_cython_function_address, intrinsic

from envs.numba_cache import kernel

__all__ = ["DTBSV", "band_cholesky_solve"]

#: address of BLAS dtbsv(uplo, trans, diag, n, k, a, lda, x, incx) in scipy.linalg.cython_blas
DTBSV = get_cython_function_address("scipy.linalg.cython_blas", "dtbsv")


@intrinsic
def _dtbsv(typingctx, fn, upper, transpose, a, x):
    """In place x <- A^-1 x (or A^-T x with ``transpose``) for the triangular band matrix A in
    LAPACK band storage ``a`` (k + 1, n), upper or lower (``upper``); BLAS dtbsv at address
    ``fn``. Non-unit diagonal, unit stride. ``a`` must be Fortran-contiguous (the caller checks:
    numba types an array that is both C- and Fortran-contiguous, e.g. (1, n), as C)."""
    if not (isinstance(fn, types.Integer) and isinstance(upper, types.Boolean)
            and isinstance(transpose, types.Boolean) and isinstance(a, types.Array)
            and a.ndim == 2 and a.layout in ("F", "C") and a.dtype == types.float64
            and isinstance(x, types.Array) and x.ndim == 1 and x.layout == "C"
            and x.dtype == types.float64):
        return None

    def codegen(context, builder, sig, args):
        i8, i32, i64 = ir.IntType(8), ir.IntType(32), ir.IntType(64)
        p8, p32 = i8.as_pointer(), i32.as_pointer()
        pd = ir.DoubleType().as_pointer()
        f, up, tr, a_val, x_val = args
        aa = context.make_array(sig.args[3])(context, builder, a_val)
        xx = context.make_array(sig.args[4])(context, builder, x_val)
        rows, n = cgutils.unpack_tuple(builder, aa.shape, 2)

        def char(flag, yes, no):
            return cgutils.alloca_once_value(builder, builder.select(
                flag, ir.Constant(i8, ord(yes)), ir.Constant(i8, ord(no))))

        def int32(v):
            return cgutils.alloca_once_value(builder, builder.trunc(v, i32))

        uplo, trans = char(up, "U", "L"), char(tr, "T", "N")
        diag = cgutils.alloca_once_value(builder, ir.Constant(i8, ord("N")))
        k = int32(builder.sub(rows, ir.Constant(i64, 1)))
        fnty = ir.FunctionType(ir.VoidType(), [p8, p8, p8, p32, p32, pd, p32, pd, p32])
        fptr = builder.inttoptr(context.cast(builder, f, sig.args[0], types.int64),
                                fnty.as_pointer())
        builder.call(fptr, [uplo, trans, diag, int32(n), k, aa.data, int32(rows), xx.data,
                            cgutils.alloca_once_value(builder, ir.Constant(i32, 1))])
        return context.get_dummy_value()

    return types.void(fn, upper, transpose, a, x), codegen


@kernel
def band_cholesky_solve(dtbsv, c, cu, b):
    """x (n,) with L L^T x = b (n,), L the lower Cholesky factor in band storage ``c``
    (bw + 1, n) (Fortran order, as LAPACK dpbtrf returns it); ``cu`` the same factor's transpose
    in upper band storage (the axpy-oriented backward sweep, see envs.tissue.solver), or ``c``
    itself to sweep backward on c transposed (dpbtrs's order). ``dtbsv``: :data:`DTBSV`. The
    sweeps of :meth:`SPDSolver._sweeps` in the same order (tested bit-identical)."""
    if not (c.flags.f_contiguous and cu.flags.f_contiguous):
        raise ValueError("band factors c and cu must be Fortran-contiguous")
    x = b.copy()
    _dtbsv(dtbsv, False, False, c, x)
    if cu is c:
        _dtbsv(dtbsv, False, True, c, x)
    else:
        _dtbsv(dtbsv, True, False, cu, x)
    return x
