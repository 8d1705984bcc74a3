"""One history per run folder: the records of a seed's training (Monitor files, validation
evaluations, best models) read against cumulative environment steps, and cut back to the step
a resumed run continues from.

A run resumes from a checkpoint (or an interrupted checkpoint) at step ``k``; whatever the
folder recorded after ``k`` belongs to a branch the resumed run discards. :func:`cut_back`
removes it, so that after a resume every file describes the history the model continues:

* ``eval/evaluations.npz``: the evaluations at timesteps <= k are kept;
* ``best/``: the best model of the kept evaluations (restored from ``best/history/``, where
  every new best is kept with its VecNormalize statistics), or none if no evaluation is kept;
* ``monitor/<i>.monitor.csv``: the episodes that ended at step <= k are kept.

Steps are environment steps summed over the ``n_envs`` environments (SB3's ``num_timesteps``).
A training episode's step is ``run_steps``, the run's step count at the episode's end, a column
of the Monitor files (:class:`RunSteps`): the environments step in lockstep, so after ``s``
steps of each of the ``n_envs`` environments the run is at step ``n_envs * s``.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

__all__ = ["RunSteps", "RUN_STEPS", "best_history_paths", "monitor_episodes",
           "monitor_time_offset", "cut_back"]

#: the Monitor column (and ``info`` key) of the run's step count at an episode's end
RUN_STEPS = "run_steps"


class RunSteps(gym.Wrapper):
    """Puts the run's step count into ``info[RUN_STEPS]`` at every step: ``n_envs`` times the
    steps of this environment, counted from ``start`` (the run's step at construction, a
    multiple of ``n_envs``), for the Monitor around it (``info_keywords=(RUN_STEPS,)``)."""

    def __init__(self, env: gym.Env, n_envs: int, start: int):
        super().__init__(env)
        if start % n_envs:
            raise ValueError(f"start must be a multiple of n_envs = {n_envs}, got {start}")
        self.n_envs, self._steps = n_envs, start // n_envs

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        info[RUN_STEPS] = self.n_envs * self._steps
        return obs, reward, terminated, truncated, info


def monitor_episodes(path: Path, n_envs: int) -> tuple[str, pd.DataFrame]:
    """The header line (``#{...}``) and the episodes of one Monitor file: columns ``r``
    (return), ``l`` (length), ``t`` (wall time, s) and ``run_steps``. A file written before
    the column existed (never resumed then) gets it as ``n_envs`` times the cumulative length."""
    with Path(path).open() as f:
        header = f.readline()
        df = pd.read_csv(f)
    if RUN_STEPS not in df:
        df[RUN_STEPS] = n_envs * np.cumsum(df["l"].to_numpy())
    return header, df


def monitor_time_offset(path: Path) -> float:
    """The wall time (s) of the last episode of a Monitor file (0 if none): a resumed Monitor
    counts its time from there, so that ``t`` keeps increasing."""
    if not Path(path).is_file():
        return 0.0
    _, df = monitor_episodes(path, 1)
    return float(df["t"].iloc[-1]) if len(df) else 0.0


#: the names of :func:`best_history_paths`
_HISTORY_FILE = re.compile(r"(?:best_model|vecnormalize)_(\d+)_steps\.(?:zip|pkl)")


def best_history_paths(best_dir: Path, steps: int) -> tuple[Path, Path]:
    """(model, VecNormalize statistics) of the best model found at ``steps`` in the kept copies
    of ``best_dir/history``."""
    h = Path(best_dir) / "history"
    return h / f"best_model_{steps}_steps.zip", h / f"vecnormalize_{steps}_steps.pkl"


def _best_step(timesteps: np.ndarray, results: np.ndarray) -> int | None:
    """The timestep of EvalCallback's best evaluation (the first strict maximum of the mean
    return over the validation scenarios), None without evaluations."""
    if not timesteps.size:
        return None
    return int(timesteps[int(np.argmax(results.mean(axis=1)))])


def _cut_evaluations(npz: Path, step: int) -> tuple[int | None, int | None]:
    """Keep the evaluations at timesteps <= step; returns the best evaluation's timestep
    before and after the cut."""
    with np.load(npz) as d:
        data: dict[str, Any] = {k: d[k] for k in d.files}
    before = _best_step(data["timesteps"], data["results"])
    keep = data["timesteps"] <= step
    for k, v in data.items():
        if v.shape[:1] == keep.shape:  # (successes is empty when no is_success is reported)
            data[k] = v[keep]
    np.savez(npz, **data)
    return before, _best_step(data["timesteps"], data["results"])


def _cut_best(best_dir: Path, step: int, before: int | None, after: int | None) -> None:
    """Remove the kept copies of best models found after ``step``; if the best model was one
    of them, put back the best of the kept record (``after``; none if nothing is kept)."""
    history = best_dir / "history"
    if history.is_dir():
        for f in history.iterdir():
            m = _HISTORY_FILE.fullmatch(f.name)
            if m and int(m.group(1)) > step:
                f.unlink()
    if before is None or before <= step:
        return
    for f in ("best_model.zip", "vecnormalize.pkl"):
        (best_dir / f).unlink(missing_ok=True)
    if after is None:
        return
    model, vn = best_history_paths(best_dir, after)
    if not model.is_file():
        raise ValueError(f"cannot resume: the best model of the kept validation record "
                         f"(step {after}), {model}, is missing")
    shutil.copyfile(model, best_dir / "best_model.zip")
    if vn.is_file():
        shutil.copyfile(vn, best_dir / "vecnormalize.pkl")


def _cut_monitor(path: Path, step: int, n_envs: int) -> None:
    header, df = monitor_episodes(path, n_envs)
    with path.open("w") as f:
        f.write(header)
        df[df[RUN_STEPS] <= step].to_csv(f, index=False)


def cut_back(seed_dir: Path, step: int, n_envs: int) -> None:
    """Remove from the seed folder ``seed_dir`` everything recorded after ``step`` (module
    docstring); Monitor files are rewritten with the ``run_steps`` column."""
    seed_dir = Path(seed_dir)
    npz = seed_dir / "eval" / "evaluations.npz"
    if npz.is_file():
        _cut_best(seed_dir / "best", step, *_cut_evaluations(npz, step))
    for m in sorted((seed_dir / "monitor").glob("*.monitor.csv")):
        _cut_monitor(m, step, n_envs)

