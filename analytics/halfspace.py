"""Stage I: stress and displacement fields of a (visco)elastic half-space under a blade-edge
load on a rectangle.

The blade edge touches the surface z = 0 over the rectangle |x| <= a, |y| <= b (a: half blade
length along x, b: half edge width along y) and transmits a uniform normal pressure p pushing
into the material (+z) and a uniform tangential shear q along +x.

Conventions: SI units (m, Pa); x along the blade length (slicing direction), y across the blade,
z pointing into the material (z > 0 inside); tension-positive stress; Voigt order
[xx, yy, zz, yz, xz, xy] on the last axis. Boundary tractions: under the patch
sigma_zz -> -p and sigma_xz -> -q as z -> 0+.

Every elastic field is split as ``sigma = S1 + (1 - 2 nu) S2`` with S1, S2 independent of the
elastic constants, so that the viscoelastic field under constant bulk modulus follows from the
correspondence principle as ``sigma(t) = S1 P(t) + S2 * int_0^t V(t - s) dP(s)``.

Closed forms. For the normal load the stresses are derivatives of Love's (1929) potentials
psi = int 1/rho and psi1 = int ln(rho + z) over the patch (Johnson, *Contact Mechanics*, 1985,
eqs 3.12 and 3.24); for the tangential load the Cerruti point-force stresses (Johnson eq 3.23)
are written as derivatives of 1/rho and of Omega = z ln(rho + z) - rho and integrated
analytically. A uniform load over the rectangle reduces every component to a signed sum over
the four corners of a "corner function" G(X, Y, z) with d2G/dXdY equal to the point-force
kernel, where X = x - xi, Y = y - eta are measured from the load point. The derivation, the
corner functions and the errors of the source's eqs 3.1/3.2 and appendix are in
``docs/stage1.md``.

The displacement is split as ``u = (traction / G) (U1 + (1 - 2 nu) U2)`` and by the
correspondence principle ``u(t) = U1 int J dP + U2 int C dP`` with the shear creep compliance J
and the creep function C of (1 - 2 nu)/G; its corner functions are those of Love's potentials
themselves and of Cerruti's displacements (docs/stage1.md). Components (u_x, u_y, u_z), m,
u_z > 0 into the material.

The stresses at points exactly on a patch edge at z -> 0 are singular (ln and atan terms
diverge or jump); the stress API requires z > 0, where every value is finite (below the corners
too). The displacements are finite for z >= 0, the surface included. ``quadrature_stress_parts`` integrates the
point-force kernels numerically and serves as the independent cross-check.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from analytics.hereditary import prony_hereditary_integral
from analytics.materials import PronyMaterial
from analytics.validation import finite_array, finite_scalar, in_range, positive, strictly_increasing

LoadType = Literal["normal", "tangential"]
LOAD_TYPES: tuple[str, ...] = ("normal", "tangential")

_INV_2PI = 1.0 / (2.0 * np.pi)
_INV_4PI = 1.0 / (4.0 * np.pi)
_TINY = np.finfo(float).tiny
# Corner signs of int_{x-a}^{x+a} int_{y-b}^{y+b} k dY dX = sum_c s_c G(X_c, Y_c).
_SX = np.array([1.0, 1.0, -1.0, -1.0])
_SY = np.array([1.0, -1.0, 1.0, -1.0])
_SIGN = _SX * _SY


def _check_points(points: ArrayLike, *, surface: bool = False) -> NDArray[np.float64]:
    """(..., 3) finite points with z > 0, or z >= 0 when ``surface`` (the displacements)."""
    pts = finite_array("points", points)
    if pts.ndim < 1 or pts.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3) with (x, y, z) in m, got {pts.shape}")
    if surface and np.any(pts[..., 2] < 0.0):
        raise ValueError("points: z must be >= 0 (in the half-space or on its surface)")
    if not surface and np.any(pts[..., 2] <= 0.0):
        raise ValueError("points: z must be > 0 (inside the half-space); z -> 0 on a patch edge is singular")
    return pts


def _check_patch(a: float, b: float) -> tuple[float, float]:
    return positive("a", a), positive("b", b)


def _log_plus_rho(u: NDArray, rho: NDArray, c2: NDArray) -> NDArray:
    """ln(u + rho) with rho = sqrt(u^2 + c2), free of cancellation for u < 0.

    For u < 0, u + rho = c2 / (rho - u): the direct sum loses all digits when |u| >> sqrt(c2).
    The arguments are floored at the smallest normal float: for z > 0 that changes nothing,
    and on the surface z = 0 the logarithm diverges only where c2 = 0 or rho = 0, where the
    displacements multiply it by a vanishing weight (X, Y or z), whose product's limit
    w ln|w| -> 0 the finite floor returns.
    """
    l = np.log(np.maximum(rho + np.abs(u), _TINY))
    return np.where(u >= 0.0, l, np.log(np.maximum(c2, _TINY)) - l)


def _atan_psi1_xx(X: NDArray, Y: NDArray, X2: NDArray, Y2: NDArray, z: NDArray, rho: NDArray) -> NDArray:
    """Corner function atan(XY (rho - z) / (X^2 rho + z Y^2)) of psi1_xx, regular everywhere.

    rho - z is written (X^2 + Y^2) / (rho + z), which keeps its digits when X, Y << z. For
    z > 0 the denominator is >= 0 and vanishes only at X = Y = 0 (below a corner), where the
    numerator vanishes faster and the limit is 0: arctan2(0, 0) = 0 gives it without the 0/0
    of the plain quotient. On the surface z = 0 the function is atan(Y / X), which jumps by pi
    across X = 0 (an edge line); the displacements use it only multiplied by X or z, which
    vanish there, and arctan2(0, 0) = 0 gives the products' limit 0.
    """
    # rho + z = 0 only at X = Y = z = 0 (a corner on the surface, displacements only), where
    # the numerator X^2 + Y^2 is 0 too: the floor keeps that point 0 rather than 0/0.
    return np.arctan2(X * Y * (X2 + Y2) / np.maximum(rho + z, _TINY), X2 * rho + z * Y2)


def _corner_sums(pts: NDArray, a: float, b: float) -> dict[str, NDArray]:
    """Signed four-corner sums of every corner function the stress components need.

    Returns arrays of shape ``pts.shape[:-1]``. Names: ``psi_*`` derivatives of the Newtonian
    potential int 1/rho (Love's psi), ``psi1_*`` those of int ln(rho + z) (Love's psi1), and
    the extra sums of the tangential (Cerruti) load.
    """
    x, y, z = pts[..., 0, None], pts[..., 1, None], pts[..., 2, None]
    X = x + _SX * a
    Y = y + _SY * b
    X2, Y2, z2 = X * X, Y * Y, z * z
    Xz2 = X2 + z2
    Yz2 = Y2 + z2
    rho = np.sqrt(X2 + Y2 + z2)
    inv_rho = 1.0 / rho
    inv_rho_z = 1.0 / (rho + z)
    XY = X * Y
    log_y = _log_plus_rho(Y, rho, Xz2)
    log_x = _log_plus_rho(X, rho, Yz2)

    def csum(g: NDArray) -> NDArray:
        return g @ _SIGN

    psi_z = csum(-np.arctan(XY * inv_rho / z))
    psi1_xx = csum(_atan_psi1_xx(X, Y, X2, Y2, z, rho))
    return {
        "psi_z": psi_z,
        "psi_zz": csum(XY * (rho * rho + z2) * inv_rho / (Xz2 * Yz2)),
        "psi_xx": csum(-XY * inv_rho / Xz2),
        "psi_yy": csum(-XY * inv_rho / Yz2),
        "psi_xy": csum(inv_rho),
        "psi_xz": csum(-z * Y * inv_rho / Xz2),
        "psi_yz": csum(-z * X * inv_rho / Yz2),
        "psi1_xx": psi1_xx,
        # psi1 is harmonic and d2 psi1/dz2 = d psi/dz, so psi1_yy = -psi_z - psi1_xx.
        "psi1_yy": -psi_z - psi1_xx,
        "psi1_xy": csum(np.log(rho + z)),
        "t_xx1": csum(X2 * Y * inv_rho / Xz2 + 2.0 * log_y),
        "t_yy1": csum(log_y - Y * inv_rho),
        "t_xy1": csum(log_x - X * inv_rho),
        "t_xx2": csum(-Y * inv_rho_z),
        "t_yy2": csum(Y * inv_rho_z - log_y),
        "t_xy2": csum(X * inv_rho_z),
    }


def _displacement_corner_sums(pts: NDArray, a: float, b: float) -> dict[str, NDArray]:
    """Signed four-corner sums of the displacement corner functions, shape ``pts.shape[:-1]``.

    Each name is the corner function (docs/stage1.md): ``X_lnY`` X ln(Y + rho), ``z_lnY``
    z ln(Y + rho), ``L_Y`` = int ln(rho + z) dY = Y ln(rho + z) + z ln(Y + rho) + X A(X, Y),
    ``z_T`` z atan(XY / (z rho)), ``z_A`` z A(X, Y), with A the psi1_xx corner function; every
    product of a vanishing factor and a diverging logarithm is taken as its limit 0, so the
    sums are finite for z >= 0.
    """
    x, y, z = pts[..., 0, None], pts[..., 1, None], pts[..., 2, None]
    X = x + _SX * a
    Y = y + _SY * b
    X2, Y2, z2 = X * X, Y * Y, z * z
    rho = np.sqrt(X2 + Y2 + z2)
    ln_y = _log_plus_rho(Y, rho, X2 + z2)
    ln_x = _log_plus_rho(X, rho, Y2 + z2)
    ln_rz = np.log(np.maximum(rho + z, _TINY))
    # arctan2(XY, z rho) = atan(XY / (z rho)) for z > 0; the factor z makes z T 0 at z = 0.
    T = np.arctan2(X * Y, z * rho)
    A_xy = _atan_psi1_xx(X, Y, X2, Y2, z, rho)
    z_lnY = z * ln_y
    z_lnX = z * ln_x

    def csum(g: NDArray) -> NDArray:
        return g @ _SIGN

    return {
        "X_lnY": csum(X * ln_y),
        "Y_lnX": csum(Y * ln_x),
        "z_lnY": csum(z_lnY),
        "z_lnX": csum(z_lnX),
        "L_Y": csum(Y * ln_rz + z_lnY + X * A_xy),
        # A(Y, X) = T - A(X, Y) pointwise (z = 0 included), one arctan2 fewer.
        "L_X": csum(X * ln_rz + z_lnX + Y * (T - A_xy)),
        "z_T": csum(z * T),
        "z_A": csum(z * A_xy),
        "rho": csum(rho),
        "z_lnRz": csum(z * ln_rz),
    }


def _assemble_displacement(c: dict[str, NDArray], load: str) -> tuple[NDArray, NDArray]:
    """(U1, U2) (..., 3) per unit traction, u = (traction / G) (U1 + (1 - 2 nu) U2).

    Normal load (Love 1929; Johnson 1985, eq 3.10): 4 pi G u_x = -z psi_x - (1 - 2 nu) psi1_x,
    likewise u_y, and 4 pi G u_z = 2 (1 - nu) psi - z psi_z with 2 (1 - nu) = 1 + (1 - 2 nu).
    Tangential load: Cerruti's point-force displacements (Johnson 1985, eq 3.22) integrated.
    """
    log_sum = c["X_lnY"] + c["Y_lnX"]
    if load == "normal":
        u1 = [-c["z_lnY"], -c["z_lnX"], log_sum]
        u2 = [-c["L_Y"], -c["L_X"], log_sum - c["z_T"]]
    else:
        u1 = [log_sum + c["Y_lnX"] - 2.0 * c["z_T"], -c["rho"], -c["z_lnY"]]
        u2 = [c["X_lnY"] - c["z_A"], c["rho"] - c["z_lnRz"], c["L_Y"]]
    return _INV_4PI * np.stack(u1, axis=-1), _INV_4PI * np.stack(u2, axis=-1)


def _assemble(c: dict[str, NDArray], z: NDArray, load: str) -> tuple[NDArray, NDArray]:
    """Voigt S1, S2 per unit traction from the corner sums (Johnson 1985, eqs 3.12, 3.23)."""
    zero = np.zeros_like(z)
    if load == "normal":
        s1 = [c["psi_z"] - z * c["psi_xx"], c["psi_z"] - z * c["psi_yy"], c["psi_z"] - z * c["psi_zz"],
              -z * c["psi_yz"], -z * c["psi_xz"], -z * c["psi_xy"]]
        s2 = [c["psi1_yy"], c["psi1_xx"], zero, zero, zero, -c["psi1_xy"]]
    else:
        s1 = [c["t_xx1"], c["t_yy1"], -z * c["psi_xz"], -z * c["psi_xy"],
              c["psi_z"] - z * c["psi_xx"], c["t_xy1"]]
        s2 = [c["t_xx2"], c["t_yy2"], zero, zero, zero, c["t_xy2"]]
    return _INV_2PI * np.stack(s1, axis=-1), _INV_2PI * np.stack(s2, axis=-1)


def _check_load(load: str) -> str:
    if load not in LOAD_TYPES:
        raise ValueError(f"load must be one of {LOAD_TYPES}, got {load!r}")
    return load


def stress_parts(points: ArrayLike, a: float, b: float, load: LoadType) -> tuple[NDArray, NDArray]:
    """Closed-form spatial parts (S1, S2) of the stress per unit uniform traction.

    Parameters
    ----------
    points : (..., 3) array of (x, y, z) in m, z > 0.
    a, b : half-sizes of the loaded rectangle along x and y, m (> 0).
    load : "normal" (unit pressure into the material) or "tangential" (unit shear along +x).

    Returns
    -------
    S1, S2 : arrays of shape ``points.shape[:-1] + (6,)`` (Voigt, Pa per Pa of traction) with
    ``sigma = S1 + (1 - 2 nu) S2``.
    """
    return _parts(points, a, b, (_check_load(load),), "stress")[load]


def all_stress_parts(points: ArrayLike, a: float, b: float) -> dict[str, tuple[NDArray, NDArray]]:
    """(S1, S2) for both load types from one pass over the corner functions.

    Returns ``{"normal": (S1, S2), "tangential": (S1, S2)}``, shapes as in :func:`stress_parts`.
    """
    return _parts(points, a, b, LOAD_TYPES, "stress")


def displacement_parts(points: ArrayLike, a: float, b: float, load: LoadType) -> tuple[NDArray, NDArray]:
    """Closed-form spatial parts (U1, U2) of the displacement per unit uniform traction.

    Parameters
    ----------
    points : (..., 3) array of (x, y, z) in m, z >= 0 (the surface included: the displacement
        of a distributed load is finite everywhere, edges and corners too).
    a, b : half-sizes of the loaded rectangle along x and y, m (> 0).
    load : "normal" (unit pressure into the material) or "tangential" (unit shear along +x).

    Returns
    -------
    U1, U2 : arrays of shape ``points.shape[:-1] + (3,)`` (components x, y, z; m) with
    ``u = (traction / G) (U1 + (1 - 2 nu) U2)``; u_z > 0 points into the material.
    """
    return _parts(points, a, b, (_check_load(load),), "displacement")[load]


def all_displacement_parts(points: ArrayLike, a: float, b: float) -> dict[str, tuple[NDArray, NDArray]]:
    """(U1, U2) for both load types from one pass over the corner functions.

    Returns ``{"normal": (U1, U2), "tangential": (U1, U2)}``, shapes as in
    :func:`displacement_parts`.
    """
    return _parts(points, a, b, LOAD_TYPES, "displacement")


# Points per block: keeps the (block, 4) corner temporaries in cache (1.6x faster than one
# pass over 2e5 points; benchmarks/bench_halfspace.py).
_BLOCK = 8192


def _parts(
    points: ArrayLike, a: float, b: float, loads: tuple[str, ...], field: Literal["stress", "displacement"]
) -> dict[str, tuple[NDArray, NDArray]]:
    """Both parts of ``field`` for each of ``loads``, point blocks of _BLOCK at a time."""
    stress = field == "stress"
    pts = _check_points(points, surface=not stress)
    a, b = _check_patch(a, b)
    flat = pts.reshape(-1, 3)
    n_comp = 6 if stress else 3
    out = {load: (np.empty((len(flat), n_comp)), np.empty((len(flat), n_comp))) for load in loads}
    for start in range(0, len(flat), _BLOCK):
        block = flat[start : start + _BLOCK]
        if stress:
            sums = _corner_sums(block, a, b)
        else:
            sums = _displacement_corner_sums(block, a, b)
        for load in loads:
            p1, p2 = _assemble(sums, block[:, 2], load) if stress else _assemble_displacement(sums, load)
            out[load][0][start : start + _BLOCK] = p1
            out[load][1][start : start + _BLOCK] = p2
    shape = pts.shape[:-1] + (n_comp,)
    return {load: (p1.reshape(shape), p2.reshape(shape)) for load, (p1, p2) in out.items()}


def elastic_stress(
    points: ArrayLike, a: float, b: float, nu: float, p: float = 1.0, q: float = 0.0
) -> NDArray:
    """Elastic stress (..., 6) in Pa under uniform pressure p (into the material) and shear q (+x).

    ``nu`` is Poisson's ratio in (-1, 0.5); p and q in Pa.
    """
    nu = in_range("nu", nu, -1.0, 0.5)
    p = finite_scalar("p", p)
    q = finite_scalar("q", q)
    parts = all_stress_parts(points, a, b)
    k = 1.0 - 2.0 * nu
    (n1, n2), (t1, t2) = parts["normal"], parts["tangential"]
    return p * (n1 + k * n2) + q * (t1 + k * t2)


def elastic_displacement(
    points: ArrayLike, a: float, b: float, G: float, nu: float, p: float = 1.0, q: float = 0.0
) -> NDArray:
    """Elastic displacement (..., 3) in m under uniform pressure p (into the material) and shear q (+x).

    ``G`` is the shear modulus in Pa (> 0), ``nu`` Poisson's ratio in (-1, 0.5); p and q in Pa;
    points with z >= 0. Components (u_x, u_y, u_z), u_z > 0 into the material (the dent).
    """
    G = positive("G", G)
    nu = in_range("nu", nu, -1.0, 0.5)
    p = finite_scalar("p", p)
    q = finite_scalar("q", q)
    parts = all_displacement_parts(points, a, b)
    k = 1.0 - 2.0 * nu
    (n1, n2), (t1, t2) = parts["normal"], parts["tangential"]
    return (p * (n1 + k * n2) + q * (t1 + k * t2)) / G


def _check_history(t: ArrayLike, P: ArrayLike, alpha: float) -> tuple[NDArray, NDArray, float]:
    """Times (n_t,) s from t[0] >= 0, strictly increasing; loads P (n_t,) Pa; alpha in [-pi/2, pi/2]."""
    t_arr = strictly_increasing("t", t)
    if t_arr.size and t_arr[0] < 0.0:
        raise ValueError(f"t must start at t >= 0, got t[0] = {t_arr[0]!r}")
    P_arr = finite_array("P", P)
    if P_arr.shape != t_arr.shape:
        raise ValueError(f"P must have the shape of t {t_arr.shape}, got {P_arr.shape}")
    alpha = in_range("alpha", alpha, -np.pi / 2, np.pi / 2, low_open=False, high_open=False)
    return t_arr, P_arr, alpha


def _at_angle(parts: dict[str, tuple[NDArray, NDArray]], alpha: float) -> tuple[NDArray, NDArray]:
    """The two parts under the load P (cos(alpha) normal, sin(alpha) tangential) per unit P."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    return (ca * parts["normal"][0] + sa * parts["tangential"][0],
            ca * parts["normal"][1] + sa * parts["tangential"][1])


def viscoelastic_stress(
    points: ArrayLike,
    a: float,
    b: float,
    material: PronyMaterial,
    t: ArrayLike,
    P: ArrayLike,
    alpha: float,
) -> NDArray:
    """Viscoelastic stress history by the correspondence principle with constant bulk modulus.

    ``sigma(t) = [S1_n cos(alpha) + S1_t sin(alpha)] P(t)
    + [S2_n cos(alpha) + S2_t sin(alpha)] int_0^t V(t - s) dP(s)``, with V(t) = E(t) / (3K)
    and P(0-) = 0 (a nonzero P[0] is a jump at t[0]). P is taken piecewise linear between the
    samples, for which the hereditary integral is evaluated exactly by recursion (cost linear
    in len(t)). The spatial parts are computed once and reused for every time.

    Parameters
    ----------
    points : (..., 3) in m, z > 0.
    a, b : patch half-sizes, m.
    material : the Prony material (supplies V(t)).
    t : (n_t,) strictly increasing times, s, t[0] >= 0.
    P : (n_t,) load magnitude (pressure on the patch), Pa.
    alpha : slicing angle, rad, in [-pi/2, pi/2]: P_n = P cos(alpha), P_t = P sin(alpha).

    Returns
    -------
    (n_t,) + points.shape[:-1] + (6,) stress in Pa.
    """
    t_arr, P_arr, alpha = _check_history(t, P, alpha)
    s1, s2 = _at_angle(all_stress_parts(points, a, b), alpha)
    hereditary = hereditary_V(material, t_arr, P_arr)
    shape = (-1,) + (1,) * s1.ndim
    return P_arr.reshape(shape) * s1 + hereditary.reshape(shape) * s2


def hereditary_V(material: PronyMaterial, t: NDArray, P: NDArray) -> NDArray:
    """int_0^t V(t - s) dP(s) for the material's V(t) = E(t) / (3K), shape (n_t,)."""
    three_k = 3.0 * material.bulk_modulus
    return prony_hereditary_integral(
        t, P, material.E_inf / three_k, np.asarray(material.E_i) / three_k, np.asarray(material.tau_i)
    )


def viscoelastic_displacement(
    points: ArrayLike,
    a: float,
    b: float,
    material: PronyMaterial,
    t: ArrayLike,
    P: ArrayLike,
    alpha: float,
) -> NDArray:
    """Viscoelastic displacement history by the correspondence principle with constant bulk modulus.

    The elastic ``u = P (U1 / G + U2 (1 - 2 nu) / G)`` carries two compliances, whose
    time-domain counterparts are creep functions: 1/G -> J(t), the shear creep compliance, and
    (1 - 2 nu)/G = 3 / (3K + G) -> C(t) = 1/K - E(t) / (9K^2) (its Carson transform
    (9K - E~) / (9K^2) is linear in E~). So

    ``u(t) = U1_a int_0^t J(t - s) dP(s) + U2_a int_0^t C(t - s) dP(s)``,
    ``U_a = U_n cos(alpha) + U_t sin(alpha)``, P(0-) = 0 and P piecewise linear between samples
    (exact recursion, as :func:`viscoelastic_stress`). A step load gives the creep of the dent,
    from the elastic field with (G0, nu0) at t = 0+ to that with the relaxed (G_inf, nu_inf).

    Parameters
    ----------
    points : (..., 3) in m, z >= 0.
    a, b : patch half-sizes, m.
    material : the Prony material (supplies J(t) and E(t), K).
    t : (n_t,) strictly increasing times, s, t[0] >= 0.
    P : (n_t,) load magnitude (pressure on the patch), Pa.
    alpha : slicing angle, rad, in [-pi/2, pi/2]: P_n = P cos(alpha), P_t = P sin(alpha).

    Returns
    -------
    (n_t,) + points.shape[:-1] + (3,) displacement in m.
    """
    t_arr, P_arr, alpha = _check_history(t, P, alpha)
    u1, u2 = _at_angle(all_displacement_parts(points, a, b), alpha)
    shear, combined = hereditary_compliances(material, t_arr, P_arr)
    shape = (-1,) + (1,) * u1.ndim
    return shear.reshape(shape) * u1 + combined.reshape(shape) * u2


def hereditary_compliances(material: PronyMaterial, t: NDArray, P: NDArray) -> tuple[NDArray, NDArray]:
    """(int_0^t J(t - s) dP(s), int_0^t C(t - s) dP(s)), each (n_t,), dimensionless (1/Pa x Pa).

    J(t) is the shear creep compliance, C(t) = 1/K - E(t) / (9K^2) the creep function of
    (1 - 2 nu)/G, both in 1/Pa; u = U1 int J dP + U2 int C dP with U in m.
    """
    j_inf, j_j, lam = material.shear_creep_prony()
    k = material.bulk_modulus
    nine_k2 = 9.0 * k * k
    shear = prony_hereditary_integral(t, P, j_inf, -j_j, lam)
    combined = prony_hereditary_integral(
        t, P, 1.0 / k - material.E_inf / nine_k2, -np.asarray(material.E_i) / nine_k2,
        np.asarray(material.tau_i),
    )
    return shear, combined


# --- Independent cross-check: numerical integration of the point-force solutions ------------


def point_force_kernels(X: NDArray, Y: NDArray, z: NDArray, load: LoadType) -> tuple[NDArray, NDArray]:
    """Point-force stress kernels (Boussinesq or Cerruti, Johnson 1985 eqs 3.20 and 3.23).

    Stress at (X, Y, z) relative to a unit force at the surface origin, pointing into the
    material (normal) or along +x (tangential), split as (K1, K2) with sigma = K1 + (1-2nu) K2,
    Voigt (..., 6). The removable 0/0 of the Boussinesq (1 - 2 nu) terms on the load axis
    r = 0 is written as (1 - z/rho)/r^2 = 1/(rho (rho + z)); the remaining direction-dependent
    (bounded) term is set to 0 at r = 0 exactly, a set of measure zero.
    """
    X, Y, z = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float), np.asarray(z, float))
    rho2 = X * X + Y * Y + z * z
    rho = np.sqrt(rho2)
    rho5 = rho2 * rho2 * rho
    zero = np.zeros_like(rho)
    if load == "normal":
        r2 = X * X + Y * Y
        with np.errstate(invalid="ignore", divide="ignore"):
            inv_r2 = np.where(r2 > 0.0, 1.0 / r2, 0.0)
        w = 1.0 / (rho * (rho + z))
        k1 = [-3 * z * X * X / rho5, -3 * z * Y * Y / rho5, -3 * z**3 / rho5,
              -3 * Y * z * z / rho5, -3 * X * z * z / rho5, -3 * X * Y * z / rho5]
        k2 = [inv_r2 * ((X * X - Y * Y) * w + z * Y * Y / (rho2 * rho)),
              inv_r2 * ((Y * Y - X * X) * w + z * X * X / (rho2 * rho)),
              zero, zero, zero,
              inv_r2 * (2.0 * X * Y * w - X * Y * z / (rho2 * rho))]
    elif load == "tangential":
        rz = rho + z
        c = 1.0 / (rho2 * rho * rz * rz)
        k1 = [-3 * X**3 / rho5, -3 * X * Y * Y / rho5, -3 * X * z * z / rho5,
              -3 * X * Y * z / rho5, -3 * X * X * z / rho5, -3 * X * X * Y / rho5]
        k2 = [X * c * (rho2 - Y * Y - 2 * rho * Y * Y / rz),
              X * c * (3 * rho2 - X * X - 2 * rho * X * X / rz),
              zero, zero, zero,
              Y * c * (-rho2 + X * X + 2 * rho * X * X / rz)]
    else:
        _check_load(load)
    return _INV_2PI * np.stack(k1, axis=-1), _INV_2PI * np.stack(k2, axis=-1)


def quadrature_stress_parts(
    points: ArrayLike, a: float, b: float, load: LoadType, *, order: int = 24, panels: int = 40
) -> tuple[NDArray, NDArray]:
    """(S1, S2) by composite Gauss-Legendre integration of the point-force kernels.

    The patch is split at the projection (x, y) of each field point and graded toward it
    (panels in geometric progression from z/16), which resolves the peak of the kernels at
    depth z. Accuracy is set by ``order`` (Gauss nodes per panel); ``panels`` caps the number
    of doublings. It is an independent check of the closed forms, not a fast path.
    """
    pts = _check_points(points)
    a, b = _check_patch(a, b)
    load = _check_load(load)
    gx, gw = np.polynomial.legendre.leggauss(order)
    flat = pts.reshape(-1, 3)
    out1 = np.empty((flat.shape[0], 6))
    out2 = np.empty((flat.shape[0], 6))
    for n, (x, y, z) in enumerate(flat):
        # Integrate over X = x - xi, Y = y - eta directly: the nodes next to the kernel's peak
        # then carry their small offsets exactly (nodes xi ~ a would round X to ~eps a, which
        # at z = 1e-9 b is a 1e-7 error).
        X, wx = _graded_nodes(x - a, x + a, z, gx, gw, panels)
        Y, wy = _graded_nodes(y - b, y + b, z, gx, gw, panels)
        k1, k2 = point_force_kernels(X[:, None], Y[None, :], z, load)
        w = wx[:, None, None] * wy[None, :, None]
        out1[n] = np.sum(k1 * w, axis=(0, 1))
        out2[n] = np.sum(k2 * w, axis=(0, 1))
    shape = pts.shape[:-1] + (6,)
    return out1.reshape(shape), out2.reshape(shape)


def _graded_nodes(
    lo: float, hi: float, scale: float, gx: NDArray, gw: NDArray, panels: int
) -> tuple[NDArray, NDArray]:
    """Gauss nodes and weights on [lo, hi], split at 0 when inside and graded toward 0.

    Panel edges sit at distances scale * 2^k (k = -4 ... panels) from the end nearest 0, so
    that every panel is about as long as its distance from the kernel's peak at 0.
    """
    pieces = [(lo, 0.0), (0.0, hi)] if lo < 0.0 < hi else [(lo, hi)]
    edges = []
    for left, right in pieces:
        length = right - left
        anchor, direction = (left, 1.0) if abs(left) <= abs(right) else (right, -1.0)
        offsets = scale * 2.0 ** np.arange(-4, panels)
        offsets = offsets[offsets < length]
        edges.append(anchor + direction * np.concatenate([[0.0], offsets, [length]]))
    e = np.unique(np.concatenate(edges))
    half = 0.5 * np.diff(e)
    mid = 0.5 * (e[1:] + e[:-1])
    nodes = (mid[:, None] + half[:, None] * gx[None, :]).ravel()
    weights = (half[:, None] * gw[None, :]).ravel()
    return nodes, weights
