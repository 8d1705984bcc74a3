"""Stress tests of the tissue FE core (slow: run with ``pytest -m slow``)."""

from __future__ import annotations

import numpy as np
import pytest

import envs.tissue.model
from analytics.materials import DEFAULT_TISSUE, PronyMaterial
from envs.tissue import BladeConfig, ContactConvergenceError, TissueConfig, TissueModel
from envs.tissue.mesh import kerf_elements

pytestmark = pytest.mark.slow


def _finite(res):
    return (np.all(np.isfinite(res.force)) and np.all(np.isfinite(res.moment))
            and np.isfinite(res.energies.external_work) and np.isfinite(res.energies.stored))


def random_trajectory(model, cfg, rng, n_steps, dts, depth_max=0.4e-3, v_max=0.05,
                      lateral_in_tissue=0.1):
    """Random blade motion: speeds up to v_max (m/s) in z and x (and in y above the surface),
    withdrawals above the surface and re-entries, depth <= depth_max, lateral range +-1.5 mm, dt
    drawn from dts. Inside the tissue the lateral speed is capped at v_max / 10: ploughing a blade
    sideways through uncut tissue at depth makes surface nodes snap around its corners, a
    quasi-static instability (docs/fe_core.md) that cutting (next issue) replaces. Returns the
    step results and the blade poses (y, z, x), m, before each step and after the last
    ((n_steps + 1, 3))."""
    y, z = cfg.y_cut, -0.2e-3
    out = []
    poses = [model.blade_pose.copy()]
    for _ in range(n_steps):
        dt = float(rng.choice(dts))
        v = rng.uniform(-v_max, v_max, size=3)
        if z > 0.0:
            v[1] *= lateral_in_tissue
        if rng.random() < 0.1:  # withdraw
            v[2] = -v_max
            if z > 0.0:
                v[1] *= lateral_in_tissue
        z_new = float(np.clip(z + v[2] * dt, -0.5e-3, depth_max))
        if z_new > 0.0 and z <= 0.0:  # entering: the lateral cap applies along the whole step
            v[1] *= lateral_in_tissue
        y = float(np.clip(y + v[1] * dt, cfg.y_cut - 1.5e-3, cfg.y_cut + 1.5e-3))
        z = z_new
        out.append(model.step(dt, (y, z), (v[0], v[1], v[2])))
        poses.append(model.blade_pose.copy())
    return out, np.array(poses)


@pytest.mark.parametrize("kind", ["punch", "wedge"])
def test_random_trajectories_stay_finite_bounded_and_balanced(kind):
    rng = np.random.default_rng(7 if kind == "punch" else 8)
    cfg = TissueConfig(blade=BladeConfig(kind=kind, mu=0.3, width=1.0e-3))
    model = TissueModel(cfg)
    # the wedge's single tip node cannot be dragged sideways (see docs/fe_core.md, known limits)
    res, poses = random_trajectory(model, cfg, rng, 600, dts=(1e-4, 1e-3, 1e-2, 1e-1),
                                   lateral_in_tissue=0.1 if kind == "punch" else 0.0)
    # bound: the confined modulus times the depth ratio times the blade width, times length
    bound = (DEFAULT_TISSUE.bulk_modulus * 0.6e-3 / 5e-3 * 1e-3 + 1.0) * cfg.length_x * 10
    for r in res:
        assert _finite(r)
        assert np.abs(r.force).max() < bound
    e = res[-1].energies
    W = e.external_work
    assert W > 0
    # The balance error booked in each step, and what a trapezoid of the blade work can miss in
    # it when a contact is made or lost inside the step: half the force change times the travel.
    booked = np.diff([0.0] + [r.energies.balance_error for r in res])
    dF = np.diff(np.vstack([np.zeros(3), [r.force for r in res]]), axis=0)
    travel = np.abs(np.diff(poses, axis=0))[:, [2, 0, 1]]  # (x, y, z), as the force
    event = 0.5 * np.sum(np.abs(dF) * travel, axis=1)
    quiet = event < 1e-6 * W
    # Steps without such an event balance to the contact tolerance: measured max 4e-8 W (punch),
    # 1e-12 W (wedge); tolerance 1e-6 W.
    assert quiet.sum() > 300 and np.abs(booked[quiet]).max() < 1e-6 * W
    # The events: a re-entry or withdrawal while slicing at up to 5 cm/s in a step of up to
    # 0.1 s (first touch / release inside a substep, integrated approximately). The punch's
    # flat 1 mm bottom pressed up to 0.9 mm in one step books a deficit of 2-5% of the work on
    # entry and returns a surplus of the same order on withdrawal; the wedge's are small. Their
    # magnitudes sum to 30% (punch) and 1.2% (wedge) of the work (the previous contact Newton,
    # which took other frictional solutions in some of these steps: 71% and 1.3%), the signed
    # totals to 3.5% and 0.7% (previously 0.75% and 0.7%: a random walk of +-4% events).
    # Tolerances: sum of magnitudes 50% / 3%, total 5% / 1.5%.
    tol_sum, tol_total = (0.5, 0.05) if kind == "punch" else (0.03, 0.015)
    assert np.abs(booked).sum() < tol_sum * W
    assert abs(e.balance_error) < tol_total * W


def test_nearly_incompressible_tissue_press_slide():
    mat = PronyMaterial(E_inf=446.54e3, E_i=(109.056e3, 134.7136e3), tau_i=(16.9315, 320.1569),
                        nu0=0.499)
    # rounded corners: at a sharp corner the corner node, loaded through the bottom, slides off
    # it when the slide begins (the incompressible layer pushes the surface out 5.8 um once
    # friction acts along x) and the energy its load releases is not in the account
    # (docs/fe_core.md section 4, known limits)
    cfg = TissueConfig(material=mat, blade=BladeConfig(kind="punch", width=1e-3, mu=0.3,
                                                       corner_radius=0.05e-3))
    model = TissueModel(cfg)
    for k in range(1, 31):
        r = model.step(0.01, (cfg.y_cut, 0.2e-3 * k / 30))
    for _ in range(50):
        r = model.step(0.01, (cfg.y_cut, 0.2e-3), (0.03, 0.0, 0.0))
    assert _finite(r) and r.force[2] < 0
    assert r.force[0] == pytest.approx(0.3 * r.force[2], rel=1e-2)
    assert abs(r.energies.balance_error) < 0.01 * r.energies.external_work
    # pressure field stays smooth (no checkerboard blow-up): max |sigma| within 20x the punch
    # pressure
    p = abs(r.force_per_length[2]) / 1e-3
    assert np.abs(model.element_stress()).max() < 20 * p


def test_stiff_bone_20GPa_contact_after_slot():
    cfg = TissueConfig(bone_E=20e9, slicing=False,
                       blade=BladeConfig(kind="punch", width=0.4e-3, mu=0.3),
                       initial_pose=(7.5e-3, 4.9e-3))
    model = TissueModel(cfg)
    model.set_active(~kerf_elements(model.mesh, cfg.y_cut, 0.5e-3))
    for k in range(1, 21):
        r = model.step(0.01, (cfg.y_cut, 4.9e-3 + 0.1e-3 * k / 20 + 1e-7 * k))
    assert r.bone_contact and _finite(r)
    assert abs(r.bone_force[2]) > 0


@pytest.mark.parametrize("dt", [1e-4, 1e-1])
def test_extreme_dt_press(dt):
    cfg = TissueConfig(blade=BladeConfig(kind="punch", width=1e-3, mu=0.3))
    model = TissueModel(cfg)
    n = 50
    for k in range(1, n + 1):
        r = model.step(dt, (cfg.y_cut, 0.1e-3 * k / n), (0.05, 0.0, 0.0))
    assert _finite(r) and r.force[2] < 0
    assert abs(r.energies.balance_error) < 0.01 * r.energies.external_work


def test_hold_1000_s_relaxes_and_stays_balanced():
    cfg = TissueConfig(blade=BladeConfig(kind="punch", width=1e-3, mu=0.3))
    model = TissueModel(cfg)
    for k in range(1, 21):
        r0 = model.step(0.01, (cfg.y_cut, 0.1e-3 * k / 20))
    for _ in range(1000):
        r = model.step(1.0, (cfg.y_cut, 0.1e-3))
    assert _finite(r)
    ratio = r.force[2] / r0.force[2]
    assert float(DEFAULT_TISSUE.relaxation_modulus(1000.0)) / DEFAULT_TISSUE.E0 < ratio < 1.0
    e = r.energies
    assert e.viscous > 0 and abs(e.balance_error) < 0.01 * e.external_work


def test_no_silent_wrong_force_when_contact_fails(monkeypatch):
    # one Newton iteration cannot solve a first contact of the punch's 9 nodes (two could, once
    # its corner nodes met the bottom: docs/fe_core.md section 4); without step cutting, since
    # pieces of 1/1024 of the step (CONVERGENCE_CUTS = 10) converge in one iteration each
    monkeypatch.setattr(envs.tissue.model, "CONVERGENCE_CUTS", 0)
    cfg = TissueConfig(contact_max_iter=1, blade=BladeConfig(kind="punch", width=2e-3, mu=0.5))
    model = TissueModel(cfg)
    with pytest.raises(ContactConvergenceError) as err:
        for k in range(1, 200):
            model.step(0.01, (cfg.y_cut, 0.5e-3 * k / 20), (0.05, 0.05, 0.0))
    # the error carries the last iterate and where it failed, not a force
    assert {"u", "f", "gap", "residual", "pose", "nodes"} <= set(err.value.state)
    assert err.value.state["residual"] > cfg.contact_tol * cfg.h_cut
