"""Residual reinforcement learning on a scripted baseline (the config's ``residual`` section,
docs/training.md "Residual policy").

The learned policy does not command the blade directly: its action is a correction to the
action of an observation-only baseline (``envs.baselines``), with the policy's output ``r`` in
[-1, 1]: added, ``a = clip(a_base(o) + scale r(o))`` (form "additive"), or as a speed factor,
``a = clip(a_base(o) exp(scale r(o)))`` (form "multiplicative": the policy runs the baseline
faster or slower by up to e^scale, and its exploration noise is relative to the baseline's
speed, which keeps the slow approach's force signal, docs/training.md "Residual policy").
This is residual policy learning (Silver et al. 2018, "Residual Policy Learning",
arXiv:1812.06298; Johannink et al. 2019, "Residual Reinforcement Learning for Robot Control",
ICRA): the policy starts at the baseline's
behaviour (its action mean starts at zero) and PPO can only move it where the return is
higher, instead of first rediscovering how to find the bone without chipping it. Both parts
read the same raw observation, so the composed controller is a function of the observation
alone, as the baselines are; the report names the baseline, and the goal asks the composed
controller to beat it.

:class:`ResidualAction` is the training side (a wrapper: PPO's actions are the residuals),
:class:`ResidualController` the evaluation side (a trained policy's controller composed with
the baseline's); both compose through :func:`compose_action`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from analytics.validation import in_range
from envs.baselines import BASELINES, OBSERVATION_ONLY

__all__ = ["RESIDUAL_BASELINES", "RESIDUAL_FORMS", "compose_action", "start_at_baseline",
           "ResidualAction", "ResidualController"]

#: the baselines a residual may start from: the observation-only ones
RESIDUAL_BASELINES = OBSERVATION_ONLY
#: how a residual corrects the baseline's action (compose_action)
RESIDUAL_FORMS = ("additive", "multiplicative")


def _baseline(name: str, env: gym.Env):
    if name not in RESIDUAL_BASELINES:
        raise ValueError(f"residual baseline must be one of {list(RESIDUAL_BASELINES)}, "
                         f"got {name!r}")
    return BASELINES[name](env)


def _form(form: str) -> str:
    if form not in RESIDUAL_FORMS:
        raise ValueError(f"form must be one of {RESIDUAL_FORMS}, got {form!r}")
    return form


def compose_action(base: NDArray[np.floating], residual: NDArray[np.floating],
                   scale: NDArray[np.float64], space: gym.spaces.Box,
                   form: str = "additive") -> NDArray[np.float32]:
    """The action the environment receives, shape ``space.shape`` (``scale`` per action
    component), clipped to ``space``: ``base + scale * r`` (``form`` "additive") or ``base *
    exp(scale * r)`` ("multiplicative": a speed factor; a zero base action stays zero), with
    the residual ``r`` clipped to [-1, 1] first, as PPO's actions are to their space, so that
    ``scale`` bounds the correction."""
    r = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    base = np.asarray(base, dtype=np.float64)
    a = base + scale * r if _form(form) == "additive" else base * np.exp(scale * r)
    return np.clip(a, space.low, space.high).astype(np.float32)


def _scale(scale: Sequence[float]) -> NDArray[np.float64]:
    """(press, slice) residual scales, each in [0, 2]."""
    s = np.asarray(scale, dtype=np.float64)
    if s.shape != (2,):
        raise ValueError(f"scale must be a (press, slice) pair, got {scale!r}")
    for name, v in zip(("scale[0] (press)", "scale[1] (slice)"), s):
        in_range(name, float(v), 0.0, 2.0, low_open=False, high_open=False)
    return s


class ResidualAction(gym.Wrapper):
    """The environment as a residual policy sees it: :meth:`step` takes the residual ``r``
    (the action space stays the environment's Box [-1, 1]^2) and steps the environment with
    :func:`compose_action` of the ``baseline``'s action (a key of :data:`RESIDUAL_BASELINES`,
    default settings, on the last raw observation) and ``r``. ``scale``: the (press, slice)
    factors, each in [0, 2] (additive: 2 lets a residual turn any baseline action into any
    other; multiplicative: speed factors up to e^2; 0 leaves that component the baseline's).
    ``form``: a key of :data:`RESIDUAL_FORMS` (see :func:`compose_action`).
    ``info["base_action"]`` is the baseline's action of the step."""

    def __init__(self, env: gym.Env, baseline: str, scale: Sequence[float],
                 form: str = "additive"):
        super().__init__(env)
        self.baseline = _baseline(baseline, env)
        self.scale = _scale(scale)
        self.form = _form(form)
        self._obs: NDArray[np.float64] | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("ResidualAction.step called before reset")
        base = self.baseline.predict(self._obs)[0]
        obs, reward, terminated, truncated, info = self.env.step(
            compose_action(base, action, self.scale, self.action_space, self.form))
        self._obs = obs
        info["base_action"] = base
        return obs, reward, terminated, truncated, info


class ResidualController:
    """A trained residual policy as a ``training.rollout.Controller``: the ``policy``
    controller's action (raw observation -> residual) composed with the ``baseline``'s on the
    (single) environment ``env``, with the (press, slice) factors ``scale`` and the ``form`` of
    the correction (as :class:`ResidualAction`)."""

    def __init__(self, policy, env: gym.Env, baseline: str, scale: Sequence[float],
                 form: str = "additive"):
        self.policy, self.env = policy, env
        self.baseline = _baseline(baseline, env)
        self.scale = _scale(scale)
        self.form = _form(form)

    def reset(self) -> None:
        self.policy.reset()

    def __call__(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        return compose_action(self.baseline.predict(obs)[0], self.policy(obs), self.scale,
                              self.env.action_space, self.form)


def start_at_baseline(policy) -> None:
    """Zero the action head of a stable-baselines3 actor-critic ``policy`` (its
    ``action_net``), so that its action mean is 0 for every observation: the composed
    controller starts exactly at the baseline's behaviour. (SB3's own initialization, an
    orthogonal matrix of gain 0.01, gives residuals of a few hundredths, which already double
    the slope baseline's 0.04 approach speed.) The weights still receive gradients: the head's
    gradient is the advantage times the hidden features, which are not zero."""
    import torch

    with torch.no_grad():
        policy.action_net.weight.zero_()
        policy.action_net.bias.zero_()
