"""The steppable tissue-on-bone FE model: quasi-static implicit solve, Prony viscoelasticity,
rigid-blade frictional contact and energy accounting.

Formulation in one paragraph (details and references in docs/fe_core.md). For a fixed dt the
tissue's algorithmic stiffness is constant (G_alg = G_inf + sum G_i gamma_i), so the system
K(dt) u^{n+1} = f_contact(u^{n+1}) - r_hist^n is linear apart from contact. K(dt) is factored once
per dt (banded Cholesky of the in-plane and antiplane blocks) and reused; contact is condensed onto the
few candidate nodes through their compliance W = K^-1 restricted to them (columns computed once
and cached), so a step costs one pair of triangular solves for the contact-free prediction, a
small dense Newton iteration for contact and one sparse matrix-vector product for the history.

The Taylor-Pister-Goudreau internal variables h_i of every Gauss point are stored in nodal form:
h_i = D_G B q_i with q_i^{n+1} = a_i q_i^n + G_i gamma_i (u^{n+1} - u^n) (vectors of the size of u,
unit Pa m). By linearity this is exactly the Gauss-point recursion, but costs O(DOF) per mode
instead of O(Gauss points x 6), and survives element removal (h_i of a surviving element is still
D_G B q_i). An elastic tissue has no modes and no history work.

Units: SI; forces per unit length along x are N/m, and results in N / J are those times
``config.length_x``. Vectors of the blade force / moment are ordered (x, y, z); nodal
displacements are returned as (N, 3) columns (u_x, u_y, u_z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from time import perf_counter

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from analytics.stress import tresca as _tresca
from envs.tissue.assembly import assemble, dofmap_ap, dofmap_ip
from envs.tissue.blade import blade_core, half_blade_core
from envs.tissue.config import TissueConfig
from envs.tissue.contact import ContactConvergenceError, ContactJumpError, not_converged
from envs.tissue.element import D_G, M_VEC, element_matrices
from envs.tissue.fracture import energy_release_rate, process_zone_update
from envs.tissue.band import DTBSV
from envs.tissue.kernels import edge_normals, history_rhs, max_element_tresca
from envs.tissue.material import ShearProny, elastic_moduli, step_factors
from envs.tissue.mesh import (BONE, TISSUE, Mesh, band_axis, boundary_edges, layered_axis,
                              half_mesh, node_tributary_length, structured_mesh)
from envs.tissue.solver import SPDSolver, sweep_order
from envs.tissue.pins import pin_system_inverse
from envs.tissue.step_kernel import solve_step

__all__ = ["TissueModel", "StepResult", "Energies", "ModelState", "build_mesh",
           "ContactConvergenceError", "XI_MAX"]

XI_MAX = 10.0  # cap of the slice-push ratio in the edge law (F_n = G_c / (1 + xi^2) < 1% G_c)
#: halvings of a step whose contact iteration does not converge before the error is raised:
#: the step's last piece may need 1/256 of a 2.5 ms step where the edge lifts off a released
#: cut-plane node at the symmetry wall (benchmarks/stress_sim_failures.py, withdraw stream)
CONVERGENCE_CUTS = 10


def build_mesh(cfg: TissueConfig) -> Mesh:
    """The graded tensor-product mesh of ``cfg`` (see :mod:`envs.tissue.mesh`)."""
    ys = band_axis(0.0, cfg.width, cfg.y_cut, cfg.band_halfwidth, cfg.h_cut, cfg.h_max, cfg.growth)
    zs, n_t = layered_axis(cfg.tissue_thickness, cfg.bone_thickness if cfg.has_bone else 0.0,
                           cfg.h_cut, cfg.h_max, cfg.growth, cfg.surface_depth_ratio,
                           cfg.tissue_growth, cfg.interface_zone)
    return structured_mesh(ys, zs, n_t)


@dataclass(frozen=True)
class Energies:
    """Cumulative energy account, J (per unit length times ``length_x``).

    external_work : work of the blade (and of prescribed displacements) on the body.
    stored : recoverable energy now (elastic + Maxwell springs + contact penalty springs).
    viscous : dissipated in the Maxwell dashpots. friction : dissipated by Coulomb sliding.
    penalty : the part of ``stored`` held by the contact penalty springs.
    removed : energy carried away by removed (eroded) elements.
    fracture : dissipated by cutting: the energy released at each advance of the cut front
        (node release), measured as the drop of the account over the instantaneous
        re-equilibration that follows it, plus the work of the slicing edge law.
    """

    external_work: float = 0.0
    stored: float = 0.0
    viscous: float = 0.0
    friction: float = 0.0
    penalty: float = 0.0
    removed: float = 0.0
    fracture: float = 0.0

    @property
    def balance_error(self) -> float:
        """external_work - (stored + viscous + friction + fracture + removed), J."""
        return self.external_work - (self.stored + self.viscous + self.friction + self.fracture
                                     + self.removed)


@dataclass(slots=True)
class StepResult:
    """Outcome of one step (a plain record: a frozen dataclass's __init__ costs 4x as much, ~4 us
    a step; treat it as read-only).

    time : s. force : (3,) resultant contact force ON THE BLADE, (F_x slicing, F_y lateral,
    F_z pressing), N; F_z < 0 when the tissue pushes the blade back up. moment : (3,) moment on
    the blade about its pose point (edge), N m. contact_length : length of the contact arc in the
    cross-section, m. tissue_force, bone_force : (3,) parts of ``force`` from tissue and bone
    nodes (bone: also the rigid foundation), N. bone_contact : the blade touches bone.
    n_contact : contact nodes. iterations : contact Newton iterations. energies : account
    after the step (evaluated on first access; until then the result holds references to that
    step's displacement vectors). force_per_length : (3,) N/m.
    cut_depth : depth of the cut front below the original surface, m (0 without cutting).
    remaining_thickness : tissue left between the blade edge and the bone (or rigid base), m
        (tissue_thickness - edge depth; negative once the edge is below the interface).
    released : cut-front node pairs released in this step.
    energy_release_rate : (4,) (G_I, G_II, G_III, G_edge) at the cut front after the step,
        J/m^2: the virtual-crack-closure rates and the edge process zone's rate
        F_n (1 + xi^2) / w (= G_c while the edge cuts).
    friction_force : summed magnitude of the Coulomb (tangential) contact forces on the blade's
        faces, N (the "frictional contact force" of FE codes; not a resultant).
    force_before_release : (3,) ``force`` at the end of the step's motion, before the step's
        node releases (each an instantaneous re-equilibration with the blade held, which drops
        the force at no work); ``force`` itself when nothing was released. The work of a step
        is the trapezoid of the previous step's ``force`` and this one on the blade's travel:
        W = -1/2 (F_prev + F_before_release) . (dx, dy, dz) (docs/cutting.md, "Energy").
    work : work done on the body in this step, J: the blade's (and that of prescribed
        displacements), the increment of ``energies.external_work``. It also covers what the
        step-end forces cannot show: the forces between the substeps of a split step and
        releases inside it.
    """

    time: float
    force: NDArray[np.float64]
    moment: NDArray[np.float64]
    contact_length: float
    tissue_force: NDArray[np.float64]
    bone_force: NDArray[np.float64]
    bone_contact: bool
    n_contact: int
    iterations: int
    force_per_length: NDArray[np.float64]
    cut_depth: float
    remaining_thickness: float
    released: int
    energy_release_rate: NDArray[np.float64]
    friction_force: float
    account: dict = field(repr=False, compare=False)
    force_before_release: NDArray[np.float64] = field(default=None, repr=False)
    work: float = 0.0

    @property
    def energies(self) -> Energies:
        """Energy account after the step (J)."""
        return _energies(self.account)


class _Stored:
    """Stored energy after a step, J, evaluated on first use: its elastic part 1/2 u.K_el u costs
    a sparse product per block that stepping itself does not need.

    parts : the J/m terms in summation order, floats or (K_el, u) pairs (u never changes in place
    once stored); pen : penalty-spring energy, J/m; L : length_x, m."""

    __slots__ = ("parts", "pen", "L", "_value")

    def __init__(self, parts: list, pen: float, L: float):
        self.parts, self.pen, self.L, self._value = parts, pen, L, None

    def value(self) -> float:
        if self._value is None:
            acc = 0.0
            for part in self.parts:
                acc += 0.5 * float(part[1] @ (part[0] @ part[1])) if isinstance(part, tuple) else part
            self._value = (acc + self.pen) * self.L
            self.parts = None
        return self._value


def _energies(account: dict) -> Energies:
    """:class:`Energies` of an account dict whose "stored" may still be a :class:`_Stored`."""
    E = dict(account)
    if isinstance(E["stored"], _Stored):
        E["stored"] = E["stored"].value()
    return Energies(**E)


@dataclass
class ModelState:
    """Full mutable state of a :class:`TissueModel` (copies, the energy account's unevaluated
    stored-energy term shared: it never changes; see snapshot/restore)."""

    arrays: dict
    scalars: dict
    active: NDArray[np.bool_]


class _Block:
    """One decoupled displacement block (in-plane [u_y, u_z, e0] or antiplane [u_x])."""

    def __init__(self, n: int, n_modes: int):
        self.n = n
        self.u = np.zeros(n)
        self.q = np.zeros((n_modes, n))
        self.Kq = np.zeros((n_modes, n))
        self.KGu = np.zeros(n)
        self.uP = np.zeros(n)  # prescribed values (used on constrained DOFs)
        self.f_c = np.zeros(n)  # contact forces of the last step, N/m
        self.reac = np.zeros(n)  # support reactions of the last step, N/m

    def state_keys(self):
        return ("u", "q", "Kq", "KGu", "uP", "f_c", "reac")


class _Factor:
    """Factorization of K(dt) for one dt, with the cached contact compliance columns."""

    def __init__(self, lu_ip, lu_ap, n_ipf, n_apf, n_nodes):
        self.lu_ip = lu_ip
        self.lu_ap = lu_ap
        self.slot = np.full(n_nodes, -1, dtype=np.int64)  # node -> slot index (-1: none)
        self.cols_ip = np.zeros((n_ipf, 0))  # (n_ipfree, 2 * slots)
        self.cols_ap = np.zeros((n_apf, 0))  # (n_apfree, slots)
        self.W_ip = np.zeros((0, 0))
        self.W_ap = np.zeros((0, 0))
        self.nodes = np.zeros(0, dtype=np.int64)
        # (pin version, S^-1 of the pin system, pinned plane indices, their nodes and slots),
        # or (pin version, None) with nothing pinned
        self.pins = None
        self.pins_seen = -1  # pin version the cached products below were made with
        self.W_S = np.zeros((0, 0))  # condensed compliance last gathered, of the nodes W_nodes
        self.W_nodes = np.zeros(0, dtype=np.int64)
        self.Wf_f = np.zeros(0)  # forces of the last contact solve with W_S, and W_S Wf_f
        self.Wf = np.zeros(0)


class TissueModel:
    """Quasi-static FE model of the tissue cross-section under a rigid blade.

    Parameters
    ----------
    config : validated :class:`TissueConfig`.
    mesh : optional explicit mesh (default: :func:`build_mesh` of ``config``).
    dirichlet : optional explicit supports, a dict with keys among "y", "z", "x" mapping to node
        index arrays whose component is constrained (default: bottom fixed, sides from
        ``config.sides``). Constrained values are 0 unless set through ``prescribed`` in
        :meth:`step`.

    Public state (read-only views): :attr:`time`, :attr:`blade_pose`, :meth:`displacements`,
    :meth:`element_stress`, :meth:`tresca`, :attr:`layer`, :attr:`active`.
    """

    def __init__(self, config: TissueConfig, mesh: Mesh | None = None,
                 dirichlet: dict[str, ArrayLike] | None = None):
        if not isinstance(config, TissueConfig):
            raise ValueError("config must be a TissueConfig")
        self.config = config
        self.fracture = config.fracture
        if self.fracture is not None and mesh is not None:
            raise ValueError("a cuttable model (config.fracture) builds its own mesh: mesh must be None")
        self.mesh = build_mesh(config) if mesh is None else mesh
        # A cuttable scene is symmetric about the cut plane y = y_cut (centred blade moving in
        # z and x): only the half y <= y_cut is meshed, and results are doubled (``_sym``). The
        # plane's tissue nodes (surface down to, not including, the interface) are held at
        # u_y = 0 by releasable constraints while uncut; its bone nodes by supports.
        self._sym = 1.0
        self._plane = self._plane_bone = np.zeros(0, dtype=np.int64)
        if self.fracture is not None:
            self.mesh, plane = half_mesh(self.mesh, config.y_cut)
            n_rows = int(np.searchsorted(self.mesh.zs, config.tissue_thickness * (1.0 - 1e-9)))
            self._plane, self._plane_bone = plane[:n_rows], plane[n_rows:]
            self._row_z = self.mesh.zs[:n_rows + 1].copy()
            self._sym = 2.0
        self._L = config.length_x * self._sym  # per-unit-length results -> N, J
        # (y, z, x) body forces -> (x, y, z) forces on the blade of the whole body: the half's
        # F_y (and moments other than M_y) are 0 by symmetry (factors 0, 1, 2: exact in any
        # order of the products)
        self._force_scale_t = (2.0, 0.0, 2.0) if self._sym != 1.0 else (1.0, 1.0, 1.0)
        self._moment_scale_t = (0.0, 2.0, 0.0) if self._sym != 1.0 else (1.0, 1.0, 1.0)
        self._pinned = np.ones(self._plane.size, dtype=bool)
        self._pin_version = 0  # bumped whenever the pinned set or the surface changes
        self._surface_of = None  # active set the cached surface data were made for
        self._plane_elems: dict[int, NDArray[np.int64]] = {}
        if not config.has_bone and np.any(self.mesh.layer == BONE):
            raise ValueError("foundation='rigid' but the mesh has bone elements")
        self.prony = ShearProny.from_material(config.material)
        self.K_bone, self.G_bone = (elastic_moduli(config.bone_E, config.bone_nu)
                                    if config.has_bone else (0.0, 0.0))
        N = self.mesh.n_nodes
        self.n_nodes = N
        self.n_ip = 2 * N + 1
        self.n_ap = N if config.slicing else 0
        self._dm_ip = dofmap_ip(self.mesh.elements, N)
        self._dm_ap = dofmap_ap(self.mesh.elements)
        self._em = element_matrices(self.mesh.nodes[self.mesh.elements], config.volumetric)
        self._h_elem = self.mesh.element_size()
        self._is_bone = self.mesh.layer == BONE
        # supports
        self._bc_ip = np.zeros(self.n_ip, dtype=bool)
        self._bc_ap = np.zeros(self.n_ap, dtype=bool)
        self._set_supports(dirichlet)
        if config.out_of_plane == "plane_strain":
            self._bc_ip[2 * N] = True
        # blade geometry
        if config.blade is not None:
            b = config.blade
            r_edge = b.edge_radius
            # (a cuttable model keeps the physical edge: it meets the cut-plane nodes head on)
            if b.kind == "wedge" and self.fracture is None:
                r_edge = min(max(b.edge_radius, config.contact_edge_radius * config.h_cut),
                             0.45 * b.thickness)
            self.contact_edge_radius = r_edge  # m, the edge radius used by contact
            self._blade_verts, self._r = blade_core(b.kind, b.angle_deg, r_edge, b.thickness,
                                                    b.width, b.corner_radius)
            # the contact obstacle: the blade, or in the half model its half joined to the
            # region beyond the symmetry plane (see half_blade_core)
            self._verts = (half_blade_core(self._blade_verts) if self._sym == 2.0
                           else self._blade_verts)
            self._nr = edge_normals(self._verts)
            if self._sym == 2.0:  # the symmetry wall below the edge (kernels._sd), just past
                # the plane so that the pinned plane nodes (u_y = 0 to round-off) never touch it
                self._nr = np.vstack([self._nr, [1e-9 * config.h_cut, 0.0]])
        self._active = np.ones(self.mesh.n_elements, dtype=bool)
        self._active_version = -1  # (counts the active sets assembled: _rebuild)
        self._no_jinv = np.zeros((0, 0))
        self._no_nodes = np.zeros(0, dtype=np.int64)
        self._no_forces = np.zeros((0, 3))
        self._no_sel = np.zeros(0, dtype=bool)
        # band factors passed to the compiled step when it does not use them
        self._no_band = (np.zeros((2, 2), order="F"),) * 4
        # a step with nothing in contact before it and no candidate penetrating its contact-free
        # prediction takes that prediction as the solution, without the contact phase (what the
        # phase returns after 0 iterations; False: always the phase, as tests compare)
        self._skip_contact_free = True
        self._rebuild()
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _set_supports(self, dirichlet):
        X = self.mesh.nodes
        N = self.n_nodes
        if dirichlet is None:
            tol = 1e-9 * max(self.config.width, self.config.depth)
            bottom = np.flatnonzero(X[:, 1] >= X[:, 1].max() - tol)
            right = X[:, 0] >= X[:, 0].max() - tol
            if self._plane.size:  # half model: the right edge is the symmetry plane
                right[:] = False
            sides = np.flatnonzero((X[:, 0] <= X[:, 0].min() + tol) | right)
            dirichlet = {"y": np.concatenate([bottom, sides]), "z": bottom, "x": bottom}
            if self.config.sides == "fixed":
                dirichlet = {"y": np.concatenate([bottom, sides]),
                             "z": np.concatenate([bottom, sides]),
                             "x": np.concatenate([bottom, sides])}
            if self._plane.size:
                dirichlet["y"] = np.concatenate([dirichlet["y"], self._plane_bone])
        for key, nodes in dirichlet.items():
            nodes = np.asarray(nodes, dtype=np.int64)
            if nodes.size and (nodes.min() < 0 or nodes.max() >= N):
                raise ValueError(f"dirichlet[{key!r}] refers to nodes that do not exist")
            if key == "y":
                self._bc_ip[2 * nodes] = True
            elif key == "z":
                self._bc_ip[2 * nodes + 1] = True
            elif key == "x":
                if self.n_ap:
                    self._bc_ap[nodes] = True
            else:
                raise ValueError(f"dirichlet keys must be 'x', 'y' or 'z', got {key!r}")

    def _rebuild(self) -> None:
        """(Re)assemble the matrices for the current active element set."""
        self._active_version += 1
        em, act, lay = self._em, self._active, self.mesh.layer
        wt = (act & (lay == TISSUE)).astype(float)
        wb = (act & (lay == BONE)).astype(float)
        p = self.prony
        self.KG_ip = assemble(em["KG_ip"], self._dm_ip, self.n_ip, wt)
        self.KV_ip = assemble(em["KV_ip"], self._dm_ip, self.n_ip, wt)
        Kb = assemble(self.K_bone * em["KV_ip"] + self.G_bone * em["KG_ip"], self._dm_ip, self.n_ip, wb)
        self.Kel_ip = (p.K * self.KV_ip + p.G_inf * self.KG_ip + Kb).tocsr()
        if self.n_ap:
            self.KG_ap = assemble(em["KG_ap"], self._dm_ap, self.n_ap, wt)
            self.Kel_ap = (p.G_inf * self.KG_ap
                           + assemble(self.G_bone * em["KG_ap"], self._dm_ap, self.n_ap, wb)).tocsr()
        else:
            self.KG_ap = sp.csr_matrix((0, 0))
            self.Kel_ap = sp.csr_matrix((0, 0))
        # orphan DOFs (no active element) are frozen
        used = np.zeros(self.n_nodes, dtype=bool)
        used[self.mesh.elements[act].ravel()] = True
        self._used = used
        con_ip = self._bc_ip.copy()
        con_ip[0:2 * self.n_nodes:2] |= ~used
        con_ip[1:2 * self.n_nodes:2] |= ~used
        self._con_ip = con_ip
        self._free_ip = np.flatnonzero(~con_ip)
        self._cons_ip = np.flatnonzero(con_ip)
        self._pos_ip = np.full(self.n_ip, -1, dtype=np.int64)
        self._pos_ip[self._free_ip] = np.arange(self._free_ip.size)
        if self.n_ap:
            con_ap = self._bc_ap | ~used
        else:
            con_ap = np.zeros(0, dtype=bool)
        self._con_ap = con_ap
        self._free_ap = np.flatnonzero(~con_ap)
        self._cons_ap = np.flatnonzero(con_ap)
        self._pos_ap = np.full(self.n_ap, -1, dtype=np.int64)
        self._pos_ap[self._free_ap] = np.arange(self._free_ap.size)
        self._factors: dict[float, _Factor] = {}
        self._update_surface()

    def _update_surface(self) -> None:
        """Contact candidates (boundary nodes of the active mesh that can move) and their penalty
        stiffnesses."""
        act, used, con_ip = self._active, self._used, self._con_ip
        if self._surface_of is None or not np.array_equal(self._surface_of, act):
            self._surface_static()
        edges = self._edges_all
        if self._plane.size:
            # a half model's symmetry plane is a surface only where cut: its edge (j, j+1) from
            # the time node j is released (the crack then reaches node j + 1)
            row = np.full(self.n_nodes, -1, dtype=np.int64)
            row[self._plane] = np.arange(self._plane.size)
            row[self._plane_bone] = self._plane.size + np.arange(self._plane_bone.size)
            r0, r1 = row[edges[:, 0]], row[edges[:, 1]]
            on_plane = (r0 >= 0) & (r1 >= 0)
            top = np.minimum(r0, r1)
            cut = np.zeros(edges.shape[0], dtype=bool)
            inside = on_plane & (top < self._plane.size)
            cut[inside] = ~self._pinned[top[inside]]
            edges = edges[~on_plane | cut]
        self._trib = node_tributary_length(self.mesh.nodes, edges)
        bnodes = np.unique(edges.ravel())
        if self._plane.size:  # the uncut front is pressed by the edge: a candidate as well
            bnodes = np.union1d(bnodes, self._plane[self._pinned][:1])
        movable = ~(con_ip[2 * bnodes] & con_ip[2 * bnodes + 1])
        self._cand = bnodes[movable & used[bnodes]]
        self._all_cand = np.ones(self._cand.size, dtype=bool)  # (screen mask: none left out)
        kn = self.config.penalty_factor * self._M_node / self._h_node * self._trib
        self._kn = kn
        self._kt = self.config.friction_stiffness_ratio * kn
        self._pin_version += 1  # the cached tie systems are stale
        self._jinv, self._jinv_nodes = None, np.zeros(0, dtype=np.int64)

    def _surface_static(self) -> None:
        """The part of :meth:`_update_surface` that depends on the active elements only (a cut's
        releases change the plane's pins, not the elements): boundary edges, per-node contact
        modulus, local size and bone flag."""
        act, lay, p = self._active, self.mesh.layer, self.prony
        self._surface_of = act.copy()
        self._edges_all = boundary_edges(self.mesh.elements, act)
        el = self.mesh.elements[act]
        M_t = p.K + 4.0 / 3.0 * p.G0
        M_b = self.K_bone + 4.0 / 3.0 * self.G_bone
        M_e = np.where(lay[act] == BONE, M_b, M_t)
        self._M_node = np.zeros(self.n_nodes)
        np.maximum.at(self._M_node, el.ravel(), np.repeat(M_e, 4))
        hs = np.zeros(self.n_nodes)
        cnt = np.zeros(self.n_nodes)
        np.add.at(hs, el.ravel(), np.repeat(self._h_elem[act], 4))
        np.add.at(cnt, el.ravel(), 1.0)
        self._h_node = np.where(cnt > 0, hs / np.maximum(cnt, 1.0), 1.0)
        self._bone_node = np.zeros(self.n_nodes, dtype=bool)
        self._bone_node[self.mesh.elements[act & (lay == BONE)].ravel()] = True

    # ------------------------------------------------------------------ factorization
    def _factor(self, dt: float) -> _Factor:
        key = float(dt)
        fac = self._factors.pop(key, None)
        if fac is not None:
            self._factors[key] = fac  # least recently used first
            return fac
        p = self.prony
        a, gam, cw = step_factors(dt, p.tau_i)
        Gg = p.G_i * gam
        extra = float(Gg.sum())
        K_ip = (self.Kel_ip + extra * self.KG_ip).tocsr()
        f = self._free_ip
        rank = np.empty(self.n_nodes, dtype=np.int64)  # node -> position in the mesh sweep
        rank[sweep_order(self.mesh.nodes)] = np.arange(self.n_nodes)
        N2 = 2 * self.n_nodes
        sweep = np.where(f < N2, 2 * rank[np.minimum(f, N2 - 1) // 2] + f % 2, N2)  # e0 last
        lu_ip = SPDSolver(K_ip[f][:, f], orders=(np.argsort(sweep, kind="stable"),))
        K_ap, lu_ap = None, None
        if self.n_ap:
            K_ap = (self.Kel_ap + extra * self.KG_ap).tocsr()
            g = self._free_ap
            lu_ap = SPDSolver(K_ap[g][:, g], orders=(np.argsort(rank[g], kind="stable"),))
        fac = _Factor(lu_ip, lu_ap, self._free_ip.size, self._free_ap.size, self.n_nodes)
        fac.K_ip_fc = K_ip[f][:, self._cons_ip].tocsr()
        fac.dofs_ip = f[lu_ip.order]  # free DOFs in the elimination order of the factor
        fac.dofs_ap = self._free_ap[lu_ap.order] if self.n_ap else self._free_ap
        fac.K_ap_fc = K_ap[self._free_ap][:, self._cons_ap].tocsr() if self.n_ap else None
        fac.a, fac.gam, fac.cw, fac.Gg, fac.sumGg = a, gam, cw, Gg, extra
        # the compiled step's own prediction needs banded factors (see envs.tissue.band): their
        # (lower, upper-or-lower) band arrays per block, or None for the general path
        blocks = [lu for lu in (lu_ip, lu_ap) if lu is not None]
        if all(lu.kind == "banded" for lu in blocks):
            band = [(lu._c, lu._c if lu._cu is None else lu._cu) for lu in blocks]
            band += [self._no_band[:2]] * (2 - len(band))
            fac.band = band[0] + band[1]
        else:
            fac.band = None
        # a cut uses the control step, dt = 0 (releases), the two parts of the step that
        # crosses the bone surface and the halves of retried steps (with front_split also
        # the quarters of the step and its substeps): keep them all
        if len(self._factors) >= (14 if self.config.front_split else 8):
            self._factors.pop(next(iter(self._factors)))
        self._factors[key] = fac
        return fac

    def _ensure_cols(self, fac: _Factor, nodes: NDArray[np.int64]) -> NDArray[np.int64]:
        """Compliance columns for ``nodes`` (computing missing ones); returns their slots."""
        slots = fac.slot[nodes]
        if slots.min() < 0:
            t0 = perf_counter()
            self._fill_cols(fac, nodes[slots < 0])
            dt_ = perf_counter() - t0
            self.timing["factor"] += dt_
            self.timing["solve"] -= dt_
            slots = fac.slot[nodes]
        return slots

    def _fill_cols(self, fac: _Factor, new) -> None:
        """Solve for the compliance columns of the nodes ``new`` and extend the caches."""
        new = np.asarray(new, dtype=np.int64)
        k = new.size
        nf = self._free_ip.size
        rhs = np.zeros((nf, 2 * k))
        for c in range(2):
            pos = self._pos_ip[2 * new + c]
            ok = pos >= 0
            rhs[pos[ok], 2 * np.flatnonzero(ok) + c] = 1.0
        cols = fac.lu_ip.solve(rhs)
        fac.cols_ip = np.hstack([fac.cols_ip, cols])
        if self.n_ap:
            rhs = np.zeros((self._free_ap.size, k))
            pos = self._pos_ap[new]
            ok = pos >= 0
            rhs[pos[ok], np.flatnonzero(ok)] = 1.0
            cols = fac.lu_ap.solve(rhs) if fac.lu_ap is not None else rhs
            fac.cols_ap = np.hstack([fac.cols_ap, cols])
        fac.slot[new] = fac.nodes.size + np.arange(k)
        fac.nodes = np.concatenate([fac.nodes, new])
        # rows of the cached columns at the cached nodes' DOFs (0 for constrained DOFs)
        allp = np.column_stack([self._pos_ip[2 * fac.nodes], self._pos_ip[2 * fac.nodes + 1]]).ravel()
        W = np.zeros((allp.size, fac.cols_ip.shape[1]))
        ok = allp >= 0
        W[ok] = fac.cols_ip[allp[ok]]
        fac.W_ip = W
        if self.n_ap:
            pa = self._pos_ap[fac.nodes]
            Wa = np.zeros((pa.size, fac.cols_ap.shape[1]))
            ok = pa >= 0
            Wa[ok] = fac.cols_ap[pa[ok]]
            fac.W_ap = Wa

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Zero displacement and history, blade at ``config.initial_pose``, time 0."""
        M = self.prony.n_modes
        self._ip = _Block(self.n_ip, M)
        self._ap = _Block(self.n_ap, M)
        cfg = self.config
        pose = cfg.initial_pose if cfg.initial_pose is not None else (cfg.y_cut, -1e-3)
        self._blade = np.array([pose[0], pose[1], 0.0])  # (y, z, x)
        self._anchor = np.full((self.n_nodes, 3), np.nan)
        self._ft_prev = np.zeros(self.n_nodes)
        self._pen_prev = np.zeros(self.n_nodes)  # penalty-spring energy per contact node, J/m
        self._time = 0.0
        self._E = dict(external_work=0.0, viscous=0.0, friction=0.0, removed=0.0, penalty=0.0,
                       stored=0.0, fracture=0.0)
        self._f_tissue_prev = np.zeros(3)
        self._fo_prev = 0.0  # rigid-foundation obstacle force (z), N/m
        self._pristine = True  # undeformed, no history, never touched (see _advance_pristine)
        self._any_prescribed = False
        self._ap_quiet = True  # the antiplane block has not moved yet (skip its solve)
        self._jinv, self._jinv_nodes = None, np.zeros(0, dtype=np.int64)
        # an episode's round-off must not depend on the one before, so that a reused model
        # repeats a fresh one bit for bit: drop the cached W f products (updated incrementally)
        # and the compliance columns (columns solved in other batches round differently); the
        # factorizations are kept
        self._pin_version += 1
        for fac in getattr(self, "_factors", {}).values():
            fac.slot[:] = -1
            fac.cols_ip, fac.cols_ap = fac.cols_ip[:, :0], fac.cols_ap[:, :0]
            fac.W_ip, fac.W_ap, fac.nodes = np.zeros((0, 0)), np.zeros((0, 0)), fac.nodes[:0]
        self._pin_force = np.zeros(self._plane.size)  # y force of the plane's pins, N/m
        self.deferred_releases = 0  # releases postponed because re-equilibration failed
        self.snap_events = 0  # accepted solution-branch jumps (see _advance_retry)
        self.contact_free_steps = 0  # steps solved without the contact phase (see _solve)
        self._jump_guard = True
        self._bone_time = math.nan
        self._xi = 0.0  # slice-push ratio of the last step
        # edge process zone: (cut depth m, F_n N/m, F_x N/m, elastic energy J/m)
        self._pz = np.zeros(4)
        self._split_depth = 0.0  # depth reached by releases ahead of the edge, m
        # the gradual front release (config.gradual_release): the plane index of the node held
        # by a force instead of its pin (-1: none), that force when it took over (N/m, the
        # half's), the edge depth where its scaling down starts (m), the scale now (1 -> 0)
        self._soft, self._soft_T0, self._soft_a, self._soft_s = -1, 0.0, 0.0, 1.0
        self._early_releases = 0  # releases of a held front at the start of the last step
        if not self._pinned.all():
            self._pinned[:] = True
            self._update_surface()
        self.reset_timing()

    def reset_timing(self) -> None:
        """Zero :attr:`timing`: accumulated wall time (s) of the step phases "factor" (including
        the contact compliance columns computed on first use), "solve" (contact-free prediction,
        pins, contact and history update: :meth:`_solve`) and "update" (energy account and
        result), and "steps"."""
        self.timing = dict(factor=0.0, solve=0.0, update=0.0, steps=0)

    def snapshot(self) -> ModelState:
        """Deep copy of the full state (restore with :meth:`restore`)."""
        arrays = {}
        for name, blk in (("ip", self._ip), ("ap", self._ap)):
            for k in blk.state_keys():
                arrays[f"{name}.{k}"] = getattr(blk, k).copy()
        arrays["blade"] = self._blade.copy()
        arrays["anchor"] = self._anchor.copy()
        arrays["ft_prev"] = self._ft_prev.copy()
        arrays["pen_prev"] = self._pen_prev.copy()
        arrays["f_tissue_prev"] = self._f_tissue_prev.copy()
        # contact iteration start (a solver cache, kept so that a restored run repeats bit-for-bit)
        arrays["jinv"] = None if self._jinv is None else self._jinv.copy()
        arrays["jinv_nodes"] = self._jinv_nodes.copy()
        arrays["pinned"] = self._pinned.copy()
        arrays["pin_force"] = self._pin_force.copy()
        arrays["pz"] = self._pz.copy()
        # (the account as it is: its stored energy may still be an unevaluated _Stored, whose
        # parts never change once made, so the snapshot can share it; evaluating or deep-copying
        # it cost a quarter of a millisecond per snapshot, and a split period takes one)
        scalars = {"time": self._time, "E": dict(self._E), "fo_prev": self._fo_prev,
                   "ap_quiet": self._ap_quiet, "any_prescribed": self._any_prescribed,
                   "bone_time": self._bone_time, "xi": self._xi,
                   "split_depth": self._split_depth,
                   "soft": (self._soft, self._soft_T0, self._soft_a, self._soft_s)}
        return ModelState(arrays=arrays, scalars=scalars, active=self._active.copy())

    def restore(self, state: ModelState) -> None:
        """Return to a state taken by :meth:`snapshot` of this model."""
        if not np.array_equal(state.active, self._active):
            self._active = state.active.copy()
            self._rebuild()
        soft = tuple(state.scalars.get("soft", (-1, 0.0, 0.0, 1.0)))
        if not np.array_equal(state.arrays["pinned"], self._pinned) or soft[0] != self._soft:
            self._pinned = state.arrays["pinned"].copy()
            self._soft = int(soft[0])
            self._update_surface()
        self._soft, self._soft_T0, self._soft_a, self._soft_s = (
            int(soft[0]), float(soft[1]), float(soft[2]), float(soft[3]))
        self._pin_force = state.arrays["pin_force"].copy()
        self._bone_time = float(state.scalars["bone_time"])
        self._xi = float(state.scalars["xi"])
        self._split_depth = float(state.scalars["split_depth"])
        self._pz = state.arrays["pz"].copy()
        for name, blk in (("ip", self._ip), ("ap", self._ap)):
            for k in blk.state_keys():
                setattr(blk, k, state.arrays[f"{name}.{k}"].copy())
        self._blade = state.arrays["blade"].copy()
        self._anchor = state.arrays["anchor"].copy()
        self._ft_prev = state.arrays["ft_prev"].copy()
        self._pen_prev = state.arrays["pen_prev"].copy()
        self._f_tissue_prev = state.arrays["f_tissue_prev"].copy()
        j = state.arrays["jinv"]
        self._jinv = None if j is None else j.copy()
        self._jinv_nodes = state.arrays["jinv_nodes"].copy()
        self._time = float(state.scalars["time"])
        self._E = dict(state.scalars["E"])
        self._fo_prev = float(state.scalars["fo_prev"])
        self._ap_quiet = bool(state.scalars["ap_quiet"])
        self._any_prescribed = bool(state.scalars["any_prescribed"])
        self._pristine = False  # (a full step decides again)

    # ------------------------------------------------------------------ element removal
    def set_active(self, active: ArrayLike) -> None:
        """Set the active (not eroded) elements, (E,) bool.

        Matrices are re-assembled and re-factored, and the body is re-equilibrated at once with
        the blade held (an instantaneous step, dt -> 0, as for a sudden cut; model time does not
        advance). The energy stored in the removed elements plus the energy released by that
        re-equilibration (not accounted as work, storage or dissipation) is booked as
        ``removed`` (the next issue turns it into fracture energy)."""
        act = np.asarray(active, dtype=bool)
        if act.shape != self._active.shape:
            raise ValueError(f"active must have shape {self._active.shape}, got {act.shape}")
        if np.array_equal(act, self._active):
            return
        err0 = self.energies.balance_error
        self._active = act.copy()
        self._pristine = False
        self._rebuild()
        for blk, KG in ((self._ip, self.KG_ip), (self._ap, self.KG_ap)):
            if blk.n:
                blk.KGu = KG @ blk.u
                for i in range(blk.q.shape[0]):
                    blk.Kq[i] = KG @ blk.q[i]
        for blk, con in ((self._ip, self._con_ip), (self._ap, self._con_ap)):
            blk.uP[con] = blk.u[con]
        self._E["stored"] = (self._stored_bulk() * self._L + self._E["penalty"])
        self._jinv, self._jinv_nodes = None, np.zeros(0, dtype=np.int64)
        t = self._time
        self._advance(0.0, None, 0.0, None)
        self._time = t
        self._E["removed"] += self.energies.balance_error - err0

    # ------------------------------------------------------------------ stepping
    def dof(self, nodes: ArrayLike, component: str) -> NDArray[np.int64]:
        """Global DOF indices of ``component`` ("x", "y", "z", or "e0" with nodes ignored) of the
        given nodes, in the numbering used by ``prescribed`` (in-plane block first, then u_x)."""
        nodes = np.asarray(nodes, dtype=np.int64)
        if component == "y":
            return 2 * nodes
        if component == "z":
            return 2 * nodes + 1
        if component == "e0":
            return np.array([2 * self.n_nodes])
        if component == "x":
            if not self.n_ap:
                raise ValueError("component 'x' needs config.slicing=True")
            return self.n_ip + nodes
        raise ValueError(f"component must be 'x', 'y', 'z' or 'e0', got {component!r}")

    def step(self, dt: float, pose: ArrayLike | None = None, velocity: ArrayLike | None = None,
             prescribed: tuple[ArrayLike, ArrayLike] | None = None) -> StepResult:
        """Advance by ``dt`` (s, > 0) to blade ``pose`` (y, z) m with ``velocity``
        (v_x, v_y, v_z) m/s; the in-plane motion is taken from the pose change, the slicing
        advance is v_x dt (v_y, v_z only checked). ``prescribed`` = (dof indices, values in m)
        sets constrained displacements at the end of the step. Returns the :class:`StepResult`."""
        try:
            dtf = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a real number, got {dt!r}") from None
        if not (math.isfinite(dtf) and dtf > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        pn = None if pose is None else self._checked_pose(pose)
        vx = 0.0 if velocity is None else self._checked_vx(velocity)
        w0 = self._E["external_work"]
        res = self._step_checked(dtf, pn, vx, prescribed)
        res.work = float(self._E["external_work"] - w0)
        return res

    def _step_checked(self, dt: float, pn: NDArray[np.float64] | None, vx: float,
                      prescribed) -> StepResult:
        """:meth:`step` with checked arguments: pose ``pn`` (2,) array or None, slicing
        velocity ``vx`` m/s."""
        cfg = self.config
        n_sub = 1
        if cfg.substep_travel > 0.0 and cfg.blade is not None and pn is not None:
            # a step whose edge crosses the bone surface (down or up) is split where it
            # crosses: the stiff touch or release then falls on a step boundary, where the
            # energy account of the node is exact (inside a step it is interpolated)
            z0 = float(self._blade[1])
            z1, tt = float(pn[1]), cfg.tissue_thickness
            lo, hi = tt * (1.0 - 1e-6), tt * (1.0 + 1e-6)
            if ((z0 < lo and z1 > hi) or (z0 > hi and z1 < lo)) and prescribed is None:
                s_ = (tt - z0) / (z1 - z0)
                mid = self._blade[:2] + s_ * (pn - self._blade[:2])
                first = self._step_checked(dt * s_, mid, vx, None)
                rest = self._step_checked(dt * (1.0 - s_), pn, vx, None)
                return replace(rest, iterations=first.iterations + rest.iterations,
                               released=first.released + rest.released)
            # slicing does not move the contact geometry: allow 8x more of it
            n_sub = self._substeps(pn, abs(vx) * dt / 8.0)
        if n_sub == 1:
            if cfg.front_split and prescribed is None:
                return self._advance_front(dt, pn, vx)
            return self._advance_retry(dt, pn, vx, prescribed, 0)
        return self._split(dt, pn, vx, prescribed, n_sub, 0)

    def _substeps(self, pose: NDArray[np.float64], other_travel: float = 0.0) -> int:
        """Equal substeps (1 to ``max_substeps``) of a move of the blade to ``pose`` (y, z):
        its in-plane travel, or ``other_travel`` (m) if larger, in pieces of at most
        ``substep_travel * h_cut``."""
        cfg = self.config
        y0, z0 = self._blade[:2].tolist()
        travel = max(math.hypot(float(pose[0]) - y0, float(pose[1]) - z0), other_travel)
        return int(min(cfg.max_substeps,
                       max(1, math.ceil(travel / (cfg.substep_travel * cfg.h_cut)))))

    def _advance_front(self, dt: float, pose: NDArray[np.float64] | None, vx: float
                       ) -> StepResult:
        """:meth:`_advance_retry` of a (sub)step without prescribed values, split in two where
        its edge reaches the cut front (``config.front_split``): at the first quarter of the
        step past the front's node (where it is now), so that its release comes at most a
        quarter step after the edge reached it, not up to a step later (the force would
        otherwise follow where the steps fall between the element rows). The parts' steps
        are quarters of dt: their factors are cached like the step's own."""
        if pose is not None and self.fracture is not None and self._pinned.size:
            j = int(self._pinned.argmax())
            if self._pinned[j] and j > 0:
                z0, z1 = float(self._blade[1]), float(pose[1])
                zf = self._row_z[j] + float(self._ip.u[2 * self._plane[j] + 1])
                zs = zf + 0.02 * (self._row_z[j + 1] - self._row_z[j])  # (touching it)
                if z0 < zs < z1:
                    q = math.ceil(4.0 * (zs - z0) / (z1 - z0)) / 4.0
                    if q < 1.0:
                        mid = self._blade[:2] + q * (pose - self._blade[:2])
                        first = self._advance_retry(dt * q, mid, vx, None, 0)
                        rest = self._advance_retry(dt * (1.0 - q), pose, vx, None, 0)
                        return replace(rest, iterations=first.iterations + rest.iterations,
                                       released=first.released + rest.released)
        return self._advance_retry(dt, pose, vx, None, 0)

    def _checked_pose(self, pose) -> NDArray[np.float64]:
        """The blade pose (y, z) m as a (2,) array; ValueError unless two finite numbers (and,
        in a cuttable model, y on the cut plane). Scalar code: ~5x cheaper than NumPy here."""
        try:
            y, z = pose
            y, z = float(y), float(z)
        except (TypeError, ValueError):
            raise ValueError(f"pose must be two finite numbers (y, z) in m, got {pose!r}") from None
        if not (math.isfinite(y) and math.isfinite(z)):
            raise ValueError(f"pose must be two finite numbers (y, z) in m, got {pose!r}")
        cfg = self.config
        if self.fracture is not None and abs(y - cfg.y_cut) > 1e-9 * cfg.width:
            raise ValueError(f"a cuttable model's blade must stay on the cut plane y = "
                             f"{cfg.y_cut!r} m, got pose y = {y!r} m")
        return np.array([y, z])

    def _checked_vx(self, velocity) -> float:
        """The slicing velocity v_x (m/s) of a blade ``velocity`` (v_x, v_y, v_z); ValueError
        unless three finite numbers (and v_x = 0 without antiplane DOFs)."""
        try:
            v = [float(c) for c in velocity]
        except (TypeError, ValueError):
            v = []
        if len(v) != 3 or not all(map(math.isfinite, v)):
            raise ValueError(f"velocity must be three finite numbers (v_x, v_y, v_z) in m/s, got {velocity!r}")
        if v[0] != 0.0 and not self.n_ap:
            raise ValueError("v_x != 0 needs config.slicing=True (antiplane DOFs)")
        return v[0]

    def _split(self, dt, pose, vx, prescribed, n_sub, depth, jump: bool = False) -> StepResult:
        """Advance by n_sub equal substeps, interpolating the pose and prescribed values
        (``jump``: the instantaneous sub-jumps of :meth:`jump`, plain :meth:`_advance` calls
        as a single jump is)."""
        start = self._blade[:2].copy()
        end = start if pose is None else pose
        p_idx = p_start = p_end = None
        if prescribed is not None:
            p_idx = np.asarray(prescribed[0], dtype=np.int64).reshape(-1)
            p_end = np.asarray(prescribed[1], dtype=float).reshape(-1)
            full = np.concatenate([self._ip.uP, self._ap.uP])
            if p_idx.shape != p_end.shape or np.any(p_idx < 0) or np.any(p_idx >= full.size):
                raise ValueError("prescribed must be (indices, values) of equal length")
            p_start = full[p_idx]
        res = None
        iters = released = 0
        front = depth == 0 and p_idx is None and self.config.front_split and not jump
        for k in range(1, n_sub + 1):
            s = k / n_sub
            if front:
                res = self._advance_front(dt / n_sub, start + s * (end - start), vx)
                iters += res.iterations
                released += res.released
                continue
            presc = None if p_idx is None else (p_idx, p_start + s * (p_end - p_start))
            if jump:
                res = self._advance(0.0, start + s * (end - start), 0.0, presc)
            else:
                res = self._advance_retry(dt / n_sub, start + s * (end - start), vx, presc, depth)
            iters += res.iterations
            released += res.released
        return replace(res, iterations=iters, released=released)

    def _advance_retry(self, dt, pose, vx, prescribed, depth) -> StepResult:
        """_advance; if contact does not converge, cut the step in two (up to
        ``CONVERGENCE_CUTS`` times, each cut applied again to the last piece). A
        solution branch jump that persists down to 1/64 of the step is a genuine snap of the
        quasi-static path (a node passing a corner of the blade): it is then accepted and
        counted in ``snap_events``."""
        # (only prescribed values change uP)
        uP = None if prescribed is None else (self._ip.uP.copy(), self._ap.uP.copy(),
                                              self._any_prescribed)
        try:
            res = self._advance(dt, pose, vx, prescribed)
        except ContactJumpError:
            if uP is not None:
                self._ip.uP, self._ap.uP, self._any_prescribed = uP
            if depth < 6:
                return self._split(dt, pose, vx, prescribed, 2, depth + 1)
            self._jump_guard = False
            try:
                res = self._advance(dt, pose, vx, prescribed)
            finally:
                self._jump_guard = True
            self.snap_events += 1
        except ContactConvergenceError:
            if depth >= CONVERGENCE_CUTS or self.config.blade is None:
                raise
            if uP is not None:
                self._ip.uP, self._ap.uP, self._any_prescribed = uP
            return self._split(dt, pose, vx, prescribed, 2, depth + 1)
        return self._propagate(res) if self.fracture is not None else res

    def _slice_ratio(self, vx: float, vz: float) -> float:
        """Slice-push ratio xi = v_x / v_z of the edge, signed like v_x; capped at
        +-``XI_MAX`` (pure slicing, v_z <= 0, gives the cap)."""
        if vx == 0.0:
            return 0.0
        if vz <= abs(vx) / XI_MAX:
            return math.copysign(XI_MAX, vx)
        return vx / vz

    def _plane_elements(self, j: int) -> NDArray[np.int64]:
        """Elements around the cut plane's node j (the Tresca check of its release)."""
        if j not in self._plane_elems:
            self._plane_elems[j] = np.flatnonzero((self.mesh.elements == self._plane[j]).any(axis=1))
        return self._plane_elems[j]

    def _max_tresca(self, elements: NDArray[np.int64]) -> float:
        """max(self.tresca(elements)), Pa, in one compiled pass (the release check's)."""
        em = self._em
        return float(max_element_tresca(
            elements, em["B_ip"], em["B_ap"], self._dm_ip, self._dm_ap, self._ip.u, self._ap.u,
            self._ip.q, self._ap.q, self._is_bone, self._active, self.prony.K, self.prony.G_inf,
            self.K_bone, self.G_bone))

    def _soft_scale(self, edge: float) -> float:
        """The scale (1 -> 0) of the force holding the front node (config.gradual_release) with
        the edge at depth ``edge`` (m): the uncut fraction of the node's tributary part of the
        cut plane (from the middle of the row above it to the middle of the row below), counted
        from where the scaling started (``_soft_a``)."""
        j = self._soft
        hi = 0.5 * float(self._row_z[j] + self._row_z[j + 1])
        if edge >= hi:
            return 0.0
        a = self._soft_a
        return 1.0 if edge <= a else (hi - edge) / (hi - a)

    def _soften(self, j: int) -> bool:
        """Hold the front node j by its pin's force instead of the pin (config.gradual_release),
        to be scaled down from the next step on; the state is unchanged (the force is the pin's).
        Returns whether the node is to be released at once (the edge is past its tributary part
        of the plane already)."""
        edge = float(self._blade[1])
        self._soft, self._soft_T0, self._soft_s = j, float(self._pin_force[j]), 1.0
        self._soft_a = max(edge, 0.5 * float(self._row_z[j - 1] + self._row_z[j]))
        # the pin system changes, the surface does not (the node stays on the uncut plane):
        # only the cached pin and chord systems are stale
        self._pin_version += 1
        self._jinv, self._jinv_nodes = None, np.zeros(0, dtype=np.int64)
        self._soft_s = self._soft_scale(edge)
        return self._soft_s <= 0.0

    def _release_held_front(self) -> tuple[int, float, float, float, float]:
        """Release the front node held by a force (config.gradual_release) before a step that
        takes that force to 0; returns what :meth:`_hold_front` needs to undo it."""
        j = self._soft
        held = (j, float(self._pin_force[j]), self._soft_T0, self._soft_a, self._soft_s)
        self._soft = -1
        self._pinned[j] = False
        self._pristine = False
        self._update_surface()
        return held

    def _hold_front(self, j: int, force: float, T0: float, a: float, s: float) -> None:
        """Undo :meth:`_release_held_front` (its step failed)."""
        self._soft, self._soft_T0, self._soft_a, self._soft_s = j, T0, a, s
        self._pinned[j] = True
        self._pin_force[j] = force
        self._update_surface()

    def _propagate(self, res: StepResult) -> StepResult:
        """Advance the cut front while a release criterion holds, after a converged step.

        The front node (the first still uncut node of the cut plane) is released
        * by the edge: when the Tresca stress of an element around it reaches tau_c and, below the
          surface pair, the blade touches it (initiation at the surface, then the edge keeps
          separating the tissue it reaches; its fracture energy is paid by the edge process
          zone);
        * ahead of the edge: when its energy release rate G_I + G_II + G_III (virtual crack
          closure from its constraint force and the opening behind it) reaches G_c.
        Each release is followed by an instantaneous re-equilibration (:meth:`_release`); the
        energy it releases is booked as fracture for a release ahead of the edge and as
        ``removed`` for one by the edge (the discrete pin under the edge, whose fracture energy
        the process zone already paid). The new front is then checked again."""
        fr = self.fracture
        released, iters = self._early_releases, res.iterations
        self._early_releases = 0
        force_before = res.force
        G = np.zeros(4)
        cut_through = not self._pinned.size
        while not cut_through:
            j = int(self._pinned.argmax())  # the front: the first pinned node, if any
            if not self._pinned[j]:
                cut_through = True
                break
            G[:] = 0.0
            G[3] = self._sym * self._pz[1] * ((1.0 + self._xi ** 2) if fr.slicing_law == "atkins" else 1.0)
            if j == self._soft:  # (held by a force: released where it reaches 0)
                by_edge = self._soft_s <= 0.0
            else:
                touched = j == 0 or self._ip.f_c[2 * self._plane[j] + 1] > 0.0
                by_edge = touched and self._max_tresca(self._plane_elements(j)) >= fr.tau_c
            ahead = False
            if j > 0 and not by_edge:
                # mirror image of the half: the opening behind is -2 u_y, the force on the
                # (mirrored) right face minus the pin force; both along y, so mode I only
                # (G_II = G_III = 0)
                da = self._row_z[j + 1] - self._row_z[j]
                u_behind = self._ip.u[2 * self._plane[j - 1]]
                G[0] = energy_release_rate(-self._pin_force[j], -2.0 * u_behind, da)
                ahead = G[0] >= fr.G_c
            if not (by_edge or ahead):
                if (j > 0 and j != self._soft and self.config.gradual_release
                        and self._soften(j)):
                    continue  # (released in the next pass: the edge is past its share)
                break
            res_new = self._release(j, "removed" if by_edge else "fracture")
            if res_new is None:
                break
            res = res_new
            if j == 0:
                # initiation (puncture): the cut opens from the surface to the edge at once, and
                # the process zone starts there, unloaded (its force then rises over its length
                # of travel, paid by the blade's work). Started at the surface instead, it
                # caught up in the next step, booking G_c per unit area of the whole indentation
                # depth as work that no force on the blade did (docs/cutting.md, "Energy").
                edge = min(max(float(self._blade[1]), 0.0), self.config.tissue_thickness)
                self._pz[0] = max(self._pz[0], edge)
            if ahead:
                self._split_depth = self._row_z[j + 1]
            released += 1
            iters += res.iterations
        if cut_through:
            G[:] = 0.0
            # the plane is released down to the interface (its last node is a row above it):
            # the cut depth follows the edge from there to the interface, continuously, instead
            # of jumping there with the last release (what is left is the process zone's)
            edge = min(float(self._blade[1]), self.config.tissue_thickness)
            if edge > self._split_depth:
                self._split_depth = edge
                res.cut_depth = self.cut_depth
        if not released:  # (res is this step's own, not yet handed out: fill it in place)
            res.energy_release_rate[:] = G
            return res
        return replace(res, released=released, iterations=iters, energy_release_rate=G.copy(),
                       cut_depth=self.cut_depth, account=dict(self._E),
                       force_before_release=force_before)

    def _release(self, j: int, account: str) -> StepResult | None:
        """Release the cut plane's node j and re-equilibrate at once with the blade held
        (dt -> 0: the unrelaxed response, time not advanced), booking the energy released into
        ``account``. Returns the re-equilibrated result, or None when that did not converge:
        the node is then kept (and counted in ``deferred_releases``) for a later try."""
        soft = (self._soft, self._pin_force[j])
        if j == self._soft:
            self._soft = -1
        self._pinned[j] = False
        self._pin_force[j] = 0.0
        self._pristine = False
        self._update_surface()
        err0 = self.energies.balance_error
        t = self._time
        try:
            res = self._advance(0.0, None, 0.0, None)
        except ContactConvergenceError:
            self._pinned[j] = True
            self._soft, self._pin_force[j] = soft
            self._update_surface()
            self.deferred_releases += 1
            return None
        self._time = t
        self._E[account] += self.energies.balance_error - err0
        return res

    def precut(self, depth: float) -> None:
        """Cut the tissue along the cut plane from the surface down to ``depth`` (m) at once, as
        a pre-existing slit (a knife cut made before the scene starts); the energy this releases
        is booked as ``removed``. Needs a cuttable model (config.fracture)."""
        if self.fracture is None:
            raise ValueError("precut needs a cuttable model (config.fracture)")
        d = float(depth)
        if not (np.isfinite(d) and 0.0 <= d <= self.config.tissue_thickness):
            raise ValueError(f"depth must lie in [0, tissue_thickness = "
                             f"{self.config.tissue_thickness!r}] m, got {depth!r}")
        for j in np.flatnonzero(self._pinned & (self._row_z[:-1] < d - 1e-12)):
            if self._release(int(j), "removed") is None:
                raise ContactConvergenceError("re-equilibration after a precut did not converge",
                                              {"time": self._time, "node": int(self._plane[j])})
        self._split_depth = max(self._split_depth, d)
        self._pz[0] = max(self._pz[0], d)  # the edge cuts fresh tissue only below the slit

    def jump(self, pose: ArrayLike | None = None,
             prescribed: tuple[ArrayLike, ArrayLike] | None = None) -> StepResult:
        """Instantaneous change (the dt -> 0 limit: unrelaxed response, a_i = gamma_i = 1):
        a step load of a relaxation test. No slicing advance.

        A blade travel over ``substep_travel * h_cut`` is applied as equal instantaneous
        sub-jumps (at most ``max_substeps``), as :meth:`step` splits its steps: in one solve
        the contact-free prediction would put the nodes under the blade deeper inside it than
        their distance to its flank, and the closest-exit normal would push them out sideways
        (a flat punch jumped 4 elements deep lost 4 of its 11 contact nodes and 22% of its
        force). Instantaneous sub-jumps compose exactly for the linear body; with friction
        they are the quasi-static path of the jump."""
        pn = None if pose is None else self._checked_pose(pose)
        cfg = self.config
        n_sub = 1
        if pn is not None and cfg.blade is not None and cfg.substep_travel > 0.0:
            n_sub = self._substeps(pn)
        w0 = self._E["external_work"]
        if n_sub == 1:
            res = self._advance(0.0, pn, 0.0, prescribed)
        else:
            res = self._split(0.0, pn, 0.0, prescribed, n_sub, 0, jump=True)
        res.work = float(self._E["external_work"] - w0)
        return res

    def _pin_system(self, fac: _Factor):
        """The pins holding the uncut part of the cut plane at u_y = 0 (see
        :mod:`envs.tissue.pins`), cached in ``fac`` per pin version: None, or (S^-1 of their
        system, pinned plane indices P, their nodes, the slots of their compliance columns)."""
        if fac.pins is None or fac.pins[0] != self._pin_version:
            P = np.flatnonzero(self._pinned)
            soft_slot = -1
            if self._soft >= 0:  # (the front, P[0]: held by a given force, not pinned)
                P = P[1:]
                soft_slot = int(self._ensure_cols(fac, self._plane[self._soft:self._soft + 1])[0])
            if P.size == 0:
                fac.pins = (self._pin_version, None, soft_slot)
                return None
            nodes = self._plane[P]
            slots = self._ensure_cols(fac, nodes)  # (a node's slot never changes once made)
            fac.pins = (self._pin_version, pin_system_inverse(fac.W_ip, slots), P, nodes, slots,
                        soft_slot)
        return None if fac.pins[1] is None else fac.pins[1:5]

    def _predict(self, fac: _Factor) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Contact-free prediction (u_ip, u_ap) of the step: K^-1 (-r_hist) with the prescribed
        values (the general path; :func:`envs.tissue.step_kernel.solve_step` computes it for
        banded factors without prescribed values, the same numbers)."""
        p = self.prony
        preds = []
        for blk, free, cons, lu, Kfc, dofs in (
                (self._ip, self._free_ip, self._cons_ip, fac.lu_ip, fac.K_ip_fc, fac.dofs_ip),
                (self._ap, self._free_ap, self._cons_ap, fac.lu_ap, fac.K_ap_fc, fac.dofs_ap)):
            if not blk.n:
                preds.append(blk.u)
                continue
            if blk is self._ap and self._ap_quiet and not self._any_prescribed:
                preds.append(np.zeros(blk.n))  # no antiplane history or load yet: u_free = 0
                continue
            # right-hand side built directly in the factor's elimination order (dofs = free[order])
            u_new = blk.uP.copy()
            if p.n_modes:
                rhs = history_rhs(fac.a @ blk.Kq, blk.KGu, fac.sumGg, dofs)
            else:
                rhs = np.zeros(free.size)
            if self._any_prescribed:
                rhs -= (Kfc @ blk.uP[cons])[lu.order]
            if free.size:
                u_new[dofs] = lu.solve_ordered(rhs)
            preds.append(u_new)
        return preds[0], preds[1]

    def _solve(self, fac: _Factor, dt: float, blade_new: NDArray[np.float64],
               soft_f: float = 0.0):
        """The solution phases of a step (:func:`envs.tissue.step_kernel.solve_step`: prediction,
        pins, contact, branch-jump check, history update), with the compliance columns a new
        contact set needs and the errors raised here. Updates the contact solver's caches (in
        ``fac`` and the chord start); the caller books the rest. Returns (the account tuple of
        :func:`envs.tissue.kernels.contact_account`, Newton iterations, u_ip, u_ap, the forces
        (|P|, 3) of the pins (the plane's |P| deepest nodes, see :attr:`cut_depth`) with the
        contact's or None without pins (``soft_f``: the y force, N/m, on the front node held
        by a force, see config.gradual_release), du_ip, du_ap (with prescribed values only), viscous dissipation J/m, stored spring energies J/m (ip, ap) or None for a block
        not updated); the account's f_tissue and f_bone ((y, z, x), N/m) and moment come as
        3-tuples of floats."""
        cfg = self.config
        ip, ap = self._ip, self._ap
        p = self.prony
        pins = self._pin_system(fac)
        if pins is None:
            pin_Sinv, pin_nodes, pin_slots = self._no_jinv, self._no_nodes, self._no_nodes
        else:
            pin_Sinv, _, pin_nodes, pin_slots = pins
        if cfg.blade is None:
            V, NR, r, cand, every = np.zeros((1, 2)), np.zeros((1, 2)), 0.0, self._no_nodes, \
                np.ones(0, dtype=bool)
        else:
            V, NR, r, cand, every = self._verts, self._nr, self._r, self._cand, self._all_cand
        if fac.pins_seen != self._pin_version:  # the cached W f products assumed other pins
            fac.W_nodes, fac.Wf_f, fac.pins_seen = self._no_nodes, np.zeros(0), self._pin_version
        predicted = fac.band is None or self._any_prescribed  # (the general path: in Python)
        if predicted:
            u_ip0, u_ap0 = self._predict(fac)
            band = self._no_band
        else:
            u_ip0, u_ap0, band = ip.u, ap.u, fac.band
        tol = cfg.contact_tol * cfg.h_cut
        max_iter = int(cfg.contact_max_iter)
        KGi, KGa = self.KG_ip, self.KG_ap
        resume, pin_forces, sel, attempt = False, self._no_forces, self._no_sel, 0
        while True:
            (status, attempt, sel, S, u_ip, u_ap, pin_forces, account, iters, jinv, fac.W_S,
             fac.W_nodes, fac.Wf_f, fac.Wf, iterate, rn, lam, jump, limit, du_ip, du_ap, visc,
             s_ip, s_ap, ip_done, ap_done, skipped) = solve_step(
                resume, predicted, u_ip0, u_ap0, pin_forces, sel,
                attempt, DTBSV, fac.a, fac.sumGg, ip.uP, ap.uP, fac.dofs_ip, fac.dofs_ap, *band,
                self._ap_quiet, pin_nodes, pin_slots, pin_Sinv, cfg.blade is not None,
                self._skip_contact_free, cand, every, fac.slot, self.mesh.nodes, ip.u, ap.u,
                fac.W_ip, fac.W_ap, fac.cols_ip, fac.cols_ap, self._free_ip, self._free_ap, self._anchor, self._blade, blade_new,
                ip.f_c, ap.f_c, self._ft_prev, self._kn, self._kt, self._bone_node, self._trib,
                V, NR, r, cfg.blade.mu if cfg.blade is not None else 0.0, tol, max_iter,
                bool(self.n_ap), fac.W_nodes, fac.W_S, self._jinv_nodes,
                self._jinv if self._jinv is not None else self._no_jinv, fac.Wf_f, fac.Wf,
                self._pen_prev, cfg.h_cut, self.fracture is not None and self._jump_guard,
                p.n_modes, KGi.indptr, KGi.indices, KGi.data, ip.q, ip.Kq, ip.KGu, KGa.indptr,
                KGa.indices, KGa.data, ap.q, ap.Kq, ap.KGu, fac.Gg, fac.gam, fac.cw, p.G_i,
                self._ap_quiet, self._any_prescribed, fac.pins[-1], soft_f)
            if status != 1:
                break
            self._ensure_cols(fac, S)  # compliance columns missing for some node of S
            resume, u_ip0, u_ap0 = True, u_ip, u_ap
        if status == 2:
            u, f = iterate[:, :3], iterate[:, 3:6]  # (the last iterate)
            err = not_converged(max_iter, tol, u, f, iterate[:, 6], rn, iters)
            err.state.update(time=self._time + dt, pose=blade_new.copy(), nodes=S.copy())
            raise err
        if status == 3:
            raise ContactConvergenceError("contact set did not settle", {"nodes": cand[sel]})
        if status == 4:
            u, f = iterate[:, :3], iterate[:, 3:6]
            raise ContactJumpError(
                f"contact solution jumped {jump:.3e} m in a step (limit {limit:.3e} m)",
                {"u": u, "f": f, "time": self._time + dt, "pose": blade_new.copy(),
                 "nodes": S.copy(), "iterations": iters})
        if S.size:
            self._jinv, self._jinv_nodes = jinv, S
        self.contact_free_steps += skipped
        return (account, iters, u_ip, u_ap, None if pins is None else lam, du_ip,
                du_ap, visc, s_ip if ip_done else None, s_ap if ap_done else None)

    def _advance(self, dt: float, pose: NDArray[np.float64] | None, vx: float,
                 prescribed) -> StepResult:
        """One step of ``dt`` s (0: instantaneous) to the checked pose (y, z) (None: held) with
        slicing velocity ``vx`` m/s (see :meth:`step`)."""
        cfg = self.config
        pose_new = self._blade[:2].copy() if pose is None else pose
        ip, ap = self._ip, self._ap
        if prescribed is not None:
            idx = np.asarray(prescribed[0], dtype=np.int64).reshape(-1)
            val = np.asarray(prescribed[1], dtype=float).reshape(-1)
            if idx.shape != val.shape or not np.all(np.isfinite(val)):
                raise ValueError("prescribed must be (indices, finite values) of equal length")
            lo = idx < self.n_ip
            if np.any(~self._con_ip[idx[lo]]) or np.any(~self._con_ap[idx[~lo] - self.n_ip]):
                raise ValueError("prescribed DOFs must be constrained (see dirichlet)")
            ip.uP[idx[lo]] = val[lo]
            ap.uP[idx[~lo] - self.n_ip] = val[~lo]
            self._any_prescribed = True
        if (self._pristine and dt > 0.0 and prescribed is None and cfg.blade is not None
                and pose_new[1] < -(2.0 * cfg.h_cut + abs(pose_new[1] - self._blade[1]))):
            return self._advance_pristine(dt, pose_new, vx)
        tm = self.timing
        t0 = perf_counter()
        fac = self._factor(dt)
        t1 = perf_counter()
        tm["factor"] += t1 - t0
        p = self.prony
        # ---- prediction, pins, contact and history update (one compiled call)
        blade_new = np.array([pose_new[0], pose_new[1], self._blade[2] + vx * dt])
        soft_f = soft_s = 0.0
        early = None
        if self._soft >= 0:  # the front node's force, scaled with the edge's depth
            soft_s = min(self._soft_s, self._soft_scale(float(blade_new[1])))
            if soft_s <= 0.0 and dt > 0.0:
                # the step ends with the node's force at 0, i.e. with the node free: release it
                # now, so that this step's solve is the re-equilibration a release after the
                # step would solve again (the same system but for the new surface's contact
                # stiffnesses; one solve a row fewer)
                early = self._release_held_front()
            soft_f = soft_s * self._soft_T0
        try:
            ((f_ip, f_ap, new_anchor, ft_new, f_tissue, f_bone, moment, contact_len, n_contact,
              bone_contact, pen_energy, fric_work, w_blade, pen_new), iters, u_ip_new, u_ap_new,
             pin_forces, du_ip, du_ap, visc, s_ip, s_ap) = self._solve(fac, dt, blade_new, soft_f)
        except ContactConvergenceError:
            if early is not None:  # (a failed step leaves the model as it was)
                self._hold_front(*early)
            raise
        t2 = perf_counter()
        tm["solve"] += t2 - t1
        # rigid foundation: a stiff obstacle at z = tissue_thickness
        fo, on_base = 0.0, False
        if cfg.blade is not None and not cfg.has_bone:
            pen = blade_new[1] - cfg.tissue_thickness
            if pen > 0.0:
                on_base = True
                k_f = cfg.penalty_factor * (p.K + 4.0 / 3.0 * p.G0) / self._sym
                fo = k_f * pen  # force pushing the blade up (on blade: -z), N/m
                pen_energy += 0.5 * k_f * pen * pen
                bone_contact = True
            # rigid-foundation obstacle work (z only)
            w_blade += 0.5 * (self._fo_prev + fo) * (blade_new[1] - self._blade[1])
        self._fo_prev = fo
        # ---- energies and the new state
        L = self._L
        if self._soft >= 0 or early is not None:
            # the work of the front node's force on the body (trapezoid over the step) leaves
            # it through the separating front, like a discrete release's drop: booked as
            # removed (the edge process zone pays the fracture energy)
            j, f_old = (self._soft, self._pin_force[self._soft]) if early is None else early[:2]
            k = 2 * int(self._plane[j])
            self._E["removed"] -= 0.5 * (f_old + soft_f) * (u_ip_new[k] - ip.u[k]) * L
            self._soft_s = soft_s
            if early is not None:
                self._early_releases += 1
        parts = []  # stored-energy terms, J/m (elastic parts evaluated on demand)
        for blk, u_new, f_c, cons, du, s_ in ((ip, u_ip_new, f_ip, self._cons_ip, du_ip, s_ip),
                                              (ap, u_ap_new, f_ap, self._cons_ap, du_ap, s_ap)):
            if s_ is None:
                continue  # not updated: no DOFs, or still no antiplane motion
            if p.n_modes:
                parts.append(s_)
            Kel = self.Kel_ip if blk is ip else self.Kel_ap
            if self._any_prescribed and cons.size:
                Ku = Kel @ u_new
                fint_c = Ku[cons] + (blk.Kq[:, cons].sum(axis=0) if p.n_modes else 0.0)
                reac_new = np.zeros(blk.n)
                reac_new[cons] = fint_c - f_c[cons]
                # work of prescribed displacements (trapezoid)
                self._E["external_work"] += 0.5 * float((blk.reac + reac_new)[cons] @ du[cons]) * L
                blk.reac = reac_new
                parts.append(0.5 * float(u_new @ Ku))
            else:
                parts.append((Kel, u_new))
            blk.u = u_new
            blk.f_c = f_c
        # the forces on the body (y, z, x), N/m, in scalar code (~10x cheaper than NumPy on
        # 3-vectors); the equivalent force of the rigid foundation goes with the bone's, the
        # edge process zone's with the tissue's (the "+ 0.0" as the vector sums had it)
        ty, tz, tx = f_tissue
        by, bz, bx = f_bone
        if on_base:
            by, bz, bx = by + 0.0, bz + fo, bx + 0.0
        pz_stored = 0.0
        if self.fracture is not None and not self._pinned[0]:
            # the edge process zone (cutting force of the separating tissue, docs/cutting.md)
            fr = self.fracture
            if dt > 0.0:
                self._xi = self._slice_ratio(vx, (blade_new[1] - self._blade[1]) / dt)
                depth, Fn, Fx, diss, pz_stored = process_zone_update(  # (the half's share)
                    self._pz[0], float(blade_new[1]), self._xi, fr.G_c / self._sym,
                    fr.process_zone_length,
                    cfg.tissue_thickness, fr.slicing_law == "atkins")
                w_blade += pz_stored - self._pz[3] + diss
                self._E["fracture"] += diss * L
                self._pz[:] = (depth, Fn, Fx, pz_stored)
            pz_stored = self._pz[3]
            ty, tz, tx = ty + 0.0, tz + self._pz[1], tx + self._pz[2]
        fy, fz, fx = ty + by, tz + bz, tx + bx
        self._E["external_work"] += w_blade * L
        self._f_tissue_prev = np.array([fy, fz, fx])
        self._E["viscous"] += visc * L
        self._E["friction"] += fric_work * L
        self._E["penalty"] = pen_energy * L
        self._E["stored"] = _Stored(parts, pen_energy + pz_stored, L)
        self._blade = blade_new
        self._anchor = new_anchor
        self._ft_prev = ft_new
        self._pen_prev = pen_new
        if pin_forces is not None:  # the uncut plane's pins: its deepest |P| nodes (cut_depth)
            front = self._pin_force.size - pin_forces.shape[0]
            self._pin_force[:front] = 0.0
            self._pin_force[front:] = pin_forces[:, 0]
        if self._soft >= 0:
            self._pin_force[self._soft] = soft_f
        elif early is not None:
            self._pin_force[early[0]] = 0.0
        if bone_contact and math.isnan(self._bone_time):
            self._bone_time = self._time + dt
        if self.n_ap and self._ap_quiet:
            self._ap_quiet = not ap.u.any()
        if self._pristine:
            self._pristine = not (n_contact or ip.u.any() or (self.n_ap and ap.u.any())
                                  or self._any_prescribed or self._pz.any())
        self._time += dt
        tm["update"] += perf_counter() - t2
        tm["steps"] += 1
        # on the blade, in its (x, y, z) order, the half model's share doubled
        (s0, s1, s2), (m0, m1, m2), sym, L = self._force_scale_t, self._moment_scale_t, \
            self._sym, cfg.length_x
        F_pl = (-fx * s0, -fy * s1, -fz * s2)
        mx, my, mz = moment
        force = np.array([F_pl[0] * L, F_pl[1] * L, F_pl[2] * L])
        return StepResult(
            time=self._time, force=force, force_before_release=force,
            moment=np.array([mx * m0 * L, my * m1 * L, mz * m2 * L]),
            contact_length=contact_len * sym,
            tissue_force=np.array([-tx * s0 * L, -ty * s1 * L, -tz * s2 * L]),
            bone_force=np.array([-bx * s0 * L, -by * s1 * L, -bz * s2 * L]),
            bone_contact=bone_contact, n_contact=n_contact, iterations=iters,
            force_per_length=np.array(F_pl), cut_depth=self.cut_depth,
            remaining_thickness=cfg.tissue_thickness - float(blade_new[1]), released=0,
            energy_release_rate=np.zeros(4), friction_force=sum(ft_new.tolist()) * sym * cfg.length_x,
            account=dict(self._E))

    def _advance_pristine(self, dt: float, pose_new: NDArray[np.float64], vx: float) -> StepResult:
        """:meth:`_advance` of an untouched body (zero displacement and history, nothing
        prescribed) with the blade's edge above the undeformed surface by more than the contact
        screen's margin (2 h_cut + the step's travel): the step's solution is zero everywhere,
        so only the blade and the clock move. (An RL episode starts with the blade in the air.)
        The result equals the full step's; tests compare them."""
        cfg = self.config
        self._blade = np.array([pose_new[0], pose_new[1], self._blade[2] + vx * dt])
        self._E["penalty"] = 0.0
        self._E["stored"] = 0.0
        self._fo_prev = 0.0
        self._time += dt
        self.timing["steps"] += 1
        z3 = np.zeros(3)
        return StepResult(
            time=self._time, force=z3, moment=z3.copy(), contact_length=0.0,
            tissue_force=z3.copy(), bone_force=z3.copy(), bone_contact=False, n_contact=0,
            iterations=0, force_per_length=z3.copy(), cut_depth=self.cut_depth,
            remaining_thickness=cfg.tissue_thickness - float(pose_new[1]), released=0,
            energy_release_rate=np.zeros(4), friction_force=0.0, account=dict(self._E),
            force_before_release=z3)

    # ------------------------------------------------------------------ read access
    def _stored_bulk(self) -> float:
        """Elastic + Maxwell-spring energy per unit length, J/m."""
        e = 0.0
        for blk, Kel in ((self._ip, self.Kel_ip), (self._ap, self.Kel_ap)):
            if blk.n:
                e += 0.5 * float(blk.u @ (Kel @ blk.u))
                for i in range(self.prony.n_modes):
                    e += float(blk.q[i] @ blk.Kq[i]) / (2.0 * self.prony.G_i[i])
        return e

    @property
    def time(self) -> float:
        """Model time, s."""
        return self._time

    @property
    def symmetric_half(self) -> bool:
        """True for a cuttable model: its mesh is the half y <= y_cut of the symmetric scene
        (results are those of the whole body)."""
        return self._sym != 1.0

    @property
    def cut_depth(self) -> float:
        """Depth of the cut below the original surface, m: where the edge process zone has
        separated the tissue, or deeper where the crack ran ahead of the edge (0 without cutting
        or before initiation); once the cut plane is released down to the interface, the edge
        depth, up to tissue_thickness (reached with the edge)."""
        if not self._plane.size:
            return 0.0
        # (once the plane is released to the interface, _propagate moves _split_depth with
        # the edge, so the depth stays continuous and reaches tissue_thickness with the edge)
        return float(max(self._pz[0], self._split_depth))

    @property
    def bone_contact_time(self) -> float:
        """Model time of the first blade-bone contact since reset, s (NaN: none yet)."""
        return self._bone_time

    @property
    def blade_pose(self) -> NDArray[np.float64]:
        """(3,) blade position (y, z, x): pose and accumulated slicing travel, m."""
        return self._blade.copy()

    @property
    def active(self) -> NDArray[np.bool_]:
        """(E,) active (not removed) elements."""
        return self._active.copy()

    @property
    def active_version(self) -> int:
        """Number of changes of the active element set since construction: equal versions,
        equal sets (a cheap key for caches of anything derived from the set)."""
        return self._active_version

    @property
    def layer(self) -> NDArray[np.int8]:
        """(E,) layer of each element: 0 tissue, 1 bone."""
        return self.mesh.layer

    @property
    def energies(self) -> Energies:
        """Current energy account (J)."""
        return _energies(self._E)

    @property
    def e0(self) -> float:
        """Out-of-plane normal strain e_xx (0 in plane strain)."""
        return float(self._ip.u[2 * self.n_nodes])

    def _nodal(self, v_ip: NDArray[np.float64], v_ap: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 3) columns (x, y, z) of an in-plane / antiplane pair of DOF vectors."""
        out = np.zeros((self.n_nodes, 3))
        out[:, 1] = v_ip[0:2 * self.n_nodes:2]
        out[:, 2] = v_ip[1:2 * self.n_nodes:2]
        if self.n_ap:
            out[:, 0] = v_ap
        return out

    def deformed_positions(self, nodes: ArrayLike) -> NDArray[np.float64]:
        """(k, 2) deformed in-plane positions (y, z) of ``nodes`` (k,): reference coordinates
        plus the in-plane displacement, m."""
        nodes = np.asarray(nodes, dtype=np.int64)
        u = self._ip.u
        return self.mesh.nodes[nodes] + np.column_stack((u[2 * nodes], u[2 * nodes + 1]))

    def displacements(self) -> NDArray[np.float64]:
        """(N, 3) nodal displacements (u_x, u_y, u_z), m."""
        return self._nodal(self._ip.u, self._ap.u)

    def _reactions_now(self) -> None:
        for blk, Kel, cons in ((self._ip, self.Kel_ip, self._cons_ip),
                               (self._ap, self.Kel_ap, self._cons_ap)):
            if blk.n and cons.size:
                fint = Kel[cons] @ blk.u + (blk.Kq[:, cons].sum(axis=0) if self.prony.n_modes else 0.0)
                blk.reac = np.zeros(blk.n)
                blk.reac[cons] = fint - blk.f_c[cons]

    def reactions(self) -> NDArray[np.float64]:
        """(N, 3) support reactions on the body (x, y, z) of the last step, N/m."""
        if not self._any_prescribed:
            self._reactions_now()
        return self._nodal(self._ip.reac, self._ap.reac)

    @property
    def axial_reaction(self) -> float:
        """Reaction conjugate to e0 (the out-of-plane resultant N_xx), N/m * m = N."""
        if not self._any_prescribed:
            self._reactions_now()
        return float(self._ip.reac[2 * self.n_nodes])

    def gauss_stress(self, elements: ArrayLike | None = None) -> NDArray[np.float64]:
        """(E, 4, 6) Cauchy stress at the Gauss points, Voigt [xx, yy, zz, yz, xz, xy], Pa;
        zero for removed elements. ``elements``: indices of a subset (default: all)."""
        sel = slice(None) if elements is None else np.asarray(elements, dtype=np.int64)
        em = self._em
        Bi, Ba = em["B_ip"][sel], em["B_ap"][sel]
        dm_ip, dm_ap = self._dm_ip[sel], self._dm_ap[sel]
        u_ip = self._ip.u[dm_ip]  # (E, 9)
        eps = np.einsum("egij,ej->egi", Bi, u_ip)
        Q_ip = self._ip.q.sum(axis=0)[dm_ip] if self.prony.n_modes else None
        epq = np.einsum("egij,ej->egi", Bi, Q_ip) if Q_ip is not None else 0.0
        if self.n_ap:
            eps = eps + np.einsum("egij,ej->egi", Ba, self._ap.u[dm_ap])
            if Q_ip is not None:
                epq = epq + np.einsum("egij,ej->egi", Ba, self._ap.q.sum(axis=0)[dm_ap])
        bone = (self.mesh.layer[sel] == BONE)[:, None, None]
        K = np.where(bone, self.K_bone, self.prony.K)
        G = np.where(bone, self.G_bone, self.prony.G_inf)
        theta = eps @ M_VEC
        sig = K * theta[..., None] * M_VEC + G * (eps @ D_G.T)
        if Q_ip is not None:
            sig = sig + np.where(bone, 0.0, 1.0) * (epq @ D_G.T)
        sig[~self._active[sel]] = 0.0
        return sig

    def element_stress(self, elements: ArrayLike | None = None) -> NDArray[np.float64]:
        """(E, 6) element-mean stress (Gauss-point average), Voigt, Pa (``elements``: subset)."""
        return self.gauss_stress(elements).mean(axis=1)

    def tresca(self, elements: ArrayLike | None = None) -> NDArray[np.float64]:
        """(E,) Tresca (maximum shear) stress (sigma_max - sigma_min) / 2 of the element-mean
        stress, Pa (``elements``: subset)."""
        return _tresca(self.element_stress(elements))
