"""The source's Stage II scenario: a blade cutting a tissue layer on bone (docs/cutting.md).

Tissue (N = 2 chicken-ligament Prony fit, 5 mm) on cortical bone (15 GPa, 5 mm), 15 mm wide;
the preset scalpel wedge presses at 1 cm/s with slicing angles 0, 30 and 60 deg (slice-push
ratio xi = v_x / v_z = tan(angle)) from just above the surface until it has pressed
``--past-bone`` into the bone. Writes, under ``--out``:

* ``forces.png``: normal (pressing) and slicing (friction) force against time and against
  edge depth, per angle, with the tissue-bone interface marked;
* ``state_<angle>_<depth>.png``: the deformed, cut mesh coloured by Tresca stress at a few
  instants (both halves of the symmetric model drawn);
* ``summary.json`` / ``summary.md``: the features the source discusses: the initial rupture
  peak, the trend of the normal force before the interface, the friction force approaching
  the interface, the jump at bone contact, the dependence on the slicing angle.

Usage: ``python -m envs.stage2 [--out out/stage2] [--fidelity default] [--angles 0 30 60]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from analytics.argtypes import number
from envs.tissue import TissueModel
from envs.tissue.plot import plot_state
from envs.tissue.presets import FIDELITIES, cutting_config

__all__ = ["run_angle", "features", "main"]

SPEED = 0.01  # m/s, the source's pressing speed


def run_angle(fidelity: str, angle_deg: float, past_bone: float, snapshots: tuple[float, ...],
              outdir: Path | None) -> dict:
    """Press-and-slice at ``angle_deg`` down to ``past_bone`` (m) below the interface. Returns
    the histories: t (s), depth (edge depth, m), F_n (pressing force on the blade, N, > 0
    resisting), F_s (slicing force, N, > 0 resisting), F_f (summed friction force magnitude on
    the faces, N), cut (cut depth, m), bone (flag), and the wall time."""
    cfg = cutting_config(fidelity)
    dt = FIDELITIES[fidelity].dt
    model = TissueModel(cfg)
    xi = math.tan(math.radians(angle_deg))
    z0 = -2e-5
    z_end = cfg.tissue_thickness + past_bone
    n = int(math.ceil((z_end - z0) / (SPEED * dt)))
    hist = {k: [] for k in ("t", "depth", "F_n", "F_s", "F_f", "cut", "bone")}
    pending = sorted(snapshots)
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        z = min(z0 + SPEED * dt * k, z_end)
        r = model.step(dt, (cfg.y_cut, z), (SPEED * xi, 0.0, SPEED))
        hist["t"].append(r.time)
        hist["depth"].append(z)
        hist["F_n"].append(-r.force[2])
        hist["F_s"].append(-r.force[0])
        hist["F_f"].append(r.friction_force)
        hist["cut"].append(r.cut_depth)
        hist["bone"].append(bool(r.bone_contact))
        while pending and z >= pending[0] and outdir is not None:
            d = pending.pop(0)
            plot_state(model, outdir / f"state_{angle_deg:g}deg_{d * 1e3:.1f}mm.png",
                       window=(cfg.y_cut - 2.5e-3, cfg.y_cut + 2.5e-3, -0.5e-3, 6.5e-3),
                       title=f"slicing {angle_deg:g} deg, edge at {z * 1e3:.2f} mm, "
                             f"cut {r.cut_depth * 1e3:.2f} mm")
    wall = time.perf_counter() - t0
    out = {k: np.asarray(v) for k, v in hist.items()}
    out["wall"] = wall
    out["energies"] = model.energies
    out["tissue_thickness"] = cfg.tissue_thickness
    out["h_cut"] = cfg.h_cut
    return out


def features(h: dict) -> dict:
    """The source's talking points as numbers (forces in N, depths in mm)."""
    tt = h["tissue_thickness"]
    depth, Fn, Fs, Ff, bone = h["depth"], h["F_n"], h["F_s"], h["F_f"], h["bone"]
    in_tissue = (depth > 0) & (depth < tt) & ~bone
    first_cut = int(np.argmax(h["cut"] > 0)) if np.any(h["cut"] > 0) else 0
    i_bone = int(np.argmax(bone)) if bone.any() else None
    late = in_tissue & (depth > tt - 1.0e-3)
    mid = in_tissue & (depth > 1.0e-3) & (depth < 2.5e-3)
    slope = np.polyfit(depth[in_tissue & (depth > 0.5e-3)], Fn[in_tissue & (depth > 0.5e-3)], 1)[0]
    friction_peak = int(np.argmax(np.where(in_tissue, Ff, -np.inf)))
    return {
        "initial_rupture": {"depth_mm": 1e3 * depth[first_cut], "F_n_N": float(Fn[first_cut]),
                            "F_s_N": float(Fs[first_cut]), "friction_N": float(Ff[first_cut])},
        "F_n_mean_1_to_2.5mm_N": float(Fn[mid].mean()),
        "F_n_slope_in_tissue_N_per_mm": float(slope * 1e-3),
        "F_n_mean_last_mm_N": float(Fn[late].mean()),
        "F_s_mean_1_to_2.5mm_N": float(Fs[mid].mean()),
        "F_s_mean_last_mm_N": float(Fs[late].mean()),
        "friction_mean_1_to_2.5mm_N": float(Ff[mid].mean()),
        "friction_mean_last_mm_N": float(Ff[late].mean()),
        "friction_peak_in_tissue": {"depth_mm": 1e3 * depth[friction_peak],
                                    "friction_N": float(Ff[friction_peak])},
        "bone_contact": None if i_bone is None else {
            "time_s": float(h["t"][i_bone]), "depth_mm": 1e3 * depth[i_bone],
            "F_n_N": float(Fn[i_bone]),
            "jump_ratio": float(Fn[i_bone] / max(Fn[late].mean(), 1e-12))},
        "F_n_max_N": float(Fn.max()),
        "energy_balance_error_rel": float(h["energies"].balance_error
                                          / h["energies"].external_work),
        "wall_s": float(h["wall"]),
        "steps": int(depth.size),
    }


def _plot(runs: dict, tt: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(10, 10), sharey="row")
    for angle, h in runs.items():
        for col, (xkey, xs) in enumerate((("t", 1.0), ("depth", 1e3))):
            for row, key in enumerate(("F_n", "F_s", "F_f")):
                axes[row, col].plot(h[xkey] * xs, h[key], label=f"{angle:g} deg")
    for row, name in enumerate(("normal (pressing) force F_n (N)", "slicing force F_x (N)",
                                "friction on the faces, sum |f_T| (N)")):
        axes[row, 0].set_ylabel(name)
        axes[row, 0].set_yscale("symlog", linthresh=10.0)
        axes[row, 1].axvline(tt * 1e3, color="k", ls="--", lw=0.8)
        axes[row, 0].axvline(tt / SPEED, color="k", ls="--", lw=0.8)
    axes[2, 0].set_xlabel("time (s)")
    axes[2, 1].set_xlabel("edge depth (mm); dashed: tissue-bone interface")
    axes[0, 0].legend(title="slicing angle")
    fig.suptitle("Stage II: blade at 1 cm/s through 5 mm tissue onto 15 GPa bone")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command line (``python -m envs.stage2 --help``); exit status 2 on bad input."""
    ap = argparse.ArgumentParser(prog="python -m envs.stage2",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/stage2"),
                    help="output folder: forces.png, summary.json, summary.md (default "
                         "%(default)s)")
    ap.add_argument("--fidelity", default="default", choices=sorted(FIDELITIES),
                    help="cutting-model preset (default %(default)s)")
    ap.add_argument("--angles", type=number(0.0, 90.0, high_open=True), nargs="+",
                    default=[0.0, 30.0, 60.0],
                    help="slicing angles, deg, in [0, 90) (default 0 30 60)")
    ap.add_argument("--past-bone", type=number(0.0, 1e-3, low_open=True), default=20e-6,
                    help="how far the edge is driven into the bone, m, in (0, 1e-3] (default "
                         "20 um)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    runs, summary = {}, {}
    for a in args.angles:
        runs[a] = run_angle(args.fidelity, a, args.past_bone, (0.5e-3, 2.5e-3, 4.9e-3), args.out)
        summary[f"{a:g}deg"] = features(runs[a])
        print(f"angle {a:g} deg: {summary[f'{a:g}deg']['steps']} steps in "
              f"{summary[f'{a:g}deg']['wall_s']:.1f} s", flush=True)
    tt = next(iter(runs.values()))["tissue_thickness"]
    _plot(runs, tt, args.out / "forces.png")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    lines = ["| angle | rupture F_n (N) | rupture friction (N) | F_n 1-2.5 mm (N) | F_n slope (N/mm) | "
             "F_x 1-2.5 mm (N) | friction 1-2.5 mm (N) | friction last mm (N) | F_n last mm (N) | "
             "F_n on bone (N) | jump | balance |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, f in summary.items():
        b = f["bone_contact"] or {"F_n_N": float("nan"), "jump_ratio": float("nan")}
        lines.append(f"| {key} | {f['initial_rupture']['F_n_N']:.2f} | "
                     f"{f['initial_rupture']['friction_N']:.2f} | {f['F_n_mean_1_to_2.5mm_N']:.2f} | "
                     f"{f['F_n_slope_in_tissue_N_per_mm']:.2f} | {f['F_s_mean_1_to_2.5mm_N']:.2f} | "
                     f"{f['friction_mean_1_to_2.5mm_N']:.2f} | {f['friction_mean_last_mm_N']:.2f} | "
                     f"{f['F_n_mean_last_mm_N']:.2f} | "
                     f"{b['F_n_N']:.1f} | {b['jump_ratio']:.1f}x | "
                     f"{100 * f['energy_balance_error_rel']:.2f}% |")
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
