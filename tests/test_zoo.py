"""The rl-baselines3-zoo hyperparameter files (training/hyperparams/) against the project's
configurations: up to date, in the zoo's format, and loaded by the zoo's own ExperimentManager
(where rl_zoo3 is installed: ``pip install -e ".[zoo]"``)."""

from __future__ import annotations

import argparse
import inspect

import numpy as np
import pytest
import yaml
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from torch import nn

from training import zoo
from training.config import load_config

#: the keys the zoo's ExperimentManager reads itself (rl_zoo3/exp_manager.py,
#: _preprocess_hyperparams); every other key goes to the algorithm's constructor
ZOO_KEYS = {"env_kwargs", "n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs",
            "frame_stack", "env_wrapper", "vec_env_wrapper", "callback", "monitor_kwargs"}
ALGO_CLASSES = {"ppo": PPO, "ppo_lstm": RecurrentPPO}


def _shipped(stem: str) -> dict:
    return yaml.safe_load((zoo.HYPERPARAMS_DIR / zoo.ZOO_FILES[stem]).read_text())


def test_every_config_has_an_up_to_date_zoo_file():
    def in_zoo(c):  # the zoo has no warm start and no residual baseline
        return c.pretrain is None and c.residual is None

    stems = sorted(p.stem for p in zoo.CONFIG_DIR.glob("*.yaml") if in_zoo(load_config(p)))
    assert stems == sorted(zoo.ZOO_FILES)  # a new configuration needs its zoo file
    for stem, name in zoo.ZOO_FILES.items():
        config = load_config(zoo.CONFIG_DIR / f"{stem}.yaml")
        text = zoo.zoo_yaml(config, f"training/configs/{stem}.yaml")
        assert (zoo.HYPERPARAMS_DIR / name).read_text() == text, f"{name}: python -m training.zoo"
    assert zoo.main(["--check"]) == 0


def test_a_warm_started_or_residual_config_has_no_zoo_file():
    with pytest.raises(ValueError, match="warm start"):
        zoo.zoo_hyperparams(load_config(zoo.CONFIG_DIR / "full_warm.yaml"))
    with pytest.raises(ValueError, match="residual"):
        zoo.zoo_hyperparams(load_config(zoo.CONFIG_DIR / "full_residual.yaml"))


@pytest.mark.parametrize("stem", sorted(zoo.ZOO_FILES))
def test_zoo_file_format(stem):
    """Without the zoo: only keys it reads or the algorithm takes, values it can parse, and the
    same settings as the project's configuration."""
    config = load_config(zoo.CONFIG_DIR / f"{stem}.yaml")
    algo = zoo.ZOO_ALGOS[config.algo]
    assert zoo.ZOO_FILES[stem].startswith(algo)  # --algo is named by the file
    (env_id, body), = _shipped(stem).items()
    assert env_id == "BladeCut-v0"
    ctor = set(inspect.signature(ALGO_CLASSES[algo].__init__).parameters) - {"self", "env"}
    assert set(body) - ZOO_KEYS <= ctor, set(body) - ZOO_KEYS - ctor
    # the zoo's schedule parser takes numbers and "lin_<x>" text, nothing else (not None)
    for k in ("learning_rate", "clip_range", "clip_range_vf"):
        if k in body:
            v = body[k]
            assert isinstance(v, float) or (isinstance(v, str) and v.startswith("lin_")), (k, v)
    # the zoo evaluates policy_kwargs with torch.nn as nn in scope
    assert eval(body["policy_kwargs"], {"nn": nn}) == config.sb3_policy_kwargs()
    assert body["env_kwargs"]["max_episode_steps"] == config.max_episode_steps
    assert body["env_kwargs"]["fidelity"] == config.env_kwargs["fidelity"]
    assert body["normalize"] == config.normalize
    assert (body["n_envs"], body["n_timesteps"], body["policy"]) == (
        config.n_envs, config.n_timesteps, config.policy)
    assert {k: body.get(k) for k in config.ppo} == config.ppo  # None: left out, SB3's default


def test_zoo_loads_and_builds_the_model(tmp_path):
    """The zoo's own loader builds the quick configuration's PPO (no training step)."""
    exp_manager = pytest.importorskip("rl_zoo3.exp_manager")
    import envs  # noqa: F401  (what --gym-packages envs does: registers BladeCut-v0)

    config = load_config(zoo.CONFIG_DIR / "quick.yaml")
    em = exp_manager.ExperimentManager(
        argparse.Namespace(), "ppo", "BladeCut-v0", str(tmp_path), seed=0, verbose=0,
        config=str(zoo.HYPERPARAMS_DIR / zoo.ZOO_FILES["quick"]))
    model, _ = em.setup_experiment()
    try:
        assert isinstance(model, PPO)
        assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma) == (
            config.ppo["n_steps"], config.ppo["batch_size"], config.ppo["n_epochs"],
            config.ppo["gamma"])
        assert model.learning_rate(1.0) == pytest.approx(config.ppo["learning_rate"], rel=1e-12)
        assert model.policy.activation_fn is nn.Tanh
        assert [m.out_features for m in model.policy.mlp_extractor.policy_net
                if isinstance(m, nn.Linear)] == config.policy_kwargs["net_arch"]
        venv = model.get_env()
        assert venv.num_envs == config.n_envs and venv.norm_obs and venv.norm_reward
        assert venv.gamma == config.ppo["gamma"]  # VecNormalize discounts with PPO's gamma
        env = venv.venv.envs[0]
        assert env.spec.max_episode_steps == config.max_episode_steps
        assert env.unwrapped.fidelity == config.env_kwargs["fidelity"]
        assert np.isfinite(venv.reset()).all()
    finally:
        model.get_env().close()
