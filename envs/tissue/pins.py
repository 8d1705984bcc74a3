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

from envs.numba_cache import kernel

__all__ = ["pin_system_inverse"]


@kernel
def pin_system_inverse(W_ip: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """S^-1 (k, k) of the pins holding the nodes in ``slots`` (k,) at u_y = 0: S = B W B^T is
    the y-y block of the cached in-plane compliance W_ip (2s, 2s) at those slots (SPD).
    One compiled call: ~3-10 us for 8-20 pins, against ~30-45 us through scipy's Cholesky."""
    k = slots.shape[0]
    S = np.empty((k, k))
    for p in range(k):
        for q in range(k):
            S[p, q] = W_ip[2 * slots[p], 2 * slots[q]]
    return np.linalg.inv(S)
