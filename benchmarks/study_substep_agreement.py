"""How well one FE step follows the quasi-static path: each FE step of BladeCut-v0 random-action
episodes against the same step taken as ``--substeps`` equal sub-steps from the same state.

With Coulomb friction a large step's contact problem can have more than one solution (a node
sticks or slides, is in contact or not), and which one the contact Newton finds depends on its
path. The finely sub-stepped step follows the quasi-static path (each sub-step starts next to
its solution), so its force is the reference for the step. For every FE step the FE model is
snapshotted, stepped as sub-steps (linearly interpolated pose), restored and stepped as one
step (the episode goes on from that). Printed: the distribution of the relative difference of
the blade force, |F_1 - F_n| / max(|F_1|, 1 mN) (max over components), over the steps in
contact.

Usage: python benchmarks/study_substep_agreement.py [--root CHECKOUT] [--fidelity fast]
       [--steps 1500] [--seed 0] [--substeps 16] [--no-slicing]
(``--root``: import ``envs`` from another checkout, e.g. ``git worktree add /tmp/base <commit>``.)
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def agreement(fidelity: str, steps: int, seed: int = 0, substeps: int = 16,
              slicing: bool = True):
    """The relative force difference (n,) of every FE step in contact of ``steps`` random-action
    BladeCut-v0 steps (action space seeded with ``seed``; ``slicing`` False: the slicing action
    set to 0, the same draws otherwise) against the same step taken as ``substeps`` sub-steps
    from the same state, and the count of sub-stepped steps that failed to converge.
    ``TissueModel.step`` is wrapped for the run and restored after it."""
    import gymnasium as gym
    import numpy as np

    import envs  # noqa: F401  (registers BladeCut-v0)
    from envs.tissue import ContactConvergenceError, TissueModel

    one_step = TissueModel.step
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    failed = [0]
    inside = [False]

    def step(self, dt, pose=None, velocity=None, prescribed=None):
        if inside[0] or pose is None or prescribed is not None:
            return one_step(self, dt, pose, velocity, prescribed)
        inside[0] = True
        try:
            snap = self.snapshot()
            p0 = np.array(self.blade_pose[:2], dtype=float)
            p1 = np.asarray(pose, dtype=float)
            try:
                for k in range(1, substeps + 1):
                    fine = one_step(self, dt / substeps, p0 + (p1 - p0) * k / substeps, velocity)
                fine_force = fine.force.copy()
            except ContactConvergenceError:
                fine_force = None
                failed[0] += 1
            self.restore(snap)
            res = one_step(self, dt, pose, velocity)
            if fine_force is not None and res.n_contact:
                pairs.append((res.force.copy(), fine_force))
            return res
        finally:
            inside[0] = False

    TissueModel.step = step
    try:
        env = gym.make("BladeCut-v0", fidelity=fidelity)
        env.action_space.seed(seed)
        env.reset(seed=seed)
        for _ in range(steps):
            a = env.action_space.sample()
            if not slicing:
                a[1] = 0.0
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        env.close()
    finally:
        TissueModel.step = one_step
    F1 = np.array([p[0] for p in pairs]).reshape(-1, 3)
    Fn = np.array([p[1] for p in pairs]).reshape(-1, 3)
    rel = np.abs(F1 - Fn).max(axis=1) / np.maximum(np.abs(F1).max(axis=1), 1e-3)
    return rel, failed[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1]),
                    help="checkout whose envs package is studied (default: this one)")
    ap.add_argument("--fidelity", default="fast")
    ap.add_argument("--steps", type=int, default=1500, help="env steps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--substeps", type=int, default=16)
    ap.add_argument("--no-slicing", action="store_true",
                    help="the slicing action set to 0 (pressing and withdrawing only)")
    args = ap.parse_args()
    sys.path.insert(0, args.root)
    import numpy as np

    import envs

    if not os.path.realpath(envs.__file__).startswith(os.path.realpath(args.root)):
        raise SystemExit(f"envs imported from {envs.__file__}, not from {args.root}")
    rel, failed = agreement(args.fidelity, args.steps, args.seed, args.substeps,
                            not args.no_slicing)
    print(f"# study_substep_agreement: {args.root}, {args.fidelity}, seed {args.seed}, "
          f"{args.steps} env steps{', no slicing' if args.no_slicing else ''}, 1 step vs "
          f"{args.substeps} sub-steps")
    print("| FE steps in contact | median | 90th pct | 95th pct | 99th pct | > 10% | > 30% | mean "
          "| sub-stepped failures |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(f"| {rel.size} | {np.median(rel):.2%} | {np.percentile(rel, 90):.1%} | "
          f"{np.percentile(rel, 95):.1%} | {np.percentile(rel, 99):.1%} | "
          f"{int((rel > 0.1).sum())} | {int((rel > 0.3).sum())} | {rel.mean():.2%} | {failed} |")


if __name__ == "__main__":
    main()
