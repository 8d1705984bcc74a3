"""What exploration noise does to the slope baseline: Gaussian noise added to its press or its
slice action (as a PPO policy's sampled actions add it to their mean), or its press speed
multiplied by exp(noise) (the noise of a multiplicative residual policy, training.residual), on
the validation scenarios, as a table of return, yield, chip rate and episode length per axis
and noise level.

Why: a stochastic policy learns from its sampled episodes. If the noise itself changes the
signal that finds the bone (the force slope against depth), the episodes PPO learns from show
another task than the deterministic policy meets (docs/training.md "Residual policy").

Usage: python benchmarks/study_exploration_noise.py [--scenarios 24] [--stds 0,0.01,0.03,0.1]
       [--log-stds 0.1,0.3,0.5] [--fidelity train] [--max-episode-steps 400]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import envs  # noqa: E402,F401  (registers BladeCut-v0)
from envs.baselines import SlopePolicy  # noqa: E402
from training.scenarios import scenario_set  # noqa: E402


def run(env, scenarios, axis: int, std: float, relative: bool = False) -> dict[str, float]:
    """Mean return, cut fraction, chip rate and length of the slope baseline with N(0, std)
    added to action component ``axis`` (0 press, 1 slice), or with that component multiplied
    by exp(N(0, std)) (``relative``), clipped to the action space; the noise drawn from a
    generator seeded per scenario (the same draws for every setting)."""
    policy = SlopePolicy(env)
    rows = []
    for s in scenarios:
        rng = np.random.default_rng(s.seed)
        obs, _ = env.reset(seed=s.seed, options=dict(s.options))
        ret, n, done = 0.0, 0, False
        while not done:
            a = policy.predict(obs)[0].astype(np.float64)
            if relative:
                a[axis] *= np.exp(std * rng.standard_normal())
            else:
                a[axis] += std * rng.standard_normal()
            obs, r, term, trunc, info = env.step(np.clip(a, -1.0, 1.0))
            ret, n, done = ret + r, n + 1, term or trunc
        rows.append((ret, info["cut_depth"] / info["tissue_thickness"],
                     float(info["bone_chipped"]), n))
    m = np.mean(rows, axis=0)
    return {"return": m[0], "yield": m[1], "chip": m[2], "steps": m[3]}


def _row(label: str, std: str, r: dict[str, float]) -> None:
    print(f"| {label} | {std} | {r['return']:.2f} | {r['yield']:.3f} | {r['chip']:.0%} | "
          f"{r['steps']:.0f} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=24)
    ap.add_argument("--stds", default="0,0.01,0.03,0.1",
                    help="noise standard deviations, fractions of the full speed")
    ap.add_argument("--log-stds", default="0.1,0.3,0.5",
                    help="standard deviations of the log of the press speed factor")
    ap.add_argument("--fidelity", default="train")
    ap.add_argument("--max-episode-steps", type=int, default=400)
    args = ap.parse_args(argv)
    env = gym.make("BladeCut-v0", fidelity=args.fidelity,
                   max_episode_steps=args.max_episode_steps)
    scenarios = scenario_set("validation", args.scenarios, {"fidelity": args.fidelity})
    stds = [float(x) for x in args.stds.split(",")]
    log_stds = [float(x) for x in args.log_stds.split(",") if x]
    print(f"# slope baseline with action noise, {args.fidelity}, {args.scenarios} validation "
          f"scenarios, {args.max_episode_steps} steps at most")
    print("| noise on | std (of full speed) | return | yield | chips | steps |")
    print("|---|---|---|---|---|---|")
    for axis, name in ((1, "slice"), (0, "press")):
        for std in stds:
            if std == 0.0 and axis == 0:
                continue  # the noise-free row is printed once
            r = run(env, scenarios, axis, std)
            label = "none" if std == 0.0 else name
            _row(label, f"{std:g}", r)
    for std in log_stds:
        _row("press, relative", f"{std:g} (of log speed)", run(env, scenarios, 0, std, True))
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
