"""Node-to-rigid-blade frictional contact, solved on the condensed (compliance) system.

The tissue is linear for a fixed dt, so the displacement of the contact candidate nodes is
u_c = u_free + W f, with W the (dense, small) compliance of those nodes and f the contact forces
on them. Contact is a penalty law per node (normal pressure stiffness k_n times the node's
tributary length) with a regularized Coulomb law (tangential spring k_t to a stick anchor that
slides when |f_T| > mu f_N; backward-Euler return mapping), acting in the (y, z) plane and along x.
The nonlinear system R(u) = u - u_free - W f(u) = 0 is solved by Newton's method with the
consistent (frozen-normal) tangent and a backtracking line search; non-convergence raises
:class:`ContactConvergenceError` with the state it reached.

Per node the unknowns are ordered (y, z, x). Forces are per unit length along x (N/m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from envs.tissue.blade import signed_distance
from envs.tissue.kernels import contact_solve, edge_normals

__all__ = ["ContactConvergenceError", "ContactSolution", "solve_contact", "nodal_forces"]


class ContactConvergenceError(RuntimeError):
    """The contact iteration did not converge; ``state`` holds the last iterate (dict of arrays:
    u, f, gap, residual, iterations)."""

    def __init__(self, message: str, state: dict):
        super().__init__(message)
        self.state = state


class ContactJumpError(ContactConvergenceError):
    """The contact iteration converged, but to a solution in which a node that stays in contact
    moved far more than the blade (a jump to another solution branch)."""


def not_converged(max_iter: int, tol: float, u, f, gap, rn: float,
                  it: int) -> ContactConvergenceError:
    """The error of a contact iteration that did not converge, with its last iterate."""
    return ContactConvergenceError(
        f"contact iteration did not converge in {max_iter} iterations (residual {rn:.3e} m, "
        f"tolerance {tol:.3e} m)",
        {"u": u, "f": f, "gap": gap, "residual": rn, "iterations": int(it)},
    )


@dataclass
class ContactSolution:
    """Converged contact state of the m candidate nodes.

    u : (m, 3) displacements (y, z, x), m. f : (m, 3) forces on the tissue nodes, N/m.
    gap : (m,) signed distance to the blade, m (negative = penetration). active : (m,) bool.
    normal : (m, 2) blade outward normals. anchors : (m, 3) new stick anchors, blade frame.
    slip : (m,) bool, nodes that slid this step. friction_work : (m,) backward-Euler dissipation
    mu f_N^{n+1} x slide, J/m. slide : (m,) slide length, m. ft : (m,) |f_T|, N/m.
    penalty_energy : (m,) energy in the normal and tangential penalty springs, J/m.
    iterations : Newton iterations used. jinv : the last inverse iteration matrix (reuse).
    """

    u: NDArray[np.float64]
    f: NDArray[np.float64]
    gap: NDArray[np.float64]
    active: NDArray[np.bool_]
    normal: NDArray[np.float64]
    anchors: NDArray[np.float64]
    slip: NDArray[np.bool_]
    friction_work: NDArray[np.float64]
    penalty_energy: NDArray[np.float64]
    iterations: int
    jinv: NDArray[np.float64] | None = None
    slide: NDArray[np.float64] | None = None
    ft: NDArray[np.float64] | None = None


def nodal_forces(X, u, blade_pos, verts, r, anchors, kn, kt, mu, want_jac=True):
    """Penalty contact forces (m, 3) on the nodes and their Jacobian (m, 3, 3) d f / d u.

    X : (m, 2) reference (y, z). u : (m, 3). blade_pos : (3,) blade (y, z, x) position.
    anchors : (m, 3) stick anchors relative to the blade (their (y, z) are also the nodes' entry
    points: a sharp blade's face, ``signed_distance(..., entry=)``). kn, kt : (m,) N/m^2 (already
    times the tributary length). Returns (f, jac, gap, normal, s_T, pn, slip).
    """
    m = X.shape[0]
    p2 = X + u[:, :2]
    gap, n2, kappa = signed_distance(p2 - blade_pos[:2], verts, r, curvature=True,
                                     entry=anchors[:, :2])
    act = gap < 0.0
    pn = np.where(act, -kn * gap, 0.0)
    n3 = np.zeros((m, 3))
    n3[:, :2] = n2
    f = pn[:, None] * n3
    P = np.column_stack([p2, u[:, 2]])
    s = P - (blade_pos[None, :] + anchors)
    sdn = np.sum(s * n3, axis=1)
    s_T = s - sdn[:, None] * n3
    sn = np.linalg.norm(s_T, axis=1)
    trial = kt * sn
    slip = act & (trial > mu * pn)
    stick = act & ~slip
    fT = np.zeros((m, 3))
    fT[stick] = -kt[stick, None] * s_T[stick]
    with np.errstate(invalid="ignore", divide="ignore"):
        shat = np.where(sn[:, None] > 0.0, s_T / sn[:, None], 0.0)
    fT[slip] = -(mu * pn[slip])[:, None] * shat[slip]
    f = f + fT
    jac = None
    if want_jac:
        jac = np.zeros((m, 3, 3))
        if np.any(act):
            nn = n3[:, :, None] * n3[:, None, :]
            t3 = np.zeros((m, 3))
            t3[:, 0], t3[:, 1] = -n2[:, 1], n2[:, 0]
            Dn = kappa[:, None, None] * (t3[:, :, None] * t3[:, None, :])  # d n / d p
            I3 = np.eye(3)[None]
            Dns = np.einsum("nij,nj->ni", Dn, s)
            dsT = I3 - nn - n3[:, :, None] * Dns[:, None, :] - sdn[:, None, None] * Dn
            jac[act] = -kn[act, None, None] * nn[act] + pn[act, None, None] * Dn[act]
            jac[stick] -= kt[stick, None, None] * dsT[stick]
            if np.any(slip):
                sh = shat[slip]
                ss = sh[:, :, None] * sh[:, None, :]
                inv = 1.0 / np.maximum(sn[slip], 1e-300)
                jac[slip] += mu * kn[slip, None, None] * (sh[:, :, None] * n3[slip][:, None, :])
                jac[slip] -= (mu * pn[slip] * inv)[:, None, None] * np.einsum(
                    "nij,njk->nik", I3 - ss, dsT[slip])
    return f, jac, gap, n2, s_T, pn, slip


def solve_contact(X: NDArray[np.float64], u_free: NDArray[np.float64], W: NDArray[np.float64],
                  blade_pos: NDArray[np.float64], verts: NDArray[np.float64], r: float,
                  anchors: NDArray[np.float64], kn: NDArray[np.float64], kt: NDArray[np.float64],
                  mu: float, tol: float, max_iter: int,
                  u_start: NDArray[np.float64] | None = None,
                  normals: NDArray[np.float64] | None = None,
                  jinv: NDArray[np.float64] | None = None) -> ContactSolution:
    """Solve the condensed contact problem for m candidate nodes.

    X : (m, 2) reference coordinates (y, z), m. u_free : (m, 3) displacement without contact, m.
    W : (3m, 3m) compliance, m per (N/m), node-major order (y, z, x). blade_pos : (3,) (y, z, x), m.
    anchors : (m, 3) stick anchors relative to the blade (the node's previous position relative to
    the previous blade for a node not in contact before). kn, kt : (m,) N/m^2. mu >= 0.
    tol : convergence tolerance on the displacement correction and residual, m.
    u_start : (m, 3) initial iterate (e.g. u_free + W f_previous, a warm start), default u_free.
    normals : (M, 2) edge normals of ``verts`` (computed when None).
    jinv : (3m, 3m) inverse iteration matrix of a previous solve on the same nodes (chord start);
        the one last built is returned in ``ContactSolution.jinv``.
    If the (warm-started) iteration does not converge in ``max_iter`` it is restarted cold from
    u_free (2 x max_iter), then by penalty continuation (k x 1e-4 ... 1, each from the previous
    solution); :class:`ContactConvergenceError` is raised if that fails too.
    """
    m = X.shape[0]
    NR = edge_normals(verts) if normals is None else normals
    u0 = u_free if u_start is None else u_start
    have = jinv is not None and jinv.shape == (3 * m, 3 * m)
    jinv_in = jinv if have else np.zeros((0, 0))
    (u, f, gap, n2, s_T, pn, slip, it, rn, ok, jinv_out, new_anchor, slide, ft_mag, pen, active,
     friction_work, _) = contact_solve(X, u_free, u0, u_start is not None, W, blade_pos, verts, NR,
                                    float(r), anchors, kn, kt, float(mu), float(tol),
                                    int(max_iter), jinv_in, have)
    if not ok:
        raise not_converged(max_iter, tol, u, f, gap, rn, it)
    return ContactSolution(u=u, f=f, gap=gap, active=active, normal=n2, anchors=new_anchor,
                           slip=slip, friction_work=friction_work, penalty_energy=pen,
                           iterations=int(it), jinv=jinv_out, slide=slide, ft=ft_mag)
