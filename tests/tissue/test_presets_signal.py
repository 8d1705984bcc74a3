"""The `train` preset: its mesh graded toward the bone, the gradual release of the cut front
(and the release split at the front it replaced), the continuous cut depth, and its
bone-approach signal against `accurate` (docs/cutting.md 6a)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from envs.tissue import TissueModel
from envs.tissue.config import ROWS_MIN, TissueConfig
from envs.tissue.mesh import layered_axis
from envs.tissue.model import build_mesh
from envs.tissue.presets import FIDELITIES, cutting_config, preset_h_cut

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from study_approach_signal import cases, compare, press, tissue  # noqa: E402


def _rows(cfg):
    zs = build_mesh(cfg).zs
    return np.diff(zs[:int(np.sum(zs < cfg.tissue_thickness * (1 - 1e-9))) + 1])


def test_interface_zone_grades_the_rows_toward_the_bone():
    # uniform rows of h over the zone above the interface, growing by at most `growth` toward
    # the surface, up to h * depth_ratio; the rows fill the tissue exactly
    zs, n_t = layered_axis(5e-3, 5e-3, 0.25e-3, 1.5e-3, 1.3, depth_ratio=1.3,
                           interface_zone=3e-3)
    sizes = np.diff(zs[:n_t + 1])
    assert zs[n_t] == pytest.approx(5e-3, abs=1e-15)
    np.testing.assert_allclose(sizes[-12:], 0.25e-3, rtol=1e-12)  # 3 mm / 0.25 mm
    assert np.all(sizes <= 1.3 * 0.25e-3 * (1 + 1e-12))
    assert np.all(sizes[1:] / sizes[:-1] <= 1.3 + 1e-12)  # no jump larger than the growth
    # a zone within h/2 of the whole thickness takes it all; no zone = uniform rows
    zs, n_t = layered_axis(3e-3, 5e-3, 0.25e-3, 1.5e-3, 1.3, 1.3, interface_zone=2.9e-3)
    np.testing.assert_allclose(np.diff(zs[:n_t + 1]), 0.25e-3, rtol=1e-12)
    a = layered_axis(5e-3, 5e-3, 0.25e-3, 1.5e-3, 1.3)
    b = layered_axis(5e-3, 5e-3, 0.25e-3, 1.5e-3, 1.3, interface_zone=0.0)
    np.testing.assert_array_equal(a[0], b[0])


def test_train_preset_mesh_and_its_thickness_rule():
    cfg = cutting_config("train")
    assert (cfg.h_cut, cfg.interface_zone, cfg.gradual_release, cfg.front_split) == (
        0.25e-3, 3e-3, True, False)
    assert FIDELITIES["train"].dt == 0.01
    assert _rows(cfg).size == 19
    for th in (3e-3, 4e-3, 8e-3):
        # the environment's rule (replace thickness and h_cut = preset_h_cut(..., depth_ratio)
        # on the preset's config) gives the preset's own config, valid for cutting, with the
        # surface rows capped at thickness / ROWS_MIN and 0.25 mm rows at the bone
        env = replace(cutting_config("train"), tissue_thickness=th,
                      h_cut=preset_h_cut("train", th, cfg.depth_ratio))
        assert env == cutting_config("train", tissue_thickness=th)
        rows = _rows(env)
        assert rows.size >= ROWS_MIN and rows.max() <= th / ROWS_MIN * (1 + 1e-9)
        assert rows[-1] == pytest.approx(0.25e-3)
    # the other presets are unchanged: uniform rows, no front split, releases at once
    for name in ("fast", "default", "accurate"):
        c = cutting_config(name)
        assert c.interface_zone == 0.0 and not c.front_split and not c.gradual_release
        np.testing.assert_allclose(_rows(c), c.h_cut * c.depth_ratio, rtol=1e-9)
    with pytest.raises(ValueError, match="interface_zone"):
        TissueConfig(interface_zone=-1e-3)


@pytest.fixture(scope="module")
def presses():
    """`train` and `accurate` pressed at 10 mm/s on the nominal tissue (~5 s)."""
    out = {}
    for name in ("train", "accurate"):
        out[name] = press(cutting_config(name), FIDELITIES[name].dt, 0.01)
    return out


def test_train_approach_signal_matches_accurate(presses):
    # The tolerances, binned by the remaining thickness (0.25 mm bins, 2.5 mm to 0):
    # mean pressing force within 3% of `accurate`'s in every bin, the approach rise (force less
    # its mean over 1.5-2.5 mm remaining; ~0.85 N over the last 0.25 mm here) within 0.08 N in
    # every bin below 1.5 mm. The cheap reference is `accurate` itself on the nominal tissue at
    # the mid speed (10 mm/s: one press, ~3 s); measured there 0.8% / 0.066 N (`fast`: 3.4% /
    # 0.20 N, docs/cutting.md 6a; with the front split instead of the gradual release 0.7% /
    # 0.033 N, and a sawtooth of 1.6 instead of 1.3 x `accurate`'s).
    train, ref = presses["train"], presses["accurate"]
    assert not train["failed"] and not ref["failed"]
    e = compare(train, ref)
    assert e["rise_last"] > 0.5  # the signal is there: the force rises toward the bone
    assert e["mean"] <= 0.03
    assert e["rise"] <= 0.08


def test_cut_depth_follows_the_blade_without_row_jumps(presses):
    # the reported cut depth is continuous: between two 10 ms periods it never advances by
    # more than 0.1 mm beyond the blade's own advance (before, the last release put it at the
    # interface a row above the bone: 0.25 mm at 0.25 mm rows), and it reaches the interface
    # with the edge
    for name, run in presses.items():
        e = compare(run, presses["accurate"])
        assert e["jump"] <= 0.1e-3, name
        assert np.all(np.diff(run["cut"]) >= -1e-15)
        assert run["cut"][-1] == pytest.approx(run["tt"])


def test_front_split_releases_where_the_edge_reaches_the_front():
    # with front_split the step that reaches the front node is split at the quarter past it:
    # the release no longer lags the edge by up to a step's travel, so the spike of a late
    # release near the bone (random tissue of the study, 10 mm/s: 12.2 N against 10.1 N) is
    # gone, and the force is the same where no front is reached
    tis = tissue(6.03e-3, 1.14, 517.0)
    F = {}
    for split in (False, True):
        cfg = cutting_config("default", front_split=split, **tis)
        run = press(cfg, 0.01, 0.01)
        assert not run["failed"]
        r = run["tt"] - run["z"]
        F[split] = run["F"][(r > 0.1e-3) & (r < 0.2e-3)][0]
    assert F[False] > 11.5 and F[True] < 10.5


@pytest.mark.slow
def test_train_approach_signal_on_randomized_tissues():
    # the same bounds on two of the study's randomized tissues (its default run, seed 0:
    # 6.18 mm, E x0.86, G_c 316 and 6.03 mm, E x1.14, G_c 517) at 10 mm/s, where `default`
    # misses on the second (9.7% / 1.04 N: a release a step late near the bone); measured
    # 1.2% / 0.043 N and 0.9% / 0.071 N (with the front split instead of the gradual release
    # 1.1% / 0.030 N and 0.8% / 0.056 N; its third, 3.08 mm, then gave 0.088 N, now 0.070 N;
    # the results move with the parameters: docs/cutting.md 6a.) ~20 s
    picked = [c for c in cases([0.002, 0.01, 0.02], 3, 0, False) if c[0].startswith(
        ("random 0", "random 2"))]
    assert len(picked) == 2
    for label, tis, v in picked:
        ref = press(cutting_config("accurate", **tis), 0.005, v)
        e = compare(press(cutting_config("train", **tis), 0.01, v), ref)
        assert e["mean"] <= 0.03 and e["rise"] <= 0.08, (label, e)


def _press_rows(gradual: bool, depth: float = 1.5e-3, v: float = 0.002):
    """`default` (0.25 mm rows) pressed at ``v`` to ``depth``: (edge depths, F_n N per 10 ms
    step, the model)."""
    cfg = cutting_config("default", gradual_release=gradual)
    model = TissueModel(cfg)
    n = int(round((depth + 2e-5) / (v * 0.01)))
    z = -2e-5 + v * 0.01 * np.arange(1, n + 1)
    F = np.array([-model.step(0.01, (cfg.y_cut, zk), (0.0, 0.0, v)).force[2] for zk in z])
    return z, F, model


def test_gradual_release_keeps_the_force_continuous_and_the_energy_balanced():
    # 2 mm/s, 0.25 mm rows: the edge crosses four rows between 0.5 and 1.5 mm (~0.4 s a press).
    # Released at once, each front release drops the force by its row's ramp: the largest
    # change between two 10 ms steps there is 0.36 N (measured; 2.3 N while the mirror wall had
    # friction and a released node carried down by the edge snapped back with a release,
    # docs/cutting.md section 2). Released gradually it is 0.24 N, as `accurate`'s own (0.22 N
    # at 0.125 mm rows, 5 ms steps, sampled every 10 ms: a face node reaching the blade's
    # shoulder): 0.3 N bounds it with a margin, and the discrete release stays 1.3x above it
    # (measured 1.5x). The work of the front node's force on the body (trapezoid per step) is
    # booked as removed, so the account stays balanced: |error| 7.5e-6 of the work measured
    # (5.1e-5 with the discrete release, whose instantaneous drop is booked from the account's
    # own change), bounded at 1e-4; the removed share falls (0.6% against 0.8% of the work).
    dF, E, removed = {}, {}, {}
    for gradual in (False, True):
        z, F, model = _press_rows(gradual)
        keep = z[1:] > 0.5e-3
        dF[gradual] = float(np.abs(np.diff(F))[keep].max())
        en = model.energies
        E[gradual] = en.balance_error / en.external_work
        removed[gradual] = en.removed / en.external_work
        assert model.deferred_releases == 0 and model.snap_events == 0
        assert model.cut_depth > 1.3e-3  # the front followed the edge (releases not stuck)
    assert dF[True] <= 0.3
    assert dF[False] >= 1.3 * dF[True]
    assert abs(E[True]) <= 1e-4
    assert 0.0 < removed[True] < removed[False]


def test_held_front_is_released_within_its_last_step(monkeypatch):
    # The step that takes a held front node's force to 0 releases the node at its start, so
    # no instantaneous (dt = 0) re-equilibration follows it: of the six releases of a 1.5 mm
    # press only the surface node's (initiation, by the Tresca criterion, not a held node)
    # takes one (counted exactly: the press is deterministic); released at once, all six do.
    counts = {}
    advance = TissueModel._advance

    def counted(self, dt, *args):
        counts[self.config.gradual_release] = counts.get(self.config.gradual_release, 0) + (
            dt == 0.0)
        return advance(self, dt, *args)

    monkeypatch.setattr(TissueModel, "_advance", counted)
    for gradual in (False, True):
        _z, _F, model = _press_rows(gradual)
        assert int((~model._pinned).sum()) == 6
    assert counts == {False: 6, True: 1}


def test_gradual_release_scales_the_front_force_with_the_edge():
    # The front node is held by its pin's force from the release of the node above on, scaled
    # by the uncut fraction of its tributary part of the plane (from the middle of the row above
    # to the middle of the row below): at the takeover the state is that of the pin (same
    # force), then the force falls linearly with the edge, and the node is released when the
    # edge is half a row past it. snapshot / restore carry that state (bit-for-bit repeat).
    cfg = cutting_config("default", gradual_release=True)
    model = TissueModel(cfg)
    v, dt = 0.01, 0.01
    seen = []
    zk = -2e-5
    while zk < 1.4e-3:
        zk += v * dt
        model.step(dt, (cfg.y_cut, zk), (0.0, 0.0, v))
        j = model._soft
        if j > 0:
            z = model._row_z
            hi = 0.5 * (z[j] + z[j + 1])
            s_expected = min(1.0, (hi - zk) / (hi - model._soft_a))
            assert model._soft_s == pytest.approx(s_expected, rel=1e-12, abs=1e-15)
            assert model._pin_force[j] == pytest.approx(model._soft_s * model._soft_T0,
                                                        rel=1e-12)
            assert z[j - 1] < zk < hi  # (the held node is the one the edge is cutting)
            seen.append(j)
    assert len(set(seen)) >= 4  # several rows crossed, each with its own held node
    state = model.snapshot()
    a = [model.step(dt, (cfg.y_cut, zk + v * dt * k), (0.0, 0.0, v)).force for k in (1, 2, 3)]
    model.restore(state)
    b = [model.step(dt, (cfg.y_cut, zk + v * dt * k), (0.0, 0.0, v)).force for k in (1, 2, 3)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
