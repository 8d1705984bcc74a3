"""What a trained residual policy changed: its press speed against the tissue left under the
edge, beside its baseline's, on test scenarios (privileged quantities, for the analysis only).

Per controller: the mean commanded press speed (mm/s) of the pressing periods in bins of the
remaining tissue, the tissue left at the withdrawal and the episode time. The trained policy
is a run's best model of one seed (composed with the baseline of the run's ``residual``
section, as the evaluation does).

Usage: python benchmarks/study_residual_actions.py --run out/runs/full_residual [--seed 0]
       [--scenarios 20] [--fidelity train]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from training.config import load_config  # noqa: E402
from training.evaluate import policy_specs  # noqa: E402
from training.rollout import controller_for, make_env  # noqa: E402
from training.scenarios import scenario_set  # noqa: E402

#: bin edges of the tissue left under the edge, mm (deepest last)
EDGES = (8.0, 3.0, 2.0, 1.0, 0.5, 0.25, 0.0)


def profile(env, controller, scenarios) -> dict[str, object]:
    """Mean press speed per bin of EDGES (mm/s; NaN where no period fell in it), mean tissue
    left at the end (mm) and mean episode time (s) of ``controller`` over ``scenarios``."""
    speeds: list[list[float]] = [[] for _ in EDGES[1:]]
    left, time = [], []
    vmax = env.unwrapped.max_press_speed
    for s in scenarios:
        obs, info = env.reset(seed=s.seed, options=dict(s.options))
        controller.reset()
        remaining, n, done = s.thickness, 0, False
        while not done:
            a = controller(obs)
            if a[0] > 0.0 and info.get("blade_depth", 0.0) > 0.0:
                k = np.searchsorted(-np.array(EDGES[1:]), -remaining * 1e3, side="right")
                speeds[min(k, len(speeds) - 1)].append(a[0] * vmax * 1e3)
            obs, _, term, trunc, info = env.step(a)
            remaining, n, done = info["remaining_thickness"], n + 1, term or trunc
        left.append((s.thickness - info["cut_depth"]) * 1e3)
        time.append(n * env.unwrapped.dt)
    return {"speed": [np.mean(v) if v else np.nan for v in speeds],
            "left": float(np.mean(left)), "time": float(np.mean(time))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True, help="a training run folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", type=int, default=20)
    ap.add_argument("--fidelity", default=None, help="preset (default: the run's)")
    args = ap.parse_args(argv)
    run = Path(args.run)
    config = load_config(run / "config.yaml")
    if config.residual is None:
        raise SystemExit(f"{run} is not a residual run (its config has no residual section)")
    env = make_env(config, fidelity=args.fidelity)
    scenarios = scenario_set("test", args.scenarios, config.env_kwargs)
    spec = policy_specs(run, config)[args.seed]
    rows = {config.residual["baseline"]: controller_for(config.residual["baseline"], env),
            f"residual seed {args.seed}": controller_for(spec, env, config.algo,
                                                         config.residual)}
    bins = [f"{hi:g}-{lo:g} mm" for hi, lo in zip(EDGES[:-1], EDGES[1:])]
    print(f"# {run}, {args.scenarios} test scenarios, "
          f"{args.fidelity or config.env_kwargs['fidelity']}: mean press speed (mm/s) by "
          f"tissue left under the edge")
    print("| controller | " + " | ".join(bins) + " | left at the end (mm) | time (s) |")
    print("|---" * (len(bins) + 3) + "|")
    for label, ctrl in rows.items():
        p = profile(env, ctrl, scenarios)
        print(f"| {label} | " + " | ".join(f"{v:.2f}" for v in p["speed"])
              + f" | {p['left']:.3f} | {p['time']:.2f} |", flush=True)
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
