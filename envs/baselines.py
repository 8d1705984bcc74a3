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
* :class:`SlopePolicy`: full speed to a safe encoder depth, then a slow press that withdraws
  when the force's slope against depth (the stiffening of the thinning layer above the bone)
  exceeds a threshold.
* :class:`OraclePolicy`: knows the true tissue thickness and blade depth (privileged, read from
  the environment): presses to ``stop_margin`` above the bone, then withdraws. An upper bound,
  not a deployable controller.

The first four read the observation only (its layout from ``env.obs_slices``) and accept a batch
of observations (n_envs, obs_dim) as from a vectorized environment. All five end an episode the
environment's way, by withdrawing the blade above ``withdraw_height``; the decision to withdraw
is kept in the observation itself (a negative previous pressing action), so they are stateless
(except :class:`SlopePolicy`, whose depth window is longer than the force history).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from analytics.validation import in_range

__all__ = ["PlungePolicy", "ForceThresholdPolicy", "TwoPhasePolicy", "SlopePolicy",
           "OraclePolicy", "BASELINES", "evaluate"]


class _ScriptedPolicy:
    """Common part: the observation layout, the press speed, :meth:`predict` over a batch."""

    def __init__(self, env, speed: float):
        self.env = env.unwrapped
        self.obs_slices = self.env.obs_slices
        self.speed = in_range("speed", speed, 0.0, 1.0, high_open=False)

    def _value(self, obs: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        return obs[self.obs_slices[name]]

    def _withdrawing(self, obs: NDArray[np.float64]) -> bool:
        return bool(self._value(obs, "previous_action")[0] < 0.0)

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
    contact), then ``speed`` (fractions of the maximum pressing speed), withdrawing when the
    slope of the pressing force against the encoder depth, fitted by least squares over the
    last ``window`` (m) of the slow travel (the periods that followed a slow command), exceeds
    ``slope`` (N/m); the fit starts once the depth exceeds max(``arm_depth``, ``safe_depth``) +
    ``window`` (past the cut initiation and the change of speed).

    The remaining layer stiffens as it thins: the converged model's slope is about 0.25 N/mm
    with more than 1.5 mm left, 0.5-0.7 N/mm at 1.5-0.5 mm and 2-4 N/mm below 0.5 mm
    (docs/cutting.md). Defaults ``speed`` 0.1 (2 mm/s), ``window`` 0.3 mm, ``slope`` 1.2 N/mm
    (1.2e3 N/m), ``arm_depth`` 0.5 mm, ``safe_depth`` 2 mm at ``fast_speed`` 1 (the thinnest
    tissue of the default randomization is 3 mm, and the slope rises over the last 1.5 mm),
    chosen on the validation scenarios (docs/environment.md, "Baselines"); ``safe_depth`` 0
    presses at ``speed`` from the start. The fit needs more than the observation's force
    history, so this policy keeps (depth, force) per environment of a batch; a new episode is
    recognised by its first observation (no contact, zero previous action)."""

    def __init__(self, env, slope: float = 1.2e3, window: float = 0.3e-3,
                 arm_depth: float = 0.5e-3, speed: float = 0.1, safe_depth: float = 2e-3,
                 fast_speed: float = 1.0):
        super().__init__(env, speed)
        self.slope = in_range("slope", slope, 0.0, np.inf)
        self.window = in_range("window", window, 0.0, np.inf)
        self.arm_depth = in_range("arm_depth", arm_depth, 0.0, np.inf, low_open=False)
        self.safe_depth = in_range("safe_depth", safe_depth, 0.0, np.inf, low_open=False)
        self.fast_speed = in_range("fast_speed", fast_speed, 0.0, 1.0, high_open=False)
        self._tracks: dict[int, list[tuple[float, float]]] = {}
        self._row = 0

    def _action(self, obs):
        a = super()._action(obs)
        if a[0] > 0.0 and self._value(obs, "depth")[0] < self.safe_depth:
            a[0] = self.fast_speed
        return a

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim == 1:
            self._row = 0
            return self._action(obs), state
        out = []
        for i, o in enumerate(obs):
            self._row = i
            out.append(self._action(o))
        return np.stack(out), state

    def _stop(self, obs):
        depth = float(self._value(obs, "depth")[0])
        fresh = (self._value(obs, "contact")[0] == 0.0
                 and not np.any(self._value(obs, "previous_action")))
        track = self._tracks.setdefault(self._row, [])
        # the fit takes the slow press only: the force changes with the speed (observed +0.3 N
        # from 20 to 2 mm/s), which a window across the change would read as a slope
        slow = abs(float(self._value(obs, "previous_action")[0]) - self.speed) < 1e-6
        if fresh or not slow:
            track.clear()
            return False
        track.append((depth, abs(float(self._value(obs, "force")[0]))))
        if depth < max(self.arm_depth, self.safe_depth) + self.window:
            return False
        while track and track[0][0] < depth - self.window:
            track.pop(0)
        d, f = np.array(track).T
        if len(d) < 3 or np.ptp(d) < 0.9 * self.window:  # (a full window: noise)
            return False
        return bool(np.polyfit(d, f, 1)[0] > self.slope)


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
