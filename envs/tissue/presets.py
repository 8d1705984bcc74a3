"""Fidelity presets of the cutting model: named sets of mesh size and time step.

Each preset is a :class:`TissueConfig` of a cuttable tissue-on-bone cross-section (the source's
Stage II scene: 5 mm of the N = 2 chicken-ligament tissue on 5 mm of cortical bone, 15 mm wide,
blade pressing at up to a few cm/s) plus the control step it was benchmarked with. Speed and
accuracy of each are measured by ``benchmarks/bench_cutting.py`` (table in docs/cutting.md).

The blade of the presets is a scalpel-like wedge: 30 deg included angle, 25 um edge radius,
0.3 mm thick (a cutting bevel, not a 1 mm spine: a thick body opens the cut by up to 1 mm of
lateral displacement of the faces, which no small-strain node-to-surface model represents
reliably, see docs/cutting.md), Coulomb mu = 0.3.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from envs.tissue.config import BladeConfig, FractureConfig, TissueConfig

__all__ = ["Fidelity", "FIDELITIES", "cutting_config", "CUTTING_BLADE"]

CUTTING_BLADE = BladeConfig(kind="wedge", angle_deg=30.0, edge_radius=25e-6, thickness=0.3e-3,
                            mu=0.3)


@dataclass(frozen=True)
class Fidelity:
    """A named fidelity level: element size at the cut ``h_cut`` (m) and step ``dt`` (s)."""

    name: str
    h_cut: float
    dt: float
    description: str


FIDELITIES = {
    "fast": Fidelity("fast", 0.375e-3, 0.01, "8 rows through 3 mm of tissue; for RL training"),
    "default": Fidelity("default", 0.25e-3, 0.01, "20 rows through 5 mm of tissue"),
    "accurate": Fidelity("accurate", 0.125e-3, 0.005, "40 rows through 5 mm; reference runs"),
}


def cutting_config(fidelity: str = "default", **overrides) -> TissueConfig:
    """The :class:`TissueConfig` of a fidelity preset (``FIDELITIES``), cuttable, with the
    preset blade and the default fracture parameters; keyword ``overrides`` replace any
    TissueConfig field (e.g. ``tissue_thickness=4e-3``, ``fracture=FractureConfig(G_c=300)``)."""
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {sorted(FIDELITIES)}, got {fidelity!r}")
    # contact_max_iter 40: a cut's contact Newton converges in at most ~35 iterations or cycles
    # (a face node flipping stick/slip); its fallbacks (cold restart, penalty continuation)
    # then take over after 40 instead of 100 wasted iterations (a full cut: 1162 -> 982
    # iterations at `default`, the same forces to 1e-10)
    base = TissueConfig(h_cut=FIDELITIES[fidelity].h_cut, blade=CUTTING_BLADE,
                        fracture=FractureConfig(), band_halfwidth=1.0e-3, contact_max_iter=40)
    try:
        return replace(base, **overrides)
    except TypeError as err:
        raise ValueError(f"unknown TissueConfig field in overrides: {err}") from None
