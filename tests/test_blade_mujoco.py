"""MuJoCo blade scene and its coupling to the tissue FE model (envs/blade_mujoco.py).

Fast (a few seconds): every coupled run is at most ~100 control periods of ~1-2 ms.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from envs.blade_mujoco import (R_WORLD, BladeScene, CoupledBladeTissue, project_to_world,
                               world_to_project)
from envs.tissue import TISSUE, BladeConfig, TissueConfig
from envs.tissue.blade import blade_core, outline

G = 9.81


def _world_mesh_vertices(scene: BladeScene) -> np.ndarray:
    """(V, 3) world coordinates of the blade mesh vertices (MuJoCo re-centres meshes)."""
    m, d = scene.model, scene.data
    gid = m.geom("blade").id
    mid = m.geom_dataid[gid]
    a, n = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
    v = m.mesh_vert[a:a + n].astype(float)
    return d.geom_xpos[gid] + v @ d.geom_xmat[gid].reshape(3, 3).T


def _slot_to_bone(c: CoupledBladeTissue, half_width: float = 0.6e-3) -> None:
    """Remove the tissue elements above the bone along the cut path (a pre-cut slot), so the
    blade meets bare bone: the cutting model that would erode them is not done yet."""
    fe = c.fe
    cen = fe.mesh.nodes[fe.mesh.elements].mean(axis=1)
    fe.set_active(~((fe.layer == TISSUE) & (np.abs(cen[:, 0] - c.config.y_cut) < half_width)))
    c.reset()


# ----------------------------------------------------------------------------- scene
def test_scene_from_another_thickness_equals_a_fresh_compile():
    """BladeScene reuses a model compiled for another tissue thickness (a copy, with the mount,
    the tissue block and the camera placed for this one): every array of the MjModel must equal
    a fresh compile's, bit for bit, and so must a loaded trajectory."""
    from envs import blade_mujoco

    a, b = TissueConfig(tissue_thickness=4e-3), TissueConfig(tissue_thickness=6.5e-3)
    blade_mujoco._COMPILED_SCENES.clear()
    fresh = BladeScene(b)
    blade_mujoco._COMPILED_SCENES.clear()
    BladeScene(a)
    reused = BladeScene(b)
    assert len(blade_mujoco._COMPILED_SCENES) == 1
    for name in dir(fresh.model):
        x = getattr(fresh.model, name, None)
        if isinstance(x, np.ndarray) and not name.startswith("_"):
            np.testing.assert_array_equal(getattr(reused.model, name), x, err_msg=name)
    assert reused.surface_height == fresh.surface_height == b.tissue_thickness + b.bone_thickness
    for sc in (fresh, reused):
        sc.set_command(0.01, -0.02)
        for _ in range(30):
            sc.apply_cut_load([0.5, 0.1, -3.0])
            sc.mj_step()
    np.testing.assert_array_equal(reused.data.qpos, fresh.data.qpos)
    np.testing.assert_array_equal(reused.edge_world, fresh.edge_world)


def test_frames_rotation_is_proper():
    assert np.linalg.det(R_WORLD) == pytest.approx(1.0)
    v = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(project_to_world(v), [[1.0, -2.0, -3.0]])
    np.testing.assert_array_equal(world_to_project(project_to_world(v)), v)


def test_scene_dimensions_come_from_the_config():
    blade = BladeConfig(angle_deg=40.0, edge_radius=50e-6, thickness=1.5e-3)
    cfg = TissueConfig(width=20e-3, tissue_thickness=4e-3, bone_thickness=6e-3, length_x=25e-3,
                       blade=blade)
    sc = BladeScene(cfg)
    m, d = sc.model, sc.data
    V = _world_mesh_vertices(sc)
    # MuJoCo stores mesh vertices in float32: ~6e-8 relative, i.e. < 1e-8 m at these sizes
    tol = 1e-8
    assert V[:, 0].max() - V[:, 0].min() == pytest.approx(cfg.length_x, abs=tol)
    assert V[:, 1].max() - V[:, 1].min() == pytest.approx(blade.thickness, abs=tol)
    assert V[:, 2].max() - V[:, 2].min() == pytest.approx(sc.blade_height, abs=tol)
    # lowest blade point = the edge site = the FE pose point (initially 1 mm above surface)
    edge = sc.edge_world
    assert V[:, 2].min() == pytest.approx(edge[2], abs=tol)
    assert edge[2] == pytest.approx(sc.surface_height + 1e-3, abs=1e-12)
    assert sc.surface_height == pytest.approx(cfg.tissue_thickness + cfg.bone_thickness)
    # the cross-section is the FE model's outline, mapped by R (world y = -y, world z = -z)
    verts, r = blade_core(blade.kind, blade.angle_deg, blade.edge_radius, blade.thickness,
                          blade.width, blade.corner_radius)
    ol = outline(verts, r, n_arc=13, top=-sc.blade_height)[:-1]
    rel = V[:, 1:] - edge[1:]
    yz = np.column_stack([-rel[:, 0], -rel[:, 1]])
    dist = np.min(np.linalg.norm(yz[:, None, :] - ol[None, :, :], axis=2), axis=1)
    assert dist.max() < tol
    # wedge faces (half angle a = 20 deg): the core apex is r above the edge and the faces are
    # offset by r, so at height h above the edge |y| <= (h - r) tan a + r / cos a
    h = -yz[:, 1]
    a = np.deg2rad(20.0)
    assert np.all(np.abs(yz[:, 0]) <= np.tan(a) * h + r / np.cos(a) - r * np.tan(a) + tol)
    # tissue and bone blocks (half-sizes, positions)
    tis, bone = m.geom("tissue").id, m.geom("bone").id
    np.testing.assert_allclose(m.geom_size[tis][1:], [cfg.width / 2, cfg.tissue_thickness / 2],
                               atol=1e-15)
    np.testing.assert_allclose(m.geom_size[bone][1:], [cfg.width / 2, cfg.bone_thickness / 2],
                               atol=1e-15)
    assert d.geom_xpos[tis][2] + m.geom_size[tis][2] == pytest.approx(sc.surface_height)
    assert d.geom_xpos[bone][2] - m.geom_size[bone][2] == pytest.approx(0.0, abs=1e-15)
    # visual only: the FE model does the contact
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # blade mass from steel density and the mesh volume (convex, closed)
    area = np.abs(np.sum(ol[:, 0] * np.roll(ol[:, 1], -1) - np.roll(ol[:, 0], -1) * ol[:, 1])) / 2
    m_blade = m.body_mass[m.body("blade").id] - 0.08  # minus the holder
    assert m_blade == pytest.approx(7850.0 * area * cfg.length_x, rel=1e-5)


@pytest.mark.parametrize("kwargs, name", [
    (dict(timestep=-1e-3), "timestep"),
    (dict(force_limit=(100.0, -1.0)), "force_limit"),
    (dict(kv=(np.nan, 1.0)), "kv"),
    (dict(xml="/nonexistent.xml"), "xml"),
])
def test_scene_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BladeScene(TissueConfig(), **kwargs)


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="blade"):
        BladeScene(TissueConfig(blade=None))
    with pytest.raises(ValueError, match="frame_skip"):
        CoupledBladeTissue(TissueConfig(), frame_skip=0)
    sc = BladeScene(TissueConfig())
    with pytest.raises(ValueError, match="command"):
        sc.set_command(np.nan, 0.0)
    with pytest.raises(ValueError, match="force"):
        sc.apply_cut_load([1.0, 2.0])


def test_free_fall_is_semi_implicit_euler_exactly():
    """No gravity compensation, actuators disabled: the z slide falls with
    a = g m_bodies / (m_bodies + armature) (the drive's reflected inertia is carried along),
    v_k = -a h k and q_N = -a h^2 N (N + 1) / 2 (MuJoCo's semi-implicit Euler), to rounding."""
    sc = BladeScene(TissueConfig(), gravity_compensation=False)
    m = sc.model
    sc.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    sc.reset(depth=0.0)
    m_bodies = m.body_subtreemass[m.body("mount_z").id]
    a = G * m_bodies / sc.moving_mass[1]
    h, N = sc.timestep, 100
    for _ in range(N):
        sc.mj_step()
    assert sc.depth == pytest.approx(a * h * h * N * (N + 1) / 2, rel=1e-12)
    assert sc.velocity[2] == pytest.approx(a * h * N, rel=1e-12)
    assert sc.x == 0.0
    assert sc.new_warnings() == []


def test_velocity_servos_track_the_command():
    """Gravity compensated, no load: first-order lag tau = m_eff / kv ~ 1.1 ms (z), 1.07 ms
    (x); after 50 ms (> 40 tau) the error is below e^-40: compare to 1e-9 m/s."""
    sc = BladeScene(TissueConfig())
    sc.set_command(0.01, -0.02)
    for _ in range(50):
        sc.mj_step()
    np.testing.assert_allclose(sc.velocity, [-0.02, 0.0, 0.01], atol=1e-9)
    # saturated servo: kv h / m_eff < 1 -> no bang-bang between +-F_max (velocity monotone)
    sc.reset()
    sc.set_command(0.05, 0.0)
    v = []
    for _ in range(40):
        sc.mj_step()
        v.append(sc.velocity[2])
    # first substep saturated (explicit), then implicit decay by 1 / (1 + kv h / m) ~ 0.53 per
    # substep: 0.53^39 ~ 1e-11 relative after 40 substeps
    assert np.all(np.diff(v) >= -1e-12) and v[-1] == pytest.approx(0.05, rel=1e-9)


def test_ft_sensor_reads_the_applied_cut_load():
    """Constant load at the edge, zero command: the velocity servo settles at constant speed
    (zero acceleration after > 100 tau), so the tool-on-mount reading is exactly
    F + m_tool g (g along +depth) and the torque M + (edge - flange) x F."""
    sc = BladeScene(TissueConfig())
    F = np.array([1.5, -0.7, -4.0])
    M = np.array([0.01, -0.02, 0.005])
    sc.set_command(0.0, 0.0)
    for _ in range(200):
        sc.apply_cut_load(F, M)
        sc.mj_step()
    sc.forward()
    f, t = sc.read_ft()
    np.testing.assert_allclose(f, F + [0.0, 0.0, sc.blade_mass * G], atol=1e-9)
    arm = np.array([0.0, 0.0, sc.blade_height])  # edge relative to the flange, project axes
    np.testing.assert_allclose(t, M + np.cross(arm, F), atol=1e-9)


# ----------------------------------------------------------------------------- coupling
def test_coupled_pressing_sensor_matches_fe_force():
    """Quasi-static pressing into the default tissue at 2 mm/s: the F/T reading minus the tool
    weight equals the FE reaction at the period's end up to the tool's inertial force m_tool a
    (a ~ the residual of the servo/force balance): within 1 % of |F| + 1 mN."""
    c = CoupledBladeTissue(TissueConfig())
    res = [c.step(0.002) for _ in range(120)]
    assert c.healthy
    last = res[-40:]
    assert all(r.force[2] < -0.1 for r in last)  # in contact with the tissue
    for r in last:
        meas = r.ft_force - np.array([0.0, 0.0, c.scene.blade_mass * G])
        assert np.all(np.abs(meas - r.force) <= 0.01 * np.abs(r.force).max() + 1e-3)
    # and exactly, at the last period: the residual is the tool's inertial force -m_tool a
    a_z = -c.scene.data.qacc[c.scene._dz]  # project depth acceleration, m/s^2
    meas = last[-1].ft_force[2] - c.scene.blade_mass * G
    assert meas - last[-1].force[2] == pytest.approx(-c.scene.blade_mass * a_z, abs=1e-9)
    # servo holds the commanded speed within kv-compliance: |F_z| / kv_z
    v = np.array([r.velocity[2] for r in last])
    kv = c.scene.model.actuator_gainprm[c.scene._az, 0]
    assert np.all(np.abs(v - 0.002) <= np.abs(last[-1].force[2]) / kv * 1.05 + 1e-6)


def test_mujoco_computes_only_what_the_coupling_reads():
    """The FE model does all contact: the template disables MuJoCo's collision pass. The substeps
    skip the sensors (read once per period, after end_period's mj_forward: the test above checks
    that reading against the period's FE load to 1e-9 N) and restore the model's flags."""
    c = CoupledBladeTissue(TissueConfig())
    m = c.scene.model
    flags = m.opt.disableflags
    assert flags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not flags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    for _ in range(3):
        c.step(0.01, 0.005)
    assert m.opt.disableflags == flags and c.scene.data.ncon == 0


@pytest.mark.parametrize("foundation", ["bone", "rigid"])
def test_blade_on_bone_is_stable_at_10ms(foundation):
    """Stiffest contact: 20 GPa bone (FE contact stiffness ~1e8 N/m; rigid base 3.9e6 N/m),
    blade driven at the maximum command (50 mm/s) so the 100 N servo saturates on the bone.
    Explicitly k T^2 / m = 1e8 * 1e-4 / 2.8 ~ 3600 >> 4: the plain staggered scheme blows up;
    the implicit-tangent scheme must land, hold -100 N with no chatter, no sign flip, no
    energy growth and a penetration of about F / k."""
    cfg = TissueConfig(tissue_thickness=1e-3, foundation=foundation, bone_E=20e9)
    c = CoupledBladeTissue(cfg)
    if foundation == "bone":
        _slot_to_bone(c)
    assert c.control_period == pytest.approx(0.01)
    out = [c.step(0.05) for _ in range(60)]
    assert c.healthy, c.health.reasons
    i0 = next(i for i, r in enumerate(out) if r.bone_contact)
    steady = out[i0 + 5:]
    Fz = np.array([r.force[2] for r in steady])
    Flim = c.scene.force_limit[0]
    # force balance: saturated servo (gravity compensated) vs. the reaction; the FE force
    # converges to -F_lim: 0.1 % (the tissue's relaxation shifts the tissue/bone split only)
    np.testing.assert_allclose(Fz, -Flim, rtol=1e-3)
    # no chatter: step-to-step relative variation < 1e-4, no sign flips, nor zero crossings
    assert np.all(np.abs(np.diff(Fz)) / np.abs(Fz[:-1]) < 1e-4)
    assert np.all(np.array([r.force[2] for r in out[i0:]]) < 0.0)
    # the landing overshoot is bounded: |F| <= 1.1 F_lim at every period after contact
    assert max(abs(r.force[2]) for r in out[i0:]) <= 1.1 * Flim
    # bounded penetration: F_lim / k_b (k_b from the FD probe), 20 % for the tissue share
    pen = np.array([r.depth for r in steady]) - cfg.tissue_thickness
    k_b = steady[-1].stiffness[2]
    assert np.all(pen > 0.0) and np.all(pen <= 1.2 * Flim / k_b + 1e-9)
    # no energy growth: stored FE energy and blade kinetic energy stay flat
    E = np.array([r.fe.energies.stored for r in steady])
    assert np.all(np.abs(np.diff(E)) <= 1e-3 * E[:-1])
    m_z = c.scene.moving_mass[1]
    assert max(0.5 * m_z * r.velocity[2] ** 2 for r in steady) < 1e-12  # J: v < 1 um/s
    assert c.fe_retries == 0


@pytest.mark.parametrize("frame_skip, h", [(10, 1e-3), (20, 5e-4)])
def test_no_substep_chatter_on_bone(frame_skip, h):
    """Inside the periods too: once settled on 20 GPa bone every MuJoCo substep has
    |v_z| < 1e-9 m/s and an applied force within 1e-6 of -F_lim (the unilateral bone spring's
    on/off state is made consistent per substep; a velocity-based guess alone chattered at
    h = 0.5 ms with a -200 N / +-9 mm/s limit cycle)."""
    cfg = TissueConfig(tissue_thickness=1e-3, foundation="bone", bone_E=20e9)
    c = CoupledBladeTissue(cfg, frame_skip=frame_skip, timestep=h)
    _slot_to_bone(c)
    c.record_substeps = True
    out = [c.step(0.05) for _ in range(30)]
    assert c.healthy
    S = np.array([s[:4] for s in c.substeps])
    i0 = int(np.argmax(S[:, 3] < -1.0))
    steady = S[i0 + 3 * frame_skip:]
    assert np.all(np.abs(steady[:, 2]) < 1e-9)
    np.testing.assert_allclose(steady[:, 3], -c.scene.force_limit[0], rtol=1e-6)
    assert out[-1].force[2] == pytest.approx(-c.scene.force_limit[0], rel=1e-6)
    assert c.probes <= 3  # pure pressing: only the k_b probes, no slicing probes


@pytest.mark.parametrize("v_x, regime", [(0.01, "stick"), (0.05, "slide")])
def test_slicing_on_bone_has_no_stick_slip_chatter(v_x, regime):
    """Pressed onto bone with 50 N (kv_z * 20 mm/s at stall), then sliced. Coulomb friction on
    bone, mu = 0.3: limit mu |F_z| = 15 N. The x servo's stall force kv_x v_x is 12 N
    (stick: the blade stays put, F_x = -12 N) or 60 N clamped to 50 N (slide: F_x = -15 N, the
    blade slides at v_x - 15 N / kv_x). Friction's stick spring is ~1e8 N/m: the dF_x/dx probe
    makes it implicit; the bounds are 1e-6 relative (the FE's contact tolerance is 1e-8 h).
    Plain P servos (kp = 0): their stall forces kv v set the two regimes (the integral action
    would take both to the force limits)."""
    cfg = TissueConfig(tissue_thickness=1e-3, foundation="bone", bone_E=20e9)
    c = CoupledBladeTissue(cfg, kp=(0.0, 0.0))
    _slot_to_bone(c)
    out = [c.step(0.02, 0.0 if i < 20 else v_x) for i in range(60)]
    assert c.healthy, c.health.reasons
    steady = out[30:]
    Fx = np.array([r.force[0] for r in steady])
    Fz = np.array([r.force[2] for r in steady])
    vx = np.array([r.velocity[0] for r in steady])
    kv_z = c.scene.model.actuator_gainprm[c.scene._az, 0]
    kv_x = c.scene.model.actuator_gainprm[c.scene._ax, 0]
    np.testing.assert_allclose(Fz, -kv_z * 0.02, rtol=1e-6)
    mu_N = cfg.blade.mu * kv_z * 0.02
    if regime == "stick":
        np.testing.assert_allclose(Fx, -kv_x * v_x, rtol=1e-6)
        assert np.all(np.abs(vx) < 1e-9)
    else:
        np.testing.assert_allclose(Fx, -mu_N, rtol=1e-6)
        np.testing.assert_allclose(vx, v_x - mu_N / kv_x, rtol=1e-6)
    assert np.all(np.abs(np.diff(Fx)) <= 1e-6 * np.abs(Fx[:-1]))


def test_substep_size_does_not_change_the_bone_equilibrium():
    """frame_skip 20 x 0.5 ms vs 10 x 1 ms: same 10 ms period, same steady bone force (the
    servo's force limit) and the same penetration F / k_b to 1e-6."""
    cfg = TissueConfig(tissue_thickness=1e-3, foundation="bone", bone_E=20e9)
    res = []
    for fs, h in ((10, 1e-3), (20, 5e-4)):
        c = CoupledBladeTissue(cfg, frame_skip=fs, timestep=h)
        _slot_to_bone(c)
        assert c.control_period == pytest.approx(0.01)
        r = [c.step(0.05) for _ in range(30)][-1]
        assert c.healthy
        res.append((r.force[2], r.depth))
    np.testing.assert_allclose(res[0], res[1], rtol=1e-6)


def test_plain_explicit_staggering_fails_on_bone():
    """The reason for the scheme: holding the FE force constant over a 10 ms period on the
    same bone contact gives forces of kN (k * v * T ~ 1e8 * 0.05 * 0.01 / 2) and the health
    flag trips (force bound), where the implicit scheme held 100 N."""
    cfg = TissueConfig(tissue_thickness=1e-3, foundation="bone", bone_E=20e9)
    c = CoupledBladeTissue(cfg, implicit=False)
    _slot_to_bone(c)
    out = [c.step(0.05) for _ in range(12)]
    assert not c.healthy
    assert "force_bound" in " ".join(c.health.reasons)
    assert max(abs(r.force[2]) for r in out) > 10 * c.scene.force_limit[0]


def test_deterministic_trajectory():
    """Same inputs, same trajectory: bit-identical (no randomness, no threading in the loop)."""
    def run():
        c = CoupledBladeTissue(TissueConfig())
        cmds = [(0.01 * np.sin(0.1 * i) + 0.005, 0.01 * np.cos(0.07 * i)) for i in range(40)]
        return np.array([np.concatenate([[r.depth, r.x], r.force, r.ft_force])
                         for r in (c.step(*u) for u in cmds)])
    np.testing.assert_array_equal(run(), run())


def test_health_flags_a_silent_mujoco_reset(tmp_path, monkeypatch):
    """MuJoCo answers a non-finite state by warning and resetting, not by raising: the warning
    counter must trip the health flag, and stepping must stop advancing. (MuJoCo appends the
    warning to MUJOCO_LOG.TXT in the working directory: run in a temporary one.)"""
    monkeypatch.chdir(tmp_path)
    c = CoupledBladeTissue(TissueConfig())
    c.step(0.01)
    assert c.healthy
    c.scene.data.qvel[c.scene._dz] = np.nan
    r = c.step(0.01)
    assert not r.healthy and not c.healthy
    assert "mjWARN_BADQVEL" in " ".join(c.health.reasons)
    t = c.time
    assert c.step(0.01).time == t  # nothing advances after a failure
    c.reset()
    assert c.healthy


def test_pickle_round_trip_continues_identically():
    """Vector envs / SubprocVecEnv pickle the environment: the coupled model must survive a
    round trip and continue bit-identically."""
    import pickle

    c = CoupledBladeTissue(TissueConfig())
    for _ in range(5):
        c.step(0.01, 0.01)
    c2 = pickle.loads(pickle.dumps(c))
    for _ in range(10):
        r1, r2 = c.step(0.01, 0.01), c2.step(0.01, 0.01)
    np.testing.assert_array_equal(r1.force, r2.force)
    assert r1.depth == r2.depth and r1.x == r2.x


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copied_model_still_sees_mujoco_warnings(how):
    """A pickled or deep-copied coupled model has a new MjData: its health checks must read
    that data's warning counters, not a stale copy (a NaN velocity: MuJoCo warns and resets its
    state, time included, and the run must be reported unhealthy)."""
    import copy
    import pickle

    c = CoupledBladeTissue(TissueConfig())
    c2 = pickle.loads(pickle.dumps(c)) if how == "pickle" else copy.deepcopy(c)
    c2.scene.data.qvel[c2.scene._dz] = np.nan
    r = c2.step(0.0)
    assert not r.healthy and "mjWARN_BADQVEL" in c2.health.reasons[0]


def _kernel_args(c, **over):
    """Arguments of envs.coupling_kernels.linearised_substeps for the coupled model ``c``: zero
    load and tangents, no bone spring, unless overridden."""
    from envs.coupling_kernels import MUJOCO_C, SERVO_ENTRIES, STATE_SIG, TIME_SIG

    sc = c.scene
    m, d = sc.model, sc.data
    a = dict(Fx0=0.0, Fy0=0.0, Fz0=0.0, kx=0.0, kz=0.0, xn=0.0, zn=0.0, zc=np.inf, kb=0.0,
             fric=False, kt=0.0, cap=0.0, xa=0.0)
    a.update(over)
    servo = np.zeros(SERVO_ENTRIES)  # zero integral gains: the plain servo on ctrl
    servo[:2] = d.ctrl[[sc._az, sc._ax]]
    return (*MUJOCO_C, m._address, d._address, c.frame_skip, sc.timestep, d.qpos, d.qvel,
            d.xfrc_applied[sc._blade_id], m.dof_damping, sc._warn_number, sc._warn_seen, sc._qz,
            sc._qx, sc._dz, sc._dx, *a.values(), np.zeros(3), sc._arm, c._state, STATE_SIG,
            TIME_SIG, c._record, d.ctrl, sc._az, sc._ax, servo)


def test_compiled_substeps_call_mujoco_like_the_bindings():
    """The compiled loop calls libmujoco's mj_step / mj_getState / mj_setState through their C
    addresses: with zero load it must take exactly the steps mujoco.mj_step(m, d, n) takes (bit
    for bit, time included), and its redone substeps (near the bone) must restore the state so
    that the time still advances by exactly n substeps."""
    from envs.coupling_kernels import linearised_substeps

    c = CoupledBladeTissue(TissueConfig())
    sc = c.scene
    sc.set_command(0.02, 0.01)
    ref = mujoco.MjData(sc.model)
    mujoco.mj_copyData(ref, sc.model, sc.data)
    for _ in range(3):
        assert linearised_substeps(*_kernel_args(c)) == (c.frame_skip, 0, 0)
        mujoco.mj_step(sc.model, ref, c.frame_skip)
        np.testing.assert_array_equal(sc.data.qpos, ref.qpos)
        np.testing.assert_array_equal(sc.data.qvel, ref.qvel)
        assert sc.data.time == ref.time
    # from rest, pressed at full speed onto a stiff spring 10 um below the edge: the first
    # substep guesses "off" from the zero velocity, ends past the spring and is redone "on";
    # each redo restores qpos, qvel and time
    c.reset()
    sc.set_command(0.05, 0.0)
    z = sc.depth
    t0 = sc.data.time
    done, redos, status = linearised_substeps(*_kernel_args(c, zc=z + 1e-5, kb=1e8))
    assert (done, status) == (c.frame_skip, 0) and redos > 0
    t = t0
    for _ in range(c.frame_skip):
        t += sc.timestep
    assert sc.data.time == t  # the same float sum as n single steps
    rec = c._record
    assert np.all(rec[:, 1] <= z + 1e-5 + 2e-6)  # the spring (F <= 100 N: 1 um) holds the blade


def test_compiled_substeps_stop_at_a_mujoco_warning():
    """A NaN velocity makes MuJoCo warn (mjWARN_BADQVEL) and reset its data: the loop stops
    after that substep with status 1, and the coupling reports the run unhealthy."""
    from envs.coupling_kernels import linearised_substeps

    c = CoupledBladeTissue(TissueConfig())
    c.scene.data.qvel[c.scene._dz] = np.nan
    assert linearised_substeps(*_kernel_args(c)) == (1, 0, 1)
    assert c.scene.new_warnings() == ["mjWARN_BADQVEL"]
