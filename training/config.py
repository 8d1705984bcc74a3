"""Training configurations: YAML files in the style of rl-baselines3-zoo, loaded and validated.

A file holds one mapping under the environment id, as rl-baselines3-zoo's
``hyperparams/ppo.yml``::

    BladeCut-v0:
      env_kwargs: {fidelity: fast}      # constructor arguments of BladeCutEnv
      max_episode_steps: 300            # TimeLimit of the training and evaluation envs
      n_envs: 2                         # parallel training environments
      vec_env: subproc                  # subproc (one process each) or dummy (in-process)
      normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}   # VecNormalize; or false
      algo: ppo                         # ppo (stable-baselines3) or recurrent_ppo (sb3-contrib)
      policy: MlpPolicy                 # MlpPolicy for ppo, MlpLstmPolicy for recurrent_ppo
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}   # recurrent_ppo also: lstm_*
      n_timesteps: 40000                # per seed
      seeds: [0]                        # one run per seed
      learning_rate: 3.0e-4             # PPO hyperparameters (any of PPO_DEFAULTS), or lin_3e-4
      n_steps: 512
      validation: {freq: 10000, scenarios: 12}   # EvalCallback every freq steps on the set
      checkpoint_freq: 10000            # CheckpointCallback, steps (0: none)
      test: {scenarios: 100, workers: 2, fidelities: [fast, default]}   # evaluation: held-out
                                        # test set, processes, presets (first: env_kwargs')
      torch_threads: 1
      pretrain: {baseline: slope, steps: 20000, rounds: 3}   # optional (ppo): a warm start,
                                        # cloning a baseline with DAgger (training.pretrain)
      residual: {baseline: slope, scale: [1.0, 0.0], form: additive}   # optional: the
                                        # policy's action is a correction to a baseline's,
                                        # added or a speed factor (training.residual)

Every key is checked: an unknown key, a wrong type or a value out of range raises
``ValueError`` naming the key (and the file); a missing file raises ``FileNotFoundError`` naming
it. :func:`load_config` returns a :class:`RunConfig` with every default filled in (the
"resolved" configuration written into the run folder); loading that file again gives the same
configuration.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from analytics.validation import in_range

__all__ = ["ENV_ID", "ALGOS", "PPO_DEFAULTS", "RECURRENT_PPO_DEFAULTS", "RunConfig",
           "load_config", "parse_config", "save_config"]

#: the only environment these configurations train
ENV_ID = "BladeCut-v0"

#: PPO hyperparameters a configuration may set, with stable-baselines3's defaults
PPO_DEFAULTS: dict[str, Any] = {
    "learning_rate": 3e-4, "n_steps": 2048, "batch_size": 64, "n_epochs": 10, "gamma": 0.99,
    "gae_lambda": 0.95, "clip_range": 0.2, "clip_range_vf": None, "normalize_advantage": True,
    "ent_coef": 0.0, "vf_coef": 0.5, "max_grad_norm": 0.5, "use_sde": False,
    "sde_sample_freq": -1, "target_kl": None}

#: RecurrentPPO (sb3-contrib) takes the same hyperparameters; only these defaults differ
RECURRENT_PPO_DEFAULTS: dict[str, Any] = {**PPO_DEFAULTS, "n_steps": 128, "batch_size": 128}

#: algorithm -> (its policy, its hyperparameter defaults)
ALGOS: dict[str, tuple[str, dict[str, Any]]] = {
    "ppo": ("MlpPolicy", PPO_DEFAULTS),
    "recurrent_ppo": ("MlpLstmPolicy", RECURRENT_PPO_DEFAULTS)}

#: the fidelity preset every evaluation also runs at (the sim-to-sim check of docs/training.md)
CHECK_FIDELITY = "default"

#: VecNormalize options a configuration may set (its ``gamma`` is PPO's), with their defaults
NORMALIZE_DEFAULTS: dict[str, Any] = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0,
                                      "clip_reward": 10.0}

#: activation functions by name (policy_kwargs.activation_fn)
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu")

_POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init")
#: policy_kwargs of RecurrentPPO's MlpLstmPolicy only
_LSTM_KWARGS = ("lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm")
_TOP = ("env_kwargs", "max_episode_steps", "n_envs", "vec_env", "normalize", "algo", "policy",
        "policy_kwargs", "n_timesteps", "seeds", "validation", "checkpoint_freq", "test",
        "torch_threads", "pretrain", "residual", *PPO_DEFAULTS)
#: the pretrain section's keys and defaults (training.pretrain)
PRETRAIN_DEFAULTS: dict[str, Any] = {"baseline": "slope", "steps": 20_000, "rounds": 3,
                                     "epochs": 30, "batch_size": 256, "learning_rate": 1e-3}
#: the residual section's keys and defaults (training.residual): no correction of the slice
#: action by default, since exploration noise in the slicing speed changes the pressing force
#: that the baseline reads (docs/training.md "Residual policy")
RESIDUAL_DEFAULTS: dict[str, Any] = {"baseline": "slope", "scale": [1.0, 0.0],
                                     "form": "additive"}
#: environment constructor arguments that are the evaluator's business, not the config's
_RENDER_ARGS = ("render_mode", "width", "height", "camera_name", "camera_id",
                "default_camera_config")


@dataclass(frozen=True)
class RunConfig:
    """A validated training configuration (see the module docstring for the keys).

    ``env_kwargs`` holds every constructor argument of ``BladeCutEnv`` except the rendering
    ones, ``algo`` a key of :data:`ALGOS`, ``ppo`` every hyperparameter of :data:`PPO_DEFAULTS`
    (RecurrentPPO's are the same), ``normalize`` every key of ``NORMALIZE_DEFAULTS`` (None: no
    VecNormalize), ``policy_kwargs`` the YAML form (activation by name), ``test_fidelities``
    the presets of the evaluation (the first is ``env_kwargs["fidelity"]``), ``pretrain``
    every key of ``PRETRAIN_DEFAULTS`` (None: PPO starts from scratch), ``residual`` every key
    of ``RESIDUAL_DEFAULTS`` (None: the policy's action is the environment's). Step counts are
    environment steps summed over the ``n_envs`` environments.
    """

    name: str
    env_kwargs: dict[str, Any]
    max_episode_steps: int
    n_envs: int
    vec_env: str
    normalize: dict[str, Any] | None
    algo: str
    policy: str
    policy_kwargs: dict[str, Any]
    n_timesteps: int
    seeds: tuple[int, ...]
    ppo: dict[str, Any]
    validation_freq: int
    validation_scenarios: int
    checkpoint_freq: int
    test_scenarios: int
    test_workers: int
    test_fidelities: tuple[str, ...]
    torch_threads: int = 1
    pretrain: dict[str, Any] | None = None
    residual: dict[str, Any] | None = None
    env_id: str = field(default=ENV_ID)

    def to_yaml_dict(self) -> dict[str, Any]:
        """The configuration in the file format (``{env_id: {...}}``), every key explicit."""
        body: dict[str, Any] = {
            "env_kwargs": dict(self.env_kwargs), "max_episode_steps": self.max_episode_steps,
            "n_envs": self.n_envs, "vec_env": self.vec_env,
            "normalize": False if self.normalize is None else dict(self.normalize),
            "algo": self.algo, "policy": self.policy, "policy_kwargs": dict(self.policy_kwargs),
            "n_timesteps": self.n_timesteps, "seeds": list(self.seeds), **self.ppo,
            "validation": {"freq": self.validation_freq, "scenarios": self.validation_scenarios},
            "checkpoint_freq": self.checkpoint_freq,
            "test": {"scenarios": self.test_scenarios, "workers": self.test_workers,
                     "fidelities": list(self.test_fidelities)},
            "torch_threads": self.torch_threads,
            "pretrain": False if self.pretrain is None else dict(self.pretrain),
            "residual": False if self.residual is None else dict(self.residual)}
        return {self.env_id: body}

    def sb3_policy_kwargs(self) -> dict[str, Any]:
        """``policy_kwargs`` for stable-baselines3 (the activation as a torch module class)."""
        from torch import nn

        classes = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
                   "silu": nn.SiLU}
        kw = dict(self.policy_kwargs)
        if "activation_fn" in kw:
            kw["activation_fn"] = classes[kw["activation_fn"]]
        return kw

    def sb3_ppo_kwargs(self) -> dict[str, Any]:
        """PPO (or RecurrentPPO) keyword arguments, ``lin_<x>`` schedules as functions of the remaining progress."""
        return {k: _schedule(v) if isinstance(v, str) else v for k, v in self.ppo.items()}

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with some fields replaced, validated again."""
        return parse_config(replace(self, **changes).to_yaml_dict(), self.name)


def _schedule(spec: str):
    """``lin_<x>``: x times the remaining progress (1 at the start, 0 at the end)."""
    x = float(spec[4:])
    return lambda progress_remaining: progress_remaining * x


# ---------------------------------------------------------------------------- value checks
def _unknown(where: str, got, allowed) -> None:
    unknown = sorted(set(got) - set(allowed))
    if unknown:
        raise ValueError(f"{where} has unknown keys {unknown}; allowed: {sorted(allowed)}")


def _mapping(where: str, value) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    return value


def _int(where: str, value, low: int) -> int:
    """An integer >= low; 40000.0 and the text "1e5" (YAML reads 1e5 as text) count."""
    v = value
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ValueError(f"{where} must be an integer >= {low}, got {value!r}")
    return v


def _float(where: str, value, low: float, high: float = math.inf, *, low_open: bool = False,
           high_open: bool = False) -> float:
    """A real number in the interval; a string such as "3e-4" (YAML reads it as text) counts."""
    try:
        if isinstance(value, bool):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a real number, got {value!r}") from None
    return in_range(where, v, low, high, low_open=low_open, high_open=high_open)


def _bool(where: str, value) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{where} must be true or false, got {value!r}")
    return value


def _rate(where: str, value, low_open: bool = True) -> float | str:
    """A positive number or a linear schedule ``lin_<positive number>``."""
    if isinstance(value, str) and value.startswith("lin_"):
        _float(where, value[4:], 0.0, low_open=low_open)
        return value
    return _float(where, value, 0.0, low_open=low_open)


def _optional(check):
    return lambda where, value: None if value is None else check(where, value)


_PPO_CHECKS = {
    "learning_rate": _rate,
    "n_steps": lambda w, v: _int(w, v, 1),
    "batch_size": lambda w, v: _int(w, v, 2),
    "n_epochs": lambda w, v: _int(w, v, 1),
    "gamma": lambda w, v: _float(w, v, 0.0, 1.0, low_open=True),
    "gae_lambda": lambda w, v: _float(w, v, 0.0, 1.0),
    "clip_range": _rate,
    "clip_range_vf": _optional(_rate),
    "normalize_advantage": _bool,
    "ent_coef": lambda w, v: _float(w, v, 0.0),
    "vf_coef": lambda w, v: _float(w, v, 0.0),
    "max_grad_norm": lambda w, v: _float(w, v, 0.0, low_open=True),
    "use_sde": _bool,
    "sde_sample_freq": lambda w, v: _int(w, v, -1),
    "target_kl": _optional(lambda w, v: _float(w, v, 0.0, low_open=True)),
}


def _net_arch(where: str, value) -> list[int] | dict[str, list[int]]:
    def layers(w, v):
        if not isinstance(v, list) or not v:
            raise ValueError(f"{w} must be a non-empty list of layer widths, got {v!r}")
        return [_int(f"{w}[{i}]", n, 1) for i, n in enumerate(v)]

    if isinstance(value, dict):
        _unknown(where, value, ("pi", "vf"))
        if set(value) != {"pi", "vf"}:
            raise ValueError(f"{where} as a mapping needs both 'pi' and 'vf', got {value!r}")
        return {k: layers(f"{where}.{k}", v) for k, v in value.items()}
    return layers(where, value)


def _policy_kwargs(where: str, value, algo: str) -> dict[str, Any]:
    kw = _mapping(where, value)
    _unknown(where, kw, _POLICY_KWARGS + (_LSTM_KWARGS if algo == "recurrent_ppo" else ()))
    out: dict[str, Any] = {}
    if "net_arch" in kw:
        out["net_arch"] = _net_arch(f"{where}.net_arch", kw["net_arch"])
    if "activation_fn" in kw:
        if kw["activation_fn"] not in ACTIVATIONS:
            raise ValueError(f"{where}.activation_fn must be one of {list(ACTIVATIONS)}, "
                             f"got {kw['activation_fn']!r}")
        out["activation_fn"] = kw["activation_fn"]
    if "log_std_init" in kw:
        out["log_std_init"] = _float(f"{where}.log_std_init", kw["log_std_init"], -20.0, 2.0)
    if "ortho_init" in kw:
        out["ortho_init"] = _bool(f"{where}.ortho_init", kw["ortho_init"])
    for k in ("lstm_hidden_size", "n_lstm_layers"):
        if k in kw:
            out[k] = _int(f"{where}.{k}", kw[k], 1)
    for k in ("shared_lstm", "enable_critic_lstm"):
        if k in kw:
            out[k] = _bool(f"{where}.{k}", kw[k])
    if out.get("shared_lstm") and out.get("enable_critic_lstm", True):
        # sb3-contrib refuses the pair (one LSTM cannot be both shared and the critic's own)
        raise ValueError(f"{where}: shared_lstm: true needs enable_critic_lstm: false")
    return out


def _env_kwargs(where: str, value) -> dict[str, Any]:
    """All constructor arguments of BladeCutEnv (defaults filled in), checked by building it."""
    from envs.bladecut_v0 import BladeCutEnv

    kw = dict(_mapping(where, value))
    params = inspect.signature(BladeCutEnv.__init__).parameters
    allowed = [k for k in params if k != "self" and k not in _RENDER_ARGS]
    _unknown(where, kw, allowed)
    full = {k: params[k].default for k in allowed}
    full.update(kw)
    full = {k: list(v) if isinstance(v, tuple) else v for k, v in full.items()}
    try:
        BladeCutEnv(**full).close()
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    return full


def _normalize(where: str, value) -> dict[str, Any] | None:
    if value is False:
        return None
    if value is True:
        return dict(NORMALIZE_DEFAULTS)
    kw = _mapping(where, value)
    _unknown(where, kw, NORMALIZE_DEFAULTS)
    out = dict(NORMALIZE_DEFAULTS)
    for k in ("norm_obs", "norm_reward"):
        if k in kw:
            out[k] = _bool(f"{where}.{k}", kw[k])
    for k in ("clip_obs", "clip_reward"):
        if k in kw:
            out[k] = _float(f"{where}.{k}", kw[k], 0.0, low_open=True)
    return out


def _section(where: str, value, defaults: dict[str, Any]) -> dict[str, Any]:
    kw = _mapping(where, value)
    _unknown(where, kw, defaults)
    return {k: _int(f"{where}.{k}", kw.get(k, d), 1) for k, d in defaults.items()}


def _fidelities(where: str, value, train_fidelity: str) -> tuple[str, ...]:
    """The evaluation's presets: the training one first (default: it and CHECK_FIDELITY)."""
    from envs.tissue.presets import FIDELITIES

    if value is None:
        return tuple(dict.fromkeys((train_fidelity, CHECK_FIDELITY)))
    if not isinstance(value, list) or not value or len(set(value)) != len(value):
        raise ValueError(f"{where} must be a non-empty list of distinct fidelity presets, got "
                         f"{value!r}")
    for i, f in enumerate(value):
        if f not in FIDELITIES:
            raise ValueError(f"{where}[{i}] must be one of {sorted(FIDELITIES)}, got {f!r}")
    if value[0] != train_fidelity:
        raise ValueError(f"{where}[0] must be the training preset env_kwargs.fidelity = "
                         f"{train_fidelity!r} (the goal and the figures refer to it), got "
                         f"{value[0]!r}")
    return tuple(value)


def _pretrain(where: str, value, algo: str) -> dict[str, Any] | None:
    """The warm start's settings (None or False: none), for PPO only."""
    from envs.baselines import OBSERVATION_ONLY

    if value is None or value is False:
        return None
    kw = _mapping(where, value)
    _unknown(where, kw, PRETRAIN_DEFAULTS)
    if algo != "ppo":
        raise ValueError(f"{where} is for algo 'ppo' (an MlpPolicy), got algo {algo!r}")
    names = sorted(OBSERVATION_ONLY)
    baseline = kw.get("baseline", PRETRAIN_DEFAULTS["baseline"])
    if baseline not in names:
        raise ValueError(f"{where}.baseline must be an observation-only baseline, one of "
                         f"{names}, got {baseline!r}")
    out: dict[str, Any] = {"baseline": baseline}
    for k in ("steps", "rounds", "epochs", "batch_size"):
        out[k] = _int(f"{where}.{k}", kw.get(k, PRETRAIN_DEFAULTS[k]), 1)
    out["learning_rate"] = _float(f"{where}.learning_rate",
                                  kw.get("learning_rate", PRETRAIN_DEFAULTS["learning_rate"]),
                                  0.0, low_open=True)
    return out


def _residual(where: str, value) -> dict[str, Any] | None:
    """The residual policy's baseline, (press, slice) scales and form (None or False: none)."""
    from training.residual import RESIDUAL_BASELINES, RESIDUAL_FORMS

    if value is None or value is False:
        return None
    kw = _mapping(where, value)
    _unknown(where, kw, RESIDUAL_DEFAULTS)
    baseline = kw.get("baseline", RESIDUAL_DEFAULTS["baseline"])
    if baseline not in RESIDUAL_BASELINES:
        raise ValueError(f"{where}.baseline must be an observation-only baseline, one of "
                         f"{list(RESIDUAL_BASELINES)}, got {baseline!r}")
    scale = kw.get("scale", RESIDUAL_DEFAULTS["scale"])
    if not isinstance(scale, list) or len(scale) != 2:
        raise ValueError(f"{where}.scale must be a [press, slice] pair of numbers in [0, 2], "
                         f"got {scale!r}")
    scale = [_float(f"{where}.scale[{i}]", v, 0.0, 2.0) for i, v in enumerate(scale)]
    if not any(scale):
        raise ValueError(f"{where}.scale must not be all zero (the policy would act on "
                         f"nothing), got {scale!r}")
    form = kw.get("form", RESIDUAL_DEFAULTS["form"])
    if form not in RESIDUAL_FORMS:
        raise ValueError(f"{where}.form must be one of {list(RESIDUAL_FORMS)}, got {form!r}")
    return {"baseline": baseline, "scale": scale, "form": form}


# ---------------------------------------------------------------------------- loading
def parse_config(data: Any, name: str = "config") -> RunConfig:
    """Validate a configuration in the file format (``{"BladeCut-v0": {...}}``); ``name``
    (the run's name, e.g. the file stem) also prefixes every error message."""
    top = _mapping(name, data)
    if list(top) != [ENV_ID]:
        raise ValueError(f"{name} must hold exactly one top-level key, the environment id "
                         f"{ENV_ID!r}; got {list(top)}")
    where = f"{name}: {ENV_ID}"
    body = _mapping(where, top[ENV_ID] if top[ENV_ID] is not None else {})
    _unknown(where, body, _TOP)

    def key(k: str) -> str:
        return f"{where}.{k}"

    algo = body.get("algo", "ppo")
    if algo not in ALGOS:
        raise ValueError(f"{key('algo')} must be one of {list(ALGOS)}, got {algo!r}")
    policy_name, defaults = ALGOS[algo]
    ppo = {k: _PPO_CHECKS[k](key(k), body.get(k, d)) for k, d in defaults.items()}
    n_envs = _int(key("n_envs"), body.get("n_envs", 1), 1)
    if (n_envs * ppo["n_steps"]) % ppo["batch_size"]:
        raise ValueError(f"{where}: n_envs * n_steps = {n_envs * ppo['n_steps']} must be a "
                         f"multiple of batch_size = {ppo['batch_size']}")
    vec_env = body.get("vec_env", "dummy")
    if vec_env not in ("subproc", "dummy"):
        raise ValueError(f"{key('vec_env')} must be 'subproc' or 'dummy', got {vec_env!r}")
    policy = body.get("policy", policy_name)
    if policy != policy_name:
        raise ValueError(f"{key('policy')} must be {policy_name!r} for algo {algo!r} (the "
                         f"observation is a vector), got {policy!r}")
    seeds = body.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"{key('seeds')} must be a non-empty list of integers, got {seeds!r}")
    seeds = tuple(_int(f"{key('seeds')}[{i}]", s, 0) for i, s in enumerate(seeds))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{key('seeds')} must not repeat a seed, got {list(seeds)}")
    validation = _section(key("validation"), body.get("validation", {}),
                          {"freq": 10_000, "scenarios": 10})
    test_body = dict(_mapping(key("test"), body.get("test", {})))
    fidelities = test_body.pop("fidelities", None)
    test = _section(key("test"), test_body, {"scenarios": 100, "workers": 2})
    if "n_timesteps" not in body:
        raise ValueError(f"{key('n_timesteps')} is required (total environment steps per seed)")
    env_kwargs = _env_kwargs(key("env_kwargs"), body.get("env_kwargs", {}))
    pretrain = _pretrain(key("pretrain"), body.get("pretrain"), algo)
    residual = _residual(key("residual"), body.get("residual"))
    if pretrain is not None and residual is not None:
        raise ValueError(f"{where}: pretrain and residual exclude each other (a residual "
                         f"policy starts at its baseline already)")
    return RunConfig(
        name=name,
        env_kwargs=env_kwargs,
        max_episode_steps=_int(key("max_episode_steps"), body.get("max_episode_steps", 1000), 1),
        n_envs=n_envs, vec_env=vec_env,
        normalize=_normalize(key("normalize"), body.get("normalize", True)),
        algo=algo, policy=policy,
        policy_kwargs=_policy_kwargs(key("policy_kwargs"), body.get("policy_kwargs", {}), algo),
        n_timesteps=_int(key("n_timesteps"), body["n_timesteps"], 1),
        seeds=seeds, ppo=ppo,
        validation_freq=validation["freq"], validation_scenarios=validation["scenarios"],
        checkpoint_freq=_int(key("checkpoint_freq"), body.get("checkpoint_freq", 0), 0),
        test_scenarios=test["scenarios"], test_workers=test["workers"],
        test_fidelities=_fidelities(f"{key('test')}.fidelities", fidelities,
                                    env_kwargs["fidelity"]),
        torch_threads=_int(key("torch_threads"), body.get("torch_threads", 1), 1),
        pretrain=pretrain, residual=residual)


def load_config(path: str | Path) -> RunConfig:
    """Read and validate a configuration file (the run's name: the file stem, or the run
    folder's name for a run folder's ``config.yaml``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{p}: not valid YAML: {e}") from None
    name = p.parent.name if p.name == "config.yaml" else p.stem
    return parse_config(data, name)


def save_config(config: RunConfig, path: str | Path) -> None:
    """Write the resolved configuration (every key explicit) as YAML."""
    Path(path).write_text(yaml.safe_dump(config.to_yaml_dict(), sort_keys=False))
