"""Environments of a configuration, controllers (trained PPO or RecurrentPPO policies and
scripted baselines) and the episode runner that records what the evaluation measures.

A controller (:class:`Controller`) maps one raw observation (``(obs_dim,)`` float64, as the
environment returns it) to one action (``(2,)`` float32), and is told by :meth:`Controller.reset`
that an episode starts. A trained policy is wrapped with its VecNormalize statistics in
evaluation mode (frozen, observations normalized as in training) and acts deterministically
(the mean of its Gaussian); a recurrent policy carries its LSTM state from one step to the next
and starts every episode from the zero state (``episode_start``), as in training. The scripted
baselines are deterministic and stateless by construction.
"""

from __future__ import annotations

import pickle
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from envs.baselines import BASELINES
from envs.bladecut_v0 import END_FLAGS
from training.config import ALGOS, RunConfig
from training.scenarios import Scenario

__all__ = ["Controller", "PolicySpec", "EpisodeRecord", "END_REASONS", "algo_class",
           "baseline_controller", "check_model_archive", "load_model", "load_vecnormalize",
           "load_policy", "controller_for", "make_env", "make_policy_env", "run_episode"]

#: a trained policy on disk: (model .zip, VecNormalize .pkl or None)
PolicySpec = tuple[Path, Path | None]

#: how an episode can end (the environment's termination flags, then the truncations)
END_REASONS = (*END_FLAGS, "sim_failure", "time_limit")

#: the library and class name of each algorithm of ``training.config.ALGOS`` (for messages)
_ALGO_NAMES = {"ppo": "stable-baselines3 PPO", "recurrent_ppo": "sb3-contrib RecurrentPPO"}


class Controller(Protocol):
    """What the episode runner drives: :meth:`reset` at the start of every episode, then one
    call per step, raw observation ``(obs_dim,)`` -> action ``(2,)`` float32."""

    def reset(self) -> None: ...

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float32]: ...


def algo_class(algo: str):
    """The stable-baselines3 (or sb3-contrib) class of ``algo``, a key of ``ALGOS``."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO

    return PPO


def make_env(config: RunConfig, render_mode: str | None = None,
             fidelity: str | None = None) -> gym.Env:
    """BladeCut-v0 with the configuration's ``env_kwargs`` and ``max_episode_steps``; with
    ``fidelity``, at that cutting-model preset instead of the configuration's."""
    kwargs = dict(config.env_kwargs)
    if fidelity is not None:
        kwargs["fidelity"] = fidelity
    return gym.make(f"envs:{config.env_id}", max_episode_steps=config.max_episode_steps,
                    render_mode=render_mode, **kwargs)


def make_policy_env(config: RunConfig) -> gym.Env:
    """The environment the configuration's policy acts in: :func:`make_env`, and with a
    ``residual`` section inside ``training.residual.ResidualAction`` (the policy's actions are
    corrections to the baseline's)."""
    env = make_env(config)
    if config.residual is None:
        return env
    from training.residual import ResidualAction

    return ResidualAction(env, config.residual["baseline"], config.residual["scale"],
                          config.residual["form"])


class _Baseline:
    """A scripted baseline as a :class:`Controller` (it keeps no state: reset does nothing)."""

    def __init__(self, policy):
        self.policy = policy

    def reset(self) -> None:
        pass

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        return self.policy.predict(obs, deterministic=True)[0]


class _Policy:
    """A trained policy as a :class:`Controller`: observations normalized by ``normalize``,
    deterministic actions, and the recurrent state (None for a feed-forward policy, which
    ignores it) carried between steps and cleared by :meth:`reset`."""

    def __init__(self, model, normalize: Callable[[NDArray[np.float64]], NDArray[np.float64]]):
        self.model, self.normalize = model, normalize
        self.reset()

    def reset(self) -> None:
        self._state: Any = None
        self._start = np.ones(1, dtype=bool)  # episode_start: the LSTM starts from zero

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        import torch

        with torch.no_grad():
            action, self._state = self.model.predict(
                self.normalize(obs), state=self._state, episode_start=self._start,
                deterministic=True)
        self._start = np.zeros(1, dtype=bool)
        return action


def baseline_controller(name: str, env: gym.Env) -> Controller:
    """The scripted baseline ``name`` (a key of ``envs.baselines.BASELINES``) with its default
    settings, on the (single) environment ``env``."""
    if name not in BASELINES:
        raise ValueError(f"baseline must be one of {sorted(BASELINES)}, got {name!r}")
    return _Baseline(BASELINES[name](env))


def _check_space(what: str, path: Path, saved: gym.spaces.Box, env_space: gym.spaces.Box):
    same = (saved.shape == env_space.shape and np.array_equal(saved.low, env_space.low)
            and np.array_equal(saved.high, env_space.high))
    if not same:
        raise ValueError(
            f"{path} is incompatible with this environment: its {what} space is "
            f"Box(shape {saved.shape}) with other bounds or size than the environment's "
            f"Box(shape {env_space.shape}); it was trained with other env_kwargs (e.g. "
            f"force_history or the speeds) - evaluate it with its own run's config")


def check_model_archive(path: str | Path, what: str = "stable-baselines3 model") -> None:
    """FileNotFoundError if ``path`` is missing, ValueError naming it (and ``what`` it should
    be) if it is not a complete stable-baselines3 archive. (A truncated one may still open as
    a zip: the policy's own archive inside it ends with a directory of its own, without SB3's
    ``data`` entry.)"""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        with zipfile.ZipFile(path) as z:
            names, bad = set(z.namelist()), z.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as e:
        raise ValueError(f"{path} is damaged (truncated?) or not a {what}: not a readable "
                         f"zip archive ({e})") from None
    if not {"data", "policy.pth"} <= names:
        raise ValueError(f"{path} is damaged (truncated?) or not a {what}: it lacks the "
                         f"'data' and 'policy.pth' entries of a stable-baselines3 model")
    if bad is not None:
        raise ValueError(f"{path} is damaged: its entry {bad!r} fails its CRC check")


def load_model(model_path: str | Path, algo: str = "ppo", **kwargs: Any):
    """The saved model ``model_path`` (``.zip``) of ``algo`` (a key of
    ``training.config.ALGOS``) on the CPU; ``kwargs`` go to its class's ``load`` (``env``...).
    FileNotFoundError names a missing file, ValueError a damaged one or one that is not a model
    of ``algo``."""
    cls = algo_class(algo)
    model_path = Path(model_path)
    check_model_archive(model_path, f"{_ALGO_NAMES[algo]} model")
    try:
        model = cls.load(model_path, device="cpu", **kwargs)
    except (zipfile.BadZipFile, KeyError, ValueError, RuntimeError, TypeError,
            AttributeError) as e:
        raise ValueError(f"{model_path} is not a {_ALGO_NAMES[algo]} model (the config's algo "
                         f"{algo!r}): {e}") from None
    # PPO.load accepts a RecurrentPPO file (it restores the saved policy class): check the class
    expected = cls.policy_aliases[ALGOS[algo][0]]
    if type(model.policy) is not expected:
        raise ValueError(f"{model_path} is not a {_ALGO_NAMES[algo]} model (the config's algo "
                         f"{algo!r}): its policy is a {type(model.policy).__name__}, not a "
                         f"{expected.__name__}")
    return model


def load_vecnormalize(path: str | Path, venv):
    """The VecNormalize statistics ``path`` (``.pkl``) around the VecEnv ``venv``.
    FileNotFoundError names a missing file, ValueError a damaged one (a truncated pickle) or
    statistics of another observation shape."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"VecNormalize statistics not found: {path}")
    try:
        with path.open("rb") as f:
            vn = pickle.load(f)
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError,
            KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path} is damaged (truncated?) or not VecNormalize statistics: "
                         f"{type(e).__name__}: {e}") from None
    if not isinstance(vn, VecNormalize):
        raise ValueError(f"{path} holds a {type(vn).__name__}, not VecNormalize statistics")
    if vn.obs_rms.mean.shape != venv.observation_space.shape:
        raise ValueError(f"{path} holds statistics of observations of shape "
                         f"{vn.obs_rms.mean.shape}, the environment's have shape "
                         f"{venv.observation_space.shape}")
    vn.set_venv(venv)  # (what VecNormalize.load does after unpickling)
    return vn


def load_policy(model_path: str | Path, vecnormalize_path: str | Path | None, env: gym.Env,
                algo: str = "ppo") -> Controller:
    """A saved model of ``algo`` (``.zip``; a key of ``training.config.ALGOS``) and its
    VecNormalize statistics (``.pkl``; None: trained without) as a deterministic controller for
    ``env``. FileNotFoundError names a missing file; ValueError says when a file is not a model
    of ``algo`` or was trained for another observation or action space."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    model_path = Path(model_path)
    model = load_model(model_path, algo)
    _check_space("observation", model_path, model.observation_space, env.observation_space)
    _check_space("action", model_path, model.action_space, env.action_space)
    normalize: Callable[[NDArray[np.float64]], NDArray[np.float64]] = lambda obs: obs
    if vecnormalize_path is not None:
        vn = load_vecnormalize(vecnormalize_path, DummyVecEnv([lambda: env]))
        vn.training, vn.norm_reward = False, False  # evaluation mode: frozen statistics
        normalize = vn.normalize_obs
    return _Policy(model, normalize)


def controller_for(spec: PolicySpec | str, env: gym.Env, algo: str = "ppo",
                   residual: dict[str, Any] | None = None) -> Controller:
    """The controller of ``spec`` on ``env``: a baseline's name or a trained policy's files
    (a model of ``algo``; with ``residual``, a configuration's residual section, composed with
    its baseline as in training)."""
    if isinstance(spec, str):
        return baseline_controller(spec, env)
    policy = load_policy(spec[0], spec[1], env, algo)
    if residual is None:
        return policy
    from training.residual import ResidualController

    return ResidualController(policy, env, residual["baseline"], residual["scale"],
                              residual["form"])


@dataclass
class EpisodeRecord:
    """What one episode of one controller on one scenario measured (SI units).

    cut_yield : final FE cut depth / tissue thickness, in [0, 1]. bone_touched : the blade
    touched the bone at some period. bone_chipped : the edge chipped the bone at some period
    (the episode's failure). peak_bone_force : largest FE bone contact force, N (0 if
    untouched). edge_pressure_peak : largest estimated edge pressure on the bone, Pa (0 if
    untouched). chip_pressure : the episode's bone strength, the edge pressure that chips it,
    Pa. duration : episode time, s. blade_work : work of the blade on the tissue,
    sum over periods of -(F_z dz + F_x dx) with the trapezoidal mean of the true (noise-free)
    force on the blade, J. end : one of :data:`END_REASONS`. Traces, one entry per period
    (index 0 = after reset), shape (steps + 1,): ``depth`` true edge depth below the tissue
    surface (m), ``force_z`` measured pressing force |F_z| (N), ``bone_force`` (N).
    """

    controller: str
    scenario: int
    thickness: float
    cut_yield: float
    bone_touched: bool
    bone_chipped: bool
    peak_bone_force: float
    edge_pressure_peak: float
    chip_pressure: float
    duration: float
    blade_work: float
    steps: int
    episode_return: float
    success: bool
    end: str
    depth: NDArray[np.float64]
    force_z: NDArray[np.float64]
    bone_force: NDArray[np.float64]

    def summary(self) -> dict[str, Any]:
        """The scalar fields (JSON-ready)."""
        return {k: v for k, v in self.__dict__.items()
                if k not in ("depth", "force_z", "bone_force")}


def run_episode(env: gym.Env, controller: Controller, scenario: Scenario,
                label: str) -> EpisodeRecord:
    """Run ``controller`` on ``env`` for the episode ``scenario`` until it terminates or is
    truncated; ``label`` names the controller in the record."""
    obs, info = env.reset(seed=scenario.seed, options=dict(scenario.options))
    controller.reset()
    x_slice = env.unwrapped.obs_slices["x"]
    force_slice = env.unwrapped.obs_slices["force"]
    depth, force_z, bone = [info["blade_depth"]], [abs(obs[force_slice][0])], [0.0]
    f_prev, x_prev = info["true_force"], float(obs[x_slice][0])
    work, ret, steps = 0.0, 0.0, 0
    touched = chipped = False
    pressure = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        steps += 1
        ret += reward
        f, x = info["true_force"], float(obs[x_slice][0])
        f_mean = 0.5 * (f + f_prev)
        work -= f_mean[2] * (info["blade_depth"] - depth[-1]) + f_mean[0] * (x - x_prev)
        f_prev, x_prev = f, x
        depth.append(info["blade_depth"])
        force_z.append(abs(obs[force_slice][0]))
        bone.append(info["bone_force"])
        # edge_pressure_peak is the period's; the episode's peak is the max over periods (the
        # flags say "so far", and their "any" is also right if they were per period)
        touched |= bool(info["bone_touched"])
        chipped |= bool(info["bone_chipped"])
        pressure = max(pressure, float(info["edge_pressure_peak"]))
        if terminated or truncated:
            break
    if info["sim_failure"]:
        end = "sim_failure"
    elif terminated:
        end = next(k for k in END_FLAGS if info[k])
    else:
        end = "time_limit"
    return EpisodeRecord(
        controller=label, scenario=scenario.index, thickness=scenario.thickness,
        cut_yield=float(min(info["cut_depth"] / info["tissue_thickness"], 1.0)),
        bone_touched=touched, bone_chipped=chipped, peak_bone_force=float(max(bone)),
        edge_pressure_peak=pressure, chip_pressure=float(info["chip_pressure"]),
        duration=steps * float(env.unwrapped.dt), blade_work=float(work), steps=steps,
        episode_return=float(ret), success=bool(info["is_success"]), end=end,
        depth=np.array(depth), force_z=np.array(force_z), bone_force=np.array(bone))
