"""Graded quadrilateral meshes of the tissue-on-bone cross-section (pure functions on arrays).

Coordinates are (y, z) in metres: y across the blade (0 <= y <= width), z pointing down into the
material from the tissue surface at z = 0 (tissue 0 <= z <= h_t, bone h_t <= z <= h_t + h_b).
Elements are bilinear quadrilaterals with nodes ordered counter-clockwise in the (y, z) plane
(positive Jacobian with y as the first and z as the second coordinate).

The mesh is a tensor product of two graded axes: in y a uniform band of size ``h_cut`` around the
cut path ``y = cut_y``, growing geometrically (ratio ``growth``, capped at ``h_max``) towards the
sides; in z uniform ``h_cut`` (times ``depth_ratio``) through the tissue (the cut path runs through
the whole tissue depth), or graded toward the bone interface (``interface_zone``: rows of
``h_cut`` over that depth above the bone, coarser toward the surface), and growing from the
interface down through the bone. It is
deterministic: the same arguments always give the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Mesh",
    "TISSUE",
    "BONE",
    "graded_sizes",
    "band_axis",
    "layered_axis",
    "structured_mesh",
    "boundary_edges",
    "node_tributary_length",
    "kerf_elements",
    "half_mesh",
]

TISSUE = 0
BONE = 1


@dataclass(frozen=True, eq=False)
class Mesh:
    """A 2D quadrilateral mesh.

    Attributes
    ----------
    nodes : (N, 2) float, reference coordinates (y, z), m.
    elements : (E, 4) int, node indices counter-clockwise in (y, z).
    layer : (E,) int8, ``TISSUE`` (0) or ``BONE`` (1).
    ys, zs : the grid lines of a structured mesh (empty for a general mesh), m.
    """

    nodes: NDArray[np.float64]
    elements: NDArray[np.int64]
    layer: NDArray[np.int8]
    ys: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    zs: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        nodes = np.ascontiguousarray(self.nodes, dtype=float)
        elems = np.ascontiguousarray(self.elements, dtype=np.int64)
        layer = np.ascontiguousarray(self.layer, dtype=np.int8)
        if nodes.ndim != 2 or nodes.shape[1] != 2:
            raise ValueError(f"nodes must have shape (N, 2), got {nodes.shape}")
        if not np.all(np.isfinite(nodes)):
            raise ValueError("nodes must be finite")
        if elems.ndim != 2 or elems.shape[1] != 4:
            raise ValueError(f"elements must have shape (E, 4), got {elems.shape}")
        if elems.size and (elems.min() < 0 or elems.max() >= nodes.shape[0]):
            raise ValueError("elements refer to nodes that do not exist")
        if layer.shape != (elems.shape[0],):
            raise ValueError(f"layer must have shape ({elems.shape[0]},), got {layer.shape}")
        if not np.all((layer == TISSUE) | (layer == BONE)):
            raise ValueError("layer entries must be 0 (tissue) or 1 (bone)")
        for name, arr in (("nodes", nodes), ("elements", elems), ("layer", layer)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.elements.shape[0])

    def element_size(self) -> NDArray[np.float64]:
        """(E,) square root of each element's area, m."""
        x = self.nodes[self.elements]
        y, z = x[..., 0], x[..., 1]
        area = 0.5 * np.abs(
            np.sum(y * np.roll(z, -1, axis=1) - np.roll(y, -1, axis=1) * z, axis=1)
        )
        return np.sqrt(area)


def graded_sizes(length: float, h_start: float, h_max: float, growth: float) -> NDArray[np.float64]:
    """Element sizes (m) filling ``length`` starting at ``h_start`` and growing by ``growth``.

    Sizes are h_start * growth**k capped at h_max, as many as needed to reach ``length``; the
    sequence is then scaled down uniformly (factor in (1/2, 1]) to sum to ``length`` exactly, so no
    size exceeds h_max. Returns an empty array for ``length == 0``.
    """
    if length <= 0.0:
        return np.zeros(0)
    sizes: list[float] = []
    h = h_start
    total = 0.0
    while total < length * (1.0 - 1e-12) or not sizes:
        sizes.append(h)
        total += h
        h = min(h * growth, h_max)
    arr = np.asarray(sizes)
    return arr * (length / arr.sum())


def band_axis(x0: float, x1: float, centre: float, half_band: float, h: float, h_max: float,
              growth: float) -> NDArray[np.float64]:
    """Grid coordinates on [x0, x1] (m): uniform size ~h on the band |x - centre| <= half_band,
    geometrically graded (ratio ``growth``, capped at ``h_max``) outside it. ``centre`` is always
    a grid line (each half of the band holds a whole number of elements), so a cut path there
    runs along element edges."""
    b0 = max(x0, centre - half_band)
    b1 = min(x1, centre + half_band)
    n0 = max(1, int(np.ceil((centre - b0) / h - 1e-9)))
    n1 = max(1, int(np.ceil((b1 - centre) / h - 1e-9)))
    band = np.concatenate([np.linspace(b0, centre, n0 + 1), np.linspace(centre, b1, n1 + 1)[1:]])
    left = graded_sizes(b0 - x0, h, h_max, growth)
    right = graded_sizes(x1 - b1, h, h_max, growth)
    left_pts = b0 - np.cumsum(left)[::-1]
    right_pts = b1 + np.cumsum(right)
    pts = np.concatenate([left_pts, band, right_pts])
    pts[0], pts[-1] = x0, x1
    return pts


def layered_axis(tissue: float, bone: float, h: float, h_max: float, growth: float,
                 depth_ratio: float = 1.0, tissue_growth: float = 1.0,
                 interface_zone: float = 0.0) -> tuple[NDArray[np.float64], int]:
    """Depth grid (m) through the tissue (size ~h*depth_ratio at the surface, growing by
    ``tissue_growth`` with depth, 1 = uniform) and the bone (graded from the interface down).
    ``interface_zone`` > 0 (with uniform ``tissue_growth`` 1) grades the tissue toward the
    bone instead: uniform rows of ~h over the last ``interface_zone`` above the interface, and
    above that rows growing by ``growth`` toward the surface up to h*depth_ratio (a zone within
    h/2 of the whole thickness takes it all). Returns (zs, n_tissue_rows)."""
    if interface_zone > 0.0 and tissue_growth == 1.0:
        zone = tissue if tissue - interface_zone < 0.5 * h else interface_zone
        n_f = max(1, int(np.ceil(zone / h - 1e-9)))
        sizes = np.full(n_f, zone / n_f)
        if zone < tissue:  # rows above the zone, from its top up to the surface
            up = graded_sizes(tissue - zone, min(h * growth, h * depth_ratio),
                              max(h, h * depth_ratio), growth)
            sizes = np.concatenate([up[::-1], sizes])
        zt = np.concatenate([[0.0], np.cumsum(sizes)])
        zt[-1] = tissue
        n_t = zt.size - 1
    elif tissue_growth == 1.0:
        n_t = max(1, int(np.ceil(tissue / (h * depth_ratio) - 1e-9)))
        zt = np.linspace(0.0, tissue, n_t + 1)
    else:
        zt = np.concatenate([[0.0], np.cumsum(graded_sizes(tissue, h * depth_ratio, h_max,
                                                          tissue_growth))])
        zt[-1] = tissue
        n_t = zt.size - 1
    h_last = zt[-1] - zt[-2]
    zb = tissue + np.cumsum(graded_sizes(bone, h_last, h_max, growth))
    zs = np.concatenate([zt, zb])
    if bone > 0.0:
        zs[-1] = tissue + bone
    return zs, n_t


def structured_mesh(ys: NDArray[np.float64], zs: NDArray[np.float64], n_tissue_rows: int) -> Mesh:
    """Tensor-product mesh on grid lines ``ys`` x ``zs``; element rows below ``n_tissue_rows``
    (counted from z = 0) are bone. Node index = j * len(ys) + i (i along y, j along z)."""
    ys = np.asarray(ys, dtype=float)
    zs = np.asarray(zs, dtype=float)
    ny, nz = ys.size, zs.size
    Y, Z = np.meshgrid(ys, zs)  # (nz, ny)
    nodes = np.column_stack([Y.ravel(), Z.ravel()])
    i = np.arange(ny - 1)
    j = np.arange(nz - 1)
    I, J = np.meshgrid(i, j)  # (nz-1, ny-1)
    n00 = (J * ny + I).ravel()
    elements = np.column_stack([n00, n00 + 1, n00 + 1 + ny, n00 + ny])
    layer = np.where(J.ravel() < n_tissue_rows, TISSUE, BONE).astype(np.int8)
    return Mesh(nodes=nodes, elements=elements, layer=layer, ys=ys, zs=zs)


def boundary_edges(elements: NDArray[np.int64], active: NDArray[np.bool_] | None = None
                   ) -> NDArray[np.int64]:
    """(B, 2) node pairs of the edges that belong to exactly one active element."""
    el = elements if active is None else elements[active]
    if el.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    edges = np.stack([el, np.roll(el, -1, axis=1)], axis=-1).reshape(-1, 2)
    key = np.sort(edges, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return edges[counts[inv.ravel()] == 1]


def node_tributary_length(nodes: NDArray[np.float64], edges: NDArray[np.int64]) -> NDArray[np.float64]:
    """(N,) half the summed length of the given edges meeting at each node, m."""
    lengths = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)
    trib = np.zeros(nodes.shape[0])
    np.add.at(trib, edges[:, 0], 0.5 * lengths)
    np.add.at(trib, edges[:, 1], 0.5 * lengths)
    return trib


def kerf_elements(mesh: Mesh, y_centre: float, half_width: float, depth: float = np.inf
                  ) -> NDArray[np.bool_]:
    """(E,) mask of the tissue elements of a pre-cut slot (kerf) below the surface.

    Elements whose centroid lies within ``half_width`` (m) of ``y_centre`` (m) and above
    ``depth`` (m, measured down from the tissue surface z = 0). Bone elements are never included.
    Removing them with ``TissueModel.set_active(~mask)`` stands in for a finished cut.
    """
    centroid = mesh.nodes[mesh.elements].mean(axis=1)
    return ((np.abs(centroid[:, 0] - y_centre) < half_width) & (centroid[:, 1] < depth)
            & (mesh.layer == TISSUE))


def half_mesh(mesh: Mesh, y_plane: float) -> tuple[Mesh, NDArray[np.int64]]:
    """The part y <= ``y_plane`` of a structured mesh whose grid line ``y_plane`` is a symmetry
    plane (the model of a cut along that plane under a centred blade). Returns (half mesh, the
    nodes on the plane (nz,) from the surface down)."""
    if mesh.zs.size == 0:
        raise ValueError("half_mesh needs a structured mesh (with grid lines ys, zs)")
    i = np.flatnonzero(np.isclose(mesh.ys, y_plane, rtol=0.0, atol=1e-12 + 1e-9 * np.ptp(mesh.ys)))
    if i.size != 1 or i[0] in (0, mesh.ys.size - 1):
        raise ValueError(f"the cut plane y = {y_plane!r} m must be an interior grid line of the mesh")
    ys = mesh.ys[:i[0] + 1]
    half = structured_mesh(ys, mesh.zs, int(np.sum(mesh.layer[::mesh.ys.size - 1] == TISSUE)))
    plane = np.arange(mesh.zs.size, dtype=np.int64) * ys.size + i[0]
    return half, plane
