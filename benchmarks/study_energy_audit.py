"""A user's own energy audit of a cut: the work integrated from what each step reports, against
the model's account.

Scenario: the preset scalpel wedge pressing at 1 cm/s (no slicing) from 20 um above the
surface through the 5 mm layer, the steps before the bone touch, at each preset and step.
Per step the user integrates the trapezoid of the previous step's ``force`` and this step's
``force_before_release`` (the force before its node releases) on the blade's travel,
W = -1/2 (F_prev + F_before_release)_z dz (N, m; F_z < 0 when the tissue pushes the blade
up). Printed: the model's external work (J), the user's work against it, the sum of
``StepResult.work`` against it, the balance residual W - (stored + viscous + friction +
fracture + removed) with the model's and with the user's work (relative to the work), the
largest step of the reported cut depth (m), and the fracture energy over G_c w thickness.

Usage: python benchmarks/study_energy_audit.py [--presets fast,train,default,accurate]
       [--dt 0.01,0.001]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.tissue import TissueModel  # noqa: E402
from envs.tissue.presets import cutting_config  # noqa: E402

SPEED = 0.01  # m/s
Z0 = -2e-5  # m, the edge's start above the surface


def audit(preset: str, dt: float) -> dict:
    """The user-side and the model's accounts of one cut (see the module docstring)."""
    cfg = cutting_config(preset)
    model = TissueModel(cfg)
    f_prev, z_prev, w_user, w_steps, depths = 0.0, Z0, 0.0, 0.0, [0.0]
    e = model.energies
    n = int(round((cfg.tissue_thickness + 0.2e-3 - Z0) / (SPEED * dt)))
    for k in range(1, n + 1):
        z = Z0 + SPEED * dt * k
        r = model.step(dt, (cfg.y_cut, z), (0.0, 0.0, SPEED))
        if r.bone_contact:
            break
        w_user -= 0.5 * (f_prev + r.force_before_release[2]) * (z - z_prev)
        w_steps += r.work
        e = r.energies
        f_prev, z_prev = float(r.force[2]), z
        depths.append(r.cut_depth)
    lost = e.stored + e.viscous + e.friction + e.fracture + e.removed
    W = e.external_work
    return {"work": W, "user": w_user / W - 1.0, "steps": w_steps / W - 1.0,
            "balance": e.balance_error / W, "balance_user": (w_user - lost) / w_user,
            "jump": float(np.diff(depths).max()),
            "fracture": e.fracture / (cfg.fracture.G_c * cfg.length_x * cfg.tissue_thickness)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="fast,train,default,accurate")
    ap.add_argument("--dt", default="0.01,0.001", help="steps, s (comma-separated)")
    a = ap.parse_args(argv)
    print("| preset | dt (ms) | work (mJ) | user's work | sum of work | balance | user's balance "
          "| largest cut-depth step (mm) | fracture / (G_c w t) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for preset in a.presets.split(","):
        for dt in (float(x) for x in a.dt.split(",")):
            r = audit(preset, dt)
            print(f"| {preset} | {dt * 1e3:g} | {r['work'] * 1e3:.2f} | {r['user']:+.3%} | "
                  f"{r['steps']:+.1e} | {r['balance']:+.3%} | {r['balance_user']:+.3%} | "
                  f"{r['jump'] * 1e3:.3f} | {r['fracture']:.4f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
