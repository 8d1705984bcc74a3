"""Rigid blade cross-sections in the (y, z) plane and their signed distance (pure functions).

Local blade frame: origin at the pose point, which is the lowest point of the blade (the edge of a
wedge, the middle of a punch's flat bottom); z points down (into the material), so the blade
occupies z <= 0 above the origin and extends upwards (to z = -1 m, i.e. effectively infinitely).

Each shape is a convex "core" polygon offset (Minkowski sum) by a disc of radius r:
  * wedge: included angle 2 alpha, edge radius r, thickness t. The core is a sharp wedge with apex
    at (0, -r), faces at +-alpha from the vertical, and vertical flanks at half-width t/2 - r;
    its r-offset has the rounded edge of radius r tangent to both faces and the lowest point at
    the origin.
  * punch: flat bottom of width b with corner radius r_c (0 = sharp); core = rectangle of
    half-width b/2 - r_c with its bottom at z = -r_c.
The signed distance of a point is negative inside the blade; the normal is the outward unit
normal of the blade at the closest surface point (for a contact node of a sharp blade, given
where it entered: the normal of the face it entered through, :func:`signed_distance`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from envs.tissue.kernels import ENTRY_TIE

__all__ = ["blade_core", "half_blade_core", "signed_distance", "entry_face", "outline"]

_TOP = -1.0  # m, top of the (semi-infinite) blade in its local frame


def blade_core(kind: str, angle_deg: float, edge_radius: float, thickness: float, width: float,
               corner_radius: float) -> tuple[NDArray[np.float64], float]:
    """Core polygon vertices (M, 2) in the local frame (counter-clockwise in (y, z)) and the
    offset radius r (m)."""
    if kind == "wedge":
        r = edge_radius
        alpha = np.deg2rad(0.5 * angle_deg)
        wc = 0.5 * thickness - r
        z1 = -r - wc / np.tan(alpha)
        verts = np.array([[0.0, -r], [wc, z1], [wc, _TOP], [-wc, _TOP], [-wc, z1]])
    elif kind == "punch":
        r = corner_radius
        wc = 0.5 * width - r
        verts = np.array([[wc, -r], [wc, _TOP], [-wc, _TOP], [-wc, -r]])
    else:
        raise ValueError(f"blade kind must be 'wedge' or 'punch', got {kind!r}")
    # orientation: make counter-clockwise (positive signed area) in (y, z)
    y, z = verts[:, 0], verts[:, 1]
    if np.sum(y * np.roll(z, -1) - np.roll(y, -1) * z) < 0.0:
        verts = verts[::-1].copy()
    return verts, float(r)


def half_blade_core(verts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Core polygon of the obstacle a symmetric half model (the tissue half y <= 0 of the blade
    frame) meets: the blade's half y <= 0 joined to everything at y >= 0 above the edge,
    z <= -r (extended to y = +1 m).

    Why: in the half model a released cut-plane node starts exactly on the symmetry plane, at
    the blade's apex, where the full blade's two flanks are equally near. Against the full blade
    round-off decides the side; a node that goes to the +y flank has crossed its own mirror image
    (the other half's face), and such nodes made the face friction, hence the cutting force,
    jump by 2x between runs whose start differed by 0.1 um. The half polygon has only the -y flank
    near the plane, and points right of the plane above the edge lie inside it, so a released node
    is always pushed out through the -y flank. Below the edge (z > 0) the polygon's bottom is the
    line z = 0 (after the r offset), which at y = 0 coincides with the rounded edge's lowest
    point, so an uncut plane node meets the same edge as before.

    ``verts`` (M, 2): a core of :func:`blade_core` (symmetric about y = 0, lowest core point
    (0, -r), the wedge's apex or the punch's flat bottom). Returns the (K, 2) convex core,
    counter-clockwise."""
    v = np.asarray(verts, dtype=float)
    z_low = float(v[:, 1].max())  # the core's lowest point (z down)
    pts = np.vstack([v[v[:, 0] <= 0.0], [[1.0, z_low], [1.0, _TOP]]])
    c = pts.mean(axis=0)
    return pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))].copy()


def signed_distance(p: NDArray[np.float64], verts: NDArray[np.float64], r: float,
                    curvature: bool = False, entry: NDArray[np.float64] | None = None):
    """Signed distance (m) of points ``p`` (n, 2), in the local frame, to the blade, and the outward
    unit normal (n, 2) at the closest point. Negative distance = inside (penetration).

    With ``curvature`` also returns kappa (n,), 1/m: d normal / d p = kappa t t^T (t the unit
    tangent); nonzero where the closest core feature is a vertex (rounded edge or corner).

    ``entry`` (n, 2): where each point was before it entered the blade (a contact node's stick
    anchor, or its previous position relative to the blade). For a sharp blade (r = 0) a point
    whose entry point lies on a face (:func:`entry_face`: the face it entered through, the
    entry point's projection within the face's ends) then meets that face's half-plane: its
    distance is the face's line distance wherever that is <= 0 (inside the blade, or beyond the
    face's end past a corner), its normal the face's, its curvature 0; elsewhere the distance to
    the blade as without ``entry``. Why: at a sharp corner the nearest face of a point just
    inside flips from the entry face to the other face within a penetration's distance of the
    vertex; a flat punch's nodes under its corners (|y| = b/2) entered through the bottom but
    are nearer the flank, whose normal pushed them sideways (they ended at u_z = 0.77 of the
    punch's travel carrying lateral force only: the punch acted one element narrower, its force
    6% low on the pressing mesh). The half-plane, not the face's part inside the blade: such a
    node, held by friction at the corner, moved a round-off past it and out of contact and
    back (its force jumps there), and the contact iteration cycled. A contact node's face is
    fixed by its anchor for the step, so its law is smooth in its position within the step.
    With a rounded blade (r > 0) the offset surface is smooth and a point inside the core has
    penetrated deeper than r: the nearest face stays."""
    a = verts
    b = np.roll(verts, -1, axis=0)
    e = b - a  # (M, 2)
    le = np.linalg.norm(e, axis=1)
    # outward normal of a counter-clockwise polygon in (y, z): (e_z, -e_y) / |e|
    nrm = np.column_stack([e[:, 1], -e[:, 0]]) / le[:, None]
    d = p[:, None, :] - a[None, :, :]  # (n, M, 2)
    line = np.einsum("nmk,mk->nm", d, nrm)  # signed distance to each edge line
    t = np.clip(np.einsum("nmk,mk->nm", d, e) / (le * le), 0.0, 1.0)
    closest = a[None] + t[..., None] * e[None]
    diff = p[:, None, :] - closest
    dist = np.linalg.norm(diff, axis=2)
    k = np.argmin(dist, axis=1)
    idx = np.arange(p.shape[0])
    dmin = dist[idx, k]
    inside = np.all(line <= 0.0, axis=1)
    kin = np.argmax(line, axis=1)
    sd = np.where(inside, line[idx, kin], dmin)
    with np.errstate(invalid="ignore", divide="ignore"):
        n_out = diff[idx, k] / dmin[:, None]
    n_out = np.where(inside[:, None] | (dmin[:, None] < 1e-300), nrm[kin], n_out)
    held = np.zeros(p.shape[0], dtype=bool)
    if entry is not None and r == 0.0:
        ka = entry_face(entry, verts, nrm)
        on = ka >= 0
        la = line[idx, np.maximum(ka, 0)]
        held = on & (la <= 0.0)
        sd = np.where(held, la, sd)
        n_out = np.where(held[:, None], nrm[np.maximum(ka, 0)], n_out)
    if not curvature:
        return sd - r, n_out
    tk = t[idx, k]
    at_vertex = (~inside) & (~held) & ((tk <= 0.0) | (tk >= 1.0))
    kappa = np.where(at_vertex, 1.0 / np.maximum(dmin, 1e-9), 0.0)
    return sd - r, n_out, kappa


def entry_face(entry: NDArray[np.float64], verts: NDArray[np.float64],
               nrm: NDArray[np.float64]) -> NDArray[np.int64]:
    """(n,) index of the face of the polygon ``verts`` (edge normals ``nrm`` (M, 2)) through which
    a point entered it from ``entry`` (n, 2), or -1 where ``entry`` lies beyond that face's ends.
    The face is the one whose line ``entry`` lies farthest outside of (at a point outside, the
    face it faces; in a vertex's region the face whose normal is nearer the direction from the
    vertex; at a point inside, the nearest face). Where two faces tie to ``ENTRY_TIE`` (``entry``
    at their vertex: a node under a punch's corner that touches it at the start), the face
    facing deeper into the material (the larger normal z component: a blade meets the tissue
    moving down), so that the node at the end of a flat bottom belongs to the bottom, not to the
    flank; ``entry``'s projection may pass a face's end by ENTRY_TIE too. Semantics of the
    compiled ``kernels._entry_face``."""
    line_e = np.einsum("nmk,mk->nm", entry[:, None, :] - verts[None, :, :], nrm)
    near = line_e >= line_e.max(axis=1, keepdims=True) - ENTRY_TIE
    ka = np.argmax(np.where(near, nrm[None, :, 1], -np.inf), axis=1)
    e = np.roll(verts, -1, axis=0) - verts
    le = np.linalg.norm(e, axis=1)
    along = np.einsum("nk,nk->n", entry - verts[ka], e[ka]) / le[ka]
    return np.where((along >= -ENTRY_TIE) & (along <= le[ka] + ENTRY_TIE), ka, -1)


def outline(verts: NDArray[np.float64], r: float, n_arc: int = 12, top: float = -0.02
            ) -> NDArray[np.float64]:
    """(K, 2) closed outline of the blade in the local frame (for plotting), clipped at z = top."""
    pts = []
    m = verts.shape[0]
    for i in range(m):
        a, b, c = verts[i - 1], verts[i], verts[(i + 1) % m]
        e0 = b - a
        e1 = c - b
        n0 = np.array([e0[1], -e0[0]]) / np.linalg.norm(e0)
        n1 = np.array([e1[1], -e1[0]]) / np.linalg.norm(e1)
        a0, a1 = np.arctan2(n0[1], n0[0]), np.arctan2(n1[1], n1[0])
        if a1 < a0:
            a1 += 2 * np.pi
        for ang in np.linspace(a0, a1, n_arc if r > 0 else 1):
            pts.append(b + r * np.array([np.cos(ang), np.sin(ang)]))
    out = np.array(pts)
    out[:, 1] = np.maximum(out[:, 1], top)
    return np.vstack([out, out[:1]])
