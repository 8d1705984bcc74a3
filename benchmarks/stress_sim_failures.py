"""Stress test of the simulation: randomized BladeCut-v0 episodes must end without a simulation
failure (``info["sim_failure"]``: FE contact not converged, non-finite state, bounds exceeded).

Every episode draws its parameters by the environment's own randomization, with the blade-tissue
friction mu drawn over ``[0, --mu-max]`` (default: its whole allowed range,
``RANDOMIZATION_BOUNDS["mu"]``, 0 and the frictionless check included), and runs up to
``--steps`` periods (``terminate_on=None``: a chip or a touch does not end it) under one of three
action streams, seeded per episode:

* ``uniform``: uniform random actions in [-1, 1]^2;
* ``press``: the same with the press action shifted by +0.5 (clipped), so that the blade spends
  its time deep in the tissue, on the bone and pressing into it, where the contact solve is
  hardest.
* ``withdraw``: the slope baseline (:class:`envs.baselines.SlopePolicy`) down to its stop,
  its press speed scaled in every period by exp(U(-1, 1)), then its withdrawal at a speed
  drawn in every period uniformly over [0.3, 1] of the full speed: the blade leaves the cut
  through poses that the baseline's full-speed exit steps over (a residual policy that scaled
  the baseline's speeds so met a contact non-convergence with the edge 1 um below the
  surface).

Prints, per fidelity and stream, the episodes, steps and failures, then each failure's reset
seed, step, mu and reason.

Usage: python benchmarks/stress_sim_failures.py [--episodes N] [--fidelity F ...]
           [--stream uniform press] [--mu-max M] [--steps S] [--seed S0]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.baselines import SlopePolicy  # noqa: E402
from envs.bladecut_v0 import RANDOMIZATION_BOUNDS, BladeCutEnv  # noqa: E402
from envs.tissue.presets import FIDELITIES  # noqa: E402

#: the press stream's shift of the press action
PRESS_BIAS = 0.5
#: the action streams (module docstring)
STREAMS = ("uniform", "press", "withdraw")
#: the withdraw stream's range of withdrawal speeds, fractions of the full speed
WITHDRAW_SPEEDS = (0.3, 1.0)


def run(fidelity: str, stream: str, episodes: int, mu_max: float, steps: int = 400,
        seed: int = 0) -> dict:
    """Run ``episodes`` episodes (reset seeds seed, seed + 1, ...); returns the episode and
    step counts, the wall time (s) and the failures as (seed, step, mu, reason) tuples."""
    if stream not in STREAMS:
        raise ValueError(f"stream must be one of {STREAMS}, got {stream!r}")
    env = BladeCutEnv(fidelity=fidelity, mu_range=(0.0, mu_max), terminate_on=None)
    bias = PRESS_BIAS if stream == "press" else 0.0
    slope = SlopePolicy(env)
    failures, n_steps, t0 = [], 0, time.perf_counter()
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        rng = np.random.default_rng(seed + ep)
        withdrawing = False
        for k in range(steps):
            if stream == "withdraw":
                # the latch is kept here: the baseline's own reads its previous action below
                # -0.5, which a slower withdrawal would release
                a = slope.predict(obs)[0].astype(np.float64)
                withdrawing = withdrawing or a[0] < 0.0
                if withdrawing:
                    a[0] = -rng.uniform(*WITHDRAW_SPEEDS)
                else:
                    a[0] = min(a[0] * np.exp(rng.uniform(-1.0, 1.0)), 1.0)
            else:
                a = rng.uniform(-1.0, 1.0, 2)
                a[0] = min(a[0] + bias, 1.0)
            obs, _, term, trunc, info = env.step(a)
            n_steps += 1
            if info["sim_failure"]:
                failures.append((seed + ep, k + 1, env.episode_parameters["mu"],
                                 info["sim_failure_reason"]))
            if term or trunc:
                break
    env.close()
    return {"episodes": episodes, "steps": n_steps, "seconds": time.perf_counter() - t0,
            "failures": failures}


def main(argv: list[str] | None = None) -> int:
    mu_hi = RANDOMIZATION_BOUNDS["mu"][2]
    ap = argparse.ArgumentParser(prog="python benchmarks/stress_sim_failures.py",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000, help="episodes per fidelity and stream")
    ap.add_argument("--fidelity", nargs="+", default=["train", "fast", "default"],
                    choices=sorted(FIDELITIES), help="fidelity presets")
    ap.add_argument("--stream", nargs="+", default=["press", "uniform", "withdraw"],
                    choices=STREAMS, help="action streams (module docstring)")
    ap.add_argument("--mu-max", type=float, default=mu_hi,
                    help=f"upper end of the drawn mu, in [0, {mu_hi}]")
    ap.add_argument("--steps", type=int, default=400, help="periods per episode at most")
    ap.add_argument("--seed", type=int, default=0, help="first reset seed")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.steps < 1:
        ap.error("argument --episodes/--steps: must be >= 1")
    if not 0.0 <= a.mu_max <= mu_hi:
        ap.error(f"argument --mu-max: must be in [0, {mu_hi}], got {a.mu_max}")
    print(f"# mu in [0, {a.mu_max}], up to {a.steps} periods an episode, seeds from {a.seed}")
    print("| fidelity | actions | episodes | steps | failures | time (s) |")
    print("|---|---|---|---|---|---|")
    failed = []
    for fid in a.fidelity:
        for stream in a.stream:
            r = run(fid, stream, a.episodes, a.mu_max, a.steps, a.seed)
            print(f"| {fid} | {stream} | {r['episodes']} | {r['steps']} | "
                  f"{len(r['failures'])} | {r['seconds']:.0f} |", flush=True)
            failed += [(fid, stream, *f) for f in r["failures"]]
    for fid, stream, seed, step, mu, reason in failed:
        print(f"  {fid} {stream} seed {seed} step {step} mu {mu:.3f}: {reason}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
