"""Factorization of the constant algorithmic stiffness (symmetric positive definite).

The narrowest of the natural, the reverse Cuthill-McKee and any caller-supplied orderings (the
model passes a sweep of the mesh along its longer side, :func:`sweep_order`: on the graded
tensor-product meshes a band of ~2 x nodes per grid line across the sweep, about half the RCM
band, whose level sets run diagonally) makes the matrix banded, and LAPACK's banded Cholesky
(dpbtrf) and two BLAS banded triangular sweeps (dtbsv) then solve in ~n * bandwidth operations
with almost no call overhead: on the default mesh ~3x faster per solve than SuperLU. Both sweeps
are column-oriented (axpy): the backward one runs on a copy of the factor's transpose in upper
band storage, because LAPACK's dpbtrs does it with dot products on the lower factor, about twice
as slow as the forward sweep at bandwidths ~40. A factor over 2.5 MB is kept once and solved by
dpbtrs (two copies no longer stay in cache). Matrices that are not narrow-banded (a free
generalized-plane-strain e0 couples every DOF) fall back to SuperLU.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import blas, lapack
from scipy.sparse.csgraph import reverse_cuthill_mckee

from envs.tissue.kernels import band_solve_many

__all__ = ["SPDSolver", "sweep_order"]


_TWO_COPY_BYTES = 5 << 19  # largest factor (bytes) kept twice, in lower and in upper storage
# from this many right-hand sides at once, one compiled pass over the factor for all of them
# (kernels.band_solve_many) beats a dtbsv pair per column (2.4x at 90 columns, even at 8)
_MANY_RHS = 8


def _bandwidth(K: sp.coo_matrix) -> int:
    return int(np.max(np.abs(K.row - K.col))) if K.nnz else 0


def sweep_order(points: np.ndarray) -> np.ndarray:
    """Permutation (n,) of the rows of ``points`` (n, 2) sorting them along the longer extent of
    the point cloud, ties (points on one grid line across it) by the other coordinate: the
    elimination order of a sweep across the mesh."""
    points = np.asarray(points, dtype=float)
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    ext = points.max(axis=0) - points.min(axis=0)
    slow = 0 if ext[0] >= ext[1] else 1
    return np.lexsort((points[:, 1 - slow], points[:, slow])).astype(np.int64)


def _upper_band(c: np.ndarray) -> np.ndarray:
    """L^T in upper band storage (w, n), Fortran order, U[w - 1 - d, j] = c[d, j - d], from L in
    lower band storage c (w, n), c[d, j] = L[j + d, j] (the layouts of LAPACK/BLAS banded
    routines with lower = 0 / 1)."""
    w, n = c.shape
    u = np.zeros((w, n), order="F")
    for d in range(w):
        u[w - 1 - d, d:] = c[d, :n - d]
    return u


class SPDSolver:
    """Factor an SPD sparse matrix once; ``solve(b)`` for b of shape (n,) or (n, k).

    ``orders`` : candidate elimination orders (permutations of range(n)) tried besides the natural
    and the RCM order; the one with the narrowest band is factored (ties: natural, RCM, then the
    candidates in turn).

    ``order`` (n,) is the elimination order of the factor: ``solve_ordered(b[order])`` returns
    ``solve(b)[order]`` without the two permutation copies (the hot path builds b in this order).

    Raises ValueError when the matrix is not positive definite (too few supports: a rigid-body
    mode is left free).
    """

    def __init__(self, K: sp.spmatrix, orders: tuple[np.ndarray, ...] = ()):
        K = sp.csr_matrix(K)
        n = K.shape[0]
        self.n = n
        self.kind = "empty"
        self.order = np.arange(n, dtype=np.int64)
        if n == 0:
            return
        coo = K.tocoo()
        perm, pos, bw = None, np.arange(n, dtype=np.int64), _bandwidth(coo)
        for cand in (reverse_cuthill_mckee(K, symmetric_mode=True), *orders):
            cand = np.asarray(cand, dtype=np.int64)
            pos_c = np.empty(n, dtype=np.int64)  # row -> position in the candidate order
            pos_c[cand] = np.arange(n)
            bw_c = int(np.max(np.abs(pos_c[coo.row] - pos_c[coo.col]))) if coo.nnz else 0
            if bw_c < bw:
                perm, pos, bw = cand, pos_c, bw_c
        if bw <= max(64, n // 6):
            ab = np.zeros((bw + 1, n))
            if K.has_canonical_format:
                # one entry per (row, col): place the lower triangle in band storage straight
                # from the positions in the order (no permuted copy of K, no add.at; ~2 ms of a
                # 5 ms factorization at 2888 DOFs), the same matrix as below
                pr, pc = pos[coo.row], pos[coo.col]
                low = pr >= pc
                ab[(pr - pc)[low], pc[low]] = coo.data[low]
            else:
                Kp = coo if perm is None else K[perm][:, perm].tocoo()
                low = Kp.row >= Kp.col
                np.add.at(ab, ((Kp.row - Kp.col)[low], Kp.col[low]), Kp.data[low])
            c, info = lapack.dpbtrf(ab, lower=1)
            if info != 0:
                raise ValueError("stiffness matrix is not positive definite: the supports leave "
                                 "a rigid-body mode free (check dirichlet / sides)")
            self.kind = "banded"
            self._c = c  # (bw+1, n) L in lower band storage: c[d, j] = L[j + d, j]
            # L^T in upper band storage, for the axpy-oriented backward sweep (when both copies
            # of the factor stay in cache; larger factors are swept by dpbtrs from one copy)
            self._cu = _upper_band(c) if c.nbytes <= _TWO_COPY_BYTES else None
            self._perm = perm
            if perm is not None:
                self.order = perm
                self._iperm = pos
            self.bandwidth = bw
        else:
            self.kind = "splu"
            try:
                self._lu = spla.splu(K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                     options=dict(SymmetricMode=True))
            except RuntimeError as err:
                raise ValueError(f"stiffness matrix is singular ({err}): the supports leave a "
                                 "rigid-body mode free") from None
            self.bandwidth = bw

    def _sweeps(self, b: np.ndarray, start: int = 0) -> np.ndarray:
        """x (n,) with L L^T x = b for b (n,) in the elimination order whose entries before
        ``start`` are zero (the forward sweep starts there, unless the factor is large and
        swept by dpbtrs)."""
        if self._cu is None:
            return lapack.dpbtrs(self._c, b, lower=1)[0]
        bw = self.bandwidth
        if start == 0:  # (the per-step solves: no zero head to skip, no copy into one)
            x = blas.dtbsv(bw, self._c, b, lower=1)
        else:
            x = np.zeros(self.n)
            x[start:] = blas.dtbsv(bw, self._c[:, start:], b[start:], lower=1)
        return blas.dtbsv(bw, self._cu, x, lower=0, overwrite_x=1)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with K x = b, b (n,) or (n, k) (from ``_MANY_RHS`` columns on, one compiled pass for
        all of them; below, a dtbsv pair per column whose forward sweep starts at its first
        nonzero: compliance columns of unit loads skip the part of the order before the load)."""
        if self.kind == "empty":
            return np.zeros_like(b)
        if self.kind == "splu":
            return self._lu.solve(b)
        bp = b if self._perm is None else b[self._perm]
        if bp.ndim == 1:
            x = self._sweeps(bp)
        elif bp.shape[1] >= _MANY_RHS:
            x = band_solve_many(self._c, np.ascontiguousarray(bp, dtype=float))
        elif self._cu is None:
            x = lapack.dpbtrs(self._c, bp, lower=1)[0]
        else:
            bp = np.asfortranarray(bp)  # contiguous columns
            x = np.zeros(bp.shape, order="F")
            for col in range(bp.shape[1]):
                nz = np.flatnonzero(bp[:, col])
                if nz.size:
                    x[:, col] = self._sweeps(bp[:, col], int(nz[0]))
        return x if self._perm is None else x[self._iperm]

    def solve_ordered(self, b: np.ndarray) -> np.ndarray:
        """Solve with b (n,) and the result in the elimination order ``order``."""
        if self.kind == "empty":
            return np.zeros_like(b)
        if self.kind == "splu":
            return self._lu.solve(b)
        return self._sweeps(b)
