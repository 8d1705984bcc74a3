"""A/B of BladeCut-v0 step speed between two checkouts, measured in the same time window, with a
check that both produce the same episodes.

This host's speed drifts by up to 2x within minutes (HalfCheetah-v5 ran at 6800-12900 steps/s in
one session), so a speed change is only visible against a baseline measured alongside: each
round runs one fresh process per checkout, alternating, and each side reports its best round.
Each process steps ``gymnasium.make("BladeCut-v0", fidelity=...)`` for ``--warmup`` steps (numba
loads every cached kernel at its first use, 0.1-0.3 s each; not a cost of steps), then times
``--steps`` steps from ``reset(seed=0)``, resetting at episode ends, and hashes every
observation and reward: equal hashes, bit-identical episodes. The actions: fixed uniform random
ones (seed 1; ``--policy random``, the default) or the privileged OraclePolicy's
(``--policy oracle``: always cutting, the row of the speed floor of docs/environment.md).

Usage: python benchmarks/compare_env.py BASELINE_CHECKOUT [--fidelity fast] [--steps 2000]
       [--rounds 4] [--policy random]   (e.g. git worktree add /tmp/base <commit>; ... /tmp/base)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

_CHILD = r"""
import hashlib, os, sys, time
root, fidelity, n, warmup = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
oracle = sys.argv[5] == "oracle"
sys.path.insert(0, root)
import numpy as np, gymnasium as gym
import envs
assert os.path.realpath(envs.__file__).startswith(os.path.realpath(root)), envs.__file__
env = gym.make("BladeCut-v0", fidelity=fidelity)
env.reset(seed=5)
for a in np.random.default_rng(7).uniform(-1, 1, size=(warmup, 2)):
    _, _, te, tr, _ = env.step(a)
    if te or tr:
        env.reset()
acts = np.random.default_rng(1).uniform(-1, 1, size=(n, 2))
if oracle:
    from envs.baselines import OraclePolicy
    pi = OraclePolicy(env)
obs, _ = env.reset(seed=0)
h, t_step = hashlib.sha1(), 0.0
for a in acts:
    if oracle:
        a = pi.predict(obs)[0]
    t = time.perf_counter()
    obs, r, te, tr, _ = env.step(a)
    t_step += time.perf_counter() - t
    h.update(obs.tobytes())
    h.update(np.float64(r).tobytes())
    if te or tr:
        obs, _ = env.reset()
        h.update(obs.tobytes())
print(n / t_step, h.hexdigest()[:12])
"""


def run_once(root: Path, fidelity: str, steps: int, warmup: int,
             policy: str = "random") -> tuple[float, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               NUMBA_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", _CHILD, str(root), fidelity, str(steps),
                          str(warmup), policy], capture_output=True, text=True, env=env,
                         check=True)
    rate, digest = out.stdout.split()[-2:]
    return float(rate), digest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline", type=Path, help="checkout to compare this one against")
    ap.add_argument("--fidelity", default="fast", help="BladeCut-v0 fidelity (default %(default)s)")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per round")
    ap.add_argument("--warmup", type=int, default=2000, help="untimed steps first")
    ap.add_argument("--rounds", type=int, default=4, help="alternating rounds per side")
    ap.add_argument("--policy", choices=("random", "oracle"), default="random",
                    help="the actions (module docstring; default %(default)s)")
    args = ap.parse_args(argv)
    if not (args.baseline / "envs" / "__init__.py").is_file():
        raise SystemExit(f"baseline must be a checkout of this repository, got {args.baseline}")
    best = {"baseline": (0.0, ""), "this": (0.0, "")}
    for _ in range(args.rounds):
        for side, root in (("baseline", args.baseline), ("this", HERE)):
            rate, digest = run_once(root, args.fidelity, args.steps, args.warmup, args.policy)
            best[side] = max(best[side], (rate, digest))
    (rb, hb), (rt, ht) = best["baseline"], best["this"]
    print(f"# compare_env: {args.fidelity}, {args.policy} actions, {args.steps} steps after "
          f"{args.warmup}, best of "
          f"{args.rounds} alternating rounds")
    print("| checkout | steps/s | episode hash |\n|---|---|---|")
    print(f"| baseline {args.baseline} | {rb:.0f} | {hb} |")
    print(f"| this {HERE} | {rt:.0f} | {ht} |")
    print(f"speed ratio this / baseline: {rt / rb:.2f}; episodes "
          f"{'bit-identical' if hb == ht else 'DIFFER'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
