"""Benchmark of the BladeCut-v0 environment: env steps per second, reset time, where the step
time goes, and Gymnasium's HalfCheetah-v5 measured in the same run as the reference.

Rows (single process, one core: OMP/OPENBLAS threads = 1, set below; every env made with
``gymnasium.make``, i.e. with its wrappers):

* ``random``: uniform random actions (``action_space.sample()``, seeded), resetting at every
  episode end, parameters randomized at every reset (as in training);
* ``oracle``: the OraclePolicy baseline (press through the tissue to 0.1 mm above the bone,
  withdraw): the cost of steps that actually cut;
* HalfCheetah-v5 with random actions: measured before the first row and after each (a third
  of a row's time), so that each row's ratio is to the reference beside it (the mean of the
  two around it): this host's speed drifts several-fold within minutes.

Steps per second count the time inside ``step()`` only: the action is drawn before the timer
starts (Gymnasium's ``Box.sample()`` alone takes ~40 us here, about half a HalfCheetah step); the
"with actions" column adds the draw back (Gymnasium's ``utils.performance.benchmark_step`` counts
it, and the resets too). Resets are timed apart: "cold" builds a new coupled model (a new tissue
configuration: the usual case with randomization), "warm" takes it from the model cache
(parameters fixed by ``reset(options=...)``). The step time is split into
the FE model (``TissueModel.step``, probes included), the rest of the coupling (MuJoCo substeps,
tangent updates, sensors) and the environment itself (observation, reward, info, wrappers).

A second table times PPO end to end (SB3 PPO, 2 environments in a DummyVecEnv, MLP 64-64,
n_steps 512: rollouts and updates) on BladeCut-v0 against the same PPO on HalfCheetah-v5, run
before the first fidelity and after each (the ratio to the two beside it).

Usage: python benchmarks/bench_env.py [--seconds S] [--quick] [--ppo-steps N]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import envs  # noqa: E402,F401  (registers BladeCut-v0)
from envs.baselines import OraclePolicy  # noqa: E402
from envs.blade_mujoco import CoupledBladeTissue  # noqa: E402
from envs.tissue import TissueModel  # noqa: E402

#: the issue's floors, env steps per second
FLOORS = {"default": 500.0, "fast": 2000.0}
#: the presets benchmarked (the training preset of the configs and its candidates)
FIDELITIES = ("default", "train", "fast")
#: steps taken before each row is timed (see measure)
WARMUP_STEPS = 1000


class _Timers:
    """Accumulated wall time of TissueModel.step and CoupledBladeTissue.step (class-level
    wrappers, installed for the benchmark only)."""

    def __init__(self):
        self.fe = 0.0
        self.coupled = 0.0
        for cls, name in ((TissueModel, "fe"), (CoupledBladeTissue, "coupled")):
            cls.step = self._wrap(cls.step, name)

    def _wrap(self, fn, name):
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                setattr(self, name, getattr(self, name) + time.perf_counter() - t)
        return timed

    def zero(self):
        self.fe = self.coupled = 0.0


def measure(env, act, seconds: float, timers: _Timers | None, seed: int = 0) -> dict:
    """Step ``env`` with ``act(obs)`` for ``seconds`` of step time; returns steps/s, step time
    percentiles (ms), the split of the step time, the mean reset time and episode count."""
    obs, _ = env.reset(seed=seed)
    # warm-up: first factorizations, and numba loading each compiled kernel from its disk
    # cache at its first use (0.1-0.3 s each, some only at the first cut-front release): a
    # one-off per process, not a cost of steps (after 20 warm-up steps, as before, the
    # default row's slowest steps were such loads, 100-150 ms; 35 ms after 1000)
    for _ in range(WARMUP_STEPS):
        obs, _r, term, trunc, _ = env.step(act(obs))
        if term or trunc:
            obs, _ = env.reset()
    if timers:
        timers.zero()
    steps, t_step, t_act, t_reset, episodes, ts = 0, 0.0, 0.0, 0.0, 0, []
    while t_step < seconds:
        t = time.perf_counter()
        a = act(obs)
        t0 = time.perf_counter()
        t_act += t0 - t
        obs, _r, term, trunc, _ = env.step(a)
        dt = time.perf_counter() - t0
        t_step += dt
        ts.append(dt)
        steps += 1
        if term or trunc:
            t = time.perf_counter()
            obs, _ = env.reset()
            t_reset += time.perf_counter() - t
            episodes += 1
    ts = np.array(ts) * 1e3
    row = {"steps_per_s": steps / t_step, "with_actions": steps / (t_step + t_act),
           "steps": steps, "median_ms": float(np.median(ts)),
           "p95_ms": float(np.percentile(ts, 95)), "max_ms": float(ts.max()),
           "episodes": episodes, "reset_ms": 1e3 * t_reset / max(episodes, 1)}
    if timers:
        row["fe_share"] = timers.fe / t_step
        row["coupling_share"] = (timers.coupled - timers.fe) / t_step
        row["env_share"] = 1.0 - timers.coupled / t_step
    return row


def reset_times(fidelity: str, n: int = 10) -> tuple[float, float]:
    """Mean (cold, warm) reset time, ms: new parameters every reset vs the same fixed ones."""
    env = gym.make("BladeCut-v0", fidelity=fidelity)
    env.reset(seed=0)
    cold = []
    for k in range(n):
        t = time.perf_counter()
        env.reset(seed=100 + k)
        env.step(np.zeros(2, dtype=np.float32))  # the first FE step factorizes: part of it
        cold.append(time.perf_counter() - t)
    opts = env.unwrapped.episode_parameters
    env.reset(options=opts)
    env.step(np.zeros(2, dtype=np.float32))
    warm = []
    for _ in range(n):
        t = time.perf_counter()
        env.reset(options=opts)
        env.step(np.zeros(2, dtype=np.float32))
        warm.append(time.perf_counter() - t)
    env.close()
    return 1e3 * float(np.mean(cold)), 1e3 * float(np.mean(warm))


def _reference_env():
    """HalfCheetah-v5 (it needs gymnasium's MuJoCo extra, imageio), action space seeded."""
    try:
        env = gym.make("HalfCheetah-v5")
    except (ImportError, gym.error.DependencyNotInstalled) as err:
        raise SystemExit(f"HalfCheetah-v5 is not available ({err}); install "
                         "'gymnasium[mujoco]'") from None
    env.action_space.seed(0)
    return env


def run(seconds: float) -> list[dict]:
    """The rows of :func:`table`. HalfCheetah-v5 is measured before the first row and after
    each row (a third of ``seconds`` each time); each row's ratio is to the mean of the two
    measurements beside it (``ref_steps_per_s``), since this host's speed drifts within
    minutes. The last row is HalfCheetah's first measurement."""
    ref_env = _reference_env()

    def reference() -> dict:
        return measure(ref_env, lambda obs: ref_env.action_space.sample(), seconds / 3.0, None)

    ref = reference()
    ref.update(env="HalfCheetah-v5", policy="random")
    before = ref["steps_per_s"]
    timers = _Timers()
    rows = []
    for fidelity in FIDELITIES:
        for policy in ("random", "oracle"):
            env = gym.make("BladeCut-v0", fidelity=fidelity)
            if policy == "random":
                env.action_space.seed(0)
                act = lambda obs, env=env: env.action_space.sample()  # noqa: E731
            else:
                pi = OraclePolicy(env)
                act = lambda obs, pi=pi: pi.predict(obs)[0]  # noqa: E731
            row = measure(env, act, seconds, timers)
            env.close()
            after = reference()["steps_per_s"]
            row.update(env=f"BladeCut-v0 {fidelity}", policy=policy,
                       ref_steps_per_s=0.5 * (before + after))
            before = after
            rows.append(row)
        cold, warm = reset_times(fidelity)
        for row in rows[-2:]:
            row.update(reset_cold_ms=cold, reset_warm_ms=warm)
    ref_env.close()
    ref["ref_steps_per_s"] = ref["steps_per_s"]
    return rows + [ref]


#: PPO settings of the end-to-end rows (those of training/configs/quick.yaml that set the cost
#: of an update; the same for both environments)
PPO_KWARGS = dict(n_steps=512, batch_size=128, n_epochs=5, learning_rate=1e-4,
                  policy_kwargs=dict(net_arch=[64, 64]))


def ppo_rate(env_id: str, timesteps: int, **env_kwargs) -> float:
    """Environment steps per second of PPO training end to end (rollouts and updates) on
    ``env_id``: SB3's PPO with :data:`PPO_KWARGS`, 2 environments in a DummyVecEnv, one torch
    thread; after one untimed rollout-and-update of warm-up."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(env_id, n_envs=2, seed=0, env_kwargs=env_kwargs)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **PPO_KWARGS)
    model.learn(2 * PPO_KWARGS["n_steps"])
    t = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    rate = timesteps / (time.perf_counter() - t)
    venv.close()
    return rate


def ppo_table(timesteps: int, fidelities: tuple[str, ...]) -> str:
    """PPO end to end on BladeCut-v0 at each fidelity against HalfCheetah-v5, same run: PPO on
    HalfCheetah before the first fidelity and after each; each ratio is to the mean of the two
    beside it."""
    before = ppo_rate("HalfCheetah-v5", timesteps)
    out = ["| env | PPO env steps/s | PPO on HalfCheetah beside it | ratio |", "|---|---|---|---|",
           f"| HalfCheetah-v5 | {before:.0f} | | 1.000 |"]
    for fidelity in fidelities:
        r = ppo_rate("BladeCut-v0", timesteps, fidelity=fidelity)
        after = ppo_rate("HalfCheetah-v5", timesteps)
        ref = 0.5 * (before + after)
        out.append(f"| BladeCut-v0 {fidelity} | {r:.0f} | {before:.0f} / {after:.0f} | "
                   f"{r / ref:.3f} |")
        before = after
    return "\n".join(out)


def table(rows: list[dict]) -> str:
    out = ["| env | policy | steps/s | / HalfCheetah beside it | floor | with actions, steps/s | "
           "median / p95 / max ms | FE / coupling / env | reset cold / warm ms |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fid = r["env"].split()[-1]
        floor = FLOORS.get(fid)
        fl = (f"{floor:.0f} ({'met' if r['steps_per_s'] >= floor else 'not met'})"
              if floor and r["policy"] == "random" else "")
        split = (f"{r['fe_share']:.0%} / {r['coupling_share']:.0%} / {r['env_share']:.0%}"
                 if "fe_share" in r else "")
        rs = (f"{r['reset_cold_ms']:.0f} / {r['reset_warm_ms']:.1f}"
              if "reset_cold_ms" in r else f"{r['reset_ms']:.2f}")
        out.append(f"| {r['env']} | {r['policy']} | {r['steps_per_s']:.0f} | "
                   f"{r['steps_per_s'] / r['ref_steps_per_s']:.3f} | {fl} | "
                   f"{r['with_actions']:.0f} | "
                   f"{r['median_ms']:.2f} / "
                   f"{r['p95_ms']:.1f} / {r['max_ms']:.0f} | {split} | {rs} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0,
                    help="step time measured per row, s (default %(default)s)")
    ap.add_argument("--quick", action="store_true", help="3 s per row")
    ap.add_argument("--ppo-steps", type=int, default=4096,
                    help="timed PPO env steps per environment (0: no PPO rows; "
                         "default %(default)s)")
    args = ap.parse_args(argv)
    seconds = 3.0 if args.quick else args.seconds
    print(f"# bench_env: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, {os.cpu_count()} CPUs, {seconds:g} s of steps per row")
    print(table(run(seconds)))
    if args.ppo_steps > 0:
        print(f"\n# PPO end to end ({args.ppo_steps} env steps timed, settings: PPO_KWARGS)")
        print(ppo_table(args.ppo_steps, FIDELITIES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
