"""Contour maps of Stage I stress and displacement fields in the planes O-xz and O-yz, the
surface profile and the dent's history (matplotlib, Agg backend).

Conventions: SI units on input (m, Pa, s); maps are drawn in mm and kPa, displacements in um. x along the blade length
(slicing direction), y across the blade, z pointing into the material (depth, z > 0 inside);
tension-positive stress; Voigt order [xx, yy, zz, yz, xz, xy] on the last axis of stress arrays.
As in the source's figures, the depth axis z points down. A plane field is sampled on a grid
``(n_z, n_h)``: rows are depths ``z`` and columns the horizontal coordinate ``h`` (x in O-xz,
y in O-yz).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import matplotlib
import numpy as np
from numpy.typing import ArrayLike, NDArray

from analytics.validation import finite_array

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.contour import QuadContourSet  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

__all__ = ["COMPONENTS", "DISPLACEMENT_COMPONENTS", "Plane", "tresca_map", "stress_component_map",
           "tresca_figure", "stress_component_figure", "displacement_figure",
           "surface_profile_figure", "dent_history_figure", "save_figure"]

Plane = Literal["xz", "yz"]
COMPONENTS: tuple[str, ...] = ("xx", "yy", "zz", "yz", "xz", "xy")
DISPLACEMENT_COMPONENTS: tuple[str, ...] = ("x", "y", "z")
_MM, _KPA, _UM = 1e3, 1e-3, 1e6


def _grid(h: ArrayLike, z: ArrayLike, field: ArrayLike, plane: str) -> tuple[NDArray, NDArray, NDArray]:
    """Validate a plane grid: h (n_h,), z (n_z,), field (n_z, n_h)."""
    if plane not in ("xz", "yz"):
        raise ValueError(f"plane must be 'xz' or 'yz', got {plane!r}")
    h_arr, z_arr, f_arr = finite_array("h", h), finite_array("z", z), finite_array("field", field)
    if h_arr.ndim != 1 or z_arr.ndim != 1 or h_arr.size < 2 or z_arr.size < 2:
        raise ValueError(
            f"h and z must be 1-D with >= 2 entries, got shapes {h_arr.shape}, {z_arr.shape}"
        )
    if f_arr.shape != (z_arr.size, h_arr.size):
        raise ValueError(
            f"field must have shape (len(z), len(h)) = {(z_arr.size, h_arr.size)}, got {f_arr.shape}"
        )
    return h_arr, z_arr, f_arr


def _decorate(ax: Axes, plane: str, title: str | None) -> None:
    """Axis labels in mm, depth pointing down."""
    ax.set_xlabel(f"{plane[0]} (mm)")
    ax.set_ylabel("z, depth (mm)")
    if not ax.yaxis_inverted():
        ax.invert_yaxis()
    if title:
        ax.set_title(title, fontsize=9)


def tresca_map(
    ax: Axes,
    h: ArrayLike,
    z: ArrayLike,
    tau: ArrayLike,
    *,
    plane: Plane = "xz",
    vmax: float | None = None,
    levels: int = 20,
    colorbar: bool = True,
    title: str | None = None,
) -> QuadContourSet:
    """Filled contour map of the Tresca stress in plane O-xz or O-yz.

    Parameters
    ----------
    ax : Axes to draw on.
    h : (n_h,) horizontal coordinate in m (x for ``plane="xz"``, y for ``"yz"``).
    z : (n_z,) depth in m (drawn pointing down).
    tau : (n_z, n_h) Tresca stress in Pa.
    plane : "xz" or "yz" (sets the horizontal axis label).
    vmax : top of the colour scale in Pa (default: the map's maximum); the scale starts at 0.
    levels : about how many contour levels (rounded to nice kPa steps).
    colorbar : add a colorbar labelled in kPa.
    title : panel title.

    Returns
    -------
    The contour set (for a shared colorbar).
    """
    h_arr, z_arr, tau_arr = _grid(h, z, tau, plane)
    top = float(tau_arr.max()) if vmax is None else float(vmax)
    bounds = MaxNLocator(nbins=levels).tick_values(0.0, max(top, np.finfo(float).tiny) * _KPA)
    cs = ax.contourf(h_arr * _MM, z_arr * _MM, tau_arr * _KPA, levels=bounds, cmap="viridis",
                     extend="max")
    if colorbar:
        ax.figure.colorbar(cs, ax=ax, label="Tresca stress (kPa)")
    _decorate(ax, plane, title)
    return cs


def stress_component_map(
    ax: Axes,
    h: ArrayLike,
    z: ArrayLike,
    stress: ArrayLike,
    component: str,
    *,
    plane: Plane = "xz",
    levels: int = 20,
    colorbar: bool = True,
    title: str | None = None,
) -> QuadContourSet:
    """Filled contour map of one stress component (diverging colours, symmetric about 0).

    Parameters
    ----------
    ax : Axes to draw on.
    h : (n_h,) horizontal coordinate in m (x for ``plane="xz"``, y for ``"yz"``).
    z : (n_z,) depth in m (drawn pointing down).
    stress : (n_z, n_h, 6) stress in Pa, Voigt order [xx, yy, zz, yz, xz, xy].
    component : one of :data:`COMPONENTS` ("xx", ..., "xy").
    plane, levels, colorbar, title : as in :func:`tresca_map` (colorbar in kPa).
    """
    if component not in COMPONENTS:
        raise ValueError(f"component must be one of {COMPONENTS}, got {component!r}")
    s = finite_array("stress", stress)
    if s.ndim != 3 or s.shape[-1] != 6:
        raise ValueError(f"stress must have shape (n_z, n_h, 6), got {s.shape}")
    return _diverging_map(ax, h, z, s[..., COMPONENTS.index(component)], _KPA,
                          f"sigma_{component} (kPa)", plane=plane, levels=levels,
                          colorbar=colorbar, title=title)


def _diverging_map(
    ax: Axes, h: ArrayLike, z: ArrayLike, field: ArrayLike, unit: float, label: str, *,
    plane: Plane, levels: int, colorbar: bool, title: str | None,
) -> QuadContourSet:
    """Filled contours of ``field`` (n_z, n_h) times ``unit``, colours symmetric about 0."""
    h_arr, z_arr, comp = _grid(h, z, field, plane)
    top = max(float(np.abs(comp).max()) * unit, np.finfo(float).tiny)
    cs = ax.contourf(h_arr * _MM, z_arr * _MM, comp * unit,
                     levels=MaxNLocator(nbins=levels, symmetric=True).tick_values(-top, top),
                     cmap="RdBu_r")
    if colorbar:
        ax.figure.colorbar(cs, ax=ax, label=label)
    _decorate(ax, plane, title)
    return cs


def tresca_figure(
    h: ArrayLike, z: ArrayLike, taus: Mapping[float, ArrayLike], *, plane: Plane, suptitle: str
) -> Figure:
    """One panel per slicing angle on a shared kPa colour scale.

    ``taus`` maps the angle in degrees to its (n_z, n_h) Tresca field in Pa.
    """
    n = len(taus)
    if n == 0:
        raise ValueError("taus must hold at least one angle")
    vmax = max(float(np.max(tau)) for tau in taus.values())
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols + 1.0, 3.3 * rows), squeeze=False,
                             constrained_layout=True)
    for ax, (deg, tau) in zip(axes.flat, taus.items()):
        cs = tresca_map(ax, h, z, tau, plane=plane, vmax=vmax, colorbar=False,
                        title=f"alpha = {deg:g} deg, max {np.max(tau) * _KPA:.3g} kPa")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.colorbar(cs, ax=axes, label="Tresca stress (kPa)")
    fig.suptitle(suptitle)
    return fig


def stress_component_figure(
    h: ArrayLike, z: ArrayLike, stress: ArrayLike, *, plane: Plane, suptitle: str
) -> Figure:
    """The six Voigt components of ``stress`` (n_z, n_h, 6) in Pa, one panel each."""
    fig, axes = plt.subplots(2, 3, figsize=(13.0, 6.6), constrained_layout=True)
    for ax, comp in zip(axes.flat, COMPONENTS):
        stress_component_map(ax, h, z, stress, comp, plane=plane, title=f"sigma_{comp}")
    fig.suptitle(suptitle)
    return fig


def displacement_figure(
    h: ArrayLike, z: ArrayLike, displacement: ArrayLike, *, plane: Plane, suptitle: str
) -> Figure:
    """The three components of ``displacement`` (n_z, n_h, 3) in m, one panel each, in um.

    u_z > 0 points into the material (down in the maps).
    """
    u = finite_array("displacement", displacement)
    if u.ndim != 3 or u.shape[-1] != 3:
        raise ValueError(f"displacement must have shape (n_z, n_h, 3), got {u.shape}")
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 3.6), constrained_layout=True)
    # A component zero by symmetry (u_y on y = 0) is round-off; drawn as such it would show
    # noise on a 1e-14 um scale, so it is drawn as 0 and labelled.
    floor = 1e-9 * float(np.abs(u).max())
    for ax, k, comp in zip(axes, range(3), DISPLACEMENT_COMPONENTS):
        zero = float(np.abs(u[..., k]).max()) <= floor
        _diverging_map(ax, h, z, np.zeros_like(u[..., k]) if zero else u[..., k], _UM,
                       f"u_{comp} (um)", plane=plane, levels=20, colorbar=not zero,
                       title=f"u_{comp}" + (" = 0 (below 1e-9 of max |u|: round-off)" if zero else ""))
    fig.suptitle(suptitle)
    return fig


def surface_profile_figure(
    x: ArrayLike, dent_x: Mapping[float, ArrayLike], y: ArrayLike, dent_y: Mapping[float, ArrayLike],
    *, suptitle: str,
) -> Figure:
    """Surface dent u_z(z = 0) along the blade (y = 0) and across it (x = 0), one curve per time.

    ``x`` (n_x,), ``y`` (n_y,) in m; ``dent_x``, ``dent_y`` map the time in s to u_z (n_x,),
    (n_y,) in m, drawn positive down (into the material), in um.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.8), constrained_layout=True)
    for ax, coord, dents, name in ((axes[0], x, dent_x, "x, along the blade (y = 0)"),
                                   (axes[1], y, dent_y, "y, across the blade (x = 0)")):
        c = finite_array("coordinate", coord)
        for t, dent in dents.items():
            ax.plot(c * _MM, finite_array("dent", dent) * _UM, label=f"t = {t:.3g} s")
        ax.set_xlabel(f"{name} (mm)")
        ax.set_ylabel("u_z at z = 0 (um, into the material)")
        if not ax.yaxis_inverted():
            ax.invert_yaxis()
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8)
    fig.suptitle(suptitle)
    return fig


def dent_history_figure(
    t: ArrayLike, load: ArrayLike, dents: Mapping[str, ArrayLike], *, suptitle: str
) -> Figure:
    """The dent u_z(t) (curves labelled by ``dents``' keys, m) under the load history P(t) (Pa).

    ``t`` (n_t,) in s; each curve (n_t,) in m, drawn in um; the load on a second axis in kPa.
    """
    t_arr = finite_array("t", t)
    fig, ax = plt.subplots(figsize=(7.0, 4.0), constrained_layout=True)
    for name, dent in dents.items():
        ax.plot(t_arr, finite_array("dent", dent) * _UM, label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("dent u_z at the centre (um)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    twin = ax.twinx()
    twin.plot(t_arr, finite_array("load", load) * _KPA, color="0.6", ls=":", label="P(t)")
    twin.set_ylabel("P (kPa), dotted")
    fig.suptitle(suptitle)
    return fig


def save_figure(fig: Figure, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG to ``path``, close it (freeing its memory) and return ``path``."""
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
