"""The observation's force slope (BladeCut-v0 ``force_slope``) along a constant press.

A press at constant commanded speed, no slicing, on the nominal 4 mm tissue (every randomized
parameter fixed, sensor noise ``--noise``), through the environment as a policy sees it; per
fidelity and speed, the ``force_slope`` entries (N/mm, one per window) at given thicknesses of
tissue left under the edge (the first period at or below each).

Usage: python benchmarks/study_force_slope.py [--fidelities train,default] [--speeds 1,2,5]
       [--noise 0.01]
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

from envs.bladecut_v0 import BladeCutEnv  # noqa: E402

#: the nominal episode parameters, 4 mm of tissue (the tests' FIXED)
NOMINAL = {"tissue_thickness": 4e-3, "modulus_scale": 1.0, "relaxation_time_scale": 1.0,
           "tau_c": 25e3, "G_c": 500.0, "mu": 0.3, "bone_strength": 150e6}
#: tissue left under the edge at which the slopes are read, m
LEFT = (2.0e-3, 1.5e-3, 1.0e-3, 0.75e-3, 0.5e-3, 0.25e-3, 0.1e-3)


def press(fidelity: str, speed: float, noise: float) -> list[np.ndarray]:
    """The force_slope entries (N/m) at each thickness of LEFT of a press at ``speed`` m/s."""
    env = BladeCutEnv(fidelity=fidelity)
    obs, info = env.reset(seed=0, options=dict(NOMINAL, force_noise=noise))
    a = np.array([speed / env.max_press_speed, 0.0])
    out: list[np.ndarray] = []
    while len(out) < len(LEFT):
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            raise RuntimeError(f"{fidelity} at {speed} m/s ended early: {info}")
        while len(out) < len(LEFT) and info["remaining_thickness"] <= LEFT[len(out)]:
            out.append(obs[env.obs_slices["force_slope"]].copy())
    env.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelities", default="train,default")
    ap.add_argument("--speeds", default="1,2,5", help="press speeds, mm/s")
    ap.add_argument("--noise", type=float, default=0.01, help="sensor noise, N")
    args = ap.parse_args(argv)
    windows = BladeCutEnv(fidelity="fast").force_slope_windows
    print(f"force_slope (N/mm) over windows {' / '.join(f'{w * 1e3:g}' for w in windows)} mm, "
          f"nominal 4 mm tissue, noise {args.noise} N")
    print("| fidelity | mm/s | " + " | ".join(f"{x * 1e3:g} mm left" for x in LEFT) + " |")
    print("|---|---|" + "---|" * len(LEFT))
    for fid in args.fidelities.split(","):
        for v in args.speeds.split(","):
            rows = press(fid, float(v) * 1e-3, args.noise)
            cells = [" / ".join(f"{s / 1e3:.2f}" for s in r) for r in rows]
            print(f"| {fid} | {v} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
