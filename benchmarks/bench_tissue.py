"""Benchmark of the tissue FE core (envs.tissue): wall time per step and force error vs mesh.

Scenario (dt = 10 ms, no cutting): the blade presses from 20 um above the surface to a depth
(1 s), then slices along x at 20 mm/s (1 s) while held at that depth. For each mesh size the table
gives nodes, DOFs, steps per second of the 200 timed steps (one core: run with OMP/OPENBLAS
threads = 1, set below) with and without the one-off work they include ("steady": less the
dt = 10 ms factorization and the contact compliance columns, which a longer run amortizes), the
split of the step time (solve = the compiled solution phases: contact-free prediction, pins,
condensed contact Newton, history update; update = energy account and result), the one-off
factor time, and the force
error against the finest mesh of the family: max over the history of |F - F_finest| /
max |F_finest| for F_z and F_x. The floor of the issue (>= 1000 steps/s with <= 2 % force error
for pressing and sliding without cutting) is checked on the pressing default mesh
(envs.tissue.pressing_config: the graded family at h_cut = 0.05 mm) with the punch, and printed
below the table.

Usage: python benchmarks/bench_tissue.py [--quick] [--repeat N] [--plots DIR]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.tissue import BladeConfig, TissueConfig, TissueModel  # noqa: E402
from envs.tissue.config import PRESSING_GRADING, PRESSING_H_CUT  # noqa: E402

DT = 0.01
N_PRESS = 100  # steps of the pressing phase (F_z is reported at its end)


FLOOR_SPS, FLOOR_ERR = 1000.0, 0.02  # the issue's floor for pressing and sliding


def scenario(cfg: TissueConfig, depth: float, n_press: int = 100, n_slide: int = 100):
    """Run press + slide; returns (forces (n, 3) N, steps/s of the timed steps, timing dict, model);
    timing["wall"] is their wall time, s."""
    model = TissueModel(cfg)
    y0 = cfg.y_cut
    F = []
    # warm-up step (factorization happens here; numba kernels compiled at import/first call)
    F.append(model.step(DT, (y0, -2e-5), (0.0, 0.0, 0.0)).force)
    t_first = dict(model.timing)
    model.reset_timing()
    t0 = time.perf_counter()
    for k in range(1, n_press + 1):
        z = -2e-5 + (depth + 2e-5) * k / n_press
        F.append(model.step(DT, (y0, z), (0.0, 0.0, (depth + 2e-5) / (n_press * DT))).force)
    for _ in range(n_slide):
        F.append(model.step(DT, (y0, depth), (0.02, 0.0, 0.0)).force)
    wall = time.perf_counter() - t0
    tm = dict(model.timing)
    tm["factor_first"] = t_first["factor"]
    tm["wall"] = wall
    return np.array(F), (n_press + n_slide) / wall, tm, model


FAMILIES = {
    # default family: uniform rows through the tissue depth (what cutting will need)
    "uniform": (dict(), [0.5e-3, 0.25e-3, 0.125e-3, 0.0625e-3]),
    # pressing/sliding family (envs.tissue.pressing_config): rows graded with depth (x1.25), fine
    # band +-1.2 mm; the default pressing mesh is its h_cut = PRESSING_H_CUT
    "graded": (PRESSING_GRADING, [0.2e-3, 0.1e-3, PRESSING_H_CUT, 0.025e-3]),
}
BLADES = {
    "wedge 30deg, r=25um, 0.5 mm deep": (BladeConfig(), 0.5e-3),
    "punch 2 mm, 0.1 mm deep": (BladeConfig(kind="punch", width=2e-3), 0.1e-3),
}


def run(quick: bool = False, repeat: int = 1) -> list[dict]:
    """The table rows; each mesh is run ``repeat`` times (same forces), its fastest run kept."""
    rows = []
    for fam, (extra, sizes) in FAMILIES.items():
        if quick:
            sizes = sizes[:3]
        for bname, (blade, depth) in BLADES.items():
            results = []
            for h in sizes:
                cfg = TissueConfig(h_cut=h, blade=blade, **extra)
                F, sps, tm, model = max((scenario(cfg, depth) for _ in range(max(1, repeat))),
                                        key=lambda res: res[1])
                results.append((h, F, sps, tm, model))
            Fref = results[-1][1]
            scale = np.max(np.abs(Fref[:, 2]))
            for h, F, sps, tm, model in results:
                n = tm["steps"]
                rows.append(dict(
                    family=fam, blade=bname, h=h, nodes=model.n_nodes,
                    dofs=model._free_ip.size + model._free_ap.size, sps=sps,
                    steady=n / (tm["wall"] - tm["factor"]),
                    solve=1e6 * tm["solve"] / n,
                    update=1e6 * tm["update"] / n, factor=1e3 * (tm["factor_first"] + tm["factor"]),
                    err_z=np.max(np.abs(F[:, 2] - Fref[:, 2])) / scale,
                    err_x=np.max(np.abs(F[:, 0] - Fref[:, 0])) / scale,
                    Fz=F[N_PRESS, 2], Fx=F[-1, 0], default=(fam == "uniform" and h == 0.25e-3),
                    pressing=(fam == "graded" and h == PRESSING_H_CUT),
                    finest=(h == sizes[-1])))
    return rows


def table(rows: list[dict]) -> str:
    head = ("| family | blade | h_cut (mm) | nodes | free DOFs | steps/s | steady steps/s | "
            "solve us | update us | factor ms | F_z end press (N) | err F_z | "
            "err F_x |")
    sep = "|" + "---|" * 13
    out = [head, sep]
    for r in rows:
        mark = " (default)" if r["default"] else " (pressing default)" if r["pressing"] else ""
        err = (("ref", "ref") if r["finest"] else
               (f"{100 * r['err_z']:.1f}%", f"{100 * r['err_x']:.1f}%"))
        out.append(
            f"| {r['family']} | {r['blade']} | {r['h'] * 1e3:.4g}{mark} | {r['nodes']} | {r['dofs']} | "
            f"{r['sps']:.0f} | {r['steady']:.0f} | {r['solve']:.0f} | {r['update']:.0f} | "
            f"{r['factor']:.0f} | {r['Fz']:.4f} | {err[0]} | {err[1]} |")
    return "\n".join(out)


def floor(rows: list[dict]) -> str:
    """The issue's floor on the pressing default mesh with the punch (the wedge pressed into
    uncut tissue has no mesh-converged force: see envs.tissue.pressing_config)."""
    out = []
    for r in rows:
        if r["pressing"] and r["blade"].startswith("punch"):
            if r["finest"]:
                out.append(f"floor: {r['sps']:.0f} steps/s on the pressing default mesh; its force "
                           "error needs the finest mesh (run without --quick)")
                continue
            err = max(r["err_z"], r["err_x"])
            ok = r["sps"] >= FLOOR_SPS and err <= FLOOR_ERR
            out.append(f"floor (pressing default mesh, {r['blade']}, h_cut {r['h'] * 1e3:.4g} mm): "
                       f"{r['sps']:.0f} steps/s (steady {r['steady']:.0f}) >= {FLOOR_SPS:.0f}, "
                       f"force error {100 * err:.1f}% <= {100 * FLOOR_ERR:.0f}%: "
                       f"{'met' if ok else 'NOT met'}")
    return "\n".join(out)


def plots(outdir: Path) -> None:
    """Figures for docs/fe_core.md: bone-approach stiffness, and a deformed state."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analytics.materials import DEFAULT_TISSUE
    from envs.tissue.mesh import kerf_elements
    from envs.tissue.plot import plot_state

    outdir.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    for depth in (0.0, 2e-3, 4e-3, 4.5e-3, 4.75e-3, 5e-3):
        cfg = TissueConfig(slicing=False, material=DEFAULT_TISSUE,
                           blade=BladeConfig(kind="punch", width=0.4e-3, mu=0.0),
                           initial_pose=(7.5e-3, depth - 1e-5))
        model = TissueModel(cfg)
        model.set_active(~kerf_elements(model.mesh, cfg.y_cut, 0.5e-3, depth))
        d = np.linspace(0, 20e-6, 11)
        F = [-model.step(DT, (cfg.y_cut, depth + di)).force[2] for di in d]
        ax.plot(d * 1e6, F, "o-", ms=3, label=f"slot depth {depth * 1e3:.2f} mm"
                + (" (bone)" if depth >= 5e-3 else ""))
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xlabel("punch travel below slot bottom (um)")
    ax.set_ylabel("pressing force |F_z| (N)")
    ax.set_title("0.4 mm punch in a pre-cut slot, 5 mm tissue on 15 GPa bone")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(outdir / "bone_approach.png", dpi=120)
    plt.close(fig)
    cfg = TissueConfig(blade=BladeConfig(mu=0.3))
    model = TissueModel(cfg)
    for k in range(1, 51):
        model.step(DT, (cfg.y_cut, 0.5e-3 * k / 50), (0.0, 0.0, 0.001))
    plot_state(model, outdir / "wedge_state.png", scale=1.0,
               window=(cfg.y_cut - 3e-3, cfg.y_cut + 3e-3, -1.5e-3, 4e-3))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the finest mesh of each family")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each mesh N times and keep its fastest run (a loaded machine)")
    ap.add_argument("--plots", type=Path, default=None, help="write figures to this folder")
    args = ap.parse_args(argv)
    print(f"# bench_tissue: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, dt = {DT} s, press 1 s + slide 1 s at 20 mm/s")
    rows = run(args.quick, args.repeat)
    print(table(rows))
    print(floor(rows))
    if args.plots:
        plots(args.plots)
        print(f"figures written to {args.plots}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
