"""``python -m analytics stage1``: Tresca maps and a summary table for a sweep of slicing angles.

Conventions: SI units (m, s, Pa, N; plots in mm and kPa); x along the blade length (slicing
direction), y across the blade, z pointing into the material (depth, z > 0 inside);
tension-positive stress; Voigt order [xx, yy, zz, yz, xz, xy].

Usage::

    python -m analytics stage1 --out DIR [--angles 0 10 30 60 85] [--a 0.1] [--b 0.001]
        [--P0 1000] [--f 0.5] [--times T ...] [--material chicken_ligament_n2] [--tau-c PA]
        [--nx 121] [--nz 60] [--nt 201] [--xz-depth M] [--yz-depth M] [--no-progress-bar]

The blade edge loads the rectangle |x| <= a, |y| <= b with the raised-cosine history
P(t) = P0 (1 - cos(2 pi f t)) (Pa), split by the slicing angle alpha into a normal pressure
P cos(alpha) and a shear P sin(alpha) along +x. The viscoelastic stress (correspondence
principle, constant K) is evaluated on two planes, each an (nz, nx) grid:

* O-xz (y = 0): x in [-1.5 a, 1.5 a], z in (0, xz_depth] (default 5 b, where the field under the
  narrow edge lives; the source plotted to depth a, which leaves that layer unresolved);
* O-yz (x = 0): y in [-yz_depth, yz_depth], z in (0, yz_depth] (default 3 b: the scale of b).

Depths are ``z_k = depth k / nz``, k = 1..nz (z = 0 is excluded: the patch edges are singular
there). The spatial parts S1, S2 are computed once per plane and the hereditary integral
``int V dP`` once for the load history (sampled at nt points on [0, max(times)] plus the
requested times); every angle and time is then a linear combination of them.

The displacement (correspondence principle with the exact creep functions) is evaluated on the
same planes and on the surface z = 0, where it is finite everywhere.

Writes to DIR: ``tresca_{plane}_t{time}s.png`` (one panel per angle),
``stress_components_{plane}_t{time}s.png`` (six components at the largest angle),
``displacement_{plane}_t{time}s.png`` (u_x, u_y, u_z at the largest angle),
``surface_profile.png`` (the dent u_z at z = 0 along and across the blade at the largest angle,
at the requested times and at 1/4, 1/2, 3/4 of max(times)), ``dent_history.png`` (the dent at
the patch centre over [0, max(times)] for every angle, and the instantaneous-elastic dent at the
largest one), ``summary.json`` and ``summary.md`` (max Tresca per plane, angle and time with its
location, and the maximum dent on that plane's surface line with its location; with
``--tau-c``, the damage-initiation time and location over the history [0, max(times)]).
Exit code 0 on success, 2 for bad input (message on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analytics.argtypes import progress
from analytics.damage import first_exceedance, plane_maximum
from analytics.halfspace import (
    all_displacement_parts,
    all_stress_parts,
    hereditary_compliances,
    hereditary_V,
)
from analytics.materials import PRESETS, PronyMaterial, preset
from analytics.plots import (
    Plane,
    dent_history_figure,
    displacement_figure,
    save_figure,
    stress_component_figure,
    surface_profile_figure,
    tresca_figure,
)
from analytics.stress import tresca
from analytics.validation import finite_scalar, in_range, positive

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``stage1`` subcommand to ``subparsers``; it sets ``func`` to :func:`run`."""
    parser = subparsers.add_parser(
        "stage1", help="Tresca maps and summary of the viscoelastic half-space (Stage I)",
        description="Viscoelastic half-space under a raised-cosine blade-edge load: Tresca maps "
                    "in O-xz and O-yz for a sweep of slicing angles, and a summary table.",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--angles", type=float, nargs="+", default=[0.0, 10.0, 30.0, 60.0, 85.0],
                        metavar="DEG", help="slicing angles in degrees, in [-90, 90] "
                        "(default 0 10 30 60 85)")
    parser.add_argument("--a", type=float, default=0.1, help="half blade length along x, m (0.1)")
    parser.add_argument("--b", type=float, default=0.001, help="half edge width along y, m (0.001)")
    parser.add_argument("--P0", type=float, default=1000.0, help="load amplitude P0, Pa (1000)")
    parser.add_argument("--f", type=float, default=0.5, help="load frequency, Hz (0.5)")
    parser.add_argument("--times", type=float, nargs="+", default=None, metavar="T",
                        help="evaluation times, s, > 0 (default the load peak 1/(2f))")
    parser.add_argument("--material", default="chicken_ligament_n2", choices=sorted(PRESETS),
                        help="Prony material preset (default chicken_ligament_n2)")
    parser.add_argument("--tau-c", type=float, default=None, dest="tau_c",
                        help="critical shear stress, Pa: report damage initiation")
    parser.add_argument("--nx", type=int, default=121, help="horizontal grid points (121)")
    parser.add_argument("--nz", type=int, default=60, help="depth grid points (60)")
    parser.add_argument("--nt", type=int, default=201,
                        help="load-history samples on [0, max(times)] (201)")
    parser.add_argument("--xz-depth", type=float, default=None, dest="xz_depth",
                        help="depth of the O-xz maps, m (default 5 b: the field under the narrow edge "
                        "decays over a few b, so the source's depth a leaves it unresolved)")
    parser.add_argument("--yz-depth", type=float, default=None, dest="yz_depth",
                        help="depth and half-width of the O-yz maps, m (default 3 b)")
    parser.add_argument("--no-progress-bar", action="store_true", dest="no_progress_bar",
                        help="no progress bar (none either when stderr is not a terminal)")
    parser.set_defaults(func=run)


@dataclass(frozen=True)
class _PlaneGrid:
    """A plane's grid: h (n_h,) and z (n_z,) in m, points (n_z, n_h, 3)."""

    name: Plane
    h: NDArray[np.float64]
    z: NDArray[np.float64]
    points: NDArray[np.float64]


def _plane(name: Plane, half_width: float, depth: float, nh: int, nz: int) -> _PlaneGrid:
    """Grid of plane O-xz (y = 0) or O-yz (x = 0); depths depth k / nz, k = 1..nz."""
    h = np.linspace(-half_width, half_width, nh)
    z = depth * np.arange(1, nz + 1) / nz
    hh, zz = np.meshgrid(h, z)
    zero = np.zeros_like(hh)
    pts = np.stack([hh, zero, zz] if name == "xz" else [zero, hh, zz], axis=-1)
    return _PlaneGrid(name, h, z, pts)


def _count(name: str, value: int, low: int) -> int:
    """Check an integer option is >= low."""
    if value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value}")
    return value


def _time_tag(t: float) -> str:
    """Time in file names: milliseconds resolution, e.g. ``1.000s``."""
    return f"{t:.3f}s"


def _per_angle(parts: dict[str, tuple[NDArray, NDArray]], deg: float) -> tuple[NDArray, NDArray]:
    """Spatial parts at slicing angle ``deg``: stress = P(t) S1 + (int V dP)(t) S2, each (..., 6);
    displacement = (int J dP)(t) U1 + (int C dP)(t) U2, each (..., 3)."""
    ca, sa = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    (n1, n2), (t1, t2) = parts["normal"], parts["tangential"]
    return ca * n1 + sa * t1, ca * n2 + sa * t2


def run(args: argparse.Namespace) -> int:
    """Compute the maps and the summary and write them to ``args.out``; returns the exit code."""
    try:
        a, b = positive("a", args.a), positive("b", args.b)
        p0, f = finite_scalar("P0", args.P0), positive("f", args.f)
        angles = [in_range("angles", d, -90.0, 90.0, low_open=False, high_open=False)
                  for d in args.angles]
        times = sorted({positive("times", t) for t in (args.times or [0.5 / f])})
        tau_c = None if args.tau_c is None else positive("tau_c", args.tau_c)
        nx, nz, nt = _count("nx", args.nx, 2), _count("nz", args.nz, 2), _count("nt", args.nt, 2)
        xz_depth = positive("xz_depth", 5.0 * b if args.xz_depth is None else args.xz_depth)
        yz_depth = positive("yz_depth", 3.0 * b if args.yz_depth is None else args.yz_depth)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    material = preset(args.material)

    # Load history: piecewise-linear samples of the raised cosine, the requested times and the
    # surface profiles' quarter times included.
    quarters = times[-1] * np.array([0.25, 0.5, 0.75])
    t_hist = np.union1d(np.linspace(0.0, times[-1], nt), np.union1d(times, quarters))
    load = p0 * (1.0 - np.cos(2.0 * np.pi * f * t_hist))
    memory = hereditary_V(material, t_hist, load)  # int_0^t V(t - s) dP(s), Pa
    # int_0^t J(t - s) dP(s) and int_0^t C(t - s) dP(s): the displacement's two compliances.
    creep = hereditary_compliances(material, t_hist, load)
    t_index = np.searchsorted(t_hist, times)

    planes = [_plane("xz", 1.5 * a, xz_depth, nx, nz), _plane("yz", yz_depth, yz_depth, nx, nz)]
    rows: list[dict[str, Any]] = []
    damage: list[dict[str, Any]] = []
    files: list[Path] = []
    args.out.mkdir(parents=True, exist_ok=True)
    # per plane: its spatial parts, each angle's maps, each time's stress and displacement
    # figures; then the surface figures
    bar = progress(total=len(planes) * (1 + len(angles) + 2 * len(times)) + 1,
                   desc="Stage I", unit="step", enabled=not args.no_progress_bar)
    for grid in planes:
        parts = all_stress_parts(grid.points, a, b)
        bar.update()
        coords = np.stack(np.meshgrid(grid.h, grid.z), axis=-1)  # (n_z, n_h, 2): (h, z)
        # The plane's surface line z = 0, where the dent is (displacements are finite there).
        surface = grid.points[0] * np.array([1.0, 1.0, 0.0])
        surface_parts = all_displacement_parts(surface, a, b)
        taus: dict[int, dict[float, NDArray]] = {k: {} for k in range(len(times))}
        for deg in angles:
            s1, s2 = _per_angle(parts, deg)
            u1, u2 = _per_angle(surface_parts, deg)
            for k, n in enumerate(t_index):
                tau = tresca(load[n] * s1 + memory[n] * s2)
                taus[k][deg] = tau
                peak = plane_maximum(tau, coords)
                dent = creep[0][n] * u1[:, 2] + creep[1][n] * u2[:, 2]
                deepest = int(np.argmax(dent))
                rows.append({"plane": grid.name, "angle_deg": deg, "time_s": float(t_hist[n]),
                             "P_Pa": float(load[n]), "max_tresca_Pa": peak.value,
                             "h_m": peak.location[0], "z_m": peak.location[1],
                             "max_dent_m": float(dent[deepest]),
                             "dent_h_m": float(grid.h[deepest])})
            if tau_c is not None:
                # One Tresca map per history sample (a loop over times, vectorized over points).
                history = np.stack([tresca(load[n] * s1 + memory[n] * s2).ravel()
                                    for n in range(t_hist.size)])
                hit = first_exceedance(t_hist, history, tau_c)
                where = (coords.reshape(-1, 2)[hit.index].tolist() if hit.index is not None
                         else [None, None])
                damage.append({"plane": grid.name, "angle_deg": deg, "tau_c_Pa": tau_c,
                               "initiation_time_s": hit.time, "h_m": where[0], "z_m": where[1],
                               "max_tresca_Pa": hit.max_tau, "max_time_s": hit.max_time})
            bar.update()
        largest = max(angles, key=abs)
        s1, s2 = _per_angle(parts, largest)
        for k, n in enumerate(t_index):
            tag = _time_tag(float(t_hist[n]))
            title = (f"Tresca stress, plane O-{grid.name}, t = {t_hist[n]:.3g} s, "
                     f"P = {load[n]:.4g} Pa, {material.name}")
            fig = tresca_figure(grid.h, grid.z, taus[k], plane=grid.name, suptitle=title)
            files.append(save_figure(fig, args.out / f"tresca_{grid.name}_t{tag}.png"))
            fig = stress_component_figure(
                grid.h, grid.z, load[n] * s1 + memory[n] * s2, plane=grid.name,
                suptitle=f"Stress components, plane O-{grid.name}, alpha = {largest:g} deg, "
                         f"t = {t_hist[n]:.3g} s")
            files.append(save_figure(fig, args.out / f"stress_components_{grid.name}_t{tag}.png"))
            bar.update()
        u1, u2 = _per_angle(all_displacement_parts(grid.points, a, b), largest)
        for n in t_index:
            tag = _time_tag(float(t_hist[n]))
            fig = displacement_figure(
                grid.h, grid.z, creep[0][n] * u1 + creep[1][n] * u2, plane=grid.name,
                suptitle=f"Displacement, plane O-{grid.name}, alpha = {largest:g} deg, "
                         f"t = {t_hist[n]:.3g} s")
            files.append(save_figure(fig, args.out / f"displacement_{grid.name}_t{tag}.png"))
            bar.update()
    files += _surface_figures(args.out, planes, a, b, angles, material, t_hist, load, creep,
                              np.union1d(times, quarters))
    bar.update()
    bar.close()

    summary = {
        "units": {"length": "m", "time": "s", "stress": "Pa", "angle": "deg", "displacement": "m"},
        "parameters": {"a": a, "b": b, "P0": p0, "f": f, "material": material.name,
                       "times": times, "angles_deg": angles, "nx": nx, "nz": nz, "nt": nt,
                       "xz_depth": xz_depth, "yz_depth": yz_depth, "tau_c": tau_c},
        "grid_note": "h is x in plane xz (y = 0) and y in plane yz (x = 0); z = depth k/nz, k >= 1",
        "max_tresca": rows,
        "damage_initiation": damage,
    }
    files.append(args.out / "summary.json")
    files[-1].write_text(json.dumps(summary, indent=2, allow_nan=False))
    files.append(args.out / "summary.md")
    files[-1].write_text(_markdown(summary))
    print("Stage I outputs:")
    for path in files:
        print(f"  {path}")
    return 0


def _surface_figures(
    out: Path, planes: list[_PlaneGrid], a: float, b: float, angles: list[float],
    material: PronyMaterial, t_hist: NDArray, load: NDArray, creep: tuple[NDArray, NDArray],
    profile_times: NDArray,
) -> list[Path]:
    """The surface profile at ``profile_times`` and the centre dent's history; returns the files.

    Profiles along x (plane O-xz's line) and across y (O-yz's), at the largest angle; the dent
    history at the centre (0, 0, 0) for every angle, with the instantaneous-elastic dent
    P(t) (U1 + (1 - 2 nu0) U2) / G0 at the largest angle for comparison (its gap to the
    viscoelastic curve is the creep).
    """
    largest = max(angles, key=abs)
    profiles = []
    for grid in planes:
        u1, u2 = _per_angle(all_displacement_parts(grid.points[0] * np.array([1.0, 1.0, 0.0]), a, b),
                            largest)
        profiles.append({float(t_hist[n]): creep[0][n] * u1[:, 2] + creep[1][n] * u2[:, 2]
                         for n in np.searchsorted(t_hist, profile_times)})
    fig = surface_profile_figure(planes[0].h, profiles[0], planes[1].h, profiles[1],
                                 suptitle=f"Surface dent, alpha = {largest:g} deg, {material.name}")
    files = [save_figure(fig, out / "surface_profile.png")]
    centre = all_displacement_parts(np.zeros(3), a, b)
    dents = {}
    for deg in angles:
        u1, u2 = _per_angle(centre, deg)
        dents[f"alpha = {deg:g} deg"] = creep[0] * u1[2] + creep[1] * u2[2]
    u1, u2 = _per_angle(centre, largest)
    dents[f"instantaneous elastic, alpha = {largest:g} deg"] = (
        load * (u1[2] + (1.0 - 2.0 * material.nu0) * u2[2]) / material.G0)
    fig = dent_history_figure(t_hist, load, dents,
                              suptitle=f"Dent at the patch centre under P(t), {material.name}")
    files.append(save_figure(fig, out / "dent_history.png"))
    return files


def _markdown(summary: dict[str, Any]) -> str:
    """Summary tables in Markdown (stresses in kPa, lengths in mm)."""
    p = summary["parameters"]
    lines = [
        "# Stage I summary",
        "",
        f"Material {p['material']}, a = {p['a']:g} m, b = {p['b']:g} m, "
        f"P(t) = {p['P0']:g} Pa (1 - cos(2 pi {p['f']:g} t)); grid {p['nx']} x {p['nz']}, "
        f"O-xz depth {p['xz_depth'] * 1e3:g} mm, O-yz depth {p['yz_depth'] * 1e3:g} mm.",
        "h is x in O-xz (y = 0) and y in O-yz (x = 0).",
        "Maxima at an edge of the patch (x = +-a or y = +-b) next to the surface sit on the",
        "logarithmic edge singularity of the uniform-load idealisation: they grow as the first",
        "grid depth shrinks (docs/stress_and_damage.md), so compare them at equal grids only.",
        "",
        "The maximum dent is the largest u_z (into the material) on the plane's surface line",
        "z = 0, at h_dent.",
        "",
        "| plane | angle (deg) | t (s) | P (kPa) | max Tresca (kPa) | h (mm) | z (mm) "
        "| max dent (um) | h_dent (mm) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in summary["max_tresca"]:
        lines.append(f"| O-{r['plane']} | {r['angle_deg']:g} | {r['time_s']:.4g} | "
                     f"{r['P_Pa'] * 1e-3:.4g} | {r['max_tresca_Pa'] * 1e-3:.4g} | "
                     f"{r['h_m'] * 1e3:.4g} | {r['z_m'] * 1e3:.4g} | "
                     f"{r['max_dent_m'] * 1e6:.4g} | {r['dent_h_m'] * 1e3:.4g} |")
    if summary["damage_initiation"]:
        lines += [
            "",
            f"Damage initiation (tau > tau_c = {p['tau_c'] * 1e-3:g} kPa) over t in "
            f"[0, {p['times'][-1]:g}] s:",
            "",
            "| plane | angle (deg) | initiation t (s) | h (mm) | z (mm) | max Tresca (kPa) |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for d in summary["damage_initiation"]:
            if d["initiation_time_s"] is None:
                when, h, z = "never", "-", "-"
            else:
                when = f"{d['initiation_time_s']:.4g}"
                h, z = f"{d['h_m'] * 1e3:.4g}", f"{d['z_m'] * 1e3:.4g}"
            lines.append(f"| O-{d['plane']} | {d['angle_deg']:g} | {when} | {h} | {z} | "
                         f"{d['max_tresca_Pa'] * 1e-3:.4g} |")
    return "\n".join(lines) + "\n"
