"""Benchmark of the cutting presets (envs.tissue.presets): run time against force error.

Scenario: the source's Stage II cut, the preset scalpel wedge pressing at 1 cm/s (no slicing)
from 20 um above the surface through 5 mm of tissue until 20 um into the bone. For each
fidelity preset the table gives the mesh, the wall time per step and per full cut (one core:
thread counts set to 1 below), steps per second, and the error of its pressing-force history
against the reference (the finest mesh at the smallest step, run in the same invocation):
RMS and peak of F_n - F_n,ref over the tissue phase, relative to the RMS / peak of F_n,ref (the
reference is interpolated to the preset's depths), the error of the mean force over the cut,
and the error of the bone-contact time; the bone-approach signal errors of
benchmarks/study_approach_signal.py against the same reference (this one cut: the pressing force
binned by the remaining thickness in 0.25 mm bins from 2.5 mm to 0, the largest error of the
approach rise over a bin below 1.5 mm, N, and the largest relative error of a bin's mean force);
the contact Newton iterations of the timed cut (its
releases included) are a deterministic measure of the solver's work, unlike the times.

(Steps are split internally so that the blade travels at most half an element per substep:
at 1 cm/s the reference's 5 ms steps run as 2.5 ms substeps.)

A second table gives the error of the friction path at the environment's control period: each
FE step of ``--path-steps`` random-action BladeCut-v0 steps against the same step taken as 16
sub-steps from the same state (benchmarks/study_substep_agreement.py), median and 95th
percentile of the relative force difference over the steps in contact.

Usage: python benchmarks/bench_cutting.py [--reference-h 6.25e-5] [--reference-dt 0.005]
       [--repeat 3] [--path-steps 300]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.tissue import TissueConfig, TissueModel  # noqa: E402
from envs.tissue.presets import FIDELITIES, cutting_config  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from study_approach_signal import compare as signal_errors  # noqa: E402

SPEED = 0.01
FLOORS = {"default": (500, 0.05), "fast": (2000, 0.15)}  # the issue's: steps/s, RMS error


def full_cut(cfg: TissueConfig, dt: float, repeat: int = 3) -> dict:
    """Press ``cfg``'s blade at SPEED to 20 um into the bone; returns depth (m), F_n (N), bone
    flags, timings.

    With ``repeat`` > 0 one untimed cut runs first on the same model, as in an RL process that
    cuts many times (numba loads or compiles each kernel specialization on its first call,
    ~0.2 s in all, which a single cut would otherwise book as step time), then ``repeat``
    timed cuts (each after reset(); the cut is deterministic, so they differ in time only):
    the fastest is reported, the usual way to keep other processes' load out of a timing.
    ``repeat`` = 0: one cold cut (the reference)."""
    model = TissueModel(cfg)
    if repeat == 0:
        return full_cut_steps(model, dt)
    full_cut_steps(model, dt)
    runs = []
    for _ in range(repeat):
        model.reset()
        runs.append(full_cut_steps(model, dt))
    return min(runs, key=lambda r: r["wall"].sum())


def full_cut_steps(model: TissueModel, dt: float) -> dict:
    """The timed cut of :func:`full_cut` on ``model``."""
    cfg = model.config
    model.step(dt, (cfg.y_cut, -2e-5 - SPEED * dt), (0.0, 0.0, SPEED))  # factorization
    z0, z_end = -2e-5, cfg.tissue_thickness + 2e-5
    n = int(math.ceil((z_end - z0) / (SPEED * dt)))
    depth, Fn, bone, wall, cut = [], [], [], [], []
    iterations = 0
    for k in range(1, n + 1):
        z = min(z0 + SPEED * dt * k, z_end)
        t0 = time.perf_counter()
        r = model.step(dt, (cfg.y_cut, z), (0.0, 0.0, SPEED))
        wall.append(time.perf_counter() - t0)
        depth.append(z)
        Fn.append(-r.force[2])
        bone.append(r.bone_contact)
        cut.append(r.cut_depth)
        iterations += r.iterations
    e = model.energies
    return dict(depth=np.array(depth), Fn=np.array(Fn), bone=np.array(bone), wall=np.array(wall),
                cut_history=np.array(cut), dt=dt,
                t_bone=model.bone_contact_time, nodes=model.n_nodes, tt=cfg.tissue_thickness,
                balance=e.balance_error / e.external_work, timing=dict(model.timing),
                cut=model.cut_depth, snaps=model.snap_events, deferred=model.deferred_releases,
                iterations=iterations)


def errors(run: dict, ref: dict) -> dict:
    tissue = (run["depth"] > 0.2e-3) & ~run["bone"]
    ref_t = ~ref["bone"]
    F_ref = np.interp(run["depth"][tissue], ref["depth"][ref_t], ref["Fn"][ref_t])
    d = run["Fn"][tissue] - F_ref
    mean_run = np.trapezoid(run["Fn"][tissue], run["depth"][tissue])
    mean_ref = np.trapezoid(F_ref, run["depth"][tissue])
    # the bone-approach signal (benchmarks/study_approach_signal.py): F_n binned by the
    # remaining thickness (0.25 mm bins, 2.5 mm to 0); the approach rise is the bin mean
    # less the mean over 1.5-2.5 mm remaining, its error the largest in the bins below 1.5 mm
    sig = [dict(failed=False, z=r["depth"], F=r["Fn"], bone=r["bone"], cut=r["cut_history"],
                tt=r["tt"], dt=r["dt"]) for r in (run, ref)]
    s = signal_errors(*sig)
    return dict(rise=s["rise"], binned=s["mean"],
                rms=math.sqrt(np.mean(d ** 2)) / math.sqrt(np.mean(F_ref ** 2)),
                peak=np.max(np.abs(d)) / np.max(np.abs(F_ref)),
                mean=abs(mean_run / mean_ref - 1.0),
                t_bone=abs(run["t_bone"] - ref["t_bone"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference-h", type=float, default=0.0625e-3)
    ap.add_argument("--reference-dt", type=float, default=0.005)
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed warm cuts per preset, the fastest reported (default 3)")
    ap.add_argument("--path-steps", type=int, default=300,
                    help="random-action env steps per preset of the friction-path table "
                         "(0: none; default %(default)s)")
    args = ap.parse_args(argv)
    print(f"# bench_cutting: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, press at {SPEED * 100:g} cm/s through 5 mm onto bone")
    t0 = time.perf_counter()
    ref = full_cut(cutting_config("default", h_cut=args.reference_h), args.reference_dt, repeat=0)
    print(f"reference h = {args.reference_h * 1e3:g} mm, dt = {args.reference_dt * 1e3:g} ms: "
          f"{ref['nodes']} nodes, {time.perf_counter() - t0:.1f} s, bone contact at "
          f"{ref['t_bone']:.4f} s, cut depth {ref['cut'] * 1e3:.3f} mm, energy balance "
          f"{100 * ref['balance']:.2f}%, {ref['snaps']} snaps, {ref['deferred']} deferred releases",
          flush=True)
    print("| preset | h_cut (mm) | dt (ms) | nodes | ms/step (mean) | ms/step (median) | steps/s | "
          "s per full cut | RMS err F_n | approach rise err (N) | binned mean err | "
          "peak err F_n | mean-force err | bone time err (ms) | energy balance | "
          "Newton iterations |")
    print("|" + "---|" * 16)
    results = {}
    for name, fid in FIDELITIES.items():
        cfg = cutting_config(name)
        run = full_cut(cfg, fid.dt, max(1, args.repeat))
        err = errors(run, ref)
        w = run["wall"]
        print(f"| {name} | {cfg.h_cut * 1e3:g} | {fid.dt * 1e3:g} | {run['nodes']} | "
              f"{1e3 * w.mean():.2f} | {1e3 * np.median(w):.2f} | {1.0 / w.mean():.0f} | "
              f"{w.sum():.2f} | {100 * err['rms']:.1f}% | {err['rise']:.3f} | "
              f"{100 * err['binned']:.1f}% | {100 * err['peak']:.1f}% | "
              f"{100 * err['mean']:.1f}% | {1e3 * err['t_bone']:.1f} | "
              f"{100 * run['balance']:.2f}% | {run['iterations']} |", flush=True)
        results[name] = (1.0 / w.mean(), err["rms"])
    for name, (speed, rms) in FLOORS.items():
        got_speed, got_rms = results[name]
        print(f"floor {name}: >= {speed} steps/s with RMS error <= {100 * rms:g}%: "
              f"{got_speed:.0f} steps/s ({'met' if got_speed >= speed else 'not met'}), "
              f"{100 * got_rms:.1f}% ({'met' if got_rms <= rms else 'not met'})")
    if args.path_steps > 0:
        path_table(args.path_steps)
    return 0


def path_table(steps: int) -> None:
    """The friction path's error at the control period per preset (module docstring), against
    the target of at most 1% median and 5% at the 95th percentile."""
    from study_substep_agreement import agreement

    print(f"\n# friction path at the control period: {steps} random-action env steps per "
          "preset (seed 0), one FE step against 16 sub-steps")
    print("| preset | FE steps in contact | median | 95th pct | target (1% / 5%) |")
    print("|---|---|---|---|---|")
    for name in FIDELITIES:
        rel, _ = agreement(name, steps)
        med, p95 = float(np.median(rel)), float(np.percentile(rel, 95))
        met = "met" if med <= 0.01 and p95 <= 0.05 else "not met"
        print(f"| {name} | {rel.size} | {med:.2%} | {p95:.1%} | {met} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
