"""The residual policy (training/residual.py): the composition of a baseline's action and a
learned correction, the training wrapper and the evaluation controller agreeing with it, the
policy starting exactly at the baseline, and the configuration section."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

from envs.baselines import SlopePolicy
from training.config import parse_config
from training.residual import (RESIDUAL_BASELINES, RESIDUAL_FORMS, ResidualAction,
                               ResidualController, compose_action, start_at_baseline)

SPACE = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
TINY = {"env_kwargs": {"fidelity": "fast"}, "max_episode_steps": 150, "n_envs": 1,
        "vec_env": "dummy", "policy_kwargs": {"net_arch": [16, 16]}, "n_timesteps": 256,
        "n_steps": 64, "batch_size": 32, "n_epochs": 2,
        "validation": {"freq": 128, "scenarios": 2}, "checkpoint_freq": 0,
        "test": {"scenarios": 2, "workers": 1}}


def _config(**changes):
    return parse_config({"BladeCut-v0": {**TINY, **changes}}, "tiny")


def test_compose_action_adds_the_scaled_clipped_residual_and_clips_to_the_space():
    scale = np.array([2.0, 0.0])
    # 0.04 + 2 * 0.25 = 0.54; the slice residual has no effect at scale 0
    np.testing.assert_allclose(compose_action([0.04, 0.0], [0.25, 0.9], scale, SPACE),
                               [0.54, 0.0], rtol=0, atol=1e-7)
    # the residual is clipped to [-1, 1] before scaling: 3 counts as 1 (-1 + 2 = 1)
    np.testing.assert_allclose(compose_action([-1.0, 0.0], [3.0, 0.0], scale, SPACE), [1.0, 0.0])
    # the sum is clipped to the action space
    np.testing.assert_allclose(compose_action([1.0, 0.5], [0.5, 1.0], np.array([1.0, 1.0]),
                                              SPACE), [1.0, 1.0])
    assert compose_action([0.0, 0.0], [0.0, 0.0], scale, SPACE).dtype == np.float32


def test_compose_action_multiplicative_is_a_bounded_speed_factor():
    scale = np.array([1.0, 0.0])
    act = lambda base, r: compose_action(base, r, scale, SPACE, "multiplicative")  # noqa: E731
    # 0.04 e^0.5 = 0.065949 (float32: 1e-7); the slice factor is e^0 = 1 at scale 0
    np.testing.assert_allclose(act([0.04, 0.3], [0.5, 0.9]), [0.04 * np.exp(0.5), 0.3],
                               rtol=0, atol=1e-7)
    # the residual is clipped first: 5 counts as 1 (at most e times the baseline's speed)
    np.testing.assert_allclose(act([0.04, 0.0], [5.0, 0.0]), [0.04 * np.e, 0.0], atol=1e-7)
    np.testing.assert_allclose(act([0.04, 0.0], [-5.0, 0.0]), [0.04 / np.e, 0.0], atol=1e-7)
    # a zero base action stays zero; a full-speed one cannot exceed the space
    np.testing.assert_array_equal(act([0.0, 0.0], [1.0, 1.0]), [0.0, 0.0])
    np.testing.assert_array_equal(act([1.0, 0.0], [1.0, 0.0]), [1.0, 0.0])
    np.testing.assert_array_equal(act([-1.0, 0.0], [1.0, 0.0]), [-1.0, 0.0])
    with pytest.raises(ValueError, match="form must be one of"):
        compose_action([0.0, 0.0], [0.0, 0.0], scale, SPACE, "exponential")


@pytest.mark.parametrize("scale, message", [
    ((2.5, 0.0), r"scale\[0\]"), ((1.0, -0.1), r"scale\[1\]"), ((1.0,), "pair")])
def test_bad_scales_name_the_problem(scale, message):
    env = gym.make("BladeCut-v0", fidelity="fast")
    with pytest.raises(ValueError, match=message):
        ResidualAction(env, "slope", scale)
    env.close()


def test_the_oracle_is_no_residual_baseline():
    env = gym.make("BladeCut-v0", fidelity="fast")
    assert "oracle" not in RESIDUAL_BASELINES and "slope" in RESIDUAL_BASELINES
    with pytest.raises(ValueError, match="residual baseline"):
        ResidualAction(env, "oracle", (1.0, 0.0))
    env.close()


def _episode(env, act, seed=7, steps=400):
    """(actions sent, forces observed) of one episode of ``act`` (obs -> action)."""
    obs, _ = env.reset(seed=seed)
    forces = []
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(act(obs))
        forces.append(obs[env.unwrapped.obs_slices["force"]].copy())
        if term or trunc:
            break
    return np.array(forces)


@pytest.mark.parametrize("form", RESIDUAL_FORMS)
def test_a_zero_residual_is_the_baseline_and_wrapper_and_controller_agree(form):
    """With a zero residual the wrapped environment runs the slope baseline's episode bit for
    bit; with a nonzero one the wrapper (training) and the controller (evaluation) send the
    same actions, so the policy is evaluated as it was trained (either form)."""
    plain = gym.make("BladeCut-v0", fidelity="fast", max_episode_steps=400)
    base = SlopePolicy(plain)
    ref = _episode(plain, lambda o: base.predict(o)[0])
    wrapped = ResidualAction(gym.make("BladeCut-v0", fidelity="fast", max_episode_steps=400),
                             "slope", (2.0, 0.0), form)
    zero = _episode(wrapped, lambda o: np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(zero, ref)
    assert len(ref) > 50  # a whole cut, not a few steps of free travel

    def residual(o):  # some correction that depends on the observation
        return np.array([np.tanh(o[0]), 0.5], dtype=np.float32)

    class _Policy:
        def reset(self):
            pass

        def __call__(self, o):
            return residual(o)

    trained = _episode(wrapped, residual)
    ctrl = ResidualController(_Policy(), plain, "slope", (2.0, 0.0), form)
    evaluated = _episode(plain, ctrl)
    np.testing.assert_array_equal(evaluated, trained)
    assert not np.array_equal(trained[:len(ref)], ref[:len(trained)])  # the residual acted
    plain.close()
    wrapped.close()


def test_start_at_baseline_zeroes_the_action_mean_and_keeps_it_trainable():
    """After start_at_baseline the PPO policy's deterministic action is 0 for any
    observation, and a policy-gradient step moves it (the head still has a gradient)."""
    import torch
    from stable_baselines3 import PPO

    env = gym.make("BladeCut-v0", fidelity="fast")
    model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=32,
                policy_kwargs={"net_arch": [16, 16]})
    start_at_baseline(model.policy)
    obs = np.random.default_rng(0).normal(size=(32, env.observation_space.shape[0]))
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], 0.0)
    obs_t = torch.as_tensor(obs, dtype=torch.float32)
    dist = model.policy.get_distribution(obs_t)
    dist.log_prob(torch.ones(32, 2)).sum().backward()
    assert float(model.policy.action_net.weight.grad.abs().sum()) > 0.0
    env.close()


def test_residual_section_resolves_round_trips_and_excludes_a_warm_start():
    assert _config().residual is None and _config(residual=False).residual is None
    c = _config(residual={})
    assert c.residual == {"baseline": "slope", "scale": [1.0, 0.0], "form": "additive"}
    assert parse_config(c.to_yaml_dict(), "tiny") == c
    m = _config(residual={"form": "multiplicative"})
    assert m.residual["form"] == "multiplicative" and parse_config(m.to_yaml_dict(), "tiny") == m
    for bad, message in [({"baseline": "oracle"}, r"residual\.baseline"),
                         ({"scale": [0.0, 0.0]}, "all zero"),
                         ({"scale": [3.0, 0.0]}, r"residual\.scale\[0\]"),
                         ({"scale": 1.0}, "pair"), ({"scael": [1, 0]}, "scael"),
                         ({"form": "log"}, r"residual\.form")]:
        with pytest.raises(ValueError, match=message):
            _config(residual=bad)
    with pytest.raises(ValueError, match="exclude"):
        _config(residual={}, pretrain={"baseline": "slope"})


def test_a_residual_run_trains_and_evaluates_composed(tmp_path):
    """A tiny run with a residual section trains, and its evaluation composes the policy with
    the baseline and says so in the metrics and the report."""
    from training.evaluate import main as evaluate_main
    from training.train import main as train_main

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({"BladeCut-v0": {**TINY, "residual": {}}}))
    assert train_main(["--config", str(cfg), "--out", str(tmp_path / "run"),
                       "--no-progress-bar"]) == 0
    assert evaluate_main(["--run", str(tmp_path / "run"), "--scenarios", "2"]) == 0
    metrics = json.loads((tmp_path / "run" / "report" / "metrics.json").read_text())
    assert metrics["evaluation"]["residual_on"] == "slope"
    text = (tmp_path / "run" / "report" / "summary.txt").read_text()
    assert "corrections to the slope baseline's" in text
