"""Run time against error for the Stage I half-space stresses, on one core.

Prints one table: points per second and max relative error (against a high-order quadrature
reference on a sample of points) for
  * the closed-form path (both load types, S1 and S2, all six components, plus Tresca),
  * the closed-form displacements (both load types, U1 and U2, three components, plus the
    elastic u), timed alternately with the stresses on the same points; its rate is also
    given relative to the stresses' (its accuracy is checked in tests/test_halfspace.py:
    there is no quadrature reference for it here),
  * the composite Gauss quadrature path at a few orders,
  * a per-point, per-component adaptive double quadrature (scipy dblquad) in the style of the
    source's MATLAB code (its dblquad/quad2d calls), the baseline.

Usage: ``python benchmarks/bench_halfspace.py [--points 200000] [--sample 40]``
The relative error of a point is the largest component error over the largest reference
component at that point (S1 and S2 of both loads together).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, as the floor is stated per core

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy import integrate  # noqa: E402

from analytics import halfspace as hs  # noqa: E402
from analytics.stress import tresca  # noqa: E402

A, B, NU = 0.1, 0.001, 0.45


def sample_points(n: int, seed: int) -> np.ndarray:
    """Points around the patch, depths 0.1 b ... 20 b, at least 0.05 b from the edge planes."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5 * A, 1.5 * A, n)
    y = rng.uniform(-5 * B, 5 * B, n)
    z = B * 10 ** rng.uniform(-1, np.log10(20), n)
    near = (np.abs(np.abs(x) - A) < 0.05 * B) | (np.abs(np.abs(y) - B) < 0.05 * B)
    y[near] += 0.1 * B
    return np.stack([x, y, z], axis=-1)


def _fields_and_elastic(parts: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Both parts of both loads side by side, and the elastic field (p = q = 1, nu = NU)."""
    fields = np.concatenate([parts["normal"][0], parts["normal"][1],
                             parts["tangential"][0], parts["tangential"][1]], axis=-1)
    k = 1.0 - 2.0 * NU
    elastic = parts["normal"][0] + k * parts["normal"][1] + parts["tangential"][0] + k * parts["tangential"][1]
    return fields, elastic


def closed_form(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fields, stress = _fields_and_elastic(hs.all_stress_parts(points, A, B))
    return fields, tresca(stress)


def closed_form_displacement(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _fields_and_elastic(hs.all_displacement_parts(points, A, B))


def quadrature(points: np.ndarray, order: int) -> np.ndarray:
    out = [np.concatenate(hs.quadrature_stress_parts(points, A, B, load, order=order), axis=-1)
           for load in hs.LOAD_TYPES]
    return np.concatenate(out, axis=-1)


def dblquad_baseline(points: np.ndarray) -> np.ndarray:
    """One scipy dblquad per nonzero component and point, as the source's appendix does."""
    out = np.zeros((len(points), 24))
    for n, (x, y, z) in enumerate(points):
        col = 0
        for load in hs.LOAD_TYPES:
            for part in (0, 1):
                for comp in range(6):
                    if part == 1 and comp in (2, 3, 4):  # identically zero (1 - 2 nu) parts
                        col += 1
                        continue

                    def f(eta, xi, part=part, comp=comp, load=load):
                        return hs.point_force_kernels(x - xi, y - eta, z, load)[part][comp]

                    out[n, col] = integrate.dblquad(f, -A, A, -B, B)[0]
                    col += 1
    return out


def rel_err(value: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.max(np.abs(value - ref), axis=-1) / np.max(np.abs(ref), axis=-1)))


def timed(fn, *args, repeat: int = 1):
    best, result = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=200_000, help="points for the closed-form timing")
    parser.add_argument("--sample", type=int, default=40, help="points with a quadrature reference")
    parser.add_argument("--baseline-points", type=int, default=2, help="points for the dblquad baseline")
    args = parser.parse_args()

    sample = sample_points(args.sample, seed=11)
    t_ref, reference = timed(quadrature, sample, 64)

    rows = []
    big = sample_points(args.points, seed=12)
    closed_form(big[:1000])  # warm-up
    closed_form_displacement(big[:1000])
    # Alternate the two so that both see the same load of the shared machine; best of three.
    t_cf, t_u = np.inf, np.inf
    for _ in range(3):
        t_cf = min(t_cf, timed(closed_form, big)[0])
        t_u = min(t_u, timed(closed_form_displacement, big)[0])
    cf_fields, _ = closed_form(sample)
    rows.append(("closed form, 24 fields + Tresca", args.points / t_cf, rel_err(cf_fields, reference)))
    rows.append(("closed form displacement, 12 fields + u", args.points / t_u, float("nan")))

    for order in (8, 16, 32):
        t_q, q = timed(quadrature, sample[: max(5, args.sample // 4)], order)
        rows.append((f"Gauss quadrature, order {order}", max(5, args.sample // 4) / t_q,
                     rel_err(q, reference[: max(5, args.sample // 4)])))

    base = sample[: args.baseline_points]
    t_b, b = timed(dblquad_baseline, base)
    base_rate = args.baseline_points / t_b
    rows.append(("per-point dblquad (source style)", base_rate, rel_err(b, reference[: args.baseline_points])))

    print(f"Stage I half-space stresses, a = {A} m, b = {B} m; one core; reference: order-64 "
          f"graded Gauss quadrature on {args.sample} points ({t_ref:.1f} s)")
    print(f"{'method':<40} {'points/s':>12} {'max rel err':>12} {'speed-up vs baseline':>22}")
    for name, rate, err in rows:
        print(f"{name:<40} {rate:>12.4g} {err:>12.2e} {rate / base_rate:>22.4g}")
    print(f"displacement rate / stress rate (same points, same run): {t_cf / t_u:.2f}")


if __name__ == "__main__":
    main()
