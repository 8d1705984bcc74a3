"""Plot helpers: the deformed cross-section coloured by Tresca stress, with the blade (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from envs.tissue.blade import outline

__all__ = ["plot_state"]


def plot_state(model, path: str | Path, scale: float = 1.0, window: tuple | None = None,
               title: str | None = None, dpi: int = 120) -> Path:
    """Save a PNG of the deformed mesh (displacements times ``scale``) coloured by the element
    Tresca stress (kPa), removed elements omitted, bone outlined in grey, the blade outline at its
    pose. ``window`` = (y0, y1, z0, z1) in m limits the view. Returns the path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    path = Path(path)
    X = model.mesh.nodes + scale * model.displacements()[:, 1:]
    act = model.active
    polys = X[model.mesh.elements[act]] * 1e3
    tr = model.tresca()[act] / 1e3
    layer = model.layer[act]
    if model.symmetric_half:  # a cut model meshes the half y <= y_cut: draw its mirror image too
        mirror = polys.copy()
        mirror[..., 0] = 2e3 * model.config.y_cut - mirror[..., 0]
        polys, tr, layer = np.concatenate([polys, mirror]), np.tile(tr, 2), np.tile(layer, 2)
        X = np.vstack([X, np.column_stack([2.0 * model.config.y_cut - X[:, 0], X[:, 1]])])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    pc = PolyCollection(polys, array=tr, cmap="viridis", edgecolors="k", linewidths=0.15)
    ax.add_collection(pc)
    bone = layer == 1
    if np.any(bone):
        ax.add_collection(PolyCollection(polys[bone], facecolors="none", edgecolors="0.6",
                                         linewidths=0.3))
    fig.colorbar(pc, ax=ax, label="Tresca stress (kPa)")
    if model.config.blade is not None:
        ol = outline(model._blade_verts, model._r, top=-3e-3) + model.blade_pose[:2]
        ax.fill(ol[:, 0] * 1e3, ol[:, 1] * 1e3, color="0.8", ec="r", lw=1.0, alpha=0.9)
    if window is not None:
        ax.set_xlim(window[0] * 1e3, window[1] * 1e3)
        ax.set_ylim(window[3] * 1e3, window[2] * 1e3)
    else:
        ax.set_xlim(X[:, 0].min() * 1e3, X[:, 0].max() * 1e3)
        ax.set_ylim(X[:, 1].max() * 1e3, min(X[:, 1].min(), model.blade_pose[1] - 1e-3) * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("y (mm)")
    ax.set_ylabel("z (mm, down into the material)")
    ax.set_title(title or f"t = {model.time:.3g} s, displacement x{scale:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
