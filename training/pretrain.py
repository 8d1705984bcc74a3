"""Behaviour-cloning warm start of a PPO policy from a scripted baseline (the config's
``pretrain`` section, docs/training.md "Warm start").

From scratch, PPO on BladeCut-v0 finds the bone by chipping it: its exploration noise at full
pressing speed makes nearly every approach a chip, and the policy either learns the plunge or
a blind, slow cut. A warm start gives it the behaviour of an observation-only baseline first
(the observation holds everything that baseline reads, so the policy can represent it), and
PPO then improves on that. It is "RL from demonstrations": the report says which baseline the
policy started from, and the goal asks the learned policy to beat that baseline.

Steps: :func:`collect` runs the baseline on freshly randomized training episodes (not the
validation or test scenarios); :func:`warm_start` fits the policy's action mean to the
baseline's actions (mean squared error; the exploration noise ``log_std`` is left as
configured) and its value head to the episodes' discounted returns-to-go, in the
normalization PPO will see: the VecNormalize statistics are first updated with the
demonstrations, as if PPO had collected them. Cloning alone drifts: the withdrawal is one
decision an episode, and a policy that takes it a little late meets states the baseline never
showed it. DAgger (Ross, Gordon & Bagnell 2011) removes that: in each further round the
policy runs its own episodes (with its exploration noise: the states PPO's rollouts reach),
the baseline labels the states it reached, and the fit goes on over all labels. The value is
then fitted again to the returns of the last round's episodes: PPO's first advantages need
the value of the policy it starts from, sampled, not the baseline's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from envs.baselines import BASELINES
from training.config import RunConfig
from training.rollout import make_env

__all__ = ["Demonstrations", "collect", "warm_start", "PRETRAIN_SEED"]

#: first reset seed of the demonstration episodes (apart from the validation and test sets'
#: 1_000_000 and 2_000_000 and from the training envs' seeds 0..n_envs-1 + seed)
PRETRAIN_SEED = 3_000_000


@dataclass
class Demonstrations:
    """Transitions labelled by a baseline: raw observations (n, obs_dim), the baseline's
    actions (n, 2), rewards (n,) and ``ends`` (n,): True where an episode ended (terminated or
    truncated); ``episodes``: how many episodes were started (the next one's index)."""

    obs: NDArray[np.float64]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float64]
    ends: NDArray[np.bool_]
    episodes: int


def collect(config: RunConfig, baseline: str, steps: int, seed: int,
            actor: Callable[[NDArray[np.float64]], NDArray[np.float32]] | None = None,
            first_episode: int = 0) -> Demonstrations:
    """``steps`` env steps of the configuration's training environment labelled with the
    actions of the observation-only ``baseline`` (a key of ``envs.baselines.BASELINES`` but the
    oracle; these baselines are functions of the observation alone, so they can label any
    state). The steps taken are the baseline's own, or with ``actor`` (raw observation ->
    action) the actor's: DAgger's rounds, which label the states the learned policy reaches.
    Episodes are reset with seeds PRETRAIN_SEED + 100_000 seed + first_episode + k; the last,
    unfinished episode is dropped."""
    env = make_env(config)
    policy = BASELINES[baseline](env)
    obs_l, act_l, rew_l, end_l = [], [], [], []
    base = PRETRAIN_SEED + 100_000 * seed + first_episode
    k = 0
    obs, _ = env.reset(seed=base)
    kept = 0
    while len(obs_l) < steps:
        a = policy.predict(obs)[0]
        obs_l.append(obs)
        act_l.append(a)
        obs, r, term, trunc, _ = env.step(a if actor is None else actor(obs))
        rew_l.append(r)
        end_l.append(term or trunc)
        if term or trunc:
            kept = len(obs_l)
            k += 1
            obs, _ = env.reset(seed=base + k)
    env.close()
    if kept == 0:
        raise ValueError(f"pretrain.steps = {steps} does not hold one whole episode of the "
                         f"{baseline!r} baseline")
    return Demonstrations(np.array(obs_l[:kept]), np.array(act_l[:kept], dtype=np.float32),
                          np.array(rew_l[:kept]), np.array(end_l[:kept]), k)


def _discounted_so_far(rewards: NDArray[np.float64], ends: NDArray[np.bool_],
                       gamma: float) -> NDArray[np.float64]:
    """The running discounted return from each episode's start (what VecNormalize's reward
    statistics track: ``ret = gamma ret + r``, reset at an episode's end)."""
    out = np.empty_like(rewards)
    acc = 0.0
    for t in range(rewards.shape[0]):
        acc = gamma * acc + rewards[t]
        out[t] = acc
        if ends[t]:
            acc = 0.0
    return out


def _returns_to_go(rewards: NDArray[np.float64], ends: NDArray[np.bool_],
                   gamma: float) -> NDArray[np.float64]:
    """Discounted sum of the rewards from each step to its episode's end."""
    g = np.zeros_like(rewards)
    acc = 0.0
    for t in range(rewards.shape[0] - 1, -1, -1):
        if ends[t]:
            acc = 0.0
        acc = rewards[t] + gamma * acc
        g[t] = acc
    return g


def _fit(policy, x, a, g, epochs: int, batch_size: int, opt, gen) -> None:
    """Minibatch Adam on the action mean's squared error to ``a`` and the value's squared
    error to ``g`` (relative to its standard deviation); either may be None (not fitted)."""
    n = x.shape[0]
    g_scale = (float(g.std()) or 1.0) if g is not None else 1.0
    policy.set_training_mode(True)
    for _ in range(epochs):
        for idx in torch.randperm(n, generator=gen).split(batch_size):
            loss = torch.zeros(())
            if a is not None:
                mean = policy.get_distribution(x[idx]).distribution.mean
                loss = loss + ((mean - a[idx]) ** 2).mean()
            if g is not None:
                value = policy.predict_values(x[idx]).squeeze(-1)
                loss = loss + (((value - g[idx]) / g_scale) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.set_training_mode(False)


def warm_start(model: Any, venv: Any, config: RunConfig, seed: int) -> dict[str, float]:
    """Fit ``model``'s (PPO, MlpPolicy) action mean to the configuration's ``pretrain``
    baseline and its value to the baseline's discounted returns-to-go, after updating
    ``venv``'s VecNormalize statistics with the baseline's episodes (when it normalizes); then
    ``rounds`` - 1 DAgger rounds: the policy's own episodes, sampled with its exploration noise
    as PPO's rollouts will be, labelled by the baseline, join the action data and the fit goes
    on; the value is then refitted to the returns of the last round's episodes (the cloned
    policy's own). Returns the fit: the action RMS error over all labelled states, the value
    RMS error relative to the returns' standard deviation, the counts."""
    spec = config.pretrain
    gamma = config.ppo["gamma"]
    demo = collect(config, spec["baseline"], spec["steps"], seed)
    normalize = (lambda o: o)
    rewards = demo.rewards
    if hasattr(venv, "obs_rms"):  # VecNormalize: its statistics as if PPO had seen the demos
        if venv.norm_obs:
            venv.obs_rms.update(demo.obs)
        if venv.norm_reward:
            venv.ret_rms.update(_discounted_so_far(demo.rewards, demo.ends, gamma))
        normalize = venv.normalize_obs
        rewards = venv.normalize_reward(demo.rewards)
    policy = model.policy
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    opt = torch.optim.Adam(params, lr=spec["learning_rate"])
    gen = torch.Generator().manual_seed(seed)

    def tensor(v):
        return torch.as_tensor(v, dtype=torch.float32)

    x, a = tensor(normalize(demo.obs)), tensor(demo.actions)
    g = tensor(_returns_to_go(rewards, demo.ends, gamma))
    _fit(policy, x, a, g, spec["epochs"], spec["batch_size"], opt, gen)
    xv, gv = x, g
    episodes = demo.episodes

    def actor(obs):  # PPO's own sampling: the states its rollouts will reach, noise and all
        return model.predict(normalize(obs), deterministic=False)[0]

    for _ in range(spec["rounds"] - 1):
        more = collect(config, spec["baseline"], spec["steps"], seed, actor, episodes)
        episodes += more.episodes
        x = torch.cat([x, tensor(normalize(more.obs))])
        a = torch.cat([a, tensor(more.actions)])
        _fit(policy, x, a, None, spec["epochs"], spec["batch_size"], opt, gen)
    if spec["rounds"] > 1:
        # the value PPO's first advantages need is the cloned policy's, sampled, not the
        # baseline's: fitted to the returns of the last round's own episodes
        rv = venv.normalize_reward(more.rewards) if hasattr(venv, "ret_rms") else more.rewards
        xv = x[-more.obs.shape[0]:]
        gv = tensor(_returns_to_go(rv, more.ends, gamma))
        _fit(policy, xv, None, gv, spec["epochs"], spec["batch_size"], opt, gen)
    with torch.no_grad():
        mean = torch.clamp(policy.get_distribution(x).distribution.mean, -1.0, 1.0)
        value = policy.predict_values(xv).squeeze(-1)
    return {"labelled_states": float(x.shape[0]), "episodes": float(episodes),
            "action_rms": float(((mean - a) ** 2).mean().sqrt()),
            "value_rms_rel": float(((value - gv) ** 2).mean().sqrt()) / (float(gv.std()) or 1.0)}
