"""Rigid blade contact: indentation vs analytic strip load, relaxation, friction, bone (issue 3,
items 5-7)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from analytics.halfspace import elastic_stress
from analytics.materials import DEFAULT_TISSUE, PronyMaterial
from envs.tissue import BladeConfig, TissueConfig, TissueModel
from envs.tissue.blade import blade_core, signed_distance
from envs.tissue.contact import nodal_forces, solve_contact
from envs.tissue.kernels import _lu_solve_small, contact_newton, edge_normals, gaps
from envs.tissue.mesh import BONE, kerf_elements

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import study_punch_corner as punch_study  # noqa: E402

ELASTIC = PronyMaterial(E_inf=6.9e5, nu0=0.45)
B = 0.5e-3  # punch half-width, m


def indentation_config(mat, h=0.05e-3, mu=0.0, slicing=False):
    """Thick layer (20 mm = 40 b) on a rigid base, 40 mm wide: a half-space for depths of a few b."""
    return TissueConfig(width=40e-3, tissue_thickness=20e-3, foundation="rigid", material=mat,
                        h_cut=h, band_halfwidth=1.5e-3, h_max=2e-3, growth=1.25, tissue_growth=1.1,
                        slicing=slicing, blade=BladeConfig(kind="punch", width=2 * B, mu=mu),
                        initial_pose=(20e-3, -1e-5))


def test_blade_signed_distance_and_kernel_agree():
    rng = np.random.default_rng(0)
    for kind in ("wedge", "punch"):
        v, r = blade_core(kind, 30.0, 25e-6, 1e-3, 2e-3, 0.1e-3 if kind == "punch" else 0.0)
        P = rng.uniform(-2e-3, 1e-3, size=(500, 2))
        d, n = signed_distance(P, v, r)
        d2 = gaps(P, 0.0, 0.0, v, edge_normals(v), r)
        assert np.allclose(d, d2, atol=1e-15)
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        # the gradient of the signed distance is the normal (central differences away from kinks)
        hh = 1e-9
        gy = (signed_distance(P + [hh, 0], v, r)[0] - signed_distance(P - [hh, 0], v, r)[0]) / (2 * hh)
        gz = (signed_distance(P + [0, hh], v, r)[0] - signed_distance(P - [0, hh], v, r)[0]) / (2 * hh)
        ok = np.abs(np.hypot(gy, gz) - 1.0) < 1e-4
        assert ok.mean() > 0.9
        assert np.allclose(np.column_stack([gy, gz])[ok], n[ok], atol=1e-4)
    # wedge: the lowest point is the pose point; edge radius 25 um
    v, r = blade_core("wedge", 30.0, 25e-6, 1e-3, 0, 0)
    assert signed_distance(np.array([[0.0, 1e-6]]), v, r)[0][0] == pytest.approx(1e-6, abs=1e-15)


def test_a_node_of_a_sharp_blade_meets_its_entry_face():
    """Sharp flat punch (r = 0), 0.5 mm wide, corner at y = -c = -0.25 mm. A node under the
    corner that entered from below (its anchor at the corner itself, or 1 um below it) meets the
    bottom even where the flank is nearer (0.1 um vs 5 um): gap = -5 um along +z; so does one
    a round-off (1 nm) past the corner (the bottom's half-plane: held there by friction, it
    must not drop out of contact). A node beside the flank that entered sideways (anchor 1 um
    left of it, 50 um up) meets the flank although the bottom is nearer. A node whose anchor is
    beyond the corner (1 um left of it and 1 um below) is outside the blade when 1 nm past the
    corner (the blade's own distance). The NumPy and the compiled law agree (forces to
    round-off), and the Jacobian is the flat face's (finite differences)."""
    v, r = blade_core("punch", 30.0, 0.0, 1e-3, 0.5e-3, 0.0)
    c = 0.25e-3
    X = np.array([[-c + 1e-7, -5e-6], [-c + 1e-7, -5e-6], [-c + 1e-7, -5e-6], [-c + 2e-7, -3e-6],
                  [-c - 1e-9, -5e-6], [-c - 1e-9, -5e-6]])
    m = X.shape[0]
    u = np.zeros((m, 3))
    bp = np.zeros(3)
    anc = np.array([[-c, 0.0, 0.0], [-c, 1e-6, 0.0], [-c - 1e-6, -5e-5, 0.0],
                    [-c - 1e-6, -5e-5, 0.0], [-c, 0.0, 0.0], [-c - 1e-6, 1e-6, 0.0]])
    kn = np.full(m, 1e10)
    f, J, gap, n2, *_ = nodal_forces(X, u, bp, v, r, anc, kn, 0.1 * kn, 0.3)
    assert np.allclose(n2, [[0, 1], [0, 1], [-1, 0], [-1, 0], [0, 1], [-1, 0]])
    assert np.allclose(gap, [-5e-6, -5e-6, -1e-7, -2e-7, -5e-6, 1e-9], rtol=1e-6, atol=0)
    # without the entry point, the nearest face: the flank
    assert np.allclose(signed_distance(X, v, r)[1], [[-1, 0]] * m)
    from envs.tissue.kernels import _forces
    fk, jk = np.zeros((m, 3)), np.zeros((m, 3, 3))
    _forces(X, u, bp, v, edge_normals(v), r, anc, kn, 0.1 * kn, 0.3, fk, jk, np.zeros(m),
            np.zeros((m, 2)), np.zeros((m, 3)), np.zeros(m), np.zeros(m, dtype=bool))
    assert np.allclose(fk, f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
    assert np.allclose(jk, J, rtol=1e-10, atol=1e-10 * np.abs(J).max())
    h = 1e-12  # below every distance to a switch of the law (1 nm): it is smooth there
    Jn = np.zeros_like(J)
    for k in range(3):
        du = np.zeros_like(u)
        du[:, k] = h
        Jn[:, :, k] = (nodal_forces(X, u + du, bp, v, r, anc, kn, 0.1 * kn, 0.3)[0]
                       - nodal_forces(X, u - du, bp, v, r, anc, kn, 0.1 * kn, 0.3)[0]) / (2 * h)
    assert np.abs(J - Jn).max() < 1e-6 * np.abs(Jn).max()


def test_contact_law_jacobian_matches_finite_differences():
    v, r = blade_core("wedge", 30.0, 25e-6, 1e-3, 0, 0)
    X = np.array([[0.0, 0.0], [1e-5, 0], [0.3e-4, 0.0]])
    u = np.array([[1e-6, -2e-6, 3e-6], [2e-6, -1e-6, -1e-6], [0, -1e-6, 1e-6]])
    bp = np.array([0, 1e-6, 0.0])
    anc = np.array([[0, 0, 0.0], [1e-5, -1e-6, 2e-6], [0, 0, -1e-5]])
    kn = np.full(3, 1e8)
    for mu in (0.3, 1e3):  # slip and stick
        f, J, *_ = nodal_forces(X, u, bp, v, r, anc, kn, kn, mu)
        Jn = np.zeros_like(J)
        h = 1e-12
        for k in range(3):
            du = np.zeros_like(u)
            du[:, k] = h
            Jn[:, :, k] = (nodal_forces(X, u + du, bp, v, r, anc, kn, kn, mu)[0]
                           - nodal_forces(X, u - du, bp, v, r, anc, kn, kn, mu)[0]) / (2 * h)
        assert np.abs(J - Jn).max() < 1e-6 * np.abs(Jn).max()
        # the compiled kernel implements the same law
        from envs.tissue.kernels import _forces
        m = X.shape[0]
        fk, jk = np.zeros((m, 3)), np.zeros((m, 3, 3))
        _forces(X, u, bp, v, edge_normals(v), r, anc, kn, kn, mu, fk, jk, np.zeros(m),
                np.zeros((m, 2)), np.zeros((m, 3)), np.zeros(m), np.zeros(m, dtype=bool))
        assert np.allclose(fk, f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
        assert np.allclose(jk, J, rtol=1e-10, atol=1e-10 * np.abs(J).max())


def _axis_stress(model, z_target, h):
    S = model.element_stress()
    C = model.mesh.nodes[model.mesh.elements].mean(axis=1)
    near = np.abs(C[:, 0] - 20e-3) < h
    j = np.argmin(np.abs(C[near, 1] - z_target))
    z = C[near, 1][j]
    sel = near & (np.abs(C[:, 1] - z) < 1e-12)
    return z, float(S[sel, 2].mean())


def _punch_sigma_zz(P, z, n=400):
    """Rigid frictionless flat punch on a half-space (plane strain): p(s) = P / (pi sqrt(b^2 -
    s^2)) superposed with Flamant's sigma_zz = -2 p z^3 / (pi (s^2 + z^2)^2) (Johnson 1985, 2.2 and
    5.2), by Gauss-Chebyshev quadrature (exact to round-off for n = 400)."""
    th = (np.arange(n) + 0.5) * np.pi / n
    s = B * np.cos(th)
    return -(2 * z ** 3 * P / np.pi ** 2) * (np.pi / n) * np.sum(1.0 / (s * s + z * z) ** 2)


def test_indentation_stress_under_punch_matches_strip_load():
    """Flat punch (2b = 1 mm) pressed 20 um into a 40 b thick layer. sigma_zz on the axis at
    depth z vs the rigid-punch half-space solution: within 1% at z ~ 2b, 3b, 4b, 6b (measured
    -0.5 / -0.3 / -0.1 / +0.2%: the mesh (h = b/10) resolves the edge singularity to ~0.5% at 2b
    once the nodes under the corners carry their share; the finite layer and width (40 b)
    change the stress by < 0.2% at these depths). Against the Stage I analytics (uniform
    pressure on a long strip, a = 1000 b) the FE must approach it with depth (the two pressure
    distributions differ by 6.9% at 2b and 0.9% at 6b, Saint-Venant): within 8% at 2b and 2% at
    6b (that difference plus the 1% above)."""
    h = 0.05e-3
    model = TissueModel(indentation_config(ELASTIC, h=h))
    for k in range(1, 5):
        res = model.step(0.01, (20e-3, 0.02e-3 * k / 4))
    P = -res.force_per_length[2]  # N/m pressing on the tissue
    assert P > 0 and res.n_contact >= 2 * B / h
    assert res.contact_length == pytest.approx(2 * B + h, rel=1e-9)  # tributary lengths of nodes
    assert abs(res.force_per_length[1]) < 1e-8 * P  # symmetric: no lateral force
    tol = {2: 0.01, 3: 0.01, 4: 0.01, 6: 0.01}
    for m, tl in tol.items():
        z, fe = _axis_stress(model, m * B, h)
        assert fe == pytest.approx(_punch_sigma_zz(P, z), rel=tl)
    for m, tl in ((2, 0.08), (6, 0.02)):
        z, fe = _axis_stress(model, m * B, h)
        uniform = elastic_stress(np.array([[0.0, 0.0, z]]), 1000 * B, B, ELASTIC.nu0, p=P / (2 * B))
        assert fe == pytest.approx(float(uniform[0, 2]), rel=tl)


#: N/m, the converged force of the sharp punch of punch_study at its TIMES (0.25 s ... 1000 s):
#: first-order Richardson from the pressing default mesh's nested refinements to h_cut / 8
#: (`python benchmarks/study_punch_corner.py`; the observed order, 1.17, gives values 0.03%
#: higher, and the punch prescribed as displacements instead of contact extrapolates to these
#: within 1e-5)
SHARP_PUNCH_FORCE = (11.9976, 23.9692, 47.8361, 47.4376, 46.3639, 44.9164, 41.7273, 38.9824,
                     36.0052, 32.9057)


def test_sharp_punch_force_on_the_pressing_mesh():
    """Issue 17: a sharp frictionless flat punch 0.5 mm wide pressed 0.1 mm into the default
    tissue layer in 1 s and held to 1000 s, on the pressing default mesh (pressing_config(),
    h_cut = 0.05 mm), against the converged force SHARP_PUNCH_FORCE: within 1.5% (the issue's
    bound) at all ten times, and from above (measured +1.28 .. +1.30%; the punch prescribed as
    displacements on the same mesh: +1.30%). Before the nodes under the corners belonged to the
    bottom face (they were pushed sideways by the flank) it was -5.8 .. -6.1%, from below."""
    err = punch_study.punch_history(0) / np.array(SHARP_PUNCH_FORCE) - 1.0
    assert np.all(err > 0.0) and np.all(err < 0.015)


def test_held_indentation_force_relaxes_as_viscoelastic_solution():
    """Step indentation held for 1000 s. The contact width is fixed (flat punch), so the force
    follows the correspondence principle; it is compared with the quasi-elastic solution
    F(t) = F_el(G(t), K) (Schapery 1962), computed by elastic FE runs at each t. The quasi-elastic
    error is of order the squared log-slope of G(t), here < 1e-3 (measured 8e-4 at 1000 s);
    tolerance 2e-3. The relaxed force lies between E(t)/E0 and 1 (constant K relaxes less)."""
    cfg = indentation_config(DEFAULT_TISSUE, h=0.1e-3)
    model = TissueModel(cfg)
    F0 = model.jump((20e-3, 0.02e-3)).force[2]
    K = DEFAULT_TISSUE.bulk_modulus

    def f_el(G):
        mat = PronyMaterial(E_inf=9 * K * G / (3 * K + G), K=K)
        return TissueModel(indentation_config(mat, h=0.1e-3)).jump((20e-3, 0.02e-3)).force[2]

    assert f_el(DEFAULT_TISSUE.G0) == pytest.approx(F0, rel=1e-9)
    for t_end, dt in ((10.0, 0.1), (100.0, 1.0), (1000.0, 10.0)):
        while model.time < t_end - 1e-9:
            res = model.step(dt)
        ratio = res.force[2] / F0
        G = float(DEFAULT_TISSUE.shear_relaxation_modulus(t_end))
        assert ratio == pytest.approx(f_el(G) / F0, rel=2e-3)
        assert float(DEFAULT_TISSUE.relaxation_modulus(t_end)) / DEFAULT_TISSUE.E0 < ratio < 1.0


def _sliding_model(mu):
    # width 1.1 mm: the contact nodes (spacing 0.25 mm) lie under the flat bottom, none at a
    # corner, so every contact normal is vertical and sum |f_N| = |F_z|
    cfg = TissueConfig(material=ELASTIC, slicing=True, h_cut=0.25e-3,
                       blade=BladeConfig(kind="punch", width=1.1e-3, mu=mu))
    return TissueModel(cfg), cfg


def test_sliding_gives_coulomb_force():
    """Press a punch 0.1 mm, then slice along x at 10 mm/s: once every contact node slides,
    F_x = -mu |F_z| (the in-plane stick force left from pressing decays geometrically): 1e-3."""
    mu = 0.3
    model, cfg = _sliding_model(mu)
    for k in range(1, 11):
        model.step(0.01, (cfg.y_cut, 0.1e-3 * k / 10 - 1e-5))
    for _ in range(100):
        res = model.step(0.01, (cfg.y_cut, 0.1e-3 - 1e-5), (0.01, 0.0, 0.0))
    Fx, Fz = res.force[0], res.force[2]
    assert Fz < 0 and Fx < 0  # tissue pushes the blade up (-z) and resists slicing (+x motion)
    assert Fx == pytest.approx(mu * Fz, rel=1e-3)
    assert res.energies.friction > 0
    # slicing in -x reverses F_x
    for _ in range(100):
        res = model.step(0.01, (cfg.y_cut, 0.1e-3 - 1e-5), (-0.01, 0.0, 0.0))
    assert res.force[0] == pytest.approx(-mu * res.force[2], rel=1e-3)
    # frictionless: no slicing force
    model0, _ = _sliding_model(0.0)
    for k in range(1, 11):
        model0.step(0.01, (cfg.y_cut, 0.1e-3 * k / 10 - 1e-5))
    res0 = model0.step(0.01, (cfg.y_cut, 0.1e-3 - 1e-5), (0.01, 0.0, 0.0))
    assert res0.force[0] == 0.0 and res0.energies.friction == 0.0


def test_stick_below_threshold():
    """A 20 um slicing displacement needs less than mu F_z: the tissue sticks to the blade (no
    friction dissipation, surface u_x follows the blade to within the penalty stretch, < 1%)."""
    mu = 0.5
    model, cfg = _sliding_model(mu)
    for k in range(1, 11):
        model.step(0.01, (cfg.y_cut, 0.1e-3 * k / 10 - 1e-5))
    dx = 20e-6
    for _ in range(5):
        res = model.step(0.01, (cfg.y_cut, 0.1e-3 - 1e-5), (dx / 0.05, 0.0, 0.0))
    assert abs(res.force[0]) < mu * abs(res.force[2])
    assert abs(res.force[0]) > 0.05 * mu * abs(res.force[2])
    assert res.energies.friction == 0.0
    ux = model.displacements()[:, 0]
    X = model.mesh.nodes
    under = (np.abs(X[:, 0] - cfg.y_cut) < 0.4e-3) & (X[:, 1] == 0.0)
    assert np.allclose(ux[under], dx, rtol=1e-2)


def _slot_model(depth, foundation="bone"):
    cfg = TissueConfig(slicing=False, foundation=foundation, material=ELASTIC,
                       blade=BladeConfig(kind="punch", width=0.4e-3, mu=0.0),
                       initial_pose=(7.5e-3, depth - 1e-5))
    model = TissueModel(cfg)
    model.set_active(~kerf_elements(model.mesh, cfg.y_cut, 0.5e-3, depth))
    return model, cfg


def _slot_stiffness(depth, foundation="bone"):
    model, cfg = _slot_model(depth, foundation)
    d = np.array([5e-6, 10e-6])
    F = [model.step(0.01, (cfg.y_cut, depth - 1e-5 + di)).force[2] for di in (1e-5,) + tuple(d + 1e-5)]
    return -(F[2] - F[1]) / (d[1] - d[0]), model


def test_stiffness_rises_toward_bone_and_bone_contact_flag():
    """Punch (0.4 mm) at the bottom of a pre-cut slot (element removal, as erosion will do) at
    increasing depth in the 5 mm tissue: the contact stiffness rises monotonically and ever faster
    as the tissue left under the blade thins (measured x2.85 with one 0.25 mm row left), then
    jumps by > 1000x (bone, 15 GPa) when the slot reaches the bone and bone contact is flagged
    with the force carried by bone nodes."""
    depths = [0.0, 1e-3, 2e-3, 3e-3, 4e-3, 4.5e-3, 4.75e-3]
    k = []
    for dep in depths:
        kk, model = _slot_stiffness(dep)
        k.append(kk)
    k = np.array(k)
    slope = np.diff(k) / np.diff(depths)
    assert np.all(np.diff(k) > 0) and np.all(np.diff(slope) > 0) and k[-1] / k[0] > 2.5
    model, cfg = _slot_model(5e-3)
    res = model.step(0.01, (cfg.y_cut, 5e-3 + 0.2e-6))
    assert res.bone_contact and res.bone_force[2] < 0
    assert np.allclose(res.force, res.bone_force + res.tissue_force)
    assert abs(res.tissue_force[2]) < 1e-6 * abs(res.bone_force[2])
    kb, _ = _slot_stiffness(5e-3 - 1e-9)
    assert kb > 1000 * k[-1]
    # before touching: no bone flag
    model, cfg = _slot_model(4.5e-3)
    assert not model.step(0.01, (cfg.y_cut, 4.5e-3 + 5e-6)).bone_contact


def test_rigid_foundation_obstacle_flags_bone():
    model, cfg = _slot_model(5e-3, foundation="rigid")
    assert not np.any(model.layer == BONE)
    res = model.step(0.01, (cfg.y_cut, 5e-3 + 1e-6))
    assert res.bone_contact and res.bone_force[2] < 0


def _wedge_force(offset, contact_edge_radius):
    cfg = TissueConfig(blade=BladeConfig(mu=0.3), contact_edge_radius=contact_edge_radius,
                       slicing=False)
    model = TissueModel(cfg)
    for k in range(1, 26):
        res = model.step(0.01, (cfg.y_cut + offset, 0.5e-3 * k / 25))
    return -res.force[2]


def test_wedge_force_does_not_depend_on_position_between_nodes():
    """With the mesh-aware contact edge radius (max(r, h_cut)) a wedge pressed 0.5 mm deep at 0,
    h/4 and h/2 from a surface node gives the same force within 5% (measured 2.6%); with the
    physical 25 um edge the edge slips between two nodes and meets almost no resistance."""
    h = 0.25e-3
    f = [_wedge_force(o, 1.0) for o in (0.0, 0.25 * h, 0.5 * h)]
    assert max(f) / min(f) < 1.05
    assert _wedge_force(0.5 * h, 0.0) < 0.2 * f[0]


def test_newton_small_lu_solve_matches_lapack_and_pivots():
    # the contact Newton's in-place LU (partial pivoting) against LAPACK's dgesv on matrices
    # like its own (I - W df/du: identity plus a stiff, non-symmetric part, n = 3-24) and on
    # one that needs pivoting (zero leading entry): the same solution to 1e-13 relative (the
    # condition numbers here are 28-230, so round-off of 1e-16 grows to at most ~1e-13)
    rng = np.random.default_rng(3)
    for n in (3, 6, 12, 24):
        J = np.eye(n) + 50.0 * rng.standard_normal((n, n)) / n
        b = rng.standard_normal(n)
        x = b.copy()
        _lu_solve_small(J.copy(), x)
        np.testing.assert_allclose(x, np.linalg.solve(J, b), rtol=1e-13, atol=1e-13 * abs(x).max())
    P = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    x = np.array([1.0, 2.0, 3.0])
    _lu_solve_small(P.copy(), x)
    np.testing.assert_allclose(P @ x, [1.0, 2.0, 3.0], rtol=1e-14)
    with pytest.raises(ValueError, match="singular"):  # rank 1: the second pivot is exactly 0
        _lu_solve_small(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))


def test_deep_jump_equals_the_same_jump_in_small_increments():
    """An instantaneous jump 4 elements deep is split internally (TissueModel.jump): in one
    solve the nodes under a flat punch would be predicted deeper inside it than their distance
    to its flank and pushed out sideways (before the split: 7 of 11 contact nodes, -22% force).
    Frictionless contact of a linear body has a unique solution (a convex energy), so the jump
    must equal 40 small jumps to the solver's tolerance (measured 1e-13; bound 1e-9)."""
    deep = 0.4e-3  # m, 4 elements of 0.1 mm
    one = TissueModel(indentation_config(ELASTIC, h=0.1e-3)).jump((20e-3, deep))
    model = TissueModel(indentation_config(ELASTIC, h=0.1e-3))
    z0 = model.blade_pose[1]
    for k in range(1, 41):
        small = model.jump((20e-3, z0 + (deep - z0) * k / 40))
    assert one.n_contact == small.n_contact == round(2 * B / 0.1e-3) + 1  # every node under it
    assert one.force[2] == pytest.approx(small.force[2], rel=1e-9)


def test_contact_at_a_kink_of_the_law_is_solved_by_the_potential_globalization():
    """A condensed contact problem captured from a slow press at `train` (0.2 mm/s, 0.25 mm
    above the bone; 7 candidate nodes, 3 in contact, mu 0.30) whose face node at the bevel's
    shoulder sits at the tangent point of its 25 um rounding: Newton on |R|^2 stalls there at
    ~1e-6 m (the full step, linearised on the flat side, raises |R| tenfold), from the warm
    start and from u_free alike. contact_solve's potential-globalized fallback
    (kernels.contact_newton_energy) must solve it; before it, contact_solve raised. The
    solution is checked against the NumPy contact law (contact.nodal_forces), independent of
    the kernels: the condensed equation u = u_free + W f(u) to 10x the solver's tolerance
    (the force is k_n ~ 3e8 N/m^2 times the displacement error), and the Coulomb law per node
    (|f_T| = mu f_N when slipping, <= when sticking) to 1e-9 relative."""
    d = np.load(Path(__file__).with_name("data") / "contact_kink_problem.npz")
    args = (d["X"], d["u_free"])
    blade, V, NR, r = d["blade"], d["V"], d["NR"], float(d["r"])
    kn, kt, mu, tol = d["kn"], d["kt"], float(d["mu"]), float(d["tol"])
    for start in (d["u_start"], d["u_free"]):  # the precondition: plain Newton stalls
        out = contact_newton(*args, start, d["W"], blade, V, NR, r, d["anchors"], kn, kt, mu,
                             tol, 200, np.zeros((0, 0)), False)
        assert not out[9] and out[8] > 1e3 * tol
    sol = solve_contact(*args, d["W"], blade, V, r, d["anchors"], kn, kt, mu, tol, 40,
                        u_start=d["u_start"], normals=NR)
    assert sol.active.sum() == 3
    f, _, gap, n2, _, pn, slip = nodal_forces(d["X"], sol.u, blade, V, r, d["anchors"], kn, kt,
                                              mu, want_jac=False)
    assert np.allclose(f, sol.f, rtol=1e-9, atol=1e-9 * np.abs(sol.f).max())
    resid = sol.u - d["u_free"] - (d["W"] @ f.ravel()).reshape(-1, 3)
    assert np.abs(resid).max() <= 10 * tol
    fn = np.einsum("ij,ij->i", f[:, :2], n2)
    ft = np.linalg.norm(f - fn[:, None] * np.column_stack([n2, np.zeros(len(n2))]), axis=1)
    act = gap < 0
    assert np.all(ft[act] <= mu * fn[act] * (1 + 1e-9))
    assert np.allclose(ft[act & slip], mu * fn[act & slip], rtol=1e-9)
