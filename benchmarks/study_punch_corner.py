"""Mesh convergence of a sharp flat punch's force on the pressing default mesh (issue 17).

Scene (:func:`punch_history`): plane strain, a rigid frictionless flat punch 0.5 mm wide with
sharp corners centred on the default N = 2 tissue layer (15 mm wide, 5 mm thick) bonded to a
rigid base, sides on rollers; the punch displacement ramps linearly to 0.1 mm in 1 s
(dt = 25 ms, 2.5 um per step: below the substep travel 0.5 h_cut of every mesh here, so all
meshes share one time grid; halving every step changes the forces by < 5e-6) and is held to
1000 s (10 equal steps between report times). Force per unit length at ten times from 0.25 s to
1000 s, in two variants:

* ``contact``: the punch as a blade (node-to-rigid-surface penalty contact);
* ``dirichlet``: no contact, u_z prescribed on the surface nodes |y| <= b/2 (u_y free: the
  frictionless punch's boundary condition; a sharp punch's contact zone is exactly its
  width), force = the z reactions of those nodes: a second discretization of the same problem,
  without penalty or contact.

Meshes (``--family``): "nested" (default) bisects every element of the pressing default mesh
``pressing_config()`` (h_cut = 0.05 mm) ``level`` times, far field included, so the sequence
converges to the continuum solution; "pressing" is ``pressing_config(h_cut=h)``, whose far
field stays capped at h_max = 1.5 mm (it converges to that far field's solution). Each variant is
extrapolated to h = 0 (Richardson) from its two finest meshes at first order (the asymptotic
order of the error at the corners; the order observed on the three finest, printed beside it,
falls towards 1 as the meshes refine); the two variants' extrapolations must agree (the
independent check); the nested contact one is the reference of
tests/tissue/test_tissue_contact.py::test_sharp_punch_force_on_the_pressing_mesh. Printed: one
markdown table per variant (force, error against the contact extrapolation per mesh: min..max
over the times) and the extrapolated values.

Usage: python benchmarks/study_punch_corner.py [--levels 4] [--family nested|pressing]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from envs.tissue import BladeConfig, TissueModel  # noqa: E402
from envs.tissue.config import PRESSING_H_CUT, pressing_config  # noqa: E402
from envs.tissue.mesh import structured_mesh  # noqa: E402
from envs.tissue.model import build_mesh  # noqa: E402

WIDTH = 0.5e-3  # m, punch width
DEPTH = 0.1e-3  # m, punch displacement after the ramp
RAMP = 1.0  # s
RAMP_DT = 0.025  # s
#: s, the report times (the first three during the ramp)
TIMES = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
HOLD_STEPS = 10  # equal steps between two report times of the hold


def punch_history(level: int, variant: str = "contact", family: str = "nested") -> np.ndarray:
    """(len(TIMES),) force per unit length (N/m, pressing positive) of the scene on the mesh of
    refinement ``level`` (h_cut = PRESSING_H_CUT / 2**level) of ``family``, ``variant``
    "contact" or "dirichlet" (module docstring)."""
    if variant not in ("contact", "dirichlet"):
        raise ValueError(f"variant must be 'contact' or 'dirichlet', got {variant!r}")
    if family not in ("nested", "pressing"):
        raise ValueError(f"family must be 'nested' or 'pressing', got {family!r}")
    base = pressing_config(h_cut=PRESSING_H_CUT / 2 ** level, foundation="rigid",
                           slicing=False, blade=None)
    if family == "nested":
        m0 = build_mesh(pressing_config(foundation="rigid"))
        mesh = structured_mesh(bisect(m0.ys, level), bisect(m0.zs, level),
                               (m0.zs.size - 1) * 2 ** level)
    else:
        mesh = build_mesh(base)
    yc = base.y_cut  # the punch's centre: mid-width, on the fine band
    if variant == "contact":
        model = TissueModel(replace(base, blade=BladeConfig(kind="punch", width=WIDTH, mu=0.0),
                                    initial_pose=(yc, 0.0)), mesh=mesh)
    else:
        X = mesh.nodes
        tol = 1e-9 * base.width
        bottom = np.flatnonzero(X[:, 1] >= X[:, 1].max() - tol)
        sides = np.flatnonzero((X[:, 0] <= tol) | (X[:, 0] >= X[:, 0].max() - tol))
        punch = np.flatnonzero((np.abs(X[:, 1]) < tol)
                               & (np.abs(X[:, 0] - yc) <= 0.5 * WIDTH + tol))
        model = TissueModel(base, mesh=mesh,
                            dirichlet={"y": np.concatenate([bottom, sides]),
                                       "z": np.concatenate([bottom, punch]), "x": bottom})
        dofs = model.dof(punch, "z")

    def advance(dt: float, d: float) -> float:
        if variant == "contact":
            return -float(model.step(dt, (yc, d)).force_per_length[2])
        model.step(dt, prescribed=(dofs, np.full(punch.size, d)))
        return float(model.reactions()[punch, 2].sum())

    out = []
    t = 0.0
    n_ramp = round(RAMP / RAMP_DT)
    for k in range(1, n_ramp + 1):
        t_new = k * RAMP_DT
        f = advance(t_new - t, DEPTH * t_new / RAMP)
        t = t_new
        if any(abs(t - T) < 1e-9 for T in TIMES):
            out.append(f)
    for T in TIMES:
        if T <= RAMP:
            continue
        for _ in range(HOLD_STEPS):  # equal steps: one factorization per interval
            f = advance((T - t) / HOLD_STEPS, DEPTH)
        t = T
        out.append(f)
    return np.array(out)


def bisect(lines: np.ndarray, level: int) -> np.ndarray:
    """Grid lines with every interval of ``lines`` split into 2**level equal parts."""
    n = 2 ** level
    a, b = lines[:-1, None], lines[1:, None]
    inner = (a + (b - a) * (np.arange(n)[None, :] / n)).ravel()
    return np.append(inner, lines[-1])


def richardson(F: np.ndarray, order: float | None = None) -> tuple[np.ndarray, float]:
    """Extrapolation to h = 0 of forces F (meshes, times) on meshes halving h, from the two
    finest, at ``order`` or (None) the order observed on the three finest (its median over the
    times); returns (F_0 (times,), the order used)."""
    if order is None:
        d1, d2 = F[-2] - F[-3], F[-1] - F[-2]
        order = float(np.median(np.log2(d1 / d2)))
    return F[-1] + (F[-1] - F[-2]) / (2.0 ** order - 1.0), order


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, default=4, help="meshes: levels 0 .. LEVELS-1 (>= 3)")
    ap.add_argument("--family", default="nested", choices=("nested", "pressing"))
    args = ap.parse_args(argv)
    if args.levels < 3:
        raise ValueError(f"levels must be >= 3 (the observed order needs three meshes), got "
                         f"{args.levels}")
    levels = range(args.levels)
    res = {}
    for variant in ("contact", "dirichlet"):
        rows = []
        for lv in levels:
            t0 = time.perf_counter()
            rows.append(punch_history(lv, variant, args.family))
            print(f"# {variant} level {lv}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        res[variant] = np.array(rows)
    # the reference: first order (the asymptotic order of the error at the punch's corners:
    # the observed order falls towards 1 as the meshes refine); the observed-order
    # extrapolation is printed beside it as the uncertainty of the extrapolation
    ref, _ = richardson(res["contact"], 1.0)
    print(f"family {args.family}")
    for variant, F in res.items():
        print(f"\n{variant}: force per length (N/m) at t (s); error vs the reference")
        print("| h_cut (mm) | " + " | ".join(f"{T:g}" for T in TIMES) + " | error min..max |")
        print("|---" * (len(TIMES) + 2) + "|")
        for lv, f in zip(levels, F):
            e = f / ref - 1.0
            print(f"| {PRESSING_H_CUT * 1e3 / 2 ** lv:g} | " + " | ".join(f"{v:.4f}" for v in f)
                  + f" | {100 * e.min():+.2f} .. {100 * e.max():+.2f}% |")
        for order in (1.0, None):
            F0, p = richardson(F, order)
            e0 = F0 / ref - 1.0
            print(f"| extrapolated, order {p:.2f} | " + " | ".join(f"{v:.4f}" for v in F0)
                  + f" | {100 * e0.min():+.3f} .. {100 * e0.max():+.3f}% |")
    gap = richardson(res["dirichlet"], 1.0)[0] / ref - 1.0
    print(f"\nthe two variants' first-order extrapolations differ by {np.abs(gap).max():.1e} "
          "(max over the times)")
    print("reference (contact, first-order extrapolation):", ", ".join(f"{v:.4f}" for v in ref))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
