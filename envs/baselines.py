"""Scripted baselines for BladeCut-v0, with the policy interface of Stable-Baselines3:
``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``.

* :class:`PlungePolicy`: constant-velocity plunge to a nominal tissue thickness (measured by
  the encoder from the first contact), then withdrawal. It touches the bone whenever the tissue
  is thinner than the nominal thickness, and leaves tissue uncut when it is thicker.
* :class:`ForceThresholdPolicy`: constant-velocity plunge that stops and withdraws when the
  pressing force rises above its recent level by a threshold (the bone is much stiffer than the
  tissue, so contact with it shows as a sharp rise of the pressing force).
* :class:`TwoPhasePolicy`: full speed down to a safe encoder depth (below the thinnest tissue
  of the randomization), then slow enough for a touch not to chip the bone, withdrawing on a
  force rise.
* :class:`SlopePolicy`: full speed to a safe encoder depth, then a slow press, slower still
  and then withdrawing as the observed force slope against depth (the stiffening of the
  thinning layer above the bone) passes two thresholds.
* :class:`OraclePolicy`: knows the true tissue thickness and blade depth (privileged, read from
  the environment): presses to ``stop_margin`` above the bone, then withdraws. An upper bound,
  not a deployable controller.

The first four read the observation only (its layout from ``env.obs_slices``) and accept a batch
of observations (n_envs, obs_dim) as from a vectorized environment. All five end an episode the
environment's way, by withdrawing the blade above ``withdraw_height``; the decision to withdraw
is kept in the observation itself (a previous pressing action below -0.5; they withdraw at
-1), so they are stateless.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from analytics.validation import in_range

__all__ = ["PlungePolicy", "ForceThresholdPolicy", "TwoPhasePolicy", "SlopePolicy",
           "OraclePolicy", "BASELINES", "OBSERVATION_ONLY", "evaluate"]


class _ScriptedPolicy:
    """Common part: the observation layout, the press speed, :meth:`predict` over a batch."""

    def __init__(self, env, speed: float):
        self.env = env.unwrapped
        self.obs_slices = self.env.obs_slices
        self.speed = in_range("speed", speed, 0.0, 1.0, high_open=False)

    def _value(self, obs: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        return obs[self.obs_slices[name]]

    def _withdrawing(self, obs: NDArray[np.float64]) -> bool:
        # these policies withdraw at -1; -0.5, not 0, so that a policy cloned from them
        # (training.pretrain) and run with exploration noise does not read a noisy slow press
        # (0.04 +- 0.05) as its decision to withdraw
        return bool(self._value(obs, "previous_action")[0] < -0.5)

    def _action(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        """Press at ``speed`` until :meth:`_stop` says so, then withdraw at full speed."""
        a_z = -1.0 if (self._withdrawing(obs) or self._stop(obs)) else self.speed
        return np.array([a_z, 0.0], dtype=np.float32)

    def _stop(self, obs: NDArray[np.float64]) -> bool:
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style: the action (or a batch of actions, one per observation row) and
        ``state`` unchanged (these policies keep no state)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim == 1:
            return self._action(obs), state
        return np.stack([self._action(o) for o in obs]), state


class PlungePolicy(_ScriptedPolicy):
    """Press at ``speed`` (fraction of the maximum pressing speed, in (0, 1]) until the encoder
    depth since the first contact reaches ``nominal_thickness - stop_margin`` (m), then
    withdraw. Defaults: 5 mm nominal (the preset's tissue), 0.5 mm margin."""

    def __init__(self, env, nominal_thickness: float = 5e-3, stop_margin: float = 0.5e-3,
                 speed: float = 1.0):
        super().__init__(env, speed)
        self.nominal_thickness = in_range("nominal_thickness", nominal_thickness, 0.0, np.inf)
        self.stop_margin = in_range("stop_margin", stop_margin, 0.0, self.nominal_thickness,
                                    low_open=False)

    def _stop(self, obs):
        return bool(self._value(obs, "depth")[0] >= self.nominal_thickness - self.stop_margin)


class ForceThresholdPolicy(_ScriptedPolicy):
    """Press at ``speed`` (in (0, 1]); once the encoder depth since contact exceeds
    ``arm_depth`` (m, default 1 mm: past the cut initiation, where the force rises from 0 to
    the plateau within 1-2 periods, and past the 0.8 mm that the 4-period force history spans
    at full speed), stop and withdraw when
    the pressing force |F_z| exceeds the median |F_z| of the observation's force history (the
    cutting plateau; the median ignores single-period spikes) by more than ``rise`` N.

    Default ``rise`` 4 N: the largest period-to-period rise of the period-mean force in steady
    cutting at full speed is 0.3-3.3 N, and a touch of the bone at full speed shows as a rise
    of tens of newtons within the period; ``rise`` was chosen on the validation scenarios
    (docs/environment.md, "Baselines"). Needs ``force_history >= 1``.
    """

    def __init__(self, env, rise: float = 4.0, arm_depth: float = 1e-3, speed: float = 1.0):
        super().__init__(env, speed)
        if self.env.force_history < 1:
            raise ValueError("ForceThresholdPolicy needs an environment with force_history >= 1")
        self.rise = in_range("rise", rise, 0.0, np.inf)
        self.arm_depth = in_range("arm_depth", arm_depth, 0.0, np.inf, low_open=False)

    def _jump(self, obs) -> bool:
        """The pressing force rose by more than ``rise`` over the history's median."""
        f_now = abs(self._value(obs, "force")[0])
        plateau = np.median(np.abs(self._value(obs, "force_history")[0::3]))  # past F_z
        return bool(f_now - plateau > self.rise)

    def _stop(self, obs):
        return self._value(obs, "depth")[0] >= self.arm_depth and self._jump(obs)


class TwoPhasePolicy(ForceThresholdPolicy):
    """Full ``speed`` down to the encoder depth ``safe_depth`` (m since the first contact),
    then ``slow_speed`` (fractions of the maximum pressing speed), withdrawing on a force rise
    of more than ``rise`` N over the history's median (as :class:`ForceThresholdPolicy`).

    Default ``safe_depth`` 2.5 mm: the thinnest tissue of the default randomization is 3 mm,
    and the cut front runs up to ~0.5 mm ahead of the edge near the bone; ``slow_speed`` 0.01
    (0.2 mm/s: a touch then meets the drive's kv v = 0.5 N plus its integral ramp of
    0.05 N/ms, below the chip force of most bones, 0.77-3.07 N; at 2 mm/s 92% of the touches
    chip); ``rise`` 0.3 N. Both chosen on the validation scenarios for the chip task
    (docs/environment.md, "Baselines"); at 0.2 mm/s the 0.3 N rise trips before the bone."""

    def __init__(self, env, safe_depth: float = 2.5e-3, slow_speed: float = 0.01,
                 rise: float = 0.3, speed: float = 1.0):
        super().__init__(env, rise=rise, arm_depth=0.0, speed=speed)
        self.safe_depth = in_range("safe_depth", safe_depth, 0.0, np.inf, low_open=False)
        self.slow_speed = in_range("slow_speed", slow_speed, 0.0, 1.0, high_open=False)

    def _action(self, obs):
        a = super()._action(obs)
        if a[0] > 0.0 and self._value(obs, "depth")[0] >= self.safe_depth:
            a[0] = self.slow_speed
        return a

    def _stop(self, obs):
        return self._value(obs, "depth")[0] >= self.safe_depth and self._jump(obs)


class SlopePolicy(_ScriptedPolicy):
    """Full ``fast_speed`` down to the encoder depth ``safe_depth`` (m since the first
    contact), then ``speed``, then ``approach_speed`` (fractions of the maximum pressing speed)
    once the observation's ``force_slope`` over ``window`` (m, one of the environment's
    ``force_slope_windows``) exceeds ``approach_slope`` (N/m), withdrawing when both that slope
    and the one over the shortest window exceed ``slope`` (N/m): the short window confirms a
    rise the long one averages, and the long one a rise that may be noise in the short one.
    The slopes are read once the depth exceeds ``safe_depth`` + ``window``, so that the window
    holds none of the fast travel: the force falls by ~0.3 N with the speed (20 to 2 mm/s),
    which a window across the change reads as a negative slope.

    The remaining layer stiffens as it thins: the 0.5 mm slope at `train` is about 0.3 N/mm
    with 2 mm of tissue left, 0.47 at 0.5 mm and 0.83 at 0.25 mm (docs/environment.md, "Force
    slope"). Defaults ``safe_depth`` 2 mm at ``fast_speed`` 1 (the thinnest tissue of the
    default randomization is 3 mm), ``speed`` 0.1 (2 mm/s), ``window`` 0.5 mm,
    ``approach_slope`` 0.45 N/mm, ``approach_speed`` 0.04 (0.8 mm/s), ``slope`` 0.8 N/mm,
    chosen on the validation scenarios (docs/environment.md, "Baselines"). Stateless: the
    slope is the observation's (it used to be refitted here from a record of past readings,
    which the observation now carries)."""

    def __init__(self, env, slope: float = 0.8e3, window: float = 0.5e-3,
                 speed: float = 0.1, safe_depth: float = 2e-3, fast_speed: float = 1.0,
                 approach_slope: float = 0.45e3, approach_speed: float = 0.04):
        super().__init__(env, speed)
        self.slope = in_range("slope", slope, 0.0, np.inf)
        windows = self.env.force_slope_windows
        if window not in windows:
            raise ValueError(f"window must be one of the environment's force_slope_windows "
                             f"{list(windows)}, got {window!r}")
        self.window = float(window)
        self._k = windows.index(window)
        self._short = int(np.argmin(windows))
        self.safe_depth = in_range("safe_depth", safe_depth, 0.0, np.inf, low_open=False)
        self.fast_speed = in_range("fast_speed", fast_speed, 0.0, 1.0, high_open=False)
        self.approach_slope = in_range("approach_slope", approach_slope, 0.0, np.inf)
        self.approach_speed = in_range("approach_speed", approach_speed, 0.0, 1.0,
                                       high_open=False)

    def _slopes(self, obs) -> tuple[float, float]:
        """The force slopes over the window and the shortest window, N/m (0 until the window
        is past safe_depth)."""
        if self._value(obs, "depth")[0] < self.safe_depth + self.window:
            return 0.0, 0.0
        s = self._value(obs, "force_slope")
        return float(s[self._k]), float(s[self._short])

    def _action(self, obs):
        a = super()._action(obs)
        if a[0] > 0.0:
            if self._value(obs, "depth")[0] < self.safe_depth:
                a[0] = self.fast_speed
            elif self._slopes(obs)[0] > self.approach_slope:
                a[0] = self.approach_speed
        return a

    def _stop(self, obs):
        return min(self._slopes(obs)) > self.slope


class OraclePolicy(_ScriptedPolicy):
    """Privileged: reads the true tissue thickness, blade depth and cutting force from the
    (single, unwrapped) environment; presses at ``speed`` (in (0, 1]) towards the depth
    ``thickness - stop_margin`` (m, default 0.1 mm), commanding at most the speed that closes
    the remaining gap in one control period (the drives track the commanded speed), and
    withdraws once within
    ``tolerance`` (m, default 10 um) of the target. ``predict`` takes single observations."""

    def __init__(self, env, stop_margin: float = 0.1e-3, tolerance: float = 10e-6,
                 speed: float = 1.0):
        super().__init__(env, speed)
        self.stop_margin = in_range("stop_margin", stop_margin, 0.0, np.inf)
        self.tolerance = in_range("tolerance", tolerance, 0.0, np.inf)

    def _gap(self) -> float:
        e = self.env
        return e.episode_parameters["tissue_thickness"] - self.stop_margin - e.blade_depth

    def _stop(self, obs):
        return self._gap() <= self.tolerance

    def _action(self, obs):
        a = super()._action(obs)
        if a[0] > 0.0:
            e = self.env
            a[0] = min(self.speed, self._gap() / e.dt / e.max_press_speed)
        return a

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 1:
            raise ValueError("OraclePolicy reads one environment's state: observation must be "
                             f"a single observation (ndim 1), got ndim {obs.ndim}")
        return super().predict(obs, state, episode_start, deterministic)


#: the baselines by name (constructors taking the environment)
BASELINES = {"plunge": PlungePolicy, "threshold": ForceThresholdPolicy,
             "two_phase": TwoPhasePolicy, "slope": SlopePolicy, "oracle": OraclePolicy}
#: the baselines that read the observation alone (the oracle reads the simulator's state,
#: which a deployable controller cannot): the ones a policy may be cloned from or built on
OBSERVATION_ONLY = tuple(k for k in BASELINES if k != "oracle")


def evaluate(env, policy, episodes: int = 20, seed: int = 0) -> dict[str, float]:
    """Run ``policy`` for ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...: randomized
    parameters) on the (single) environment ``env``. Returns the mean return, the fractions of
    episodes that touched and that chipped the bone, the mean cut fraction (cut depth / tissue
    thickness), the success rate (``info["is_success"]`` at the end) and the mean episode
    length in steps."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    stats = {"return": 0.0, "bone_touched": 0.0, "bone_chipped": 0.0, "cut_fraction": 0.0,
             "success": 0.0, "steps": 0.0}
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            obs, r, terminated, truncated, info = env.step(policy.predict(obs)[0])
            done = terminated or truncated
            stats["return"] += r
            stats["steps"] += 1
        stats["bone_touched"] += info["bone_touched"]
        stats["bone_chipped"] += info["bone_chipped"]
        stats["cut_fraction"] += info["cut_depth"] / info["tissue_thickness"]
        stats["success"] += info["is_success"]
    return {k: v / episodes for k, v in stats.items()}


def main(argv: list[str] | None = None) -> int:
    """``python -m envs.baselines [--fidelity fast] [--episodes 20] [--terminate-on chip]``: a
    table of the baselines on BladeCut-v0 (default parameter randomization), the episode ending
    on the bone event ``--terminate-on`` ("chip", the default; "touch"; "none")."""
    import argparse

    import gymnasium as gym

    import envs  # noqa: F401  (registers BladeCut-v0)
    from analytics.argtypes import integer
    from envs.tissue.presets import FIDELITIES

    ap = argparse.ArgumentParser(prog="python -m envs.baselines",
                                 description="Evaluate the scripted BladeCut-v0 baselines: a "
                                             "table of mean return, touch and chip rates, cut "
                                             "fraction, success rate and episode length.")
    ap.add_argument("--fidelity", default="fast", choices=sorted(FIDELITIES),
                    help="cutting-model preset (default %(default)s)")
    ap.add_argument("--episodes", type=integer(1), default=20,
                    help="episodes per baseline, >= 1 (default %(default)s)")
    ap.add_argument("--seed", type=integer(0), default=0,
                    help="seed of the first episode; episode i uses seed + i (default "
                         "%(default)s)")
    ap.add_argument("--terminate-on", choices=("chip", "touch", "none"), default="chip",
                    help="the bone event that ends an episode (default %(default)s)")
    a = ap.parse_args(argv)
    end = None if a.terminate_on == "none" else a.terminate_on
    print(f"# BladeCut-v0 {a.fidelity}, {a.episodes} episodes (seeds {a.seed}...), "
          f"terminate_on={end!r}")
    print("| baseline | return | bone touched | bone chipped | cut fraction | success | steps |")
    print("|---|---|---|---|---|---|---|")
    env = gym.make("BladeCut-v0", fidelity=a.fidelity, terminate_on=end)
    for name, cls in BASELINES.items():
        s = evaluate(env, cls(env), a.episodes, a.seed)
        print(f"| {name} | {s['return']:.2f} | {s['bone_touched']:.0%} | "
              f"{s['bone_chipped']:.0%} | {s['cut_fraction']:.3f} | {s['success']:.0%} | "
              f"{s['steps']:.0f} |", flush=True)
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
