"""Validated configuration of the tissue FE core (frozen dataclasses, SI units).

Every non-physical or inconsistent value raises ``ValueError`` naming the field and the allowed
range (negative sizes, a blade wider than the body, Poisson ratios out of range, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analytics.materials import DEFAULT_TISSUE, PronyMaterial

__all__ = ["BladeConfig", "FractureConfig", "TissueConfig", "PRESSING_GRADING", "PRESSING_H_CUT",
           "pressing_config", "ROWS_MIN"]

#: element rows a cut must cross at least (the bound h_cut * depth_ratio <= tissue_thickness /
#: ROWS_MIN of a cuttable TissueConfig): cut depth, bone approach and the crack front's energy
#: release rate resolved
ROWS_MIN = 8


def _pos(name: str, v: float, allow_zero: bool = False) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {v!r}") from None
    if not np.isfinite(x) or (x < 0.0 if allow_zero else x <= 0.0):
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ValueError(f"{name} must lie in {rng}, got {v!r}")
    return x


def _choice(name: str, v: str, options: tuple[str, ...]) -> str:
    if v not in options:
        raise ValueError(f"{name} must be one of {options!r}, got {v!r}")
    return v


@dataclass(frozen=True)
class BladeConfig:
    """Rigid blade cross-section (see :mod:`envs.tissue.blade`).

    kind : "wedge" or "punch". angle_deg : wedge included angle, degrees, in (0, 180).
    edge_radius : wedge edge radius (sharpness), m, >= 0, < thickness / 2.
    thickness : wedge body thickness, m. width : punch flat-bottom width, m.
    corner_radius : punch corner radius, m, >= 0, < width / 2. mu : Coulomb coefficient, >= 0.
    """

    kind: str = "wedge"
    angle_deg: float = 30.0
    edge_radius: float = 25e-6
    thickness: float = 1.0e-3
    width: float = 2.0e-3
    corner_radius: float = 0.0
    mu: float = 0.3

    def __post_init__(self) -> None:
        _choice("blade.kind", self.kind, ("wedge", "punch"))
        a = float(self.angle_deg)
        if not (np.isfinite(a) and 0.0 < a < 180.0):
            raise ValueError(f"blade.angle_deg must lie in (0, 180), got {self.angle_deg!r}")
        _pos("blade.edge_radius", self.edge_radius, allow_zero=True)
        _pos("blade.thickness", self.thickness)
        _pos("blade.width", self.width)
        _pos("blade.corner_radius", self.corner_radius, allow_zero=True)
        _pos("blade.mu", self.mu, allow_zero=True)
        if self.kind == "wedge" and not self.edge_radius < 0.5 * self.thickness:
            raise ValueError("blade.edge_radius must be < blade.thickness / 2")
        if self.kind == "punch" and not self.corner_radius < 0.5 * self.width:
            raise ValueError("blade.corner_radius must be < blade.width / 2")

    @property
    def lateral_size(self) -> float:
        """Largest width of the cross-section, m."""
        return self.thickness if self.kind == "wedge" else self.width


@dataclass(frozen=True)
class FractureConfig:
    """Cutting by node release on a zero-thickness cut plane under the blade (docs/cutting.md).

    tau_c : critical Tresca (maximum shear) stress (sigma_max - sigma_min)/2 that initiates the
        cut at the surface, Pa, > 0 (default 25 kPa: cross-fibre raw muscle).
    G_c : fracture energy per unit crack area, J/m^2, > 0 (default 500: meat, mid-range). The
        blade edge pays it where it separates the tissue (the edge process zone); a crack-front
        node pair ahead of the edge is also released when its energy release rate
        G_I + G_II + G_III (virtual crack closure) reaches G_c.
    slicing_law : "atkins" (default): the edge's cutting force follows its relative velocity
        (press and slice, Atkins, Xu and Jeronimidis 2004): G_c/(1+xi^2) against pressing and
        xi G_c/(1+xi^2) against slicing at slice-push ratio xi = v_x/v_z; "none": G_c against
        pressing whatever the slicing (slicing then acts through friction only).
    process_zone_length : edge travel into fresh tissue over which the cutting force builds up
        to its steady value, m, > 0 (default 50 um, twice the default edge radius).
    """

    tau_c: float = 25e3
    G_c: float = 500.0
    slicing_law: str = "atkins"
    process_zone_length: float = 50e-6

    def __post_init__(self) -> None:
        _pos("fracture.tau_c", self.tau_c)
        _pos("fracture.G_c", self.G_c)
        _pos("fracture.process_zone_length", self.process_zone_length)
        _choice("fracture.slicing_law", self.slicing_law, ("atkins", "none"))


@dataclass(frozen=True)
class TissueConfig:
    """Geometry, mesh, materials, supports and contact settings of the cross-section model.

    Geometry (m): ``width`` across the blade (y), ``tissue_thickness``, ``bone_thickness``.
    ``foundation`` "bone" meshes the bone (linear elastic ``bone_E`` Pa, ``bone_nu``); "rigid"
    removes the bone mesh: the tissue is bonded to a rigid base at z = tissue_thickness.
    ``sides`` "roller" (u_y = 0) or "fixed" (all components 0); the bottom is always fixed.
    Mesh: ``h_cut`` element size at the cut path y = ``cut_y`` (None = mid-width) within
    ``band_halfwidth``; graded by ``growth`` up to ``h_max`` away from it; tissue rows of size
    ``h_cut * depth_ratio`` at the surface, growing by ``tissue_growth`` with depth (1 = uniform,
    the default: the cut path runs through the whole depth). ``interface_zone`` > 0 (m) grades
    the tissue rows toward the bone instead: rows of ``h_cut`` over the last ``interface_zone``
    above the interface (where the bone approach is resolved), growing by ``growth`` from there
    up to ``h_cut * depth_ratio`` at the surface, capped at ``tissue_thickness / ROWS_MIN``
    (:attr:`surface_depth_ratio`); 0 (default) = uniform rows of ``h_cut * depth_ratio``.
    ``slicing`` False drops u_x (2 DOF per node; v_x must then be 0).
    ``out_of_plane`` "plane_strain" (e_xx = 0) or "generalized" (uniform free e_xx, zero axial
    resultant). ``volumetric`` "bbar" (default) or "full" (locking, for demonstration only).
    Contact: normal penalty k_n = ``penalty_factor`` * M / h (M = P-wave modulus of the contacted
    material, h = local element size), tangential k_t = ``friction_stiffness_ratio`` * k_n;
    Newton tolerance ``contact_tol`` * h_cut (m), at most ``contact_max_iter`` iterations.
    ``length_x`` (m) converts per-unit-length results (N/m, J/m) to N and J.
    ``contact_edge_radius``: the contact geometry of a wedge uses the edge radius
    max(blade.edge_radius, contact_edge_radius * h_cut) (capped at 0.45 x thickness): node-to-
    surface contact cannot resolve a sharper edge, which would otherwise slip between two surface
    nodes and enter the tissue unopposed (0 disables; blade.edge_radius stays the physical value).
    ``substep_travel``: a step whose in-plane blade travel (or an eighth of its slicing travel)
    exceeds ``substep_travel * h_cut`` is split internally into equal substeps (at most ``max_substeps``;
    0 disables), so that contact onset, stick-slip and the energy account stay resolved.
    ``front_split``: a cut's step (or substep) whose edge reaches the cut front's node is split
    at the first quarter of the step past it, so the release follows the edge within a quarter
    step instead of up to a step late (False, the default: releases after each step).
    ``gradual_release``: the cut front's pin (below the surface node) is released gradually
    instead of at once (docs/cutting.md section 6a): when a plane node becomes the front, its
    pin is replaced by the pin's force, scaled down with the edge's depth as the uncut fraction
    of the node's tributary part of the plane (from the middle of the row above it to the middle
    of the row below), and the node is released when the edge has cut through it; the force on
    the blade then does not jump with the element rows (False, the default: at once).
    ``initial_pose`` (y, z) of the blade at reset, m (None = above the cut path, 1 mm clear).
    ``fracture``: a :class:`FractureConfig` makes the tissue cuttable along y = ``cut_y`` (the
    mesh gets a tied zero-thickness cut plane there); None (default) = no cutting, no cut plane.
    Cutting needs tissue rows without ``tissue_growth`` (= 1; an ``interface_zone`` may grade
    them), the cut plane at mid-width (the scene is symmetric about it and only one half is
    meshed) and h_cut * surface_depth_ratio <= tissue_thickness / 8.
    """

    width: float = 15e-3
    tissue_thickness: float = 5e-3
    bone_thickness: float = 5e-3
    foundation: str = "bone"
    sides: str = "roller"
    material: PronyMaterial = field(default_factory=lambda: DEFAULT_TISSUE)
    bone_E: float = 15e9
    bone_nu: float = 0.3
    h_cut: float = 0.25e-3
    band_halfwidth: float = 1.0e-3
    h_max: float = 1.5e-3
    growth: float = 1.3
    depth_ratio: float = 1.0
    tissue_growth: float = 1.0
    interface_zone: float = 0.0
    cut_y: float | None = None
    slicing: bool = True
    out_of_plane: str = "plane_strain"
    volumetric: str = "bbar"
    blade: BladeConfig | None = field(default_factory=BladeConfig)
    penalty_factor: float = 100.0
    friction_stiffness_ratio: float = 0.1
    contact_tol: float = 1e-8
    contact_max_iter: int = 100
    length_x: float = 15e-3
    contact_edge_radius: float = 1.0
    substep_travel: float = 0.5
    max_substeps: int = 200
    front_split: bool = False
    gradual_release: bool = False
    initial_pose: tuple[float, float] | None = None
    fracture: FractureConfig | None = None

    def __post_init__(self) -> None:
        for name in ("width", "tissue_thickness", "h_cut", "band_halfwidth", "h_max",
                     "depth_ratio", "penalty_factor", "contact_tol", "length_x"):
            _pos(name, getattr(self, name))
        _pos("bone_thickness", self.bone_thickness, allow_zero=True)
        _pos("interface_zone", self.interface_zone, allow_zero=True)
        _pos("friction_stiffness_ratio", self.friction_stiffness_ratio)
        _pos("substep_travel", self.substep_travel, allow_zero=True)
        _pos("contact_edge_radius", self.contact_edge_radius, allow_zero=True)
        if int(self.max_substeps) < 1:
            raise ValueError("max_substeps must be >= 1")
        _choice("foundation", self.foundation, ("bone", "rigid"))
        _choice("sides", self.sides, ("roller", "fixed"))
        _choice("out_of_plane", self.out_of_plane, ("plane_strain", "generalized"))
        _choice("volumetric", self.volumetric, ("bbar", "full"))
        if not isinstance(self.material, PronyMaterial):
            raise ValueError("material must be an analytics.materials.PronyMaterial")
        if self.foundation == "bone":
            _pos("bone_thickness", self.bone_thickness)
            _pos("bone_E", self.bone_E)
            nu = float(self.bone_nu)
            if not (np.isfinite(nu) and -1.0 < nu < 0.5):
                raise ValueError(f"bone_nu must lie in (-1, 0.5), got {self.bone_nu!r}")
        for name in ("growth", "tissue_growth"):
            g = float(getattr(self, name))
            if not (np.isfinite(g) and 1.0 <= g <= 3.0):
                raise ValueError(f"{name} must lie in [1, 3], got {getattr(self, name)!r}")
        if self.h_cut > min(self.width, self.tissue_thickness):
            raise ValueError("h_cut must not exceed the body width or the tissue thickness")
        if self.h_max < self.h_cut:
            raise ValueError("h_max must be >= h_cut")
        if self.cut_y is not None:
            c = float(self.cut_y)
            if not (np.isfinite(c) and 0.0 < c < self.width):
                raise ValueError(f"cut_y must lie in (0, width), got {self.cut_y!r}")
        if int(self.contact_max_iter) < 1:
            raise ValueError("contact_max_iter must be >= 1")
        if self.blade is not None:
            if not isinstance(self.blade, BladeConfig):
                raise ValueError("blade must be a BladeConfig or None")
            if self.blade.lateral_size >= self.width:
                raise ValueError(
                    f"the blade ({self.blade.lateral_size!r} m across) must be narrower than the "
                    f"body (width {self.width!r} m)")
        if self.initial_pose is not None:
            p = np.asarray(self.initial_pose, dtype=float)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise ValueError("initial_pose must be two finite numbers (y, z)")
        if self.fracture is not None:
            if not isinstance(self.fracture, FractureConfig):
                raise ValueError("fracture must be a FractureConfig or None")
            if self.blade is None:
                raise ValueError("fracture needs a blade")
            if self.tissue_growth != 1.0:
                raise ValueError("fracture needs uniform tissue rows along the cut path "
                                 f"(tissue_growth = 1), got tissue_growth={self.tissue_growth!r}")
            bound = self.tissue_thickness / ROWS_MIN
            if self.h_cut * self.surface_depth_ratio > bound * (1.0 + 1e-9):
                raise ValueError(
                    f"h_cut * depth_ratio = {self.h_cut * self.surface_depth_ratio!r} m is too "
                    "coarse for "
                    f"cutting: it must be <= tissue_thickness / {ROWS_MIN} = {bound!r} m (the cut "
                    f"must cross at least {ROWS_MIN} element rows for the cut depth, the bone "
                    "approach and the crack-front energy release rate to be resolved)")
            if self.cut_y is not None and abs(self.cut_y - 0.5 * self.width) > 1e-9 * self.width:
                raise ValueError("fracture needs the cut plane at mid-width (cut_y None or "
                                 "width / 2): the cut model meshes one symmetric half")

    @property
    def y_cut(self) -> float:
        """The cut path position, m."""
        return 0.5 * self.width if self.cut_y is None else float(self.cut_y)

    @property
    def surface_depth_ratio(self) -> float:
        """Depth of the surface tissue rows over h_cut: ``depth_ratio``, or with an
        ``interface_zone`` at most tissue_thickness / (ROWS_MIN h_cut) (and at least 1)."""
        if self.interface_zone > 0.0:
            return max(1.0, min(self.depth_ratio,
                                self.tissue_thickness / (ROWS_MIN * self.h_cut)))
        return self.depth_ratio

    @property
    def has_bone(self) -> bool:
        return self.foundation == "bone"

    @property
    def depth(self) -> float:
        """Total meshed depth, m."""
        return self.tissue_thickness + (self.bone_thickness if self.has_bone else 0.0)


# The pressing/sliding mesh (no cutting): tissue rows grown x1.25 with depth from h_cut at the
# surface and a fine band +-1.2 mm (a 2 mm punch plus 4 elements of 0.05 mm each side).
PRESSING_GRADING = dict(tissue_growth=1.25, band_halfwidth=1.2e-3)
# The coarsest such mesh that holds a sharp 0.5 mm punch's force within 1.5 % of its converged
# value (+1.3 %, first order in h; docs/fe_core.md section 4), m. (The press-slide benchmark's
# 2 mm punch is within 2 % of the finest graded mesh from h_cut = 0.2 mm on: section 8.)
PRESSING_H_CUT = 0.05e-3


def pressing_config(**overrides) -> TissueConfig:
    """The default mesh for pressing and sliding without cutting: ``TissueConfig`` with
    ``h_cut = PRESSING_H_CUT`` (0.05 mm) and the ``PRESSING_GRADING`` (rows graded x1.25 with
    depth, fine band +-1.2 mm); ``overrides`` are further TissueConfig fields (blade, material,
    h_cut, ...). The band must cover the contact zone: widen ``band_halfwidth`` for a blade wider
    than 2 mm or a lateral travel.

    Not the default of ``TissueConfig`` itself: cutting needs uniform rows along the whole cut
    path (elements eroded row after row at the cut resolution), which is the uniform 0.25 mm
    default mesh; graded rows coarsen below the surface, where a cut would run. The wedge pressed
    into uncut tissue has no mesh-converged force on any of these meshes (a near point load whose
    FE compliance grows logarithmically under refinement, with its contact edge blunted to h_cut),
    so the 2 % floor is met and stated for the punch (docs/fe_core.md section 8)."""
    kw = dict(h_cut=PRESSING_H_CUT, **PRESSING_GRADING)
    kw.update(overrides)
    return TissueConfig(**kw)
