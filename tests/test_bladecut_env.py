"""The BladeCut-v0 Gymnasium environment (envs/bladecut_v0.py) and its scripted baselines.

Fast tests use the "fast" fidelity and short episodes (a few seconds each); the stability test on
bone uses the default fidelity. Slow-marked: 200 random-action episodes per fidelity.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import envs
from envs.baselines import (ForceThresholdPolicy, OraclePolicy, PlungePolicy, SlopePolicy,
                            TwoPhasePolicy)
from envs.bladecut_v0 import (CAMERAS, END_FLAGS, FORCE_SLOPE_START, RANDOMIZED, REWARD_TERMS,
                               BladeCutEnv, pressing_force_slopes)
from envs.tissue import ContactConvergenceError

#: every randomized parameter fixed (evaluation setting), thickness 4 mm
FIXED = {"tissue_thickness": 4e-3, "modulus_scale": 1.0, "relaxation_time_scale": 1.0,
         "tau_c": 25e3, "G_c": 500.0, "mu": 0.3, "force_noise": 0.05,
         "bone_strength": 150e6}


def _actions(n: int, seed: int = 0) -> np.ndarray:
    """Actions that press on average (so the blade cuts) and slice both ways."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.3, 1.0, n), rng.uniform(-1.0, 1.0, n)])


def _rollout(env, actions, seed, options=None):
    """(observations, rewards, infos) of reset(seed) + the given actions, until the end."""
    obs, info = env.reset(seed=seed, options=options)
    O, R, I = [obs], [], [info]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        O.append(obs)
        R.append(r)
        I.append(info)
        if term or trunc:
            break
    return np.array(O), np.array(R), I


def _run(env, policy, seed, options=None, max_steps=1000):
    """Run ``policy`` for one episode; returns the list of infos of the steps. Every step's
    ``terminated`` must be explained by one of the END_FLAGS."""
    obs, _ = env.reset(seed=seed, options=options)
    infos = []
    for _ in range(max_steps):
        obs, _r, term, trunc, info = env.step(policy.predict(obs)[0])
        assert term == any(info[f] for f in END_FLAGS)
        infos.append(info)
        if term or trunc:
            break
    return infos


# ----------------------------------------------------------------------------- ecosystem
def test_checkers_pass_without_warnings():
    env = gym.make("BladeCut-v0", fidelity="fast")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # also renders both declared modes (new envs from the spec) and checks close()
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_registration_forms():
    spec = gym.spec("BladeCut-v0")
    assert spec.max_episode_steps == envs.MAX_EPISODE_STEPS == 1000
    env = gym.make("BladeCut-v0", fidelity="fast", frame_skip=20, progress_weight=2.0)
    u = env.unwrapped
    assert isinstance(u, BladeCutEnv)
    assert (u.fidelity, u.frame_skip, u.progress_weight) == ("fast", 20, 2.0)
    assert u.dt == pytest.approx(0.02, rel=1e-12)
    assert env.spec.max_episode_steps == 1000
    env.close()
    # "module:id" with nothing imported first (a fresh interpreter)
    code = ("import gymnasium as gym, sys; e = gym.make('envs:BladeCut-v0', fidelity='fast'); "
            "e.reset(seed=0); assert 'envs' in sys.modules; "
            "print(type(e.unwrapped).__name__, e.spec.max_episode_steps)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["BladeCutEnv", "1000"]


def test_truncation_by_the_time_limit():
    env = gym.make("BladeCut-v0", fidelity="fast", max_episode_steps=3)
    env.reset(seed=0)
    ends = [env.step(np.zeros(2))[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]


def test_same_seed_same_trajectory():
    acts = _actions(40)
    a = BladeCutEnv(fidelity="fast")
    O1, R1, I1 = _rollout(a, acts, seed=7)
    # another env that ran a different episode first (other model, other FE history)
    b = BladeCutEnv(fidelity="fast")
    _rollout(b, acts[:15], seed=3)
    O2, R2, _ = _rollout(b, acts, seed=7)
    # and the first env again: its model comes from the cache, reset after an episode
    model = a._coupled
    O3, R3, _ = _rollout(a, acts, seed=7)
    assert a._coupled is model
    for O, R in ((O2, R2), (O3, R3)):  # bit-for-bit: nothing but the seed drives it
        np.testing.assert_array_equal(O, O1)
        np.testing.assert_array_equal(R, R1)
    assert I1[-1]["cut_depth"] > 1e-3  # the trajectory did cut (the comparison means something)
    # another seed draws other parameters and other sensor noise
    O4, _, I4 = _rollout(a, acts[:5], seed=8)
    assert I4[0]["tissue_thickness"] != I1[0]["tissue_thickness"]
    assert not np.array_equal(O4[0], O1[0])


def test_reset_options_fix_the_parameters():
    env = BladeCutEnv(fidelity="fast")
    _, info = env.reset(seed=1, options=FIXED)
    assert {k: info[k] for k in RANDOMIZED} == FIXED
    assert env.episode_parameters == FIXED
    cfg = env._coupled.config
    assert (cfg.tissue_thickness, cfg.fracture.G_c, cfg.fracture.tau_c, cfg.blade.mu) == (
        4e-3, 500.0, 25e3, 0.3)
    assert cfg.material == env._base.material  # scales 1: the preset tissue itself
    # a partial fix keeps the other draws of the seed: the stream does not depend on options
    _, i1 = env.reset(seed=2)
    _, i2 = env.reset(seed=2, options={"G_c": 400.0})
    assert i2["G_c"] == 400.0
    assert all(i1[k] == i2[k] for k in RANDOMIZED if k != "G_c")
    # the draws stay inside the constructor's ranges
    for seed in range(5):
        _, info = env.reset(seed=seed)
        for k in RANDOMIZED:
            lo, hi = env._ranges[k]
            assert lo <= info[k] <= hi


def test_randomized_material_scales_the_prony_series():
    env = BladeCutEnv(fidelity="fast")
    env.reset(seed=0, options={"modulus_scale": 1.25, "relaxation_time_scale": 0.5})
    base, mat = env._base.material, env._coupled.config.material
    assert mat.E_inf == pytest.approx(1.25 * base.E_inf, rel=1e-15)
    np.testing.assert_allclose(mat.E_i, 1.25 * np.array(base.E_i), rtol=1e-15)
    np.testing.assert_allclose(mat.tau_i, 0.5 * np.array(base.tau_i), rtol=1e-15)
    assert mat.nu0 == pytest.approx(base.nu0, rel=1e-12)  # same Poisson ratio: K scales too


def test_action_is_clipped_and_non_finite_raises():
    env = BladeCutEnv(fidelity="fast")
    big = np.array([[5.0, -7.0]] * 12)
    O1, R1, I1 = _rollout(env, big, seed=0)
    O2, R2, I2 = _rollout(env, np.clip(big, -1, 1), seed=0)
    np.testing.assert_array_equal(O1, O2)
    np.testing.assert_array_equal(R1, R2)
    # the clipped action is what is priced and echoed: |a|^2 = 2
    assert I1[-1]["reward_ctrl"] == pytest.approx(-env.ctrl_cost_weight * env.dt * 2.0,
                                                 rel=1e-12)
    np.testing.assert_array_equal(O1[-1][env.obs_slices["previous_action"]], [1.0, -1.0])
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="action must be finite"):
            env.step(np.array(bad))
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros(3))


def test_observation_holds_no_privileged_information():
    """Before the first contact, tissue and bone cannot be sensed: two episodes that differ
    only in the privileged parameters (thickness, material, fracture, friction, bone strength)
    observe exactly the same (same seed, so the same sensor noise), although the bone is 3 mm
    apart."""
    env = BladeCutEnv(fidelity="fast")
    press = np.array([[1.0, 0.5]] * 12)
    thin = dict(FIXED, tissue_thickness=3.5e-3)
    thick = dict(FIXED, tissue_thickness=6.5e-3, modulus_scale=1.3, G_c=650.0, tau_c=30e3,
                 mu=0.4, bone_strength=190e6)
    O1, _, I1 = _rollout(env, press, seed=4, options=thin)
    O2, _, I2 = _rollout(env, press, seed=4, options=thick)
    n_free = next(i for i, o in enumerate(O1) if o[env.obs_slices["contact"]][0] == 1.0)
    assert n_free >= 4  # 1 mm above the surface at 0.2 mm per period
    np.testing.assert_array_equal(O1[:n_free], O2[:n_free])
    assert I1[0]["bone_depth"] != I2[0]["bone_depth"]
    # the encoder depth counts from the first contact, not from the (unknown) surface
    s = env.obs_slices["depth"]
    j = n_free + 3
    assert O1[j][s][0] == pytest.approx(I1[j]["blade_depth"] - I1[n_free]["blade_depth"],
                                        abs=1e-15)
    # the observed force is the noisy, tared sensor reading, the true force is in info only
    f_obs = O1[j][env.obs_slices["force"]]
    f_true = I1[j]["true_force"][[2, 1, 0]]
    assert f_obs[0] < -1.0  # cutting: the tissue pushes the blade up
    # (the difference is the noise, 6 sigma, plus the tool's inertia m_tool |a|: 0.082 kg at a
    # few cm/s^2 in steady cutting, < 0.01 N; observed 0.02-0.05 N)
    assert 0 < np.max(np.abs(f_obs - f_true)) < 6 * FIXED["force_noise"] + 0.01
    assert len(O1[0]) == sum(env.observation_structure.values()) == env.observation_space.shape[0]


def test_pressing_force_slopes_of_a_line_and_of_too_short_a_record():
    """A line's slope is returned by every window that holds two readings spanning half of it
    (least squares is exact on a line: 1e-9 relative covers the rounding of 20 sums); a window
    whose readings span less than half of it, or hold one reading, gives 0."""
    z = np.linspace(0.0, 2e-3, 21)  # a reading every 0.1 mm
    f = 3.0 + 1.7e3 * z  # 1.7 N/mm
    got = pressing_force_slopes(z, f, (0.25e-3, 1e-3, 5e-3))
    np.testing.assert_allclose(got[:2], 1.7e3, rtol=1e-9)
    assert got[2] == 0.0  # the whole record spans 2 mm, less than half of 5 mm
    assert pressing_force_slopes(z[-2:], f[-2:], (0.15e-3, 0.3e-3)).tolist() == [
        pytest.approx(1.7e3, rel=1e-9), 0.0]  # 0.1 mm spans 2/3 of 0.15 mm, 1/3 of 0.3 mm
    assert pressing_force_slopes(z[:1], f[:1], (1e-3,)).tolist() == [0.0]
    # a kink: the window sees only the steeper part
    f2 = np.where(z > 1.5e-3, 3.0 + 1.7e3 * z + 4e3 * (z - 1.5e-3), f)
    assert pressing_force_slopes(z, f2, (0.5e-3,))[0] == pytest.approx(5.7e3, rel=1e-9)


def test_force_slope_is_the_fit_of_the_observed_pressing_readings():
    """User-side check: the ``force_slope`` entries equal the least-squares slope of the
    observation's own pressing force (-``force``[0]) against its encoder ``depth`` over the
    periods that took the blade deeper, from 0.5 mm of depth on (past the cut initiation),
    recomputed here from the observations (1e-9 relative: the same sums in another order). The record is of new depth only: a withdrawal and a
    return to a shallower depth leave the slopes unchanged."""
    env = BladeCutEnv(fidelity="fast")
    windows = env.force_slope_windows
    obs, _ = env.reset(seed=2, options=FIXED)
    sl, ds, fs = env.obs_slices["force_slope"], env.obs_slices["depth"], env.obs_slices["force"]
    depths, forces = [], []
    plan = [0.5] * 40 + [-0.5] * 3 + [0.2] * 2
    for k, a in enumerate(plan):
        obs, *_ = env.step(np.array([a, 0.0]))
        d, f = obs[ds][0], -obs[fs][0]
        if (obs[env.obs_slices["contact"]][0] == 1.0 and d >= FORCE_SLOPE_START
                and (not depths or d > depths[-1])):
            depths.append(d)
            forces.append(f)
            want = pressing_force_slopes(np.array(depths), np.array(forces), windows)
            np.testing.assert_allclose(obs[sl], want, rtol=1e-9, atol=1e-9)
        elif k >= 40:
            np.testing.assert_array_equal(obs[sl], want)
    assert len(depths) > 15 and np.all(obs[sl] != 0.0)


def test_force_slope_rises_as_the_layer_under_the_blade_thins():
    """The approach signal reaches the observation: a 2 mm/s press at `train` (sensor noise
    0.01 N) sees the 0.5 mm slope of the pressing force with 0.25 mm of tissue left more than
    twice that with 2 mm left (the converged model: ~0.25 N/mm with more than 1.5 mm left,
    2-4 N/mm in the last 0.5 mm, docs/cutting.md section 6a)."""
    env = BladeCutEnv(fidelity="train")
    k = env.force_slope_windows.index(0.5e-3)
    obs, info = env.reset(seed=0, options=dict(FIXED, force_noise=0.01))
    at = {}
    while info["remaining_thickness"] > 0.25e-3:
        obs, _, term, trunc, info = env.step(np.array([0.1, 0.0]))
        assert not (term or trunc)
        for left in (2e-3, 0.25e-3):
            if left not in at and info["remaining_thickness"] <= left:
                at[left] = obs[env.obs_slices["force_slope"]][k]
    assert at[2e-3] > 0.0 and at[0.25e-3] > 2.0 * at[2e-3], at


def test_reward_terms_sum_to_the_reward():
    env = BladeCutEnv(fidelity="fast", terminate_on=None)
    O, R, I = _rollout(env, np.array([[1.0, 0.3]] * 30), seed=0,
                       options=dict(FIXED, tissue_thickness=3e-3))
    cut = np.array([i["cut_depth"] for i in I])
    for k, (r, info) in enumerate(zip(R, I[1:]), start=1):
        assert r == sum(info[t] for t in REWARD_TERMS)  # the same float sum: exact
        a = np.clip([1.0, 0.3], -1, 1)
        expect = {
            "reward_progress": env.progress_weight * (cut[k] - cut[k - 1]),
            "reward_chip": -env.chip_weight * (info["bone_chipped"]
                                                and not I[k - 1]["bone_chipped"]),
            "reward_bone_force": -env.bone_force_weight * info["bone_force"],
            "reward_time": -env.time_weight * env.dt,
            "reward_ctrl": -env.ctrl_cost_weight * env.dt * float(a @ a),
        }
        for t in REWARD_TERMS:  # (rounding of the products and differences: 1e-12)
            assert info[t] == pytest.approx(expect[t], rel=1e-12, abs=1e-15), t
    # the run covered every term: the full cut and some periods on the bone
    assert sum(i["reward_progress"] for i in I[1:]) == pytest.approx(
        env.progress_weight * 3e-3, rel=1e-9)
    on_bone = [i for i in I[1:] if i["bone_contact"]]
    assert len(on_bone) >= 5 and all(i["reward_bone_force"] < -1.0 for i in on_bone[1:])
    # a full-speed landing chips the bone, once: the penalty comes in one period only
    assert [i["reward_chip"] for i in I[1:]].count(-env.chip_weight) == 1


@pytest.mark.parametrize("kwargs, name", [
    (dict(fidelity="ultra"), "fidelity"),
    (dict(frame_skip=0), "frame_skip"),
    (dict(max_press_speed=0.1), "max_press_speed"),
    (dict(max_slice_speed=0.0), "max_slice_speed"),
    (dict(progress_weight=-1.0), "progress_weight"),
    (dict(chip_weight=-10.0), "chip_weight"),
    (dict(terminate_on="bone"), "terminate_on"),
    (dict(terminate_on=False), "terminate_on"),
    (dict(edge_radius=0.0), "edge_radius"),
    (dict(bone_strength_range=(0.0, 150e6)), "bone_strength_range"),
    (dict(bone_strength_range=(200e6, 100e6)), "bone_strength_range"),
    (dict(bone_force_weight="a lot"), "bone_force_weight"),
    (dict(time_weight=np.nan), "time_weight"),
    (dict(cut_through_margin=-1e-4), "cut_through_margin"),
    (dict(withdraw_height=0.5e-3), "withdraw_height"),
    (dict(slice_limit=0.0), "slice_limit"),
    (dict(thickness_range=(0.5e-3, 5e-3)), "thickness_range"),  # < MIN_THICKNESS (1 mm)
    (dict(thickness_range=(6e-3, 4e-3)), "thickness_range"),   # low > high
    (dict(thickness_range=(3e-3, 0.05)), "thickness_range"),   # deeper than the blade
    (dict(thickness_range=(3e-3,)), "thickness_range"),
    (dict(modulus_scale_range=(0.0, 1.0)), "modulus_scale_range"),
    (dict(mu_range=(-0.1, 0.3)), "mu_range"),
    (dict(force_noise_range=(0.0, np.inf)), "force_noise_range"),
    (dict(force_history=-1), "force_history"),
    (dict(force_history=2.5), "force_history"),
    (dict(force_slope_windows=(0.0,)), "force_slope_windows"),
    (dict(force_slope_windows=(0.5e-3, 0.02)), "force_slope_windows"),  # > 10 mm
    (dict(force_slope_windows=("wide",)), "force_slope_windows"),
    (dict(force_slope_windows=(np.nan,)), "force_slope_windows"),
    (dict(model_cache_size=0), "model_cache_size"),
    (dict(render_mode="video"), "render_mode"),
    (dict(width=10), "width"),
    (dict(frame_skip=True), "frame_skip"),  # a bool is not a count (True would be 1)
    (dict(frame_skip=2.0), "frame_skip"),
    (dict(terminate_on="no"), "terminate_on"),
    (dict(terminate_on_cut_through="no"), "terminate_on_cut_through"),  # bool("no") is True
    (dict(fidelity=["fast"]), "fidelity"),  # unhashable: was a TypeError of the dict lookup
    # the physical upper bounds (docs/environment.md, "Domain randomization")
    (dict(modulus_scale_range=(1.0, 1e6)), "modulus_scale_range"),
    (dict(relaxation_time_scale_range=(1.0, 101.0)), "relaxation_time_scale_range"),
    (dict(tau_c_range=(15e3, 1e15)), "tau_c_range"),
    (dict(G_c_range=(300.0, 10.1e3)), "G_c_range"),
    (dict(mu_range=(0.2, 1e6)), "mu_range"),
    (dict(force_noise_range=(0.01, 1.5)), "force_noise_range"),
    (dict(bone_strength_range=(100e6, 600e6)), "bone_strength_range"),
    (dict(camera_name="top"), "camera_name"),
    (dict(camera_id=2), "camera_id"),
    (dict(camera_id=-2), "camera_id"),
    (dict(camera_name="section", camera_id=0), "camera_name and camera_id"),
    (dict(default_camera_config={"zoom": 2.0}), "default_camera_config"),
    (dict(default_camera_config={"lookat": [0.0, 0.0]}), "default_camera_config"),
    (dict(default_camera_config={"distance": "far"}), "default_camera_config"),
    (dict(default_camera_config={"distance": 0.1}, camera_name="section"),
     "default_camera_config"),
    (dict(reset_noise_scale=-1e-4), "reset_noise_scale"),
    (dict(reset_noise_scale=1e-3), "reset_noise_scale"),  # > 0.5 mm: could start in the tissue
])
def test_bad_constructor_arguments_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BladeCutEnv(**{"fidelity": "fast", **kwargs})


@pytest.mark.parametrize("options, name", [
    ({"thickness": 5e-3}, "options"),
    ({"tissue_thickness": 0.5e-3}, "tissue_thickness"),  # < MIN_THICKNESS = 1 mm
    ({"G_c": -5.0}, "G_c"),
    ({"force_noise": np.nan}, "force_noise"),
    ({"mu": 1e6}, "mu"),  # above the physical upper bound of mu_range's
    ({"tau_c": 1e15}, "tau_c"),
    ("abc", "options"),
    ([("mu", 0.3)], "options"),
])
def test_bad_reset_options_name_the_option(options, name):
    env = BladeCutEnv(fidelity="fast")
    with pytest.raises(ValueError, match=name):
        env.reset(seed=0, options=options)


def test_the_upper_bounds_themselves_are_allowed():
    """Every upper bound of RANDOMIZATION_BOUNDS is allowed itself: a range reaching it
    builds, an option equal to it resets to it."""
    env = BladeCutEnv(fidelity="fast", mu_range=(0.0, 0.6), G_c_range=(300.0, 10e3),
                      bone_strength_range=(100e6, 500e6), force_noise_range=(0.0, 1.0))
    _, info = env.reset(seed=0, options={"mu": 0.6, "modulus_scale": 10.0})
    assert info["mu"] == 0.6 and info["modulus_scale"] == 10.0


@pytest.mark.parametrize("action", ["ab", np.array([1j, 0.0]), [1j, 0], [True, False],
                                    [None, 0.0], {"a_z": 0.0}])
def test_bad_actions_name_the_action(action):
    """Text, complex (whose cast to float would drop the imaginary part: [1j, 0] became
    [0, 0]), booleans and objects are refused, naming the action."""
    env = BladeCutEnv(fidelity="fast")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_vector_envs_agree_with_each_other():
    """SyncVectorEnv, AsyncVectorEnv (2 processes) and SB3's SubprocVecEnv give the same
    trajectories for the same seeds: nothing depends on the process. ("envs:BladeCut-v0":
    SB3 starts its workers by forkserver, fresh interpreters that have not imported envs.)"""
    def make():
        return gym.make("envs:BladeCut-v0", fidelity="fast")

    acts = np.stack([_actions(12, 0), _actions(12, 1)], axis=1)  # (steps, 2 envs, 2)
    runs = []
    for cls in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        venv = cls([make, make])
        obs, _ = venv.reset(seed=[10, 11])
        O, R = [obs], []
        for a in acts:
            obs, r, _term, _trunc, info = venv.step(a.astype(np.float32))
            O.append(obs)
            R.append(r)
        venv.close()
        assert set(REWARD_TERMS) <= set(info)
        runs.append((np.array(O), np.array(R)))
    sb3 = SubprocVecEnv([make, make])
    sb3.seed(10)  # seeds 10 and 11 at the next reset
    O, R = [sb3.reset()], []
    for a in acts:
        obs, r, _done, _infos = sb3.step(a.astype(np.float32))
        O.append(obs)
        R.append(r)
    sb3.close()
    runs.append((np.array(O), np.array(R)))
    assert runs[0][0].shape == (13, 2, 25)
    for O, R in runs[1:]:
        np.testing.assert_array_equal(O, runs[0][0])
        np.testing.assert_array_equal(R, runs[0][1])
    assert not np.array_equal(runs[0][0][:, 0], runs[0][0][:, 1])


def test_pickle_round_trip_gives_the_same_environment():
    acts = _actions(20, 3)
    for env in (BladeCutEnv(fidelity="fast", progress_weight=500.0),
                gym.make("BladeCut-v0", fidelity="fast", progress_weight=500.0)):
        env.reset(seed=0)
        env.step(np.ones(2))
        copy = pickle.loads(pickle.dumps(env))
        assert copy.unwrapped.progress_weight == 500.0
        O1, R1, _ = _rollout(env, acts, seed=5)
        O2, R2, _ = _rollout(copy, acts, seed=5)
        np.testing.assert_array_equal(O1, O2)
        np.testing.assert_array_equal(R1, R2)


# ----------------------------------------------------------------------------- health
def _fe_fails(env, monkeypatch):
    def fail(*args, **kwargs):
        raise ContactConvergenceError("forced by the test", state={})
    monkeypatch.setattr(env._coupled.fe, "step", fail)


def _mujoco_warns(env, monkeypatch):
    # a warning raised since the last check (its counter moved), whatever raised it
    env._coupled.scene.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number += 1


def _mujoco_blows_up(env, monkeypatch):
    # a real one: MuJoCo warns (BADQVEL) and silently resets its data, time included
    env._coupled.scene.data.qvel[:] = np.nan


@pytest.mark.parametrize("inject, reason", [(_fe_fails, "FE contact did not converge"),
                                            (_mujoco_warns, "MuJoCo warning"),
                                            (_mujoco_blows_up, "mjWARN_BADQVEL")])
def test_unhealthy_simulation_ends_the_episode_with_a_flag(inject, reason, monkeypatch):
    env = BladeCutEnv(fidelity="fast")
    env.reset(seed=0)
    for _ in range(3):
        *_, info = env.step(np.array([1.0, 0.0]))
        assert not info["sim_failure"] and info["sim_failure_reason"] == ""
    inject(env, monkeypatch)
    obs, r, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
    assert truncated and not terminated
    assert info["sim_failure"] and reason in info["sim_failure_reason"]
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    # the next reset starts a healthy episode
    monkeypatch.undo()
    env.reset(seed=0)
    *_, truncated, info = env.step(np.array([1.0, 0.0]))
    assert not truncated and not info["sim_failure"]


@pytest.mark.parametrize("a_x", [0.0, 0.5])
def test_blade_on_bone_is_stable_at_the_default_control_period(a_x):
    """Default fidelity, 10 ms period: cut through 3.5 mm at full pressing speed onto the bone
    and keep pressing (optionally slicing) for 40 periods (3.5 mm: at 3 mm the FE contact
    iteration fails on the bone, see docs/coupling.md, "Limits"). The z drive's integral action takes
    its force to the force limit F_max = 100 N: no chatter, no overshoot beyond it, no energy
    growth; sliding, the x drive holds the commanded speed against the bone's friction."""
    env = BladeCutEnv(fidelity="default", terminate_on=None)
    assert env.dt == 0.01
    env.reset(seed=0, options=dict(FIXED, tissue_thickness=3.5e-3))
    I, stored = [], []
    for _ in range(80):
        *_, info = env.step(np.array([1.0, a_x]))
        I.append(info)
        stored.append(env._coupled.fe.energies.stored)
    c = env._coupled
    assert c.healthy, c.health.reasons
    first = next(k for k, i in enumerate(I) if i["bone_contact"])
    assert len(I) - first >= 45 and all(i["bone_contact"] for i in I[first:])
    Fz = np.array([i["true_force"][2] for i in I[first:]])
    f_max = c.scene.force_limit[0]
    # landing: no overshoot beyond the force limit (backward Euler on the bone spring)
    assert np.all(Fz < 0.0) and np.max(np.abs(Fz)) <= 1.001 * f_max
    # holding (from 10 periods after the landing): at rest the saturated drive pushes exactly
    # F_max (gravity compensated). The FE force reported at the period's end differs from the
    # linearised reaction MuJoCo balanced by the tissue's relaxation over one period (observed
    # < 2e-3 N, varying by < 1e-3 N between periods); chatter would swing by newtons
    Fz_hold = Fz[10:]
    np.testing.assert_allclose(Fz_hold, -f_max, atol=2e-3)
    assert np.max(np.abs(np.diff(Fz_hold))) < 1e-3
    assert abs(c.scene.velocity[2]) < 1e-9
    if a_x:  # sliding on the bone: friction mu F_n < the x drive's 50 N limit, so its integral
        # action holds the commanded speed (observed 2.3e-6 relative: the friction force still
        # relaxes and the integral follows it); stick-slip chatter would swing F_x by ~30 N
        Fx = np.array([i["true_force"][0] for i in I[-20:]])
        assert np.max(np.abs(np.diff(Fx))) < 1e-3
        assert abs(Fx[-1]) < c.scene.force_limit[1]
        assert c.scene.velocity[0] == pytest.approx(a_x * env.max_slice_speed, rel=1e-5)
    # no energy growth: after the landing transient (it peaks 5-8 periods after the touch when
    # sliding) the FE's stored energy only relaxes (viscoelastic); 1e-6 for rounding
    held = np.array(stored[first + 10:])
    assert np.all(held <= held[0] * (1.0 + 1e-6))


# ----------------------------------------------------------------------------- baselines
@pytest.mark.parametrize("thickness", [3.2e-3, 5.0e-3, 7.8e-3])
def test_oracle_never_touches_the_bone_and_cuts_through(thickness):
    env = gym.make("BladeCut-v0", fidelity="fast")
    oracle = OraclePolicy(env)
    infos = _run(env, oracle, seed=int(thickness * 1e4), options={"tissue_thickness": thickness})
    assert not any(i["bone_contact"] for i in infos)
    last = infos[-1]
    assert last["withdrawn"] and last["is_success"]
    assert last["uncut_thickness"] <= env.unwrapped.cut_through_margin


def test_plunge_touches_bone_only_in_tissue_thinner_than_nominal():
    env = gym.make("BladeCut-v0", fidelity="fast")
    plunge = PlungePolicy(env, nominal_thickness=5e-3)
    thin = _run(env, plunge, seed=0, options={"tissue_thickness": 3.5e-3})
    # at full speed the touch chips the bone, and the episode ends on it
    assert thin[-1]["bone_contact"] and thin[-1]["bone_chipped"] and thin[-1]["bone_chip_end"]
    thick = _run(env, plunge, seed=0, options={"tissue_thickness": 7e-3})
    assert not any(i["bone_contact"] for i in thick) and thick[-1]["withdrawn"]
    # it stops at 5 - 0.5 mm on the encoder (zeroed up to one 0.2 mm period below the
    # surface) and the crack runs ahead of the edge only near the bone: >= 2 mm left uncut
    assert thick[-1]["uncut_thickness"] >= 2e-3


def test_force_threshold_withdraws_on_touching_the_bone():
    """With the episode kept going on bone contact, the controller sees the touch in the
    period-mean force (a rise of tens of newtons over the cutting plateau) and withdraws at
    once."""
    env = gym.make("BladeCut-v0", fidelity="fast", terminate_on=None)
    pi = ForceThresholdPolicy(env)
    infos = _run(env, pi, seed=1, options={"tissue_thickness": 4e-3})
    assert infos[-1]["withdrawn"] and infos[-1]["uncut_thickness"] == 0.0
    on_bone = [i for i in infos if i["bone_contact"]]
    # touch, the stall period that trips the threshold, and the period of the reversal
    assert 1 <= len(on_bone) <= 3
    # the impact: the blade's momentum m_z v ~ 0.056 N s stopped within a 1 ms substep plus
    # the drive's push, within its force limit (the landing does not overshoot it: the
    # stability test); a touch that registers nothing (the old coupling's 0.01-0.13 N) fails
    u = env.unwrapped
    peak = max(i["bone_force"] for i in on_bone)
    assert 20.0 < peak <= 1.001 * u._coupled.scene.force_limit[0]
    # before the bone, the cutting-force fluctuations never tripped it: it cut all the way
    assert not any(i["withdrawn"] for i in infos[:-1])


def test_slope_controller_reads_the_approach_and_stops_short_of_the_bone():
    """At `train` (the training preset, docs/cutting.md section 6a) the slope controller, which
    reads only the observation, withdraws before the bone and after most of the tissue: on the
    nominal 5 mm tissue it stops with 0.1-1 mm left (observed 0.31 mm; the bounds: it saw the
    stiffening of the last 1.5 mm, and it did not touch), after slowing to its approach speed
    (the slope passed its first threshold before the second)."""
    env = gym.make("BladeCut-v0", fidelity="train")
    pi = SlopePolicy(env)
    obs, _ = env.reset(seed=3, options=dict(FIXED, tissue_thickness=5e-3))
    speeds = []
    while True:
        a = pi.predict(obs)[0]
        speeds.append(float(a[0]))
        obs, _r, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["withdrawn"] and not info["bone_touched"]
    assert 0.1e-3 <= info["uncut_thickness"] <= 1e-3
    first_back = speeds.index(-1.0)
    assert speeds[first_back - 1] == pytest.approx(pi.approach_speed)
    assert {pi.fast_speed, pi.speed, pi.approach_speed} <= {round(v, 6) for v in speeds}


def test_two_phase_controller_slows_at_its_safe_depth():
    """Full speed (20 mm/s) until 2.5 mm on the encoder, then 0.2 mm/s (the chip task's
    defaults): on a 3.2 mm tissue on a 150 MPa bone (chip force 1.73 N) it does not chip. The
    same controller with the first task's 2 mm/s and 1.5 N rise touches the bone at the drive's
    kv v = 5 N plus a period of its integral ramp (observed 9.2 N, far below a full-speed
    impact's 60-95 N; bound 25 N) and chips: slowing down is what avoids the chip."""
    env = gym.make("BladeCut-v0", fidelity="train")
    options = dict(FIXED, tissue_thickness=3.2e-3)
    infos = _run(env, TwoPhasePolicy(env), seed=4, options=options)
    assert infos[-1]["withdrawn"] and not infos[-1]["bone_chipped"]
    # it slowed at 2.5 mm: periods of 2 um (0.2 mm/s x 10 ms) after those of 0.2 mm
    dz = np.diff([i["blade_depth"] for i in infos])
    assert np.sum(dz > 0.19e-3) >= 12 and np.sum((dz > 0.0) & (dz < 0.01e-3)) >= 3
    fast = _run(env, TwoPhasePolicy(env, slow_speed=0.1, rise=1.5), seed=4, options=options)
    assert fast[-1]["bone_touched"] and fast[-1]["bone_chipped"] and fast[-1]["bone_chip_end"]
    assert 1.73 < max(i["bone_force"] for i in fast) < 25.0


def test_baselines_accept_batches_like_sb3_policies():
    env = gym.make("BladeCut-v0", fidelity="fast")
    obs, _ = env.reset(seed=0)
    for pi in (PlungePolicy(env), ForceThresholdPolicy(env), TwoPhasePolicy(env),
               SlopePolicy(env)):
        a, state = pi.predict(obs, state="s", episode_start=np.array([True]))
        assert a.shape == (2,) and a.dtype == np.float32 and state == "s"
        assert env.action_space.contains(a)
        batch, _ = pi.predict(np.stack([obs, obs]))
        assert batch.shape == (2, 2)
    with pytest.raises(ValueError, match="single observation"):
        OraclePolicy(env).predict(np.stack([obs, obs]))
    with pytest.raises(ValueError, match="force_history"):
        ForceThresholdPolicy(gym.make("BladeCut-v0", fidelity="fast", force_history=0))


@pytest.mark.parametrize("cls, kwargs, name", [
    (PlungePolicy, dict(stop_margin=6e-3), "stop_margin"),      # more than the nominal 5 mm
    (PlungePolicy, dict(speed=1.5), "speed"),
    (ForceThresholdPolicy, dict(rise=0.0), "rise"),
    (TwoPhasePolicy, dict(slow_speed=2.0), "slow_speed"),
    (SlopePolicy, dict(window=0.0), "window"),
    (SlopePolicy, dict(window=0.3e-3), "window"),  # not one of the observation's windows
    (SlopePolicy, dict(approach_speed=0.0), "approach_speed"),
    (SlopePolicy, dict(approach_slope=-1.0), "approach_slope"),
    (OraclePolicy, dict(tolerance=-1e-6), "tolerance"),
])
def test_baselines_bad_arguments_name_the_argument(cls, kwargs, name):
    with pytest.raises(ValueError, match=name):
        cls(BladeCutEnv(fidelity="fast"), **kwargs)


# ----------------------------------------------------------------------------- random
def _random_episodes(fidelity: str, episodes: int, max_steps: int, seed0: int) -> None:
    """Random actions: finite observations inside the space, finite rewards, bounded forces,
    no exception; an unhealthy simulation (FE contact non-convergence happens when the blade
    re-enters a cut) must end its episode as a flagged truncation."""
    env = gym.make("BladeCut-v0", fidelity=fidelity, max_episode_steps=max_steps)
    u = env.unwrapped
    f_lim = u._coupled.scene.force_limit  # (F_z, F_x) of the servos, N
    env.action_space.seed(seed0)
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed0 + ep)
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            done = term or trunc
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            assert env.observation_space.contains(obs)
            # the servos push at most F_lim; the coupling's landing transient stays below
            # 2.1 F_lim even at 50 mm/s (docs/coupling.md) and the press speed here is 20 mm/s
            F = info["true_force"]
            assert abs(F[2]) <= 1.5 * f_lim[0] and abs(F[0]) <= 1.5 * f_lim[1]
        if info["sim_failure"]:
            assert trunc and info["sim_failure_reason"]


@pytest.mark.parametrize("fidelity", ["fast", "default"])
def test_random_actions_few_episodes(fidelity):
    _random_episodes(fidelity, episodes=2, max_steps=150, seed0=100)


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(4))
@pytest.mark.parametrize("fidelity", ["fast", "default", "accurate"])
def test_random_actions_200_episodes(fidelity, chunk):
    """200 episodes per fidelity (4 chunks of 50 for the workers), 200 steps (2 s) each."""
    _random_episodes(fidelity, episodes=50, max_steps=200, seed0=1000 + 50 * chunk)


# ----------------------------------------------------------------------------- rendering
def test_rgb_array_frame_shows_the_scene_and_the_stressed_section():
    env = BladeCutEnv(fidelity="fast", render_mode="rgb_array", width=400, height=240)
    env.reset(seed=0, options=FIXED)
    f0 = env.render()
    assert f0.shape == (240, 400, 3) and f0.dtype == np.uint8
    for _ in range(20):  # 2 mm into the tissue
        env.step(np.array([1.0, 0.0]))
    f1 = env.render()
    left, right = slice(0, 200), slice(200, 400)
    assert np.mean(f0[:, left] != f1[:, left]) > 0.01  # the blade moved in the MuJoCo view
    # the section: stress colours (viridis above ~0.2: blue to green) appear in the tissue
    # under the loaded blade; the unloaded tissue is uniformly dark purple (viridis 0), and
    # the colour bar, the same in both frames, cancels in the difference
    def stressed(f):
        r, g, b = (f[:, right, k].astype(int) for k in range(3))
        return int(np.sum((g > 60) & (b > 60) & (r < 110)))
    assert stressed(f1) > stressed(f0) + 50
    env.close()


def test_scene_panel_draws_the_deformed_fe_tissue():
    """The MuJoCo panel shows the FE tissue (both halves of every active tissue element as a
    box, coloured by Tresca stress) in place of the fixed tissue box, made transparent: from
    the section camera, the stress under the pressing blade shows in the 3D view too."""
    from envs.tissue import TISSUE

    env = BladeCutEnv(fidelity="fast", render_mode="rgb_array", width=320, height=160,
                      camera_name="section")
    env.reset(seed=0, options=FIXED)

    def scene_panel():
        frame = env.render()[:, :160]
        renderer, fe = env._renderer, env._coupled.fe
        drawn = renderer.scene.ngeom
        geoms = renderer.scene.geoms  # (kept: the geoms are views into it)
        tissue = env._coupled.scene.model.geom("tissue").id
        (box,) = [geoms[i] for i in range(drawn) if geoms[i].objtype ==
                  mujoco.mjtObj.mjOBJ_GEOM and geoms[i].objid == tissue]
        assert box.rgba[3] == 0.0
        renderer.update_scene(env._coupled.scene.data, camera=env._camera)  # MuJoCo's own
        assert drawn - renderer.scene.ngeom == 2 * np.sum(fe.active & (fe.layer == TISSUE))
        return frame

    def stressed(f):  # viridis above ~0.3 (teal to green), absent from the unloaded scene
        r, g, b = (f[..., k].astype(int) for k in range(3))
        return int(np.sum((g > 90) & (b > 80) & (r < 90) & (g > r + 40)))

    f0 = scene_panel()
    for _ in range(30):  # 3 mm into the 4 mm tissue
        env.step(np.array([1.0, 0.0]))
    f1 = scene_panel()
    assert stressed(f1) > stressed(f0) + 20, (stressed(f0), stressed(f1))
    env.close()


def test_v5_camera_keywords_choose_the_panel_camera():
    """Gymnasium MuJoCo v5's camera_name / camera_id / default_camera_config: the scene's
    cameras by name or index (CAMERAS is the MJCF order), -1 the free camera."""
    frames = {}
    for key, kw in {"default": {}, "oblique": dict(camera_name="oblique"),
                    "id1": dict(camera_id=1), "section": dict(camera_name="section"),
                    "id0": dict(camera_id=0), "free": dict(camera_id=-1),
                    "far": dict(default_camera_config={"distance": 0.5, "elevation": -20.0})
                    }.items():
        env = BladeCutEnv(fidelity="fast", render_mode="rgb_array", width=160, height=96, **kw)
        env.reset(seed=0, options=FIXED)
        frames[key] = env.render()[:, :80]
        if key == "default":
            model = env.unwrapped._coupled.scene.model
            assert [model.camera(i).name for i in range(model.ncam)] == list(CAMERAS)
        env.close()
    np.testing.assert_array_equal(frames["default"], frames["oblique"])
    np.testing.assert_array_equal(frames["oblique"], frames["id1"])
    np.testing.assert_array_equal(frames["section"], frames["id0"])
    # each other camera sees another picture (more than 10% of the pixels differ)
    views = [frames[k] for k in ("oblique", "section", "free", "far")]
    for i in range(len(views)):
        for j in range(i):
            assert np.mean(views[i] != views[j]) > 0.1, (i, j)


def test_depth_array_is_the_scene_depth_in_metres():
    env = BladeCutEnv(fidelity="fast", render_mode="depth_array", width=160, height=96,
                      camera_name="section")
    env.reset(seed=0, options=FIXED)
    d0 = env.render()
    assert d0.shape == (96, 160) and d0.dtype == np.float32
    # the section camera stands 0.12 m from the blade, 0.09 m from the 60 mm block's end face:
    # the nearest surfaces lie 0.05-0.12 m away and fill much of the view; the background is
    # the far clipping plane (zfar x the scene's extent, metres away)
    assert np.all(np.isfinite(d0)) and 0.05 < d0.min() < 0.12
    assert 0.2 < np.mean(d0 < 0.3) < 1.0 and d0.max() > 1.0
    for _ in range(20):  # the blade 2 mm down
        env.step(np.array([1.0, 0.0]))
    assert np.mean(env.render() != d0) > 0.001
    env.close()


def test_reset_noise_scale_offsets_the_start_height_only():
    """Default 0: no offset and no extra draw (the episode parameters of a seed unchanged);
    > 0: the edge starts 1 mm +- the scale above the tissue, varying with the seed."""
    quiet = BladeCutEnv(fidelity="fast")
    noisy = BladeCutEnv(fidelity="fast", reset_noise_scale=0.4e-3)
    starts = []
    for seed in range(6):
        quiet.reset(seed=seed)
        noisy.reset(seed=seed)
        assert noisy.episode_parameters == quiet.episode_parameters
        assert quiet.blade_depth == pytest.approx(-1e-3, abs=1e-12)
        starts.append(noisy.blade_depth)
    starts = np.array(starts)
    assert np.all(np.abs(starts + 1e-3) <= 0.4e-3 + 1e-12)
    assert np.ptp(starts) > 0.1e-3  # six uniform draws over 0.8 mm: not all within 0.1 mm


def test_record_video_wrapper_writes_an_mp4(tmp_path):
    """gymnasium.wrappers.RecordVideo with the [video] extra (MoviePy) installed."""
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("BladeCut-v0", fidelity="fast", render_mode="rgb_array",
                               width=160, height=96, max_episode_steps=4),
                      str(tmp_path / "video"), episode_trigger=lambda i: True,
                      disable_logger=True)
    env.reset(seed=0)
    for _ in range(4):
        env.step(np.array([1.0, 0.0]))
    env.close()
    (video,) = (tmp_path / "video").glob("*.mp4")
    assert video.stat().st_size > 1000  # an MP4 container with 5 encoded frames


def test_human_mode_draws_into_a_window():
    env = BladeCutEnv(fidelity="fast", render_mode="human", width=200, height=120)
    env.reset(seed=0)
    assert env.render() is None
    env.step(np.array([1.0, 0.0]))
    assert env._window.get_size() == (200, 120)
    env.close()
    assert env._window is None


def test_record_script_writes_a_gif(tmp_path):
    from PIL import Image

    from envs.record_episode import main

    out = tmp_path / "ep.gif"
    assert main(["--out", str(out), "--max-frames", "4", "--width", "200", "--height",
                 "120"]) == 0
    im = Image.open(out)
    assert im.n_frames == 4 and im.size == (200, 120)


@pytest.mark.parametrize("fidelity,indices", [("train", (6, 8, 18, 19, 27, 31, 34)),
                                              ("default", (12,))])
def test_slow_touch_onto_the_bone_completes(fidelity, indices):
    """The validation scenarios whose slow touch (full speed to 0.5 mm above the bone, then
    0.2 mm/s, withdraw once the bone is touched) failed the FE contact iteration before the
    contact solver's potential-globalized fallback (docs/fe_core.md, "Steps whose solution
    sits at a kink of the contact law"): each must now touch and withdraw with no simulation
    failure."""
    from training.scenarios import scenario_set

    env = BladeCutEnv(fidelity=fidelity, terminate_on=None)
    scenarios = scenario_set("validation", 40, {"fidelity": fidelity})
    for i in indices:
        sc = scenarios[i]
        env.reset(seed=sc.seed, options=dict(sc.options))
        touched = False
        for _ in range(2000):
            gap = sc.thickness - env.blade_depth
            if touched:
                a_z = -1.0
            elif gap > 0.5e-3:
                a_z = min(1.0, (gap - 0.45e-3) / env.dt / env.max_press_speed + 0.01)
            else:
                a_z = 0.2e-3 / env.max_press_speed
            *_, term, trunc, info = env.step([a_z, 0.0])
            assert not info["sim_failure"], (i, info["sim_failure_reason"])
            touched |= info["bone_touched"]
            if term or trunc:
                break
        assert touched and info["withdrawn"], i
