"""Stage I as a check of the Stage II FE model: a uniform pressure strip on a thick layer.

The FE model (``envs.tissue``, public API only) is loaded by a uniform pressure p on the strip
|y - y_c| <= b of its surface (no blade), in plane strain (e_xx = 0: the centre x = 0 of a long
blade, the section's generalized plane strain with u_x = 0 for a normal load), on a layer
``DEPTH`` b thick and twice as wide, bonded to a rigid base (roller sides). It is compared with
the Stage I half-space field of the rectangle |x| <= a, |y| <= b with a = ``A_OVER_B`` b, at
x = 0: sigma_zz and sigma_yy on the axis below the strip centre, and the surface dent relative
to a far surface point, u_z(0) - u_z(y_far). (A strip's own dent is unbounded, logarithmically,
so only the relative dent has a half-space limit.)

The FE model has no traction load; the pressure is applied exactly through its supports: the
strip's surface nodes get u_z prescribed, and the prescribed values are solved for so that the
support reactions equal the consistent nodal forces of the uniform pressure (p times each node's
tributary length; the strip's ends lie on nodes). The reactions are affine in the prescribed
values with the matrix K_ss (columns from unit prescribed displacements, once per time step
size), so u_s = K_ss^-1 (f - c), c the history part of the step's reactions, found by a trial
step from a snapshot. Instantaneous response: ``jump`` (the unrelaxed moduli). Relaxed: the
pressure held for ``T_RELAXED`` s (retardation times 20 s and 418 s for the default tissue)
with the exact Prony recursion, against the Stage I viscoelastic field at that time.

Usage: ``python benchmarks/study_stage1_fe.py [--h-over-b 5 10 20]`` prints the table of
docs/stage1.md (relative errors against the Stage I values, per mesh size).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from analytics.halfspace import viscoelastic_displacement, viscoelastic_stress
from analytics.materials import DEFAULT_TISSUE, PronyMaterial
from envs.tissue import TissueConfig, TissueModel

B = 0.5e-3  # strip half-width, m
P = 1e3  # pressure, Pa
DEPTH = 80.0  # layer thickness, in b (the width is twice it)
A_OVER_B = 1e4  # Stage I rectangle half-length: a >> b and >> the layer, so x = 0 is plane strain
Y_FAR = 4.0  # the far surface point of the relative dent, in b
DEPTHS = (1.0, 2.0, 4.0)  # axis depths of the stress comparison, in b
T_RELAXED, DT = 6000.0, 5.0  # s: exp(-6000 / 418) = 6e-7 of the slowest creep left


@dataclass(frozen=True)
class Response:
    """FE or Stage I values: sigma_zz, sigma_yy (Pa) at the axis points, relative dent (m)."""

    z: NDArray[np.float64]  # (n,) depths of the axis points, m
    y: NDArray[np.float64]  # (n,) their offsets from the strip centre, m
    szz: NDArray[np.float64]
    syy: NDArray[np.float64]
    dent: float  # u_z(centre) - u_z(far), m
    y_far: float  # offset of the far surface point from the centre, m (the FE node nearest Y_FAR b)


class StripModel:
    """The FE layer under the pressure strip, mesh size ``h`` (m) at the strip and surface."""

    def __init__(self, material: PronyMaterial, h: float, depth: float = DEPTH):
        cfg = TissueConfig(width=2 * depth * B, tissue_thickness=depth * B, foundation="rigid",
                           material=material, blade=None, h_cut=h, band_halfwidth=2 * B,
                           h_max=8 * B, growth=1.2, tissue_growth=1.05, slicing=False,
                           out_of_plane="plane_strain")
        probe = TissueModel(cfg)
        X = probe.mesh.nodes
        self.yc = cfg.y_cut
        tol = 1e-9 * B
        surface = np.flatnonzero(X[:, 1] < tol)
        self.strip = surface[np.abs(X[surface, 0] - self.yc) <= B + tol]
        ys = np.sort(X[self.strip, 0])
        if not (abs(ys[0] - (self.yc - B)) < tol and abs(ys[-1] - (self.yc + B)) < tol):
            raise ValueError(f"h = {h!r} m: the strip's ends must lie on nodes")
        bottom = np.flatnonzero(X[:, 1] > X[:, 1].max() - tol)
        sides = np.flatnonzero((X[:, 0] < X[:, 0].min() + tol) | (X[:, 0] > X[:, 0].max() - tol))
        self.model = TissueModel(cfg, dirichlet={"y": np.concatenate([bottom, sides]),
                                                 "z": np.concatenate([bottom, self.strip])})
        self.dofs = self.model.dof(self.strip, "z")
        # Consistent nodal forces of the uniform pressure (linear elements): p x tributary length.
        order = np.argsort(X[self.strip, 0])
        seg = np.diff(X[self.strip[order], 0])
        trib = np.zeros(self.strip.size)
        trib[order[:-1]] += 0.5 * seg
        trib[order[1:]] += 0.5 * seg
        self.force = P * trib  # N/m, +z (into the material)
        self.far = surface[np.argmin(np.abs(X[surface, 0] - (self.yc + Y_FAR * B)))]
        self._k: dict[float, NDArray] = {}

    def _strip_reactions(self) -> NDArray[np.float64]:
        return self.model.reactions()[self.strip, 2]

    def _stiffness(self, dt: float) -> NDArray[np.float64]:
        """K_ss (n, n): strip reactions per unit prescribed u_z at the zero state, step dt."""
        if dt not in self._k:
            cols = []
            for j in range(self.dofs.size):
                self.model.reset()
                unit = np.zeros(self.dofs.size)
                unit[j] = 1.0
                if dt == 0.0:
                    self.model.jump(prescribed=(self.dofs, unit))
                else:
                    self.model.step(dt, prescribed=(self.dofs, unit))
                cols.append(self._strip_reactions())
            self._k[dt] = np.column_stack(cols)
            self.model.reset()
        return self._k[dt]

    def _check_load(self) -> None:
        # The supports must carry exactly the pressure's nodal forces (the solve is linear).
        err = np.max(np.abs(self._strip_reactions() - self.force)) / np.max(self.force)
        if err > 1e-8:
            raise RuntimeError(f"strip reactions miss the pressure's nodal forces by {err:.1e}")

    def instantaneous(self) -> None:
        """The unrelaxed response to the pressure applied at t = 0."""
        k0 = self._stiffness(0.0)
        self.model.reset()
        self.model.jump(prescribed=(self.dofs, np.linalg.solve(k0, self.force)))
        self._check_load()

    def hold(self, t_end: float, dt: float) -> None:
        """From the instantaneous state, the pressure held until ``t_end`` s in steps ``dt``."""
        k = self._stiffness(dt)
        self.instantaneous()
        u_s = self.model.displacements()[self.strip, 2]
        while self.model.time < t_end - 1e-9 * dt:
            snap = self.model.snapshot()
            self.model.step(dt, prescribed=(self.dofs, u_s))  # trial: the history's reactions
            u_s = u_s + np.linalg.solve(k, self.force - self._strip_reactions())
            self.model.restore(snap)
            self.model.step(dt, prescribed=(self.dofs, u_s))
            self._check_load()

    def response(self) -> Response:
        """sigma_zz, sigma_yy of the elements next to the axis at DEPTHS, and the relative dent."""
        m = self.model
        S = m.element_stress()
        C = m.mesh.nodes[m.mesh.elements].mean(axis=1)
        right = C[:, 0] > self.yc
        near = right & (C[:, 0] == C[right, 0].min())  # the column of elements next to the axis
        idx = [int(np.flatnonzero(near)[np.argmin(np.abs(C[near, 1] - d * B))]) for d in DEPTHS]
        u = m.displacements()[:, 2]
        centre = self.strip[np.argmin(np.abs(m.mesh.nodes[self.strip, 0] - self.yc))]
        return Response(z=C[idx, 1], y=C[idx, 0] - self.yc, szz=S[idx, 2], syy=S[idx, 1],
                        dent=float(u[centre] - u[self.far]),
                        y_far=float(m.mesh.nodes[self.far, 0] - self.yc))


def stage1(material: PronyMaterial, t: float, at: Response) -> Response:
    """The Stage I viscoelastic values at time t (s; P held from 0) at the FE points."""
    a = A_OVER_B * B
    times = np.array([0.0, t]) if t > 0 else np.array([0.0])
    load = np.full(times.shape, P)
    pts = np.stack([np.zeros_like(at.z), at.y, at.z], axis=-1)
    s = viscoelastic_stress(pts, a, B, material, times, load, 0.0)[-1]
    surf = np.array([[0.0, 0.0, 0.0], [0.0, at.y_far, 0.0]])
    u = viscoelastic_displacement(surf, a, B, material, times, load, 0.0)[-1]
    return Response(z=at.z, y=at.y, szz=s[:, 2], syy=s[:, 1], dent=float(u[0, 2] - u[1, 2]),
                    y_far=at.y_far)


def compare(h_over_b: float, depth: float = DEPTH, dt: float = DT,
            material: PronyMaterial = DEFAULT_TISSUE) -> dict[str, dict[str, NDArray]]:
    """Relative FE errors (FE - Stage I) / p for the stresses and / dent for the dent, layer
    ``depth`` b thick, the relaxed state reached in steps ``dt`` (s)."""
    strip = StripModel(material, B / h_over_b, depth)
    out = {}
    for name, t in (("instantaneous", 0.0), ("relaxed", T_RELAXED)):
        if t == 0.0:
            strip.instantaneous()
        else:
            strip.hold(t, dt)
        fe = strip.response()
        ref = stage1(material, t, fe)
        out[name] = {"szz": (fe.szz - ref.szz) / P, "syy": (fe.syy - ref.syy) / P,
                     "dent": np.array([(fe.dent - ref.dent) / ref.dent]),
                     "z": fe.z, "ref_szz": ref.szz / P, "ref_dent": np.array([ref.dent]),
                     "y_far": np.array([fe.y_far])}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--h-over-b", type=float, nargs="+", default=[5.0, 10.0, 20.0],
                        help="mesh sizes as b / h (b / h must be an integer)")
    parser.add_argument("--depth", type=float, default=DEPTH,
                        help=f"layer thickness in b (the width is twice it; default {DEPTH:g})")
    args = parser.parse_args()
    print(f"uniform strip b = {B * 1e3:g} mm, p = {P:g} Pa, layer {args.depth:g} b x {2 * args.depth:g} b on a rigid "
          f"base; Stage I a = {A_OVER_B:g} b; relaxed = held {T_RELAXED:g} s (dt {DT:g} s)")
    print("| response | h | sigma_zz err / p at z = 1, 2, 4 b | sigma_yy err / p | dent err (rel) |")
    print("|---|---|---|---|---|")
    results = {hb: compare(hb, args.depth) for hb in args.h_over_b}
    for hb, res in results.items():
        for name, r in res.items():
            szz = ", ".join(f"{v:+.4f}" for v in r["szz"])
            syy = ", ".join(f"{v:+.4f}" for v in r["syy"])
            print(f"| {name} | b/{hb:g} | {szz} | {syy} | {r['dent'][0]:+.4f} |")
    for name, r in results[args.h_over_b[-1]].items():
        print(f"Stage I {name}: sigma_zz / p = {np.round(r['ref_szz'], 4).tolist()} at z = "
              f"{np.round(r['z'] / B, 3).tolist()} b; dent u_z(0) - u_z({r['y_far'][0] / B:.3f} b) = "
              f"{r['ref_dent'][0] * 1e6:.4f} um")


if __name__ == "__main__":
    main()
