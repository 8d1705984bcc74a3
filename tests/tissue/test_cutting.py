"""Cutting model (envs.tissue with a FractureConfig): symmetric half model, fracture energy,
energy balance, bone contact, slicing, robustness and bad input (docs/cutting.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from analytics.materials import DEFAULT_TISSUE, PronyMaterial
from envs.tissue import BladeConfig, TissueConfig, TissueModel
from envs.tissue.config import FractureConfig
from envs.tissue.fracture import energy_release_rate
from envs.tissue.mesh import BONE
from envs.tissue.presets import CUTTING_BLADE, cutting_config

Y = 7.5e-3
ELASTIC = PronyMaterial(E_inf=690e3, E_i=(), tau_i=(), nu0=0.45)


def press(model: TissueModel, depth_end: float, v: float = 0.01, dt: float = 0.01,
          vx: float = 0.0, z0: float = -2e-5, stop_on_bone: bool = False):
    """Blade from z0 down to depth_end at v (m/s); returns the step results."""
    out = []
    n = int(round((depth_end - z0) / (v * dt)))
    for k in range(1, n + 1):
        r = model.step(dt, (Y, z0 + v * dt * k), (vx, 0.0, v))
        out.append(r)
        if stop_on_bone and r.bone_contact:
            break
    return out


def test_half_model_with_pins_equals_the_full_model_before_cutting():
    # a punch pressed and slid on the uncut body: the cuttable half model (plane pinned at
    # u_y = 0, results doubled) must reproduce the full symmetric model. Both solve the same
    # discrete problem, so only round-off separates them (1e-9 relative).
    blade = BladeConfig(kind="punch", width=1e-3, mu=0.3)
    full = TissueModel(TissueConfig(blade=blade, initial_pose=(Y, -1e-5)))
    half = TissueModel(TissueConfig(blade=blade, initial_pose=(Y, -1e-5),
                                    fracture=FractureConfig(tau_c=1e12)))
    assert half.mesh.n_nodes < 0.6 * full.mesh.n_nodes
    for k in range(1, 31):
        v = (0.02 if k > 20 else 0.0, 0.0, 0.01)
        rf = full.step(0.01, (Y, -1e-5 + 5e-6 * k), v)
        rh = half.step(0.01, (Y, -1e-5 + 5e-6 * k), v)
        scale = np.abs(rf.force).max()
        assert np.abs(rh.force - rf.force).max() <= 1e-9 * scale
    ef, eh = full.energies, half.energies
    for name in ("external_work", "stored", "viscous", "friction"):
        assert getattr(eh, name) == pytest.approx(getattr(ef, name), rel=1e-8, abs=1e-15)
    assert half.cut_depth == 0.0


def test_half_model_obstacle_pushes_strayed_plane_nodes_back_to_their_own_side():
    # the half model's obstacle (half blade + everything past the symmetry plane, kernels._sd):
    # exact distances at points whose answer is known by geometry. Preset wedge: 15 deg half
    # angle, 25 um edge radius, lowest point at the origin of the blade frame, z down.
    from envs.tissue.blade import blade_core, half_blade_core
    from envs.tissue.kernels import _sd, edge_normals
    V, r = blade_core("wedge", 30.0, 25e-6, 0.3e-3, 0.0, 0.0)
    H = half_blade_core(V)
    w = 1e-13
    NR = np.vstack([edge_normals(H), [[w, 0.0]]])
    # below the edge, 10 um past the plane: through the wall, straight back (-y)
    g, ny, nz, _ = _sd(10e-6, 50e-6, H, NR, r)
    assert (g, ny, nz) == pytest.approx((w - 10e-6, -1.0, 0.0), abs=1e-15)
    # just above the edge, 5 um past the plane: around the union's concave corner at the edge
    g, ny, nz, _ = _sd(5e-6, -5e-6, H, NR, r)
    assert g == pytest.approx(-math.hypot(5e-6 - w, 5e-6), rel=1e-9)
    assert ny < 0.0 and nz > 0.0
    # high up past the plane: out through the -y flank (vertical there), never to +y
    g, ny, nz, _ = _sd(50e-6, -2e-3, H, NR, r)
    assert (g, ny, nz) == pytest.approx((-(50e-6 + 0.15e-3), -1.0, 0.0), rel=1e-9, abs=1e-12)
    # on the tissue's side the obstacle is the blade itself
    for p in ((-0.2e-3, -1e-3), (-10e-6, 5e-6), (0.0, 30e-6), (-0.1e-3, -0.3e-3)):
        assert _sd(*p, H, NR, r)[:3] == pytest.approx(_sd(*p, V, edge_normals(V), r)[:3],
                                                        rel=1e-12, abs=1e-18)


def test_a_node_past_the_symmetry_plane_meets_its_mirror_without_friction():
    # past the plane the obstacle is the node's own mirror image (the other half's face, which
    # moves with it): no relative slip, so mu = 0 there; on the tissue's side and on the plane
    # (an uncut node, u_y = 0) the blade's own mu
    from envs.tissue.kernels import _friction_coefficient
    M, w = 5, 1e-13
    NR = np.zeros((M + 1, 2))
    NR[M, 0] = w
    assert _friction_coefficient(2 * w, M, NR, 0.3) == 0.0
    assert _friction_coefficient(w, M, NR, 0.3) == 0.3
    assert _friction_coefficient(0.0, M, NR, 0.3) == 0.3
    assert _friction_coefficient(-1e-6, M, NR, 0.3) == 0.3
    assert _friction_coefficient(1.0, M, NR[:M], 0.3) == 0.3  # a full model has no wall


@pytest.mark.parametrize("mu", [0.2, 0.3])
def test_released_surface_node_is_not_carried_down_by_the_edge(mu):
    # with friction on the mirror wall its concave corner at the edge held the released surface
    # node at the edge's lowest point and carried it 0.76 mm down (1 ms steps, 1 cm/s, mu 0.2
    # and 0.3), until it snapped back up the flank: the step booked -0.6 mJ of blade work (the
    # trapezoid of the node's force over its 0.7 mm jump) with the blade moving 10 um. Now a
    # released node stays within 0.08 mm of its own depth (measured 0.035 / 0.075 mm; the
    # tolerance is a third of an element, 0.25 mm here) and no step of a steady press books
    # negative work.
    cfg = cutting_config("default", blade=replace(CUTTING_BLADE, mu=mu))
    model = TissueModel(cfg)
    Xz = model.mesh.nodes[model._plane, 1]
    drag = 0.0
    for r in press(model, 1.5e-3, dt=1e-3):
        assert r.work >= 0.0  # (0 before the touch)
        free = ~model._pinned
        if free.any():
            z = model.deformed_positions(model._plane[free])[:, 1]
            drag = max(drag, float((z - Xz[free]).max()))
    assert drag < 0.08e-3


def test_cutting_force_is_insensitive_to_a_tiny_change_of_the_start():
    # a 0.3 um (0.1% of h) shift of the blade's start must not change the cut: before the
    # symmetric obstacle it switched the faces' friction between 1.4 and 3.1 N (mean F_n 9.35 vs
    # 11.1 N) because released plane nodes picked a flank by round-off. Measured now:
    # 8.48 / 8.48 N, friction 0.86 / 0.86 N; 1% allows for a different release step.
    means, fric = [], []
    for off in (0.0, 3e-7):
        model = TissueModel(cutting_config("default"))
        res = press(model, 4e-3, z0=-2e-5 + off)
        win = [r for r in res if r.cut_depth >= 1e-3]
        means.append(np.mean([-r.force[2] for r in win]))
        fric.append(np.mean([r.friction_force for r in win]))
    assert means[1] == pytest.approx(means[0], rel=0.01)
    assert fric[1] == pytest.approx(fric[0], rel=0.05)


@pytest.fixture(scope="module")
def full_cut():
    """The default preset cut at 1 cm/s down to the bone (the source's Stage II scenario)."""
    cfg = cutting_config("default")
    model = TissueModel(cfg)
    res = press(model, cfg.tissue_thickness + 0.2e-3, stop_on_bone=True)
    return cfg, model, res


def test_fracture_energy_is_Gc_per_unit_area(full_cut):
    # the edge process zone dissipates G_c per unit new crack area, whatever the mesh, from the
    # depth where the surface ruptured (the puncture opens the cut to the edge at once, paid by
    # the energy the release frees) down to the bone: fracture = G_c * length_x * (thickness -
    # d0), exact up to round-off; releases ahead of the edge, if any, add their drop on top.
    cfg, model, res = full_cut
    e = res[-1].energies
    d0 = next(r.cut_depth for r in res if r.cut_depth > 0.0)
    assert 0.0 < d0 < 0.5 * cfg.h_cut  # (0.08 mm here: 8 of the 10 ms steps' travel)
    nominal = cfg.fracture.G_c * cfg.length_x * (cfg.tissue_thickness - d0)
    assert res[-1].cut_depth == pytest.approx(cfg.tissue_thickness)
    assert e.fracture >= nominal * (1 - 1e-9)
    assert e.fracture == pytest.approx(nominal, rel=0.02)


def test_energy_balance_over_a_full_cut_to_bone(full_cut):
    # issue floor: |W - (U + D_visc + D_fric + D_frac + E_removed)| <= 2% of W over a cut to the
    # bone; every term is reported separately and non-negative.
    cfg, model, res = full_cut
    e = res[-1].energies
    for name in ("external_work", "stored", "viscous", "friction", "fracture", "removed"):
        assert getattr(e, name) >= -1e-12
    assert abs(e.balance_error) <= 0.02 * e.external_work


@pytest.mark.parametrize("preset, dt", [
    ("train", 0.01), ("train", 1e-3), ("default", 0.01), ("default", 1e-3), ("fast", 0.01),
    ("fast", 1e-3), pytest.param("accurate", 0.01, marks=pytest.mark.slow),
    pytest.param("accurate", 1e-3, marks=pytest.mark.slow)])
def test_work_integrated_from_the_reported_forces_closes_the_balance(preset, dt):
    # a user's own account of a cut down to the bone at 1 cm/s (the steps before the touch):
    # the trapezoid of the reported forces (the previous step's force, this step's force
    # before its releases) on the blade's travel. Measured: within 0.43% of the model's
    # external work and a balance residual within 0.45% at every preset and at 1 and 10 ms
    # steps (with the step-end forces alone, before the initiation fix and force_before_release:
    # -1.9% to -4.0% at 10 ms); the issue's bound is 1%. The reported step work sums to the
    # account exactly.
    cfg = cutting_config(preset)
    model = TissueModel(cfg)
    f_prev, z_prev, w_user, w_steps = np.zeros(3), -2e-5, 0.0, 0.0
    for r in press(model, cfg.tissue_thickness + 0.2e-3, dt=dt, stop_on_bone=True):
        if r.bone_contact:
            break
        z = cfg.tissue_thickness - r.remaining_thickness
        w_user -= 0.5 * (f_prev[2] + r.force_before_release[2]) * (z - z_prev)
        w_steps += r.work
        e = r.energies
        f_prev, z_prev = r.force, z
    assert np.array_equal(r.force_before_release, r.force) or r.released
    assert w_steps == pytest.approx(e.external_work, rel=1e-12)
    assert w_user == pytest.approx(e.external_work, rel=0.01)
    dissipated = e.stored + e.viscous + e.friction + e.fracture + e.removed
    assert abs(w_user - dissipated) <= 0.01 * w_user


def test_cut_follows_the_edge_and_never_lets_it_through_without_force(full_cut):
    cfg, model, res = full_cut
    for r in res:
        assert np.all(np.isfinite(r.force)) and np.isfinite(r.energies.balance_error)
        edge = cfg.tissue_thickness - r.remaining_thickness
        if 0.0 < edge < cfg.tissue_thickness:
            # the edge is in tissue: it cuts and is resisted (at least the steady cutting
            # force G_c w = 7.5 N once the process zone is loaded, 2 * 50 um after initiation)
            assert r.force[2] < 0.0
            if edge > 0.2e-3:
                assert -r.force[2] >= cfg.fracture.G_c * cfg.length_x * (1 - 1e-9)
                # the cut trails the edge by the process-zone length at most (it is that
                # length behind while the edge cuts; a release ahead of the edge by the crack-
                # front energy release rate puts it up to one element ahead)
                lag = edge - r.cut_depth
                assert -cfg.h_cut <= lag <= cfg.fracture.process_zone_length + 1e-9
    # bone never cut: its elements are all active and the plane's bone nodes never released
    assert model.active.all()
    assert np.all(np.isfinite(model.element_stress()))


def test_energy_release_rate_is_the_crack_closure_work_per_area():
    # VCCT: releasing a tie force F while the faces open by delta releases F delta / 2 per
    # advance da (Rybicki & Kanninen 1977); a closed (compressed) mode releases nothing. The
    # scalar path (the front check's) equals the vector path bit for bit, and a NaN propagates.
    F, delta, da = 12.5, 3e-6, 0.25e-3
    assert energy_release_rate(-F, delta, da) == pytest.approx(F * delta / (2 * da), rel=1e-15)
    G = energy_release_rate(np.array([-F, 2.0, -1.0]), np.array([delta, 1e-6, 4e-6]), da)
    np.testing.assert_allclose(G, [F * delta / (2 * da), 0.0, 4e-6 / (2 * da)], rtol=1e-15)
    for tie, opening in ((-F, delta), (F, delta), (-0.3, -2e-7), (0.0, delta)):
        assert energy_release_rate(tie, opening, da) == energy_release_rate(
            np.array([tie]), np.array([opening]), da)[0]
    assert math.isnan(energy_release_rate(math.nan, delta, da))
    with pytest.raises(ValueError, match="da"):
        energy_release_rate(-F, delta, 0.0)


def test_pinned_nodes_stay_the_deepest_of_the_plane_through_a_sliced_cut():
    # TissueModel relies on it (cut_depth, the pin forces written as slices): releases go
    # front first and a precut from the surface down, so the pinned nodes are always a suffix
    # of the plane's (ordered from the surface down); checked after every step of a precut,
    # sliced cut to the bone with withdrawals and re-entries
    cfg = cutting_config("fast")
    model = TissueModel(cfg)
    model.precut(1.1e-3)
    n = model._pinned.size
    released = []
    depths = np.r_[np.linspace(-1e-4, 3e-3, 40), np.linspace(3e-3, 1e-3, 10),
                   np.linspace(1e-3, cfg.tissue_thickness + 0.1e-3, 60)]
    for z in depths:
        model.step(0.01, (cfg.y_cut, float(z)), (0.02, 0.0, 0.01))
        pinned = model._pinned
        front = int(pinned.argmax()) if pinned.any() else n
        assert np.array_equal(pinned, np.arange(n) >= front)
        released.append(n - int(pinned.sum()))
    assert released[0] >= 2 and released[-1] == n  # the precut, then cut through to the bone
    assert model.cut_depth == pytest.approx(cfg.tissue_thickness)


def _step_both(ref, model, cfg, z):
    """One 10 ms step of both models to edge depth z (m) while slicing at 4 mm/s; asserts the
    two results equal bit for bit (a fast path against the path it replaces)."""
    a = ref.step(0.01, (cfg.y_cut, z), (0.004, 0.0, 0.01))
    b = model.step(0.01, (cfg.y_cut, z), (0.004, 0.0, 0.01))
    for name in ("force", "moment", "tissue_force", "bone_force", "energy_release_rate"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.time, a.cut_depth, a.n_contact, a.iterations, a.remaining_thickness,
            a.friction_force) == (b.time, b.cut_depth, b.n_contact, b.iterations,
                                  b.remaining_thickness, b.friction_force)
    assert a.energies == b.energies
    return a, b


def test_untouched_body_skips_the_solve_with_the_same_result(monkeypatch):
    """The blade in the air above an untouched body: _advance_pristine moves only the blade and
    the clock. The results must be those of the full step, bit for bit, on the approach and
    after the first contact (forced full steps as the reference)."""
    cfg = cutting_config("fast")
    calls = []
    fast_path = TissueModel._advance_pristine
    monkeypatch.setattr(TissueModel, "_advance_pristine",
                        lambda self, *a: calls.append(1) or fast_path(self, *a))
    ref, model = TissueModel(cfg), TissueModel(cfg)
    z = np.linspace(-3e-3, 0.8e-3, 39)  # 0.1 mm steps: 38 in the air, then pressing
    for k, zk in enumerate(z[1:]):
        ref._pristine = False  # always the full step
        a, b = _step_both(ref, model, cfg, zk)
    assert len(calls) >= 20  # the approach took the short path (edge > 2 h_cut above the surface)
    assert b.n_contact > 0 and -b.force[2] > 1.0  # and the cut was reached and loaded
    np.testing.assert_array_equal(ref.displacements(), model.displacements())
    np.testing.assert_array_equal(ref.blade_pose, model.blade_pose)


def test_step_without_contact_skips_the_contact_phase_with_the_same_result():
    """No node touched the blade before the step and none penetrates it in the contact-free
    prediction: the step then takes that prediction as the solution without the contact phase.
    The results must be those of the contact phase, bit for bit: pressing in, withdrawing above
    the relaxing (no longer untouched) body, pressing in again, with slicing."""
    cfg = cutting_config("fast")
    ref, model = TissueModel(cfg), TissueModel(cfg)
    ref._skip_contact_free = False  # always the contact phase
    # (0.1 mm steps that avoid an edge exactly on the surface: with slicing, that one pose
    # makes the contact Newton cycle, with and without the skip)
    z = np.concatenate([np.linspace(-1.23e-3, 0.77e-3, 21), np.linspace(0.67e-3, -1.53e-3, 23),
                        np.linspace(-1.43e-3, 0.97e-3, 25)])
    n_free = 0
    for zk in z:
        ref._pristine = model._pristine = False  # the full step, not the untouched-body path
        a, b = _step_both(ref, model, cfg, zk)
        n_free += a.n_contact == 0
    np.testing.assert_array_equal(ref.displacements(), model.displacements())
    # the air steps, before and after the cut
    assert n_free >= 20 and model.contact_free_steps >= 20 and ref.contact_free_steps == 0
    assert b.n_contact > 0 and model.cut_depth > 0.5e-3


def test_compiled_prediction_equals_the_python_prediction(monkeypatch):
    """The compiled step computes the contact-free prediction itself for banded factors
    (BLAS dtbsv from numba); TissueModel._predict computes it in Python (the path of prescribed
    values and SuperLU factors). Forcing every factor onto the Python path must give the same
    cut bit for bit: pressing, slicing, releases of the cut front."""
    cfg = cutting_config("fast")
    ref, model = TissueModel(cfg), TissueModel(cfg)
    calls = []
    real = TissueModel._predict
    monkeypatch.setattr(TissueModel, "_predict",
                        lambda self, fac: calls.append(1) or real(self, fac))
    real_factor = TissueModel._factor

    def python_path(self, dt):
        fac = real_factor(self, dt)
        if self is ref:
            fac.band = None
        return fac

    monkeypatch.setattr(TissueModel, "_factor", python_path)
    for zk in np.linspace(-0.53e-3, 2.47e-3, 31):
        ref._pristine = model._pristine = False
        _step_both(ref, model, cfg, zk)
    np.testing.assert_array_equal(ref.displacements(), model.displacements())
    assert len(calls) >= 31  # every step of ref (and releases) took the Python prediction
    assert model.cut_depth > 1e-3  # and the front was released several times


def test_compiled_release_check_equals_the_numpy_tresca():
    """The release check's compiled max Tresca (kernels.max_element_tresca) is the NumPy path's
    TissueModel.tresca(...).max(): the same formulas in another order, so round-off only (1e-12
    relative). Checked mid-cut with slicing (antiplane stresses), Prony history, eroded plane
    nodes, and on elements of both layers."""
    cfg = cutting_config("fast")
    model = TissueModel(cfg)
    press(model, 2.5e-3, vx=0.004)
    assert model.cut_depth > 1e-3
    all_e = np.arange(model.mesh.elements.shape[0])
    for els in (all_e, model._plane_elements(2), model._plane_elements(5), all_e[model.layer == BONE]):
        ref = float(model.tresca(els).max())
        assert ref > 1e3
        assert model._max_tresca(els) == pytest.approx(ref, rel=1e-12)


def test_bone_contact_flagged_at_the_interface_with_a_force_jump(full_cut):
    cfg, model, res = full_cut
    first = next(i for i, r in enumerate(res) if r.bone_contact)
    edge = cfg.tissue_thickness - res[first].remaining_thickness
    h = cfg.h_cut
    # flagged when the edge is within one element of the interface (issue: "at the right
    # depth within one element size"), and not before the cut has reached it
    assert abs(edge - cfg.tissue_thickness) <= h
    assert all(not r.bone_contact for r in res[:first])
    # first-contact time against the kinematics: edge from -20 um at 1 cm/s
    t_expected = (cfg.tissue_thickness + 2e-5) / 0.01
    assert model.bone_contact_time == pytest.approx(t_expected, abs=h / 0.01)
    # the force jumps: the step onto the bone exceeds 10x the mean of the last mm of tissue
    before = [-r.force[2] for r in res[:first]
              if cfg.tissue_thickness - r.remaining_thickness > cfg.tissue_thickness - 1e-3]
    assert -res[first].force[2] > 10 * np.mean(before)


def test_slicing_lowers_the_cutting_force_as_press_and_slice_mechanics_predicts():
    # frictionless thin blade on elastic tissue at the source's slicing angles: the pressing
    # force is the process-zone share G_c w / (1 + xi^2) (Atkins, Xu & Jeronimidis 2004) plus
    # the wedge's contact on the faces and the front, which does not depend on xi; the slicing
    # force is xi G_c w / (1 + xi^2). Means over 1-2 mm of cut.
    blade = BladeConfig(angle_deg=10.0, edge_radius=10e-6, thickness=0.1e-3, mu=0.0)
    Gw = FractureConfig().G_c * 15e-3
    Fz, contact = [], []
    for alpha in (0.0, 30.0, 60.0):
        xi = math.tan(math.radians(alpha))
        model = TissueModel(cutting_config("fast", blade=blade, material=ELASTIC))
        res = press(model, 2.0e-3, v=0.01, vx=0.01 * xi)
        win = [r for r in res if 1e-3 <= model.config.tissue_thickness - r.remaining_thickness <= 2e-3]
        F_z, F_x = np.mean([-r.force[2] for r in win]), np.mean([-r.force[0] for r in win])
        # the slicing force is the process zone's alone (no friction): exact to round-off
        assert F_x == pytest.approx(xi * Gw / (1 + xi * xi), rel=1e-6, abs=1e-9)
        Fz.append(F_z)
        contact.append(F_z - Gw / (1 + xi * xi))
    assert Fz[0] > Fz[1] > Fz[2]
    # the contact share is the same at every angle (frictionless flanks slip in any direction);
    # measured 0.005 G_c w for this 0.1 mm blade (0.107 before the half model's obstacle, when
    # released plane nodes could land on the far flank); 1% of G_c w covers the sampling of the
    # window
    assert 0.0 < contact[0] < 0.02 * Gw
    assert max(contact) - min(contact) < 0.01 * Gw


def test_friction_share_redirects_with_slicing():
    # with Coulomb friction the flank friction follows the faces' slip direction, so the
    # pressing force still falls monotonically with the slicing ratio
    Fz = []
    for alpha in (0.0, 30.0, 60.0):
        xi = math.tan(math.radians(alpha))
        model = TissueModel(cutting_config("fast", material=ELASTIC))
        res = press(model, 2.0e-3, v=0.01, vx=0.01 * xi)
        Fz.append(np.mean([-r.force[2] for r in res[-5:]]))
    assert Fz[0] > Fz[1] > Fz[2]


def test_precut_slit_needs_no_fracture_energy_until_the_edge_reaches_its_bottom():
    model = TissueModel(cutting_config("fast", material=ELASTIC))
    model.precut(2e-3)
    assert model.cut_depth == pytest.approx(2e-3)
    press(model, 1.5e-3)
    assert model.energies.fracture == 0.0
    press(model, 2.5e-3, z0=1.5e-3)
    assert model.energies.fracture == pytest.approx(
        500.0 * 15e-3 * (2.5e-3 - model.config.fracture.process_zone_length - 2e-3), rel=1e-6)


def test_snapshot_restore_repeats_a_cut_bit_for_bit():
    model = TissueModel(cutting_config("fast"))
    press(model, 1.0e-3)
    snap = model.snapshot()
    a = press(model, 1.6e-3, z0=1.0e-3)
    model.restore(snap)
    b = press(model, 1.6e-3, z0=1.0e-3)
    assert [r.cut_depth for r in a] == [r.cut_depth for r in b]
    assert np.array_equal(np.array([r.force for r in a]), np.array([r.force for r in b]))
    model.reset()
    assert model.cut_depth == 0.0 and model.energies.fracture == 0.0


def test_presets_mesh_thinner_tissue_with_8_rows():
    """A preset's h_cut holds from 8 h_cut of tissue up; thinner tissue gets 8 rows (the
    coarsest mesh the cutting model accepts), an explicit h_cut is kept, bad names raise."""
    assert cutting_config("fast").h_cut == 0.625e-3  # 5 mm of tissue: 8 rows exactly
    assert cutting_config("fast", tissue_thickness=8e-3).h_cut == 0.625e-3
    assert cutting_config("fast", tissue_thickness=3e-3).h_cut == pytest.approx(0.375e-3, rel=1e-12)
    assert cutting_config("default", tissue_thickness=3e-3).h_cut == 0.25e-3
    assert cutting_config("default", tissue_thickness=1.6e-3).h_cut == pytest.approx(0.2e-3, rel=1e-12)
    assert cutting_config("fast", h_cut=0.5e-3).h_cut == 0.5e-3
    model = TissueModel(cutting_config("fast", tissue_thickness=3e-3))
    assert model._plane.size == 8  # the cut plane's tissue nodes above the bone: 8 rows
    with pytest.raises(ValueError, match="unknown TissueConfig field"):
        cutting_config("fast", thickness=3e-3)
    with pytest.raises(ValueError, match="fidelity"):
        cutting_config("ultra")


@pytest.mark.parametrize("kwargs, match", [
    (dict(fracture=FractureConfig(tau_c=1.0), tissue_growth=1.2), "tissue_growth"),
    (dict(fracture=FractureConfig(), h_cut=1e-3), "too coarse"),
    (dict(fracture=FractureConfig(), cut_y=5e-3), "mid-width"),
    (dict(fracture=FractureConfig(), blade=None), "needs a blade"),
])
def test_invalid_cutting_configs_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TissueConfig(**kwargs)


@pytest.mark.parametrize("field, value", [("tau_c", 0.0), ("G_c", -1.0),
                                          ("process_zone_length", 0.0),
                                          ("slicing_law", "sawing")])
def test_invalid_fracture_parameters_raise(field, value):
    with pytest.raises(ValueError, match=field):
        FractureConfig(**{field: value})


def test_blade_off_the_cut_plane_and_foreign_mesh_raise():
    cfg = cutting_config("fast")
    model = TissueModel(cfg)
    with pytest.raises(ValueError, match="cut plane"):
        model.step(0.01, (Y + 1e-4, 0.0))
    with pytest.raises(ValueError, match="mesh must be None"):
        TissueModel(cfg, mesh=model.mesh)
    with pytest.raises(ValueError, match="precut"):
        TissueModel(TissueConfig()).precut(1e-3)
    assert CUTTING_BLADE.thickness == 0.3e-3


@pytest.mark.slow
def test_mesh_objective_cutting_force_and_its_energy_consistency():
    # issue floor: the mean cutting force over a depth window at element sizes h, h/2, h/4 at
    # the cut: the two finest within 5%, and the mean force consistent with the dissipation
    # and storage per unit advance within 5%. Preset blade, viscoelastic tissue, mu = 0.3;
    # window 1.5-3.5 mm (8 rows of the coarsest mesh). Measured 8.512 / 8.553 / 8.568 N (h/2 vs
    # h/4: 0.18%); work per unit advance 8.71 / 8.71 / 8.66 N (2.4% above the mean of the
    # step-end forces: the force is sampled at step ends, the work is its path integral). The
    # 5% floors of the issue are asserted; 1% between the two finest keeps a regression of the
    # symmetric obstacle (half_blade_core, the symmetry wall) visible: without it the faces'
    # friction jumped by 2x with a 0.1 um change of the start.
    lo, hi = 1.5e-3, 3.5e-3
    means = []
    for h in (0.25e-3, 0.125e-3, 0.0625e-3):
        model = TissueModel(cutting_config("default", h_cut=h))
        press(model, lo)
        e0 = model.energies
        res = press(model, hi, z0=lo)
        e1 = res[-1].energies
        F = np.array([-r.force[2] for r in res])
        mean = float(np.mean(F))
        means.append(mean)
        dissipated = sum(getattr(e1, k) - getattr(e0, k)
                         for k in ("fracture", "friction", "viscous", "removed", "stored"))
        assert mean * (hi - lo) == pytest.approx(dissipated, rel=0.05)
    assert abs(means[1] - means[2]) <= 0.01 * means[2]
    assert abs(means[0] - means[2]) <= 0.05 * means[2]


STRESS_CASES = {
    # name: (preset, TissueConfig overrides, trajectories, bound of |F| in N)
    "fast": ("fast", {}, 1000, 5e3),
    "near-incompressible nu=0.499": ("fast", {"material": replace(DEFAULT_TISSUE, nu0=0.499)},
                                     100, 5e3),
    "stiff bone 20 GPa": ("fast", {"bone_E": 20e9}, 100, 7e3),
    "default": ("default", {}, 100, 5e3),
    "accurate": ("accurate", {}, 20, 5e3),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(STRESS_CASES))
def test_random_cutting_trajectories_stay_finite_bounded_and_balanced(case, capsys):
    # random 0.6 s trajectories: pressing speed up to 5 cm/s with 30% withdrawal steps (re-entry
    # into the cut), slicing back and forth at up to 5 cm/s, driven up to 20 um into the bone at
    # full speed. No exception, finite forces, |F| below the bound (20 um into 15 GPa bone is a
    # 1.7 kN stall, into 20 GPa 2.2 kN: bounds 5 / 7 kN). Energy residual: the touches and
    # releases of face nodes inside steps are interpolated; measured medians 0.001-0.009%,
    # worst cases 1.72% (fast, 1000 trajectories), 2.97% (nu = 0.499), 1.74% (20 GPa bone),
    # 0.26% (default), 0.65% (accurate), so: median < 0.2%, every trajectory < 5%. The worst
    # case is printed (and its seed, to replay it).
    preset, overrides, n, bound = STRESS_CASES[case]
    rng = np.random.default_rng(11)
    model = TissueModel(cutting_config(preset, **overrides))
    tt = model.config.tissue_thickness
    rel = []
    for i in range(n):
        model.reset()
        z = -2e-5
        for _ in range(60):
            vz = rng.uniform(-0.05, 0.05) if rng.random() < 0.3 else rng.uniform(0.0, 0.05)
            vx = rng.uniform(-0.05, 0.05)
            z = float(np.clip(z + vz * 0.01, -1e-3, tt + 2e-5))
            r = model.step(0.01, (Y, z), (vx, 0.0, vz))
            assert np.all(np.isfinite(r.force)) and np.abs(r.force).max() < bound
        assert np.all(np.isfinite(model.element_stress()))
        assert model.active.all()  # bone (and tissue) elements are never eroded
        e = model.energies
        rel.append(abs(e.balance_error) / e.external_work)
    rel = np.array(rel)
    with capsys.disabled():
        print(f"\n{case}: {n} trajectories, energy residual median {100 * np.median(rel):.3f}%, "
              f"worst {100 * rel.max():.2f}% of the work (trajectory {int(rel.argmax())}, "
              f"rng seed 11)")
    assert np.median(rel) < 0.002
    assert rel.max() < 0.05


def test_frictionless_cut_on_a_fine_mesh_passes_the_shoulder():
    """A frictionless cut at 1 cm/s on 0.0625 mm elements raised ContactConvergenceError at
    2.58 mm edge depth (a face node at the tangent point of the bevel shoulder's rounding, the
    |R|^2 line search stalled there); with the potential-globalized fallback of the contact
    solve (docs/fe_core.md) it must cut past that depth, the cut front following the edge
    (cut depth within two elements of the edge: the front is released an element or so
    behind it)."""
    h = 0.0625e-3
    model = TissueModel(cutting_config("default", h_cut=h, blade=replace(CUTTING_BLADE, mu=0.0)))
    res = press(model, 2.7e-3)
    assert res[-1].cut_depth == pytest.approx(2.7e-3, abs=2 * h)
