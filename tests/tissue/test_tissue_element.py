"""Mesh, element, assembly and linear solve: patch tests, locking, confined compression."""

from __future__ import annotations

import numpy as np
import pytest

from analytics.materials import DEFAULT_TISSUE, PronyMaterial
from envs.tissue import TissueConfig, TissueModel, build_mesh
from envs.tissue.element import D_G, M_VEC, element_matrices
from envs.tissue.mesh import BONE, TISSUE

from tissue_helpers import block_config, block_mesh, uniaxial_block, uniaxial_stress

ELASTIC = PronyMaterial(E_inf=1.0e6, nu0=0.3, name="elastic")


def test_default_mesh_is_graded_and_layered():
    cfg = TissueConfig()
    mesh = build_mesh(cfg)
    dy = np.diff(mesh.ys)
    band = np.abs(0.5 * (mesh.ys[1:] + mesh.ys[:-1]) - cfg.y_cut) < cfg.band_halfwidth
    # band elements are the requested size, the far field coarser but never above h_max
    assert np.allclose(dy[band], cfg.h_cut, rtol=1e-9)
    assert dy.max() <= cfg.h_max * (1 + 1e-9) and dy.max() > 3 * cfg.h_cut
    assert mesh.ys[0] == 0.0 and mesh.ys[-1] == pytest.approx(cfg.width, rel=1e-15)
    assert mesh.zs[-1] == pytest.approx(cfg.depth, rel=1e-15)
    zc = mesh.nodes[mesh.elements].mean(axis=1)[:, 1]
    assert np.all((zc < cfg.tissue_thickness) == (mesh.layer == TISSUE))
    assert np.any(mesh.layer == BONE)
    # deterministic and exact total area
    again = build_mesh(cfg)
    assert np.array_equal(mesh.nodes, again.nodes) and np.array_equal(mesh.elements, again.elements)
    assert np.sum(mesh.element_size() ** 2) == pytest.approx(cfg.width * cfg.depth, rel=1e-12)
    rigid = build_mesh(TissueConfig(foundation="rigid"))
    assert np.all(rigid.layer == TISSUE)


def test_element_matrices_symmetric_rigid_modes_and_decoupled():
    mesh = block_mesh(1e-3, 1e-3, 1, 1, distort=0.0)
    X = mesh.nodes[mesh.elements]
    X = X + np.array([[0, 0], [0.1e-3, 0.05e-3], [0.2e-3, 0], [0, -0.1e-3]])  # distort
    em = element_matrices(X)
    for k in ("KG_ip", "KV_ip", "KG_ap"):
        assert np.allclose(em[k], np.swapaxes(em[k], 1, 2), atol=1e-14 * np.abs(em[k]).max())
    # rigid translations and in-plane rotation: zero energy (e0 = 0)
    xy = X[0]
    modes = [np.r_[np.tile([1.0, 0.0], 4), 0.0], np.r_[np.tile([0.0, 1.0], 4), 0.0],
             np.r_[np.column_stack([-xy[:, 1], xy[:, 0]]).ravel(), 0.0]]
    K = em["KG_ip"][0] + 3.0 * em["KV_ip"][0]
    for v in modes:
        assert np.abs(K @ v).max() < 1e-10 * np.abs(K).max() * np.abs(v).max()
    assert np.abs(em["KG_ap"][0] @ np.ones(4)).max() < 1e-12 * np.abs(em["KG_ap"]).max()
    # B-bar: one dilatation per element (rank-1 volumetric matrix)
    assert np.linalg.matrix_rank(em["KV_ip"][0], tol=1e-10 * np.abs(em["KV_ip"][0]).max()) == 1
    assert np.allclose(D_G @ M_VEC, 0.0)


@pytest.mark.parametrize("material", [ELASTIC, DEFAULT_TISSUE], ids=["elastic", "prony"])
def test_patch_test_linear_field_is_exact(material):
    """A linear displacement field prescribed on the boundary of a distorted mesh is reproduced
    exactly in the interior and gives a uniform stress (to round-off: tolerance 1e-9 relative,
    ~1e6 x machine epsilon for a condition number ~1e4 and a few hundred steps)."""
    mesh = block_mesh(1e-3, 1e-3, 4, 4, distort=0.3, seed=3)
    cfg = block_config(material, slicing=True)
    X = mesh.nodes
    tol = 1e-12
    bnd = np.flatnonzero((X[:, 0] < tol) | (X[:, 0] > 1e-3 - tol) | (X[:, 1] < tol)
                         | (X[:, 1] > 1e-3 - tol))
    model = TissueModel(cfg, mesh=mesh, dirichlet={"x": bnd, "y": bnd, "z": bnd})
    A = np.array([[1e-3, 2e-3, -0.5e-3], [0.7e-3, -1.5e-3, 0.4e-3]])  # rows: u_y, u_z; cols: 1,y,z
    Ax = np.array([0.2e-3, 1.1e-3, -0.6e-3])

    def field(s):
        uy = s * (A[0, 0] * 1e-3 + A[0, 1] * X[:, 0] + A[0, 2] * X[:, 1])
        uz = s * (A[1, 0] * 1e-3 + A[1, 1] * X[:, 0] + A[1, 2] * X[:, 1])
        ux = s * (Ax[0] * 1e-3 + Ax[1] * X[:, 0] + Ax[2] * X[:, 1])
        return ux, uy, uz

    dofs = np.concatenate([model.dof(bnd, "y"), model.dof(bnd, "z"), model.dof(bnd, "x")])
    for k in range(1, 6):
        s = 0.2 * k
        ux, uy, uz = field(s)
        model.step(0.5, prescribed=(dofs, np.concatenate([uy[bnd], uz[bnd], ux[bnd]])))
    ux, uy, uz = field(1.0)
    U = model.displacements()
    scale = np.abs(U).max()
    assert np.abs(U[:, 0] - ux).max() < 1e-9 * scale
    assert np.abs(U[:, 1] - uy).max() < 1e-9 * scale
    assert np.abs(U[:, 2] - uz).max() < 1e-9 * scale
    sig = model.gauss_stress().reshape(-1, 6)
    assert np.abs(sig - sig[0]).max() < 1e-8 * np.abs(sig).max()
    if material.is_elastic:
        K, G = material.bulk_modulus, material.E0 / (2 * (1 + material.nu0))
        eps = np.array([0.0, A[0, 1], A[1, 2], A[0, 2] + A[1, 1], Ax[2], Ax[1]])
        expect = K * eps[:3].sum() * M_VEC + G * D_G @ eps
        assert np.allclose(sig[0], expect, rtol=1e-9, atol=1e-9 * np.abs(expect).max())


def test_confined_compression_nearly_incompressible():
    """nu = 0.499, fully confined (rollers, plane strain): sigma_zz = (K + 4G/3) eps exactly for
    any element; B-bar must not add spurious stiffness. Tolerance 1% (issue); achieved ~1e-10."""
    mat = PronyMaterial(E_inf=1.0e6, nu0=0.499)
    mesh = block_mesh(1e-3, 1e-3, 4, 4, distort=0.25, seed=1)
    cfg = block_config(mat, slicing=False)
    X = mesh.nodes
    tol = 1e-12
    sides = np.flatnonzero((X[:, 0] < tol) | (X[:, 0] > 1e-3 - tol))
    bottom = np.flatnonzero(X[:, 1] > 1e-3 - tol)
    top = np.flatnonzero(X[:, 1] < tol)
    model = TissueModel(cfg, mesh=mesh, dirichlet={"y": sides, "z": np.concatenate([bottom, top])})
    eps = 0.01
    model.step(1.0, prescribed=(model.dof(top, "z"), np.full(top.size, eps * 1e-3)))
    K, G = mat.bulk_modulus, mat.E0 / (2 * (1 + mat.nu0))
    sig_top = model.reactions()[top, 2].sum() / 1e-3  # traction on top = -sigma_zz, compression
    expect = (K + 4.0 * G / 3.0) * eps
    assert sig_top == pytest.approx(expect, rel=1e-2)
    assert sig_top == pytest.approx(expect, rel=1e-8)


def _footing_force(volumetric: str, n: int, nu: float = 0.499) -> float:
    """Rigid bonded footing on a quarter of the top of a block; reaction per unit length."""
    mat = PronyMaterial(E_inf=1.0e6, nu0=nu)
    mesh = block_mesh(4e-3, 2e-3, 2 * n, n)
    cfg = block_config(mat, slicing=False, volumetric=volumetric, width=4e-3, tissue_thickness=2e-3)
    X = mesh.nodes
    tol = 1e-12
    bottom = np.flatnonzero(X[:, 1] > 2e-3 - tol)
    sides = np.flatnonzero((X[:, 0] < tol) | (X[:, 0] > 4e-3 - tol))
    foot = np.flatnonzero((X[:, 1] < tol) & (X[:, 0] <= 1e-3 + tol))
    model = TissueModel(cfg, mesh=mesh, dirichlet={"y": np.concatenate([bottom, sides, foot]),
                                                   "z": np.concatenate([bottom, foot])})
    model.step(1.0, prescribed=(model.dof(foot, "z"), np.full(foot.size, 1e-6)))
    return float(model.reactions()[foot, 2].sum())


def test_bbar_is_locking_free_and_full_integration_locks():
    """Footing on a nu = 0.499 block. The B-bar force converges under refinement (coarse within
    10% of a 4x finer mesh: the footing edge singularity limits convergence to O(h^0.5)), while
    full 2x2 integration of the volumetric term locks: at least 1.5x too stiff on the coarse mesh."""
    ref = _footing_force("bbar", 16)
    coarse = _footing_force("bbar", 4)
    locked = _footing_force("full", 4)
    assert abs(coarse / ref - 1.0) < 0.10
    assert locked / ref > 1.5
    # at nu = 0.3 both integrations agree closely (no locking to remove)
    assert _footing_force("full", 4, nu=0.3) / _footing_force("bbar", 4, nu=0.3) < 1.10


def test_generalized_plane_strain_uniaxial_elastic():
    """Free e_xx: uniaxial stress gives sigma_zz = E eps and e_xx = -nu eps (1e-10: round-off)."""
    model, top = uniaxial_block(ELASTIC)
    eps = 1e-3
    model.step(1.0, prescribed=(top, np.full(top.size, -eps * 1e-3)))
    assert uniaxial_stress(model, top) == pytest.approx(ELASTIC.E0 * eps, rel=1e-10)
    assert model.e0 == pytest.approx(-ELASTIC.nu0 * eps, rel=1e-10)
    assert abs(model.axial_reaction) < 1e-9 * ELASTIC.E0 * eps * 1e-3


def test_banded_solver_orderings_and_sweeps_match_splu():
    """The graded mesh's sweep order halves the RCM band; the axpy-oriented banded sweeps (one and
    several right-hand sides, unit loads) agree with SuperLU to round-off, and a factor over the
    two-copy limit (dpbtrs path) gives the same solution."""
    import scipy.sparse.linalg as spla

    from envs.tissue import BladeConfig
    from envs.tissue import solver as slv

    cfg = TissueConfig(h_cut=0.1e-3, tissue_growth=1.25, band_halfwidth=1.2e-3,
                       blade=BladeConfig(kind="punch", width=2e-3))
    model = TissueModel(cfg)
    fac = model._factor(0.01)
    f = model._free_ip
    K = (model.Kel_ip + fac.sumGg * model.KG_ip).tocsr()[f][:, f]
    rcm = slv.SPDSolver(K)
    assert fac.lu_ip.kind == "banded" and fac.lu_ip.bandwidth < 0.6 * rcm.bandwidth
    ref = spla.splu(K.tocsc())
    rng = np.random.default_rng(3)
    b = rng.standard_normal(K.shape[0])
    B = np.zeros((K.shape[0], 4))
    B[rng.choice(K.shape[0], 4, replace=False), np.arange(4)] = 1.0  # unit loads
    B[:, 3] += b  # and one dense column
    for lu in (fac.lu_ip, rcm):
        x = lu.solve(b)
        assert np.allclose(x, ref.solve(b), rtol=0, atol=1e-12 * np.abs(x).max())
        assert np.array_equal(lu.solve_ordered(b[lu.order]), x[lu.order])
        X = lu.solve(B)
        assert np.allclose(X, ref.solve(B), rtol=0, atol=1e-12 * np.abs(X).max())
    limit = slv._TWO_COPY_BYTES
    try:
        slv._TWO_COPY_BYTES = 0
        one_copy = slv.SPDSolver(K, orders=(fac.lu_ip.order,))
    finally:
        slv._TWO_COPY_BYTES = limit
    assert one_copy._cu is None and one_copy.bandwidth == fac.lu_ip.bandwidth
    X = fac.lu_ip.solve(B)
    assert np.allclose(one_copy.solve(B), X, rtol=0, atol=1e-12 * np.abs(X).max())


def test_many_rhs_band_pass_and_compiled_csr_product_match_the_library_ones():
    """From _MANY_RHS columns on, SPDSolver.solve runs one compiled pass over the factor for all
    of them (the compliance columns of a punch's ~45 nodes): same columns as the per-column dtbsv
    sweeps (bit-identical where dtbsv's axpy uses FMA, as on the development machine; 1e-14 is
    allowed for other BLAS builds), also for a factor kept once (no upper copy). The compiled
    CSR product of the history step sums in SciPy's order: the same numbers."""
    import scipy.sparse as sp

    from envs.tissue import BladeConfig
    from envs.tissue import solver as slv
    from envs.tissue.kernels import csr_matvec

    cfg = TissueConfig(h_cut=0.1e-3, tissue_growth=1.25, band_halfwidth=1.2e-3,
                       blade=BladeConfig(kind="punch", width=2e-3))
    model = TissueModel(cfg)
    fac = model._factor(0.01)
    lu = fac.lu_ip
    n, k = lu.n, 3 * slv._MANY_RHS
    rng = np.random.default_rng(5)
    B = np.zeros((n, k))
    B[rng.choice(n, k, replace=False), np.arange(k)] = 1.0  # unit loads
    B[:, -1] = rng.standard_normal(n)  # and one dense column
    X = lu.solve(B)
    Bp = B[lu.order]
    cols = np.column_stack([lu._sweeps(Bp[:, c].copy(), int(np.flatnonzero(Bp[:, c])[0]))
                            for c in range(k)])[lu._iperm]
    assert np.allclose(X, cols, rtol=0, atol=1e-14 * np.abs(cols).max())
    f = model._free_ip
    K = (model.Kel_ip + fac.sumGg * model.KG_ip).tocsr()[f][:, f]
    limit = slv._TWO_COPY_BYTES
    try:
        slv._TWO_COPY_BYTES = 0
        one_copy = slv.SPDSolver(K, orders=(lu.order,))
    finally:
        slv._TWO_COPY_BYTES = limit
    assert one_copy._cu is None
    assert np.allclose(one_copy.solve(B), X, rtol=0, atol=1e-12 * np.abs(X).max())
    # the band placed straight from the order positions (canonical K) is the factor of the
    # permuted copy (the path for K with duplicate entries: each entry here split in halves)
    rows = [np.r_[K.indptr[i]:K.indptr[i + 1]] for i in range(n)]
    take = np.concatenate([np.r_[r, r] for r in rows])
    split = sp.csr_matrix((0.5 * K.data[take], K.indices[take], 2 * K.indptr), shape=K.shape)
    assert not split.has_canonical_format
    assert np.array_equal(slv.SPDSolver(split, orders=(lu.order,))._c, lu._c)
    for A in (model.KG_ip, model.KG_ap):
        x = rng.standard_normal(A.shape[0])
        # SciPy's C++ loop may fuse multiply-adds (FMA, e.g. on arm64) where numba does not:
        # equal within the rounding bound of a k-term dot product, k eps (|A| |x|) per row
        k = np.diff(A.indptr).max()
        bound = k * np.finfo(float).eps * (abs(A) @ np.abs(x))
        assert np.all(np.abs(csr_matvec(A.indptr, A.indices, A.data, x) - A @ x) <= bound)
