"""Fixed scenario sets: the validation set (model selection, tuning) and the held-out test set.

A scenario fixes every randomized parameter of BladeCut-v0 (``envs.bladecut_v0.RANDOMIZED``)
through ``reset(options=...)`` and the reset seed (which then only drives the force-sensor
noise). Both sets are functions of their size and of the environment's parameter ranges alone:

* **test**: the tissue thicknesses are evenly spaced over the whole range, both ends included
  (``linspace``); every other parameter is a stratified draw (one value per equal-width stratum
  of its range, strata shuffled) from a generator seeded with :data:`TEST_SEED`; reset seeds
  ``TEST_SEED + i``.
* **validation**: every parameter, the thickness included, a stratified draw from a generator
  seeded with :data:`VALIDATION_SEED`; reset seeds ``VALIDATION_SEED + i``.

Training episodes draw their parameters at random (the environment's own randomization from the
training seed), so neither set is ever trained on by construction; the two sets share no reset
seed and (with probability one) no parameter value.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from envs.bladecut_v0 import RANDOMIZED, BladeCutEnv

__all__ = ["Scenario", "ScenarioCycle", "TEST_SEED", "VALIDATION_SEED", "parameter_ranges",
           "scenario_set"]

#: seed of the validation set (generator and first reset seed)
VALIDATION_SEED = 1_000_000
#: seed of the test set (generator and first reset seed)
TEST_SEED = 2_000_000


@dataclass(frozen=True)
class Scenario:
    """One evaluation episode: ``reset(seed=seed, options=options)``.

    index : position in its set. seed : reset seed. options : every randomized parameter
    (name -> value, SI units: tissue_thickness in m, tau_c in Pa, G_c in J/m^2, force_noise in N).
    """

    index: int
    seed: int
    options: Mapping[str, float]

    @property
    def thickness(self) -> float:
        """Tissue thickness above the bone, m."""
        return self.options["tissue_thickness"]


def parameter_ranges(env_kwargs: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """(low, high) of every randomized parameter for the environment built with ``env_kwargs``
    (its ``*_range`` arguments, else BladeCutEnv's defaults), in :data:`RANDOMIZED` order."""
    params = inspect.signature(BladeCutEnv.__init__).parameters
    out = {}
    for name in RANDOMIZED:
        arg = "thickness_range" if name == "tissue_thickness" else f"{name}_range"
        lo, hi = env_kwargs.get(arg, params[arg].default)
        out[name] = (float(lo), float(hi))
    return out


def _stratified(rng: np.random.Generator, n: int, lo: float, hi: float) -> np.ndarray:
    """(n,) values, one uniform in each of n equal strata of [lo, hi], in random order."""
    u = (rng.permutation(n) + rng.uniform(size=n)) / n
    return lo + u * (hi - lo)


def scenario_set(kind: str, n: int, env_kwargs: Mapping[str, Any]) -> list[Scenario]:
    """The ``n`` scenarios of the ``kind`` set ("validation" or "test", module docstring) for
    the environment built with ``env_kwargs``; the test set is sorted by thickness."""
    if kind not in ("validation", "test"):
        raise ValueError(f"kind must be 'validation' or 'test', got {kind!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n (number of scenarios) must be an integer >= 1, got {n!r}")
    seed = TEST_SEED if kind == "test" else VALIDATION_SEED
    rng = np.random.default_rng(seed)
    values = {}
    for name, (lo, hi) in parameter_ranges(env_kwargs).items():
        if kind == "test" and name == "tissue_thickness":
            values[name] = np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
        else:
            values[name] = _stratified(rng, n, lo, hi)
    return [Scenario(i, seed + i, {k: float(v[i]) for k, v in values.items()})
            for i in range(n)]


class ScenarioCycle(gym.Wrapper):
    """Runs the given scenarios in order, one per ``reset`` (cycling), whatever seed or options
    the caller passes: how SB3's EvalCallback, which resets without either, evaluates on a fixed
    set. :meth:`restart` goes back to the first scenario (before each evaluation)."""

    def __init__(self, env: gym.Env, scenarios: Sequence[Scenario]):
        super().__init__(env)
        if not scenarios:
            raise ValueError("scenarios must not be empty")
        self.scenarios = list(scenarios)
        self._next = 0

    def restart(self) -> None:
        """The next reset runs the first scenario."""
        self._next = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        s = self.scenarios[self._next % len(self.scenarios)]
        self._next += 1
        return self.env.reset(seed=s.seed, options=dict(s.options))
