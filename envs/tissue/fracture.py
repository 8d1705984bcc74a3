"""Crack-front criteria of the cutting model (pure functions; docs/cutting.md).

The cut runs down the zero-thickness plane y = y_cut as a sequence of node pairs released one
at a time. Conventions: y across the blade (the opening direction), z down (the direction the
front advances), x along the blade (slicing); forces per unit length along x (N/m), energy
release rates in J/m^2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["energy_release_rate", "process_zone_update"]


def energy_release_rate(tie_force: NDArray[np.float64], opening: NDArray[np.float64],
                        da: float) -> NDArray[np.float64]:
    """Energy release rates (G_I, G_II, G_III), J/m^2, at a crack front by the one-step virtual
    crack closure technique (Rybicki and Kanninen 1977; Krueger 2004, Appl Mech Rev 57:109).

    tie_force : (3,) (y, z, x) force the constraints of the front pair exert on its right copy
        (the +y face to be), N/m. opening : (3,) displacement jump u_R - u_L of the pair just
        behind the front, m. da : the element length ahead of the front, m (> 0). (Scalars or
        any matching shapes work per mode: a front loaded in mode I only passes the y parts.)

    Releasing the front pair lets this force relax to zero while the faces open by about the
    opening behind, so the work released per unit crack advance is -tie_force . opening /
    (2 da), per mode: y = opening (I), z = in-plane sliding along the advance (II), x = antiplane
    tearing along the front (III). A mode whose tie force and opening have opposite sense (a
    closed, compressed front) releases nothing and is clipped to zero.
    """
    if not da > 0.0:
        raise ValueError(f"da must be > 0 m, got {da!r}")
    if isinstance(tie_force, float) and isinstance(opening, float):
        # one mode in scalars (the cut's front check, every step): ~10x cheaper than NumPy;
        # written so that a NaN propagates as np.maximum's does
        work = -tie_force * opening
        return (0.0 if work < 0.0 else work) / (2.0 * da)
    work = -np.asarray(tie_force, dtype=float) * np.asarray(opening, dtype=float)
    return np.maximum(0.0, work) / (2.0 * da)


def process_zone_update(depth: float, edge_depth: float, xi: float, G_c: float, length: float,
                        limit: float, slicing: bool = True) -> tuple[float, float, float, float,
                                                                     float]:
    """One update of the edge process zone: the material separating at the blade edge.

    A sharp edge cutting a soft solid pays the fracture energy where it separates the
    material, so per unit blade length its cutting force does work G_c per unit advance
    (Atkins 2009, The Science and Engineering of Cutting, ch. 3; Williams and Patel 2016,
    Interface Focus 6:20150111). Pressing and slicing at slice-push ratio xi = v_x / v_z, the
    resultant follows the edge's relative velocity, so the force splits into F_n = G_c/(1+xi^2)
    against the pressing and F_x = xi G_c/(1+xi^2) against the slicing (Atkins, Xu and
    Jeronimidis 2004, J Mater Sci 39:2761); its power F_n v_z + F_x v_x = G_c v_z is the fracture
    dissipation. The zone is rigid-plastic with an elastic precursor of ``length`` (m): the force
    rises over ``length`` of edge travel into fresh material, then the cut depth follows the edge.

    depth : cut depth reached by the zone so far, m. edge_depth : depth of the edge now, m.
    xi : slice-push ratio (signed like v_x; 0 = pushing only). G_c : J/m^2. length : m (> 0).
    limit : depth where the tissue ends (the zone is exhausted there), m. slicing : False drops
    the xi partition (F_n = G_c while cutting, no F_x).
    Returns (new depth m, F_n N/m (pressing, on the body +z), F_x N/m (on the body, along the
    slicing motion), dissipation J/m in this update, elastic energy J/m held by the zone now).
    """
    if depth >= limit:
        return limit, 0.0, 0.0, 0.0, 0.0
    k = G_c / length
    cap = G_c / (1.0 + xi * xi) if slicing else G_c
    trial = k * (edge_depth - depth)
    if trial <= cap:
        F = max(0.0, trial)
        return depth, F, 0.0, 0.0, 0.5 * F * F / k
    new = edge_depth - cap / k
    if new >= limit:  # cut through in this update: the zone ends at the interface
        return limit, 0.0, 0.0, G_c * (limit - depth), 0.0
    return new, cap, (xi * cap if slicing else 0.0), G_c * (new - depth), 0.5 * cap * cap / k
