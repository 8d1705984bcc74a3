"""rl-baselines3-zoo hyperparameter files generated from the project's training configurations.

The project's configurations (``training/configs/*.yaml``, :mod:`training.config`) are in the
zoo's layout but carry keys the zoo does not read (``seeds``, ``validation``, ``test``, ...)
and the activation by name; the zoo passes every key it does not know to the algorithm's
constructor. :func:`zoo_hyperparams` turns a configuration into what the zoo's
``ExperimentManager`` reads (its documented keys: ``env_kwargs``, ``n_envs``, ``n_timesteps``,
``normalize``, ``policy``, ``policy_kwargs`` as Python text, the algorithm's keyword arguments
with ``lin_<x>`` schedules)::

    python -m rl_zoo3.train --algo ppo --env BladeCut-v0 --gym-packages envs \\
        --conf-file training/hyperparams/ppo.yml --vec-env subproc --seed 0 --num-threads 1

What the zoo takes on its command line instead of the file (``vec_env``, ``seeds``,
``torch_threads``, ``validation``, ``checkpoint_freq``), and what it does not do (the
project's fixed validation and test scenarios, the baselines' report), is listed in
docs/training.md. ``python -m training.zoo`` writes the files of :data:`ZOO_FILES`;
``--check`` only compares them (tests/test_zoo.py does the same).
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path
from typing import Any

import yaml

from training.config import RunConfig, load_config

__all__ = ["ZOO_ALGOS", "ZOO_FILES", "CONFIG_DIR", "HYPERPARAMS_DIR", "zoo_hyperparams",
           "zoo_yaml", "main"]

#: the project's algo -> the zoo's name for it (``--algo``)
ZOO_ALGOS = {"ppo": "ppo", "recurrent_ppo": "ppo_lstm"}

#: configuration stem (training/configs/<stem>.yaml) -> its zoo file (training/hyperparams/);
#: every configuration without a warm start or a residual baseline has one (the zoo has no
#: ``pretrain`` or ``residual``: a file without them would train another policy than the
#: configuration)
ZOO_FILES = {"quick": "ppo.yml", "full": "ppo_full.yml", "quick_recurrent": "ppo_lstm.yml"}

CONFIG_DIR = Path(__file__).parent / "configs"
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"

#: torch.nn class names of the configuration's activations (the zoo evaluates ``nn.<name>``)
_TORCH_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU",
                      "silu": "SiLU"}


def _changed_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The constructor arguments that differ from BladeCutEnv's defaults (so that the file
    names what the configuration chose and follows the environment's defaults otherwise)."""
    from envs.bladecut_v0 import BladeCutEnv

    params = inspect.signature(BladeCutEnv.__init__).parameters

    def plain(v: Any) -> Any:
        return list(v) if isinstance(v, tuple) else v

    return {k: plain(v) for k, v in env_kwargs.items() if plain(v) != plain(params[k].default)}


def _python_text(value: Any) -> str:
    """``value`` as Python source (dicts as ``dict(key=...)``, the zoo's own style)."""
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{k}={_python_text(v)}" for k, v in value.items()) + ")"
    return repr(value)


def zoo_hyperparams(config: RunConfig) -> dict[str, Any]:
    """The zoo's hyperparameter file for ``config``: ``{env_id: {...}}``.

    The episode limit goes into ``env_kwargs`` as ``max_episode_steps`` (``gym.make`` takes it:
    the same TimeLimit as the project's envs); hyperparameters that are None (SB3's "off") are
    left out, since the zoo's schedule parser refuses None. A configuration with a warm start
    (``pretrain``) has no zoo equivalent: ValueError.
    """
    if config.pretrain is not None:
        raise ValueError(f"{config.name}: the zoo has no warm start (pretrain); train it with "
                         f"python -m training.train")
    if config.residual is not None:
        raise ValueError(f"{config.name}: the zoo file would train the policy without its "
                         f"residual baseline (residual); train it with python -m training.train")
    policy_kwargs = dict(config.policy_kwargs)
    body: dict[str, Any] = {
        "env_kwargs": {**_changed_env_kwargs(config.env_kwargs),
                       "max_episode_steps": config.max_episode_steps},
        "n_envs": config.n_envs,
        "n_timesteps": config.n_timesteps,
        "normalize": False if config.normalize is None else dict(config.normalize),
        "policy": config.policy,
    }
    if policy_kwargs:
        if "activation_fn" in policy_kwargs:
            name = _TORCH_ACTIVATIONS[policy_kwargs["activation_fn"]]
            policy_kwargs["activation_fn"] = _Raw(f"nn.{name}")
        body["policy_kwargs"] = _python_text(policy_kwargs)
    body.update({k: v for k, v in config.ppo.items() if v is not None})
    return {config.env_id: body}


class _Raw(str):
    """Python text written as is (not quoted) by :func:`_python_text`."""

    def __repr__(self) -> str:
        return str(self)


def zoo_yaml(config: RunConfig, source: str) -> str:
    """The file's text: a header naming ``source`` (the configuration it comes from) and the
    command that trains it, then :func:`zoo_hyperparams` as YAML."""
    algo = ZOO_ALGOS[config.algo]
    header = (f"# Generated from {source} by `python -m training.zoo`; do not edit\n"
              f"# (tests/test_zoo.py compares it with the configuration). rl-baselines3-zoo:\n"
              f"#   python -m rl_zoo3.train --algo {algo} --env {config.env_id} "
              f"--gym-packages envs --conf-file <this file>\n")
    return header + yaml.safe_dump(zoo_hyperparams(config), sort_keys=False, width=1000)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m training.zoo",
        description="Write (or check) the rl-baselines3-zoo hyperparameter files "
                    "training/hyperparams/*.yml from training/configs/*.yaml.")
    ap.add_argument("--check", action="store_true",
                    help="only compare the files with the configurations; exit 1 if any differs")
    a = ap.parse_args(argv)
    stale = []
    for stem, name in ZOO_FILES.items():
        config = load_config(CONFIG_DIR / f"{stem}.yaml")
        text = zoo_yaml(config, f"training/configs/{stem}.yaml")
        path = HYPERPARAMS_DIR / name
        if a.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print("out of date (run python -m training.zoo): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
