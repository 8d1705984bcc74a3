"""Study of the bone-approach signal of the cutting presets against `accurate`.

A constant press (no slicing, the pose prescribed, TissueModel directly: no MuJoCo) from 20 um
above the surface until the blade touches the bone, on the nominal tissue and on tissues
randomized as the environment draws them (thickness 3-8 mm, modulus scale 0.7-1.3, G_c
300-700 J/m^2), at several press speeds. Each preset runs at its own step ``Fidelity.dt``; the
reference is `accurate`, run in the same invocation on the same cases. Per preset (the worst
case over the cases):

* mean-force error: the pressing force -F_z averaged over 0.25 mm bins of the remaining
  thickness from 2.5 mm to 0 (linear interpolation of each history), the largest relative
  difference of a bin from the reference's;
* rise error: the approach rise (the bin mean minus the mean over 1.5-2.5 mm remaining), the
  largest absolute difference from the reference's in the bins below 1.5 mm, N;
* sawtooth ratio: the RMS (and, in brackets, the largest) period-to-period change of the
  force, sampled every 10 ms (the environment's control period), in steady cutting (edge at
  least 0.5 mm deep and 1.5 mm above the bone), divided by the reference's;
* cut-depth jump: the largest advance of the reported cut depth beyond the blade's own advance
  between two 10 ms periods, mm (the release that reaches the interface included);
* time per step (the wall time of all the cases' steps over their number; thread counts set
  to 1) and per 10 ms of pressing.

Usage: python benchmarks/study_approach_signal.py [--presets fast,train,default]
       [--speeds 2,10,20] [--random 3] [--seed 0]
(a preset may carry TissueConfig overrides, ``name:field=value[:field=value]``, e.g.
``fast:gradual_release=True`` or ``train:gradual_release=False:front_split=True``, the
`train` of before the gradual release; it runs at the preset's step)
(the default run: nominal tissue at 2, 10 and 20 mm/s plus 3 randomized tissues at 10 mm/s;
`--all-speeds` runs the randomized tissues at every speed).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import ast  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.tissue import TissueConfig, TissueModel  # noqa: E402
from envs.tissue.config import FractureConfig  # noqa: E402
from envs.tissue.contact import ContactConvergenceError  # noqa: E402
from envs.tissue.presets import FIDELITIES, cutting_config  # noqa: E402

BIN = 0.25e-3  # bin width of the remaining thickness, m
R_MAX = 2.5e-3  # bins from here down to the interface
PLATEAU = (1.5e-3, 2.5e-3)  # the approach rise is taken against the mean force over this, m
PERIOD = 0.01  # the environment's control period, s
STEADY = (0.5e-3, 1.5e-3)  # steady cutting: edge this deep at least, this far from the bone


def tissue(thickness: float = 5e-3, modulus_scale: float = 1.0, G_c: float = 500.0) -> dict:
    """cutting_config overrides of a tissue drawn like the environment's (its _tissue_config:
    moduli scaled, thickness, G_c; the rest nominal)."""
    mat = TissueConfig().material
    s = modulus_scale
    material = replace(mat, E_inf=mat.E_inf * s, E_i=tuple(e * s for e in mat.E_i),
                       K=None if mat.K is None else mat.K * s)
    return dict(tissue_thickness=thickness, material=material, fracture=FractureConfig(G_c=G_c))


def press(cfg: TissueConfig, dt: float, speed: float, model: TissueModel | None = None) -> dict:
    """Press ``cfg``'s blade at ``speed`` (m/s) from 20 um above the surface until it touches
    the bone (or 20 um past the interface); per step: edge depth z (m), F_n (N), cut depth (m),
    bone contact, wall time (s); ``failed`` when a step's contact did not converge."""
    model = TissueModel(cfg) if model is None else model
    z0, z_end = -2e-5, cfg.tissue_thickness + 2e-5
    n = int(math.ceil((z_end - z0) / (speed * dt)))
    z, F, cut, bone, wall = [], [], [], [], []
    for k in range(1, n + 1):
        zk = min(z0 + speed * dt * k, z_end)
        t0 = time.perf_counter()
        try:
            r = model.step(dt, (cfg.y_cut, zk), (0.0, 0.0, speed))
        except ContactConvergenceError:  # (counted as a failed case: every error infinite)
            return dict(failed=True, wall=np.array(wall), nodes=model.n_nodes)
        wall.append(time.perf_counter() - t0)
        z.append(zk)
        F.append(-r.force[2])
        cut.append(r.cut_depth)
        bone.append(r.bone_contact)
        if r.bone_contact:
            break
    return dict(failed=False, z=np.array(z), F=np.array(F), cut=np.array(cut),
                bone=np.array(bone), wall=np.array(wall),
                tt=cfg.tissue_thickness, dt=dt, speed=speed, nodes=model.n_nodes)


def _tissue_phase(run: dict) -> tuple[np.ndarray, np.ndarray]:
    """(remaining thickness ascending, F_n) of the steps with the edge in the tissue."""
    r = run["tt"] - run["z"]
    keep = (r > 0.0) & (run["z"] > 0.0) & ~run["bone"]
    return r[keep][::-1], run["F"][keep][::-1]


def _bins(r: np.ndarray) -> np.ndarray:
    """Bin index of each remaining thickness r (0: the last 0.25 mm; -1 outside 0-2.5 mm)."""
    k = np.floor(r / BIN + 1e-9).astype(int)
    return np.where((r > 0.0) & (k < round(R_MAX / BIN)), k, -1)


def sawtooth(run: dict) -> tuple[float, float]:
    """(RMS, largest) change of F_n between consecutive 10 ms periods in steady cutting, N."""
    every = max(1, int(round(PERIOD / run["dt"])))
    z, F = run["z"][every - 1::every], run["F"][every - 1::every]
    dF = np.diff(F)
    keep = (z[:-1] >= STEADY[0]) & (run["tt"] - z[1:] >= STEADY[1])
    if not keep.any():
        return math.nan, math.nan
    return float(np.sqrt(np.mean(dF[keep] ** 2))), float(np.max(np.abs(dF[keep])))


def cut_jump(run: dict) -> float:
    """Largest advance of the reported cut depth beyond the blade's advance between two
    consecutive 10 ms periods, m."""
    every = max(1, int(round(PERIOD / run["dt"])))
    z = np.r_[-2e-5, run["z"][every - 1::every]]
    c = np.r_[0.0, run["cut"][every - 1::every]]
    if run["z"].size % every:  # the last (bone contact) step as well
        z, c = np.r_[z, run["z"][-1]], np.r_[c, run["cut"][-1]]
    return float(np.max(np.diff(c) - np.maximum(np.diff(z), 0.0)))


def compare(run: dict, ref: dict) -> dict:
    """The signal errors of ``run`` against ``ref`` (same tissue and speed): the reference is
    interpolated (linearly, in the remaining thickness) to the run's steps, so that both are
    averaged over the same points, the ones the run reports (as bench_cutting does)."""
    if run["failed"] or ref["failed"]:
        return dict(mean=math.inf, rise=math.inf, saw=math.inf, saw_max=math.inf,
                    jump=math.inf, rise_last=math.nan)
    r, F = _tissue_phase(run)
    r_ref, F_ref = _tissue_phase(ref)
    keep = r >= r_ref[0]  # (not below the reference's last tissue step)
    r, F = r[keep], F[keep]
    G = np.interp(r, r_ref, F_ref)
    k = _bins(r)
    n_bins = round(R_MAX / BIN)
    plat = (r >= PLATEAU[0]) & (r <= PLATEAU[1])
    p, p_ref = F[plat].mean(), G[plat].mean()
    mean_err = np.zeros(n_bins)
    rise_err = np.zeros(n_bins)
    rise_ref = np.zeros(n_bins)
    for i in range(n_bins):
        s = k == i
        if not s.any():
            continue
        mean_err[i] = abs(F[s].mean() / G[s].mean() - 1.0)
        rise_ref[i] = G[s].mean() - p_ref
        rise_err[i] = abs((F[s].mean() - p) - rise_ref[i])
    low = np.arange(n_bins) < round(PLATEAU[0] / BIN)
    saw, saw_max = sawtooth(run)
    saw_ref, saw_ref_max = sawtooth(ref)
    return dict(mean=float(mean_err.max()), rise=float(rise_err[low].max()),
                saw=saw / saw_ref, saw_max=saw_max / saw_ref_max, jump=cut_jump(run),
                rise_last=float(rise_ref[0]))


def cases(speeds, n_random: int, seed: int, all_speeds: bool) -> list[tuple[str, dict, float]]:
    """(label, tissue overrides, speed m/s): the nominal tissue at every speed, then
    ``n_random`` randomized tissues (at the middle speed, or at every speed)."""
    out = [(f"nominal {v * 1e3:g} mm/s", tissue(), v) for v in speeds]
    rng = np.random.default_rng(seed)
    for i in range(n_random):
        th, s, G = rng.uniform(3e-3, 8e-3), rng.uniform(0.7, 1.3), rng.uniform(300.0, 700.0)
        label = f"random {i}: {th * 1e3:.2f} mm, E x{s:.2f}, G_c {G:.0f}"
        for v in (speeds if all_speeds else [speeds[len(speeds) // 2]]):
            out.append((f"{label}, {v * 1e3:g} mm/s", tissue(th, s, G), v))
    return out


def preset_spec(name: str):
    """(config factory: tissue overrides -> TissueConfig, step s) of the preset ``name``, or
    of ``preset:field=value[:field=value...]`` (TissueConfig overrides, Python literals)."""
    base, *items = name.split(":")
    over = {}
    for item in items:
        key, _, value = item.partition("=")
        over[key] = ast.literal_eval(value)
    return (lambda **tis: cutting_config(base, **{**over, **tis})), FIDELITIES[base].dt


def study(specs: dict, case_list, verbose: bool = True) -> dict:
    """Runs every spec ({name: (config factory, dt)}, `accurate` added as the reference) on
    every case; returns {name: summary} (worst case over the cases)."""
    specs = {"accurate": preset_spec("accurate"), **specs}
    names = list(specs)
    # load / compile the kernels once (numba) so that no case books it as step time
    for make, dt in specs.values():
        press(make(**tissue(3e-3)), dt, 0.02)
    runs = {n: [] for n in names}
    for label, tis, v in case_list:
        for n in names:
            make, dt = specs[n]
            runs[n].append(press(make(**tis), dt, v))
        if verbose:
            ref = runs["accurate"][-1]
            msg = "; ".join(f"{n} {100 * c['mean']:.1f}% {c['rise']:.3f} N saw {c['saw']:.1f} "
                            f"({c['saw_max']:.1f}) jump {c['jump'] * 1e3:.2f}"
                            for n in names[1:] for c in [compare(runs[n][-1], ref)])
            print(f"# {label}: accurate rise over the last 0.25 mm "
                  f"{compare(ref, ref)['rise_last']:.2f} N; {msg}", flush=True)
    out = {}
    for n in names:
        cs = [compare(r, ref) for r, ref in zip(runs[n], runs["accurate"])]
        ms = sum(r["wall"].sum() for r in runs[n]) / sum(r["wall"].size for r in runs[n])
        make, dt = specs[n]
        cfg = make(**tissue())
        out[n] = dict(mean=max(c["mean"] for c in cs), rise=max(c["rise"] for c in cs),
                      saw=max(c["saw"] for c in cs), saw_max=max(c["saw_max"] for c in cs),
                      jump=max(c["jump"] for c in cs), ms_step=1e3 * ms,
                      ms_period=1e3 * ms * PERIOD / dt, dt=dt, h_cut=cfg.h_cut,
                      rows=_rows(cfg), nodes=TissueModel(cfg).n_nodes)
    return out


def table(out: dict) -> str:
    rows = ["| preset | h_cut (mm) | rows (5 mm) | dt (ms) | nodes (5 mm) | mean-force err | "
            "rise err (N) | sawtooth ratio RMS (max) | cut-depth jump (mm) | ms/step | "
            "ms per 10 ms |", "|" + "---|" * 11]
    for n, s in out.items():
        rows.append(f"| {n} | {s['h_cut'] * 1e3:g} | {s['rows']} | {s['dt'] * 1e3:g} | "
                    f"{s['nodes']} | {100 * s['mean']:.1f}% | {s['rise']:.3f} | "
                    f"{s['saw']:.2f} ({s['saw_max']:.2f}) | {1e3 * s['jump']:.2f} | "
                    f"{s['ms_step']:.2f} | {s['ms_period']:.2f} |")
    return "\n".join(rows)


def _rows(cfg: TissueConfig) -> int:
    """Element rows through the tissue of ``cfg``'s mesh."""
    from envs.tissue.model import build_mesh
    zs = build_mesh(cfg).zs
    return int(np.sum(zs < cfg.tissue_thickness * (1 - 1e-9)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(n for n in FIDELITIES if n != "accurate"))
    ap.add_argument("--speeds", default="2,10,20", help="press speeds, mm/s")
    ap.add_argument("--random", type=int, default=3, help="randomized tissues (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--all-speeds", action="store_true",
                    help="run the randomized tissues at every speed")
    args = ap.parse_args(argv)
    speeds = [float(s) * 1e-3 for s in args.speeds.split(",")]
    t0 = time.perf_counter()
    specs = {n: preset_spec(n) for n in args.presets.split(",") if n != "accurate"}
    out = study(specs, cases(speeds, args.random, args.seed, args.all_speeds))
    print(table(out))
    print(f"# criteria: mean-force err <= 3%, rise err <= 0.08 N, sawtooth ratio <= 2, "
          f"cut-depth jump <= 0.1 mm; {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
