"""Exact releasable constraints on the cut plane, condensed like contact.

A cuttable scene is symmetric about its cut plane, and only the half y <= y_cut is meshed
(:func:`envs.tissue.mesh.half_mesh`). Its stiffness K(dt) is factored once with the plane free,
as if cut all the way; while a plane node is still uncut, a linear constraint B u = 0 holds it
on the plane (u_y = 0, the symmetry condition; it also keeps the node under a sharp edge from
sliding off the edge's apex, an unstable equilibrium of node-to-surface contact). With the
compliance W = K^-1 restricted to the nodes involved, the multipliers lam (N/m) solve

    S lam = -(B u),   S = B W B^T,

and the constraint forces on the nodes are B^T lam. A constraint costs no refactorization, and
releasing a node (the cut advancing by one row) only drops its row from this small dense
system. The pin force is what the virtual crack closure technique needs (docs/cutting.md).
Vectors are node-major with components (y, z, x), as in the contact solve.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

__all__ = ["plane_pins", "constraint_blocks", "constraint_factor", "constraint_multipliers"]


def plane_pins(n_nodes: int) -> NDArray[np.float64]:
    """(n, 3 n) constraint matrix B holding ``n_nodes`` nodes at u_y = 0."""
    B = np.zeros((n_nodes, 3 * n_nodes))
    B[np.arange(n_nodes), 3 * np.arange(n_nodes)] = 1.0
    return B


def constraint_blocks(Wb: NDArray[np.float64], m_c: int, B: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """From the node-major compliance ``Wb`` of the nodes [C (m_c), P (constrained)], the
    constraint gaps caused by unit forces on C, D = B W_{P,C} (k, 3 m_c), and
    S = B W_{P,P} B^T (k, k)."""
    c = 3 * m_c
    BW = B @ Wb[c:]
    return BW[:, :c], BW[:, c:] @ B.T


def constraint_factor(S: NDArray[np.float64]):
    """Cholesky factor of the (symmetric positive definite) constraint system S."""
    return sla.cho_factor(S, lower=True, check_finite=False)


def constraint_multipliers(factor, gap: NDArray[np.float64]) -> NDArray[np.float64]:
    """lam = -S^-1 gap: the multipliers (N/m) that close the constraint gaps ``gap`` (k, ...)."""
    return -sla.cho_solve(factor, gap, check_finite=False)
