"""PPO or RecurrentPPO training on BladeCut-v0 (the config's ``algo``):
``python -m training.train --config training/configs/quick.yaml``.

One run folder (``--out``, default ``out/runs/<config name>``) holds everything::

    config.yaml         the resolved configuration (every default explicit)
    versions.json       Python, library versions, platform, git commit
    seed_<s>/           one training run per seed of the configuration
      model.zip, vecnormalize.pkl         final policy and its VecNormalize statistics
      pretrain.json                       with a ``pretrain`` section: the warm start's fit
                                          and the warm-started policy's validation return
      best/best_model.zip, best/vecnormalize.pkl   best on the validation set (EvalCallback)
      best/history/                       every new best with its statistics, by step
      eval/evaluations.npz                validation returns, lengths, successes over time
      checkpoints/ppo_<n>_steps.zip, checkpoints/ppo_vecnormalize_<n>_steps.pkl
      checkpoints/ppo_interrupted_<n>_steps.zip, ...   saved on SIGINT or SIGTERM
      monitor/<i>.monitor.csv             training episodes (return, length, wall time,
                                          run_steps: the run's step at the episode's end)
      tb/                                 TensorBoard logs (``tensorboard --logdir <run>``)

SIGINT (Ctrl-C) or SIGTERM stops training at the next step: the model at the start of the
current rollout and its VecNormalize statistics are saved as an interrupted checkpoint, every
environment is closed, one line on stderr says what was saved and how to resume, and the exit
status is 130 (SIGINT) or 143 (SIGTERM); a second signal stops at once, saving nothing more.

``--resume`` continues a run folder: every seed continues from the latest of its final model
and its checkpoints (model and VecNormalize statistics) to ``n_timesteps`` (a seed already
there is only saved again). What the folder recorded after that step (validation evaluations,
best model, Monitor episodes) is cut away first (:func:`training.history.cut_back`): every file
describes one history. The configuration must equal the saved one, except that
``n_timesteps`` may grow. Both algorithms share this layout (the checkpoints keep the ``ppo_``
prefix for either).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
import zipfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from copy import deepcopy
from functools import partial
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize,
                                              sync_envs_normalization)

from analytics.argtypes import integer
from training.config import RunConfig, load_config, save_config
from training.history import (RUN_STEPS, RunSteps, best_history_paths, cut_back,
                              monitor_time_offset)
from training.pretrain import warm_start
from training.residual import start_at_baseline
from training.rollout import (algo_class, check_model_archive, load_model,
                              load_vecnormalize, make_policy_env)
from training.scenarios import ScenarioCycle, scenario_set

__all__ = ["train", "train_seed", "library_versions", "resume_point", "saved_steps",
           "StopRequest", "StopNow", "TrainingInterrupted", "main"]

_PACKAGES = ("numpy", "scipy", "torch", "stable-baselines3", "sb3-contrib", "gymnasium",
             "mujoco", "numba", "pyyaml", "matplotlib")


def library_versions() -> dict[str, str]:
    """Python, the libraries training depends on, the platform and the git commit."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    out.update({p: version(p) for p in _PACKAGES})
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        commit = ""
    out["git_commit"] = commit or "unknown"
    return out


class SaveBest(BaseCallback):
    """Called by EvalCallback on a new best model: saves the VecNormalize statistics beside it
    (the best model is useless without the statistics it was trained with), and keeps a copy
    of both in ``best/history`` under the step, so that a resume from an earlier step can put
    back the best model of the history it continues (:func:`training.history.cut_back`)."""

    def __init__(self, best_dir: Path):
        super().__init__()
        self.best_dir = best_dir

    def _on_step(self) -> bool:
        model, vn_copy = best_history_paths(self.best_dir, self.num_timesteps)
        model.parent.mkdir(exist_ok=True)
        shutil.copyfile(self.best_dir / "best_model.zip", model)
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(self.best_dir / "vecnormalize.pkl"))
            shutil.copyfile(self.best_dir / "vecnormalize.pkl", vn_copy)
        return True


def _continue_schedule(callback: BaseCallback) -> None:
    """Count a callback's calls from the run's step, not from the start of this ``learn``: a
    resumed run then validates and saves checkpoints at the same steps as one never stopped
    (SB3's callbacks fire when ``n_calls`` is a multiple of their frequency)."""
    callback.n_calls = callback.model.num_timesteps // callback.model.n_envs


class ValidationCallback(EvalCallback):
    """EvalCallback on the fixed validation set: the evaluation env cycles through the set
    (:class:`ScenarioCycle`), restarted at its first scenario before each evaluation, with one
    episode per scenario; on resume the earlier evaluations of ``evaluations.npz`` (cut back
    to the resumed step) are kept and the schedule continues."""

    def _init_callback(self) -> None:
        super()._init_callback()
        _continue_schedule(self)
        log = Path(f"{self.log_path}.npz") if self.log_path else None
        if log is not None and log.is_file():
            with np.load(log) as d:
                self.evaluations_timesteps = list(d["timesteps"])
                self.evaluations_results = [list(r) for r in d["results"]]
                self.evaluations_length = [list(r) for r in d["ep_lengths"]]
                self.evaluations_successes = [list(r) for r in d.get("successes", [])]
                if d["results"].size:
                    self.best_mean_reward = float(np.max(np.mean(d["results"], axis=1)))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.env_method("restart")
        return super()._on_step()


class RunCheckpoints(CheckpointCallback):
    """CheckpointCallback (model and VecNormalize statistics) on the run's step schedule."""

    def _init_callback(self) -> None:
        super()._init_callback()
        _continue_schedule(self)


#: the signals that stop training with an interrupted checkpoint
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopNow(KeyboardInterrupt):
    """A second SIGINT or SIGTERM (``signum``): stop at once, nothing more saved."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopRequest:
    """The signal handler of SIGINT and SIGTERM while training: the first signal is recorded
    (``signum``) for :class:`StopOnRequest` to stop at the next step; a second one raises
    :class:`StopNow`."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise StopNow(signum)
        self.signum = signum

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        """Handle SIGINT and SIGTERM within the block (the previous handlers after it); only
        the main thread can (elsewhere the block runs without). A signal the process was
        started ignoring (``nohup``, a background job of a script: SIGINT) stays ignored."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {s: signal.signal(s, self) for s in _STOP_SIGNALS
                    if signal.getsignal(s) is not signal.SIG_IGN}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)



class StopOnRequest(BaseCallback):
    """Ends ``learn`` at the first step after a :class:`StopRequest`, and keeps the state at
    the start of the current rollout for the interrupted checkpoint: the step and the
    VecNormalize statistics (the policy only changes between rollouts). The steps of the
    unfinished rollout were never learned from: the checkpoint does not count them."""

    def __init__(self, stop: StopRequest):
        super().__init__()
        self.stop = stop
        self.rollout_start: tuple[int, Any] | None = None

    def _on_rollout_start(self) -> None:
        vn = self.model.get_vec_normalize_env()
        stats = None if vn is None else (deepcopy(vn.obs_rms), deepcopy(vn.ret_rms))
        self.rollout_start = (self.model.num_timesteps, stats)

    def _on_step(self) -> bool:
        return self.stop.signum is None

    def save_interrupted(self, checkpoints: Path, start: int, latest: int) -> list[Path]:
        """Save the model at the start of the current rollout as an interrupted checkpoint
        (``checkpoints/ppo_interrupted_<n>_steps.zip``, its statistics beside it), unless
        nothing was learned since the step ``start`` this run began at, or the latest
        checkpoint (step ``latest``) is past it; returns the files. (A periodic checkpoint at
        the rollout's start itself precedes the update that this one has.)"""
        if self.rollout_start is None:
            return []
        step, stats = self.rollout_start
        if step <= start or step < latest:
            return []
        self.model.num_timesteps = step
        checkpoints.mkdir(exist_ok=True)
        files = [checkpoints / f"ppo_interrupted_{step}_steps.zip"]
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            vn.obs_rms, vn.ret_rms = stats
            files.append(checkpoints / f"ppo_vecnormalize_interrupted_{step}_steps.pkl")
        _save(self.model, *files)
        return files


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped :func:`train` (after the saves, with every env closed and the
    seed's records cut back to its resume point): ``signum``, the ``seed`` it stopped in, the
    ``saved`` files (empty: nothing new to save) and ``resume_from``, the step a resume
    continues the seed from (0: from the start)."""

    def __init__(self, signum: int, seed: int, saved: list[Path], resume_from: int):
        super().__init__(f"{signal.Signals(signum).name} in seed {seed}, resume from step "
                         f"{resume_from}")
        self.signum, self.seed, self.saved, self.resume_from = signum, seed, saved, resume_from


def _save(model, model_path: Path, vecnormalize_path: Path | None = None) -> None:
    """Save the model (and its VecNormalize statistics) through temporary files renamed into
    place: a kill while saving leaves the previous file, never a truncated one."""
    tmp = model_path.with_name(f".{model_path.stem}.tmp.zip")
    model.save(tmp)
    os.replace(tmp, model_path)
    if vecnormalize_path is not None:
        tmp = vecnormalize_path.with_name(f".{vecnormalize_path.name}.tmp")
        model.get_vec_normalize_env().save(str(tmp))
        os.replace(tmp, vecnormalize_path)


def _monitored_env(config: RunConfig, monitor_file: str, start: int, t_offset: float,
                   worker: bool):
    """A training env in its Monitor (episodes with their ``run_steps``, appended to the file
    from step ``start`` > 0 on, wall time continued from ``t_offset`` s). In a worker process
    (``worker``) SIGINT and SIGTERM are ignored: the main process stops the run (a Ctrl-C
    reaches the whole process group) and closes the workers."""
    if worker:
        for s in _STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
    env = Monitor(RunSteps(make_policy_env(config), config.n_envs, start), monitor_file,
                  override_existing=start == 0, info_keywords=(RUN_STEPS,))
    env.t_start -= t_offset
    return env


def _validation_env(config: RunConfig) -> VecEnv:
    scenarios = scenario_set("validation", config.validation_scenarios, config.env_kwargs)
    venv = DummyVecEnv([lambda: ScenarioCycle(Monitor(make_policy_env(config)), scenarios)])
    if config.normalize is None:
        return venv
    return VecNormalize(venv, training=False, norm_reward=False,
                        clip_obs=config.normalize["clip_obs"], gamma=config.ppo["gamma"])


_CHECKPOINT = re.compile(r"ppo_(interrupted_)?(\d+)_steps\.zip")


def saved_steps(model_path: str | Path) -> int:
    """The step count (``num_timesteps``) a model was saved at, from its archive's ``data``
    (ValueError naming a damaged file)."""
    check_model_archive(model_path)
    with zipfile.ZipFile(model_path) as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def resume_point(seed_dir: Path) -> tuple[Path, Path | None, int] | None:
    """(model, VecNormalize statistics or None, step) to resume ``seed_dir`` from: the latest
    of its final model (``model.zip``; of a shorter run when ``n_timesteps`` grew) and its
    checkpoints (``checkpoints/ppo_<n>_steps.zip``, ``checkpoints/ppo_interrupted_<n>_steps.zip``),
    else None. At an equal step the final model comes first, then the interrupted checkpoint:
    both were saved after the update that a periodic checkpoint of that step precedes."""
    found = []
    if (seed_dir / "model.zip").is_file():
        found.append((saved_steps(seed_dir / "model.zip"), 2, seed_dir / "model.zip",
                      seed_dir / "vecnormalize.pkl"))
    for p in (seed_dir / "checkpoints").glob("ppo_*_steps.zip"):
        m = _CHECKPOINT.fullmatch(p.name)
        if m:
            vn = p.with_name(f"ppo_vecnormalize_{m.group(1) or ''}{m.group(2)}_steps.pkl")
            found.append((int(m.group(2)), int(bool(m.group(1))), p, vn))
    if not found:
        return None
    steps, _, model, vn = max(found)
    return model, vn if vn.is_file() else None, steps


def _close(venv: VecEnv) -> None:
    """Close a VecEnv; a worker that is already gone (killed) is said on stderr, not raised
    over the error that ended training."""
    try:
        venv.close()
    except (OSError, EOFError) as e:
        print(f"warning: closing the training environments: a worker had already exited "
              f"({type(e).__name__}: {e})", file=sys.stderr)


def _warm_start(model, venv: VecEnv, eval_env: VecEnv, config: RunConfig, seed: int,
                seed_dir: Path) -> None:
    """The configuration's warm start (:func:`training.pretrain.warm_start`), then the
    warm-started policy's mean return on the validation set; both into ``pretrain.json``."""
    fit = warm_start(model, venv, config, seed)
    sync_envs_normalization(venv, eval_env)
    eval_env.env_method("restart")
    returns, _ = evaluate_policy(model, eval_env, config.validation_scenarios,
                                 deterministic=True, return_episode_rewards=True)
    (seed_dir / "pretrain.json").write_text(json.dumps(
        {**config.pretrain, **fit, "validation_return": float(np.mean(returns))}, indent=1))


def train_seed(config: RunConfig, seed: int, seed_dir: Path, *, resume: bool = False,
               progress_bar: bool = True, stop: StopRequest | None = None) -> Path:
    """Train one seed into ``seed_dir`` (with ``resume``: continue from :func:`resume_point`,
    the seed's records cut back to its step) until ``config.n_timesteps`` steps; returns the
    final model's path. With ``stop``, a stop request ends training early: the model is saved
    as an interrupted checkpoint, every env closed, and :class:`TrainingInterrupted` raised."""
    torch.set_num_threads(config.torch_threads)
    seed_dir.mkdir(parents=True, exist_ok=True)
    (seed_dir / "monitor").mkdir(exist_ok=True)
    (seed_dir / "best").mkdir(exist_ok=True)
    ckpt = resume_point(seed_dir) if resume else None
    start = 0 if ckpt is None else ckpt[2]
    if resume:
        cut_back(seed_dir, start, config.n_envs)
    with ExitStack() as closing:
        monitors = [seed_dir / "monitor" / f"{i}.monitor.csv" for i in range(config.n_envs)]
        fns = [partial(_monitored_env, config, str(m), start,
                       monitor_time_offset(m) if start else 0.0, config.vec_env == "subproc")
               for m in monitors]
        venv: VecEnv = SubprocVecEnv(fns) if config.vec_env == "subproc" else DummyVecEnv(fns)
        closing.callback(_close, venv)
        if config.normalize is not None:
            if ckpt is not None and ckpt[1] is not None:
                venv = load_vecnormalize(ckpt[1], venv)
            else:
                venv = VecNormalize(venv, gamma=config.ppo["gamma"], **config.normalize)
            # after a warm start the statistics stay the warm start's: the cloned policy is a
            # function of the normalized observation, and statistics drifting with PPO's
            # rollouts moved it into the bone within 25k steps (docs/training.md)
            venv.training = config.pretrain is None
        eval_env = _validation_env(config)
        closing.callback(_close, eval_env)
        if ckpt is not None:
            model = load_model(ckpt[0], config.algo, env=venv,
                               tensorboard_log=str(seed_dir / "tb"))
        else:
            model = algo_class(config.algo)(
                config.policy, venv, seed=seed, device="cpu", verbose=0,
                tensorboard_log=str(seed_dir / "tb"), policy_kwargs=config.sb3_policy_kwargs(),
                **config.sb3_ppo_kwargs())
            if config.pretrain is not None:
                _warm_start(model, venv, eval_env, config, seed, seed_dir)
            if config.residual is not None:
                start_at_baseline(model.policy)
        stopper = StopOnRequest(stop or StopRequest())
        callbacks = [stopper, ValidationCallback(
            eval_env, n_eval_episodes=config.validation_scenarios,
            eval_freq=max(config.validation_freq // config.n_envs, 1),
            best_model_save_path=str(seed_dir / "best"), log_path=str(seed_dir / "eval"),
            deterministic=True, verbose=0, callback_on_new_best=SaveBest(seed_dir / "best"))]
        if config.checkpoint_freq:
            callbacks.append(RunCheckpoints(
                max(config.checkpoint_freq // config.n_envs, 1), str(seed_dir / "checkpoints"),
                name_prefix="ppo", save_vecnormalize=True))
        remaining = config.n_timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                        tb_log_name=config.algo, reset_num_timesteps=ckpt is None)
        stopped = stopper.stop.signum is not None and model.num_timesteps < config.n_timesteps
        if stopped:
            latest = resume_point(seed_dir)  # a periodic one may be past the rollout's start
            saved = stopper.save_interrupted(seed_dir / "checkpoints", start,
                                             latest[2] if latest else 0)
        else:
            _save(model, seed_dir / "model.zip",
                  None if config.normalize is None else seed_dir / "vecnormalize.pkl")
    if stopped:  # the envs are closed (their Monitor files too): cut the folder back now
        latest = resume_point(seed_dir)
        resume_from = latest[2] if latest else 0
        cut_back(seed_dir, resume_from, config.n_envs)
        raise TrainingInterrupted(stopper.stop.signum, seed, saved, resume_from)
    return seed_dir / "model.zip"


def _check_resumable(config: RunConfig, run_dir: Path) -> None:
    saved = load_config(run_dir / "config.yaml")
    ours = config.to_yaml_dict()[config.env_id]
    theirs = saved.to_yaml_dict()[saved.env_id]
    diff = sorted(k for k in ours if k != "n_timesteps" and ours[k] != theirs[k])
    if diff:
        raise ValueError(f"cannot resume {run_dir}: the configuration differs from the saved "
                         f"one ({run_dir / 'config.yaml'}) in {diff}")
    if config.n_timesteps < saved.n_timesteps:
        raise ValueError(f"cannot resume {run_dir}: n_timesteps {config.n_timesteps} is below "
                         f"the saved run's {saved.n_timesteps}")


def train(config: RunConfig, run_dir: str | Path, *, resume: bool = False,
          progress_bar: bool = True) -> list[Path]:
    """Train every seed of ``config`` into the run folder ``run_dir`` (module docstring);
    returns the final models' paths. Without ``resume`` the folder must not hold a run yet."""
    run_dir = Path(run_dir)
    if (run_dir / "config.yaml").exists():
        if not resume:
            raise ValueError(f"run folder {run_dir} already holds a run; pass --resume to "
                             f"continue it, or choose another --out")
        _check_resumable(config, run_dir)
    elif resume and run_dir.exists() and any(run_dir.iterdir()):
        raise ValueError(f"cannot resume {run_dir}: it has no config.yaml")
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(config, run_dir / "config.yaml")
    (run_dir / "versions.json").write_text(json.dumps(library_versions(), indent=2) + "\n")
    models = []
    stop = StopRequest()
    with stop.installed():
        for seed in config.seeds:
            if stop.signum is not None:  # it came while the previous seed was being saved
                raise TrainingInterrupted(stop.signum, seed, [], 0)
            seed_dir = run_dir / f"seed_{seed}"
            t0 = time.perf_counter()
            models.append(train_seed(config, seed, seed_dir, resume=resume,
                                     progress_bar=progress_bar, stop=stop))
            print(f"seed {seed}: {config.n_timesteps} steps in {time.perf_counter() - t0:.0f} s "
                  f"-> {seed_dir}", flush=True)
    return models


def _resume_command(args: argparse.Namespace, run_dir: Path | None) -> str:
    """The command line that resumes the run of ``args`` in ``run_dir``."""
    cmd = ["python", "-m", "training.train", "--config", args.config]
    if run_dir is not None:
        cmd += ["--out", str(run_dir)]
    cmd.append("--resume")
    if args.timesteps is not None:
        cmd += ["--timesteps", str(args.timesteps)]
    return shlex.join(cmd)


def main(argv: list[str] | None = None) -> int:
    """Command line (``python -m training.train --help``)."""
    ap = argparse.ArgumentParser(prog="python -m training.train",
                                 description="Train PPO or RecurrentPPO on BladeCut-v0 from a "
                                             "YAML config (docs/training.md)")
    ap.add_argument("--config", required=True,
                    help="training configuration, e.g. training/configs/quick.yaml")
    ap.add_argument("--out", help="run folder (default out/runs/<config name>)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the run folder from its latest checkpoints")
    ap.add_argument("--timesteps", type=integer(1),
                    help="override n_timesteps (steps per seed, >= 1), e.g. for a smoke test")
    ap.add_argument("--no-progress-bar", action="store_true",
                    help="no progress bar (stable-baselines3's, tqdm and rich) while training")
    a = ap.parse_args(argv)
    run_dir = None
    try:
        config = load_config(a.config)
        if a.timesteps is not None:
            config = config.with_changes(n_timesteps=a.timesteps)
        run_dir = Path(a.out) if a.out else Path("out") / "runs" / config.name
        t0 = time.perf_counter()
        train(config, run_dir, resume=a.resume, progress_bar=not a.no_progress_bar)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except TrainingInterrupted as e:
        if e.saved:
            what = f"saved {' and '.join(map(str, e.saved))} (step {e.resume_from})"
        else:
            what = f"nothing new to save (seed {e.seed} resumes from step {e.resume_from})"
        print(f"interrupted by {signal.Signals(e.signum).name}: {what}; resume with: "
              f"{_resume_command(a, run_dir)}", file=sys.stderr, flush=True)
        return 128 + e.signum
    except StopNow as e:
        print(f"interrupted again by {signal.Signals(e.signum).name}: stopped without saving; "
              f"resume from the latest checkpoint with: {_resume_command(a, run_dir)}",
              file=sys.stderr, flush=True)
        return 128 + e.signum
    except KeyboardInterrupt:  # Ctrl-C before training began (the handlers not yet in place)
        print("interrupted by SIGINT before training began: nothing saved", file=sys.stderr)
        return 128 + signal.SIGINT
    print(f"training done in {time.perf_counter() - t0:.0f} s: {run_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
