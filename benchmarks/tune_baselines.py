"""Parameter sweep of the observation-only baselines of BladeCut-v0 on the validation scenarios.

For every grid point of each baseline (``envs.baselines``: force threshold, two-phase, slope)
the table gives the mean return, the bone-touch and bone-chip rates, the cut fraction (cut
depth / tissue thickness) and the success rate over the first ``--episodes`` scenarios of the
validation set (``training.scenarios``; the test set is never used for tuning), in the
registered task (``gym.make("BladeCut-v0")``: 10 s at most, or ``--max-episode-steps``). The defaults of the baselines are
the best mean return of this sweep at the chosen fidelity, or one within its spread that cuts
deeper (docs/environment.md, "Scripted baselines", says which).

Usage: python benchmarks/tune_baselines.py [--fidelity default] [--episodes 12]
       [--only slope] [--max-episode-steps 400]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym  # noqa: E402

import envs  # noqa: E402, F401  (registers BladeCut-v0)
from envs.baselines import ForceThresholdPolicy, SlopePolicy, TwoPhasePolicy  # noqa: E402
from training.scenarios import scenario_set  # noqa: E402

#: the grids: baseline -> (class, {parameter: values})
GRIDS = {
    "threshold": (ForceThresholdPolicy, {"rise": [1.5, 3.0, 6.0, 15.0]}),
    "two_phase": (TwoPhasePolicy, {"slow_speed": [0.01, 0.02, 0.05, 0.1],
                                   "rise": [0.3, 0.5, 1.5]}),
    "slope": (SlopePolicy, {"slope": [0.7e3, 0.8e3, 1.0e3], "window": [0.5e-3, 1e-3],
                            "approach_slope": [0.45e3], "approach_speed": [0.02, 0.04],
                            "speed": [0.1, 0.15]}),
}


def run(env: gym.Env, policy, scenarios) -> dict[str, float]:
    """Mean return, touch and chip rates, cut fraction, success and episode time (s) over
    ``scenarios``."""
    s = dict.fromkeys(("return", "touched", "chipped", "cut_fraction", "success", "time"), 0.0)
    for sc in scenarios:
        obs, _ = env.reset(seed=sc.seed, options=dict(sc.options))
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(policy.predict(obs)[0])
            s["return"] += r
            s["time"] += env.unwrapped.dt
            done = term or trunc
        s["touched"] += info["bone_touched"]
        s["chipped"] += info["bone_chipped"]
        s["cut_fraction"] += info["cut_depth"] / info["tissue_thickness"]
        s["success"] += info["is_success"]
    return {k: v / len(scenarios) for k, v in s.items()}


def cells(s: dict[str, float]) -> str:
    """The table cells of a :func:`run` summary: return, touched, chipped, cut fraction,
    success."""
    return (f"{s['return']:.2f} | {s['touched']:.0%} | {s['chipped']:.0%} | "
            f"{s['cut_fraction']:.3f} | {s['success']:.0%}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--only", choices=sorted(GRIDS), nargs="*", default=None)
    ap.add_argument("--max-episode-steps", type=int, default=None,
                    help="time limit in periods (default: the registered task's 1000, 10 s; "
                         "the full training configuration's evaluation: 400)")
    a = ap.parse_args(argv)
    # the time limit ends the slow approaches as in the evaluation it is tuned for
    limit = {} if a.max_episode_steps is None else {"max_episode_steps": a.max_episode_steps}
    env = gym.make("BladeCut-v0", fidelity=a.fidelity, **limit)
    scenarios = scenario_set("validation", a.episodes, {"fidelity": a.fidelity})
    print(f"# validation scenarios 0-{a.episodes - 1}, fidelity {a.fidelity}, time limit "
          f"{env.spec.max_episode_steps} periods")
    print("| baseline | parameters | return | bone touched | bone chipped | cut fraction "
          "| success |")
    print("|---|---|---|---|---|---|---|")
    for name in a.only or GRIDS:
        cls, grid = GRIDS[name]
        for values in itertools.product(*grid.values()):
            kw = dict(zip(grid, values))
            s = run(env, cls(env, **kw), scenarios)
            par = ", ".join(f"{k}={v:g}" for k, v in kw.items())
            print(f"| {name} | {par} | {cells(s)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
