"""Exact constraints on the node pairs of the cut plane, condensed like contact.

The cuttable mesh is built already split along the cut plane (:func:`envs.tissue.mesh.split_cut_line`),
and its stiffness K(dt) is factored once in that split state. While a pair (L, R) is still
joined, linear constraints B u = 0 hold it together: u_z and u_x of the two copies are tied
(u_L - u_R = 0), and u_y of each copy is held on the plane (u_y = 0: the uncut plane is the
symmetry plane of the scene, and pinning it keeps the node under a sharp edge from sliding off
the edge's apex, an unstable equilibrium of node-to-surface contact). With the compliance
W = K^-1 restricted to the nodes involved, the multipliers lam (N/m) solve

    S lam = -(B u),   S = B W B^T,

and the constraint forces on the nodes are B^T lam. A constraint costs no refactorization, and
releasing a pair (the cut advancing by one node) only drops its rows from this small dense
system. The forces on the pair are what the virtual crack closure technique needs
(docs/cutting.md). Vectors are node-major over the nodes [L_1..L_m, R_1..R_m] with components
(y, z, x), as in the contact solve.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

__all__ = ["pair_constraints", "constraint_blocks", "constraint_factor", "constraint_multipliers"]


def pair_constraints(n_pairs: int, has_ap: bool) -> NDArray[np.float64]:
    """(k, 6 n_pairs) constraint matrix B of ``n_pairs`` joined pairs: per pair u_y(L) = 0,
    u_y(R) = 0, u_z(L) - u_z(R) = 0 and, with the antiplane block, u_x(L) - u_x(R) = 0."""
    rows_per = 4 if has_ap else 3
    B = np.zeros((rows_per * n_pairs, 6 * n_pairs))
    for p in range(n_pairs):
        lo, ro, r = 3 * p, 3 * (n_pairs + p), rows_per * p
        B[r, lo] = 1.0
        B[r + 1, ro] = 1.0
        B[r + 2, lo + 1], B[r + 2, ro + 1] = 1.0, -1.0
        if has_ap:
            B[r + 3, lo + 2], B[r + 3, ro + 2] = 1.0, -1.0
    return B


def constraint_blocks(Wb: NDArray[np.float64], m_c: int, B: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """From the node-major compliance ``Wb`` of the nodes [C (m_c), L, R], the constraint gaps
    caused by unit forces on C, D = B W_{LR,C} (k, 3 m_c), and S = B W_{LR,LR} B^T (k, k)."""
    c = 3 * m_c
    BW = B @ Wb[c:]
    return BW[:, :c], BW[:, c:] @ B.T


def constraint_factor(S: NDArray[np.float64]):
    """Cholesky factor of the (symmetric positive definite) constraint system S."""
    return sla.cho_factor(S, lower=True, check_finite=False)


def constraint_multipliers(factor, gap: NDArray[np.float64]) -> NDArray[np.float64]:
    """lam = -S^-1 gap: the multipliers (N/m) that close the constraint gaps ``gap`` (k, ...)."""
    return -sla.cho_solve(factor, gap, check_finite=False)
