"""Verification of the Stage I half-space stresses (analytics.halfspace).

Every check is independent of the closed forms' derivation: numerical integration of the
textbook point-force solutions, equilibrium by finite differences, boundary tractions, the
point-force far field, and Love's closed form on the axis.
"""

import numpy as np
import pytest

from analytics import halfspace as hs
from analytics import hereditary as hered
from analytics.materials import DEFAULT_TISSUE, PronyMaterial

A, B = 0.1, 0.001  # the source's blade: 20 cm long, 2 mm edge width (m)
LOADS = ("normal", "tangential")


def _random_points(n: int, seed: int) -> np.ndarray:
    """Points around the patch at depths from 0.2 b to 20 b (m), none on an edge plane."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5 * A, 1.5 * A, n)
    y = rng.uniform(-5 * B, 5 * B, n)
    z = B * 10 ** rng.uniform(np.log10(0.2), np.log10(20), n)
    return np.stack([x, y, z], axis=-1)


def _rel_err(value: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-point error relative to the largest component of the reference tensor."""
    return np.max(np.abs(value - reference), axis=-1) / np.max(np.abs(reference), axis=-1)


@pytest.mark.parametrize("load", LOADS)
def test_closed_form_matches_quadrature(load):
    pts = _random_points(12, seed=1)
    c1, c2 = hs.stress_parts(pts, A, B, load)
    q1, q2 = hs.quadrature_stress_parts(pts, A, B, load)
    # S1 and S2 compared together, relative to the largest component of either, because S2 of
    # the tangential load vanishes identically on x = 0 and per-part ratios would be 0/0.
    ref = np.concatenate([q1, q2], axis=-1)
    err = _rel_err(np.concatenate([c1, c2], axis=-1), ref)
    # The issue's floor is 1e-8; both paths are accurate to ~1e-13, so 1e-10 leaves margin.
    assert err.max() < 1e-10


def _edge_points(a: float, b: float) -> np.ndarray:
    """Points on the planes x = +-a and y = +-b, on their vertical lines of intersection (below
    the four corners) and off the patch, each at depths from 1e-9 min(a, b) to 1e3 max(a, b)."""
    lateral = [(sx * a, sy * b) for sx in (1, -1) for sy in (1, -1)]  # corner lines
    lateral += [(sx * a, y) for sx in (1, -1) for y in (0.3 * b, -9 * b)]
    lateral += [(x, sy * b) for sy in (1, -1) for x in (0.0, 7 * a)]
    depths = np.concatenate([min(a, b) * 10.0 ** np.arange(-9.0, 0.0, 2.0),
                             max(a, b) * 10.0 ** np.arange(0.0, 4.0)])
    return np.array([(x, y, z) for x, y in lateral for z in depths])


@pytest.mark.parametrize("load", LOADS)
@pytest.mark.parametrize("a, b", [(A, B), (2 * B, B)])
def test_finite_on_edge_planes_lines_and_corners(load, a, b):
    # Issue 18: below a corner (|x| = a, |y| = b) psi1_xx's atan was 0/0 (NaN in S2).
    pts = _edge_points(a, b)
    c1, c2 = hs.stress_parts(pts, a, b, load)
    closed = np.concatenate([c1, c2], axis=-1)
    assert np.all(np.isfinite(closed))
    # Order 16 is accurate to ~1e-14 near the patch (docs/stage1.md) at half the cost of 24.
    ref = np.concatenate(hs.quadrature_stress_parts(pts, a, b, load, order=16), axis=-1)
    # Error relative to the natural size of the field at distance r from the centre: the
    # point-force stress F / (2 pi r^2) (F = 4ab), capped at the traction, or the tensor itself
    # where larger (the log-singular edge stresses). Relative to the tensor alone is 0/0-prone:
    # the tangential field vanishes on x = 0.
    r2 = np.sum(pts**2, axis=-1)
    scale = np.maximum(np.minimum(1.0, 4 * a * b / (2 * np.pi * r2)), np.max(np.abs(ref), axis=-1))
    err = np.max(np.abs(closed - ref), axis=-1) / scale
    # The corner sums add O(1) terms (atan, ln) whose sum is ~ scale: round-off ~ eps r^2 / (ab)
    # far away (measured 0.9 eps r^2/(ab) at r = 1e3 a for the source's a = 100 b). Near the
    # patch both paths agree to ~1e-12 (graded quadrature; 1e-13 for random points).
    tol = 1e-9 + 10 * np.finfo(float).eps * r2 / (a * b)
    assert np.all(err < tol), (pts[np.argmax(err / tol)], err.max())


@pytest.mark.parametrize("load", LOADS)
@pytest.mark.parametrize("part", (0, 1))
def test_equilibrium_each_part(load, part):
    # Both S1 and S2 must be in equilibrium by themselves: sigma is affine in (1 - 2 nu) and in
    # equilibrium for every nu. (The source's printed (1 - 2 nu) fields are not.)
    pts = _random_points(20, seed=2)
    h = 1e-4 * pts[:, 2:3]  # step relative to depth: truncation ~ (h/z)^2 = 1e-8
    div = np.zeros((len(pts), 3))
    # Voigt index of sigma_ij for i (row: force direction) and j (derivative direction).
    voigt = [[0, 5, 4], [5, 1, 3], [4, 3, 2]]
    for j in range(3):
        step = np.zeros((len(pts), 3))
        step[:, j] = h[:, 0]
        plus = hs.stress_parts(pts + step, A, B, load)[part]
        minus = hs.stress_parts(pts - step, A, B, load)[part]
        grad = (plus - minus) / (2 * h)
        for i in range(3):
            div[:, i] += grad[:, voigt[i][j]]
    s = hs.stress_parts(pts, A, B, load)[part]
    scale = np.max(np.abs(s), axis=-1) / pts[:, 2]  # natural size of a stress gradient
    # Round-off in the difference quotient ~ 1e-16 / 1e-4 = 1e-12, truncation ~ 1e-8
    # times the third derivative (~ scale / z^2): 1e-6 is far above both, far below O(1).
    assert np.max(np.linalg.norm(div, axis=-1) / scale) < 1e-6


@pytest.mark.parametrize("load", LOADS)
def test_surface_tractions(load):
    z = 1e-9  # m: 1e-6 of the edge half-width, so the surface limit is reached to ~1e-6
    inside = np.array([[0.03, 0.3 * B, z], [-0.09, -0.6 * B, z], [0.0, 0.0, z]])
    outside = np.array([[0.03, 2 * B, z], [0.12, 0.0, z], [-0.2, -3 * B, z]])
    nu = 0.3
    p, q = (1.0, 0.0) if load == "normal" else (0.0, 1.0)
    s_in = hs.elastic_stress(inside, A, B, nu, p=p, q=q)
    s_out = hs.elastic_stress(outside, A, B, nu, p=p, q=q)
    # Traction on z = 0 (outward normal -z) is -sigma_iz: it must equal the applied load.
    tol = 1e-5  # O(z / distance to nearest edge) = 1e-9 / 4e-4 plus round-off
    np.testing.assert_allclose(s_in[:, 2], -p, atol=tol)
    np.testing.assert_allclose(s_in[:, 4], -q, atol=tol)
    np.testing.assert_allclose(s_in[:, 3], 0.0, atol=tol)
    np.testing.assert_allclose(s_out[:, [2, 3, 4]], 0.0, atol=tol)


@pytest.mark.parametrize("load", LOADS)
def test_far_field_is_point_force(load):
    # A uniform load of resultant F = 4ab x traction tends to the point force; the error of
    # the monopole approximation decays as (size / distance)^2 (the dipole term vanishes by
    # symmetry of the patch), so doubling the distance must cut it by ~4.
    direction = np.array([0.6, 0.3, 0.74])
    direction /= np.linalg.norm(direction)
    errors = []
    for dist in (5 * A, 10 * A, 20 * A):
        pt = dist * direction
        s1, s2 = hs.stress_parts(pt, A, B, load)
        k1, k2 = hs.point_force_kernels(*pt, load)
        force = 4 * A * B
        ref = np.concatenate([k1, k2]) * force
        errors.append(np.max(np.abs(np.concatenate([s1, s2]) - ref)) / np.max(np.abs(ref)))
    errors = np.array(errors)
    # The quadrupole correction is ~ (a/D)^2 with an O(1) factor (2.5e-3 at D = 20a).
    assert errors[-1] < 2 * (A / (20 * A)) ** 2
    ratios = errors[:-1] / errors[1:]
    np.testing.assert_allclose(ratios, 4.0, rtol=0.1)  # second order, 10% for higher terms


def test_axis_closed_form_sigma_zz():
    # Love (1929) on the axis below the centre of a uniformly loaded rectangle.
    z = np.array([1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0])
    pts = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=-1)
    R = np.sqrt(A**2 + B**2 + z**2)
    ref = -(2 / np.pi) * (np.arctan(A * B / (z * R)) + A * B * z / R * (1 / (A**2 + z**2) + 1 / (B**2 + z**2)))
    s1, s2 = hs.stress_parts(pts, A, B, "normal")
    np.testing.assert_allclose(s1[:, 2], ref, rtol=1e-12)  # both closed forms, round-off only
    assert np.all(s2[:, 2] == 0.0)  # sigma_zz of the normal load is independent of nu


def test_symmetries():
    pts = _random_points(10, seed=3)
    mirror_x = pts * np.array([-1.0, 1.0, 1.0])
    n1, n2 = hs.stress_parts(pts, A, B, "normal")
    m1, m2 = hs.stress_parts(mirror_x, A, B, "normal")
    # Normal load is even in x: components with one x index (xz, xy) flip sign.
    flip = np.array([1, 1, 1, 1, -1, -1])
    np.testing.assert_allclose(m1, n1 * flip, atol=1e-13 * np.abs(n1).max())
    np.testing.assert_allclose(m2, n2 * flip, atol=1e-13 * np.abs(n2).max())
    t1, _ = hs.stress_parts(pts, A, B, "tangential")
    u1, _ = hs.stress_parts(mirror_x, A, B, "tangential")
    # A shear along +x mirrored in x is a shear along -x: the mirrored field is -flip * field.
    np.testing.assert_allclose(u1, -t1 * flip, atol=1e-13 * np.abs(t1).max())


def test_elastic_stress_is_the_split():
    pts = _random_points(5, seed=4)
    nu, p, q = 0.42, 3e3, -1.2e3
    (n1, n2), (t1, t2) = hs.stress_parts(pts, A, B, "normal"), hs.stress_parts(pts, A, B, "tangential")
    expected = p * (n1 + (1 - 2 * nu) * n2) + q * (t1 + (1 - 2 * nu) * t2)
    np.testing.assert_allclose(hs.elastic_stress(pts, A, B, nu, p, q), expected, rtol=1e-14, atol=0)


def test_viscoelastic_step_load():
    # P jumps to P0 at t = 0: sigma(t) = P0 [S1 + S2 V(t)] exactly (Stieltjes integral of a step).
    mat = DEFAULT_TISSUE
    pts = _random_points(4, seed=5)
    t = np.array([0.0, 1.0, 10.0, 100.0, 1000.0])
    P0, alpha = 2e3, np.radians(30)
    P = np.full_like(t, P0)
    sig = hs.viscoelastic_stress(pts, A, B, mat, t, P, alpha)
    s1, s2 = (np.cos(alpha) * n + np.sin(alpha) * tg
              for n, tg in zip(hs.stress_parts(pts, A, B, "normal"), hs.stress_parts(pts, A, B, "tangential")))
    expected = P0 * (s1[None] + mat.V(t)[:, None, None] * s2[None])
    assert sig.shape == (len(t), len(pts), 6)
    np.testing.assert_allclose(sig, expected, rtol=1e-12, atol=1e-12 * P0)


def test_viscoelastic_ramp_load():
    # P = r t: int_0^t V(t-s) r ds = r [V_inf t + sum V_i tau_i (1 - exp(-t/tau_i))].
    mat = DEFAULT_TISSUE
    pts = _random_points(3, seed=6)
    t = np.linspace(0.0, 600.0, 7)  # coarse: the recursion is exact for piecewise-linear P
    r = 5.0
    sig = hs.viscoelastic_stress(pts, A, B, mat, t, r * t, 0.0)
    K3 = 3 * mat.bulk_modulus
    hered = r * (mat.E_inf * t + sum(Ei * ti * (1 - np.exp(-t / ti)) for Ei, ti in zip(mat.E_i, mat.tau_i))) / K3
    s1, s2 = hs.stress_parts(pts, A, B, "normal")
    expected = (r * t)[:, None, None] * s1 + hered[:, None, None] * s2
    np.testing.assert_allclose(sig, expected, rtol=1e-11, atol=1e-12 * np.abs(expected).max())


def test_viscoelastic_elastic_limit():
    # No Prony terms: V = E/(3K) = 1 - 2 nu0 at all times, so the elastic solution is recovered.
    mat = PronyMaterial(E_inf=600e3, nu0=0.45)
    pts = _random_points(3, seed=7)
    t = np.array([0.0, 0.5, 1.0])
    P = np.array([1e3, 2e3, 0.5e3])
    alpha = np.radians(60)
    sig = hs.viscoelastic_stress(pts, A, B, mat, t, P, alpha)
    for k in range(len(t)):
        ref = hs.elastic_stress(pts, A, B, 0.45, p=P[k] * np.cos(alpha), q=P[k] * np.sin(alpha))
        np.testing.assert_allclose(sig[k], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(points=[[0.0, 0.0, 0.0]]), "z must be > 0"),
        (dict(points=[[0.0, 0.0, -1e-3]]), "z must be > 0"),
        (dict(points=[[0.0, 0.0]]), "shape"),
        (dict(points=[[np.nan, 0.0, 1e-3]]), "points must be finite"),
        (dict(a=0.0), "a must lie in"),
        (dict(b=-1.0), "b must lie in"),
        (dict(a=np.inf), "a must be finite"),
        (dict(load="shear"), "load must be one of"),
    ],
)
def test_stress_parts_bad_input(kwargs, match):
    args = dict(points=[[0.0, 0.0, 1e-3]], a=A, b=B, load="normal") | kwargs
    with pytest.raises(ValueError, match=match):
        hs.stress_parts(**args)


@pytest.mark.parametrize("nu, match", [(0.5, "nu must lie in"), (-1.0, "nu must lie in"), (np.nan, "nu must be finite")])
def test_elastic_stress_bad_nu(nu, match):
    with pytest.raises(ValueError, match=match):
        hs.elastic_stress([[0.0, 0.0, 1e-3]], A, B, nu)


@pytest.mark.parametrize(
    "t, P, alpha, match",
    [
        ([0.0, 1.0, 1.0], [1.0, 1.0, 1.0], 0.0, "t must be strictly increasing"),
        ([0.0, 1.0, 2.0], [1.0, 1.0], 0.0, "P must have the shape of t"),
        ([-1.0, 1.0], [1.0, 1.0], 0.0, "t must start at t >= 0"),
        ([0.0, 1.0], [1.0, np.inf], 0.0, "P must be finite"),
        ([0.0, 1.0], [1.0, 1.0], 2.0, "alpha must lie in"),
    ],
)
def test_viscoelastic_bad_input(t, P, alpha, match):
    with pytest.raises(ValueError, match=match):
        hs.viscoelastic_stress([[0.0, 0.0, 1e-3]], A, B, DEFAULT_TISSUE, t, P, alpha)


# --- Displacements ------------------------------------------------------------------------

# Sixth-order central difference: truncation ~ (h/z)^6 = 1e-12 at h = 1e-2 z, round-off
# ~ eps |corner terms| / h ~ 1e-13 relative.
_FD6 = {-3: -1 / 60, -2: 3 / 20, -1: -3 / 4, 1: 3 / 4, 2: -3 / 20, 3: 1 / 60}
_VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def _gradient(field, pts: np.ndarray) -> np.ndarray:
    """d field_i / d x_j (..., n_i, 3) by _FD6 with h = 1e-2 z; ``field(points)`` -> (..., n_i)."""
    h = 1e-2 * pts[..., 2:3]
    cols = []
    for j in range(3):
        step = np.zeros_like(pts)
        step[..., j] = h[..., 0]
        cols.append(sum(c * field(pts + k * step) for k, c in _FD6.items()) / h)
    return np.stack(cols, axis=-1)


def _voigt(tensor: np.ndarray) -> np.ndarray:
    return np.stack([tensor[..., i, j] for i, j in _VOIGT], axis=-1)


@pytest.mark.parametrize("load", LOADS)
def test_displacement_gradient_gives_the_stress_parts(load):
    # u = (U1 + k U2) / G with k = 1 - 2 nu, and Hooke's law with lambda / G = (1 - k) / k gives
    # sigma = 2 eps(U1) + (1 - k) div U2 I + 2 k eps(U2) + (1 - k) / k div U1 I: affine in k only
    # if div U1 = 0, and then S1 = 2 eps(U1) + div U2 I, S2 = 2 eps(U2) - div U2 I.
    pts = _random_points(12, seed=8)
    grads = [_gradient(lambda p, m=m: hs.displacement_parts(p, A, B, load)[m], pts) for m in (0, 1)]
    eps1, eps2 = (0.5 * (g + np.swapaxes(g, -1, -2)) for g in grads)
    div1, div2 = np.trace(eps1, axis1=-2, axis2=-1), np.trace(eps2, axis1=-2, axis2=-1)
    eye = np.eye(3)
    s1 = _voigt(2 * eps1 + div2[:, None, None] * eye)
    s2 = _voigt(2 * eps2 - div2[:, None, None] * eye)
    ref = np.concatenate(hs.stress_parts(pts, A, B, load), axis=-1)
    scale = np.max(np.abs(ref), axis=-1)
    # Measured 3e-10 (FD error above); the issue's requirement is 1e-8.
    assert np.max(np.abs(div1) / scale) < 1e-8
    assert np.max(_rel_err(np.concatenate([s1, s2], axis=-1), ref)) < 1e-8


@pytest.mark.parametrize("a, b", [(A, B), (B, B), (3 * B, B)])
def test_surface_dent_matches_love(a, b):
    # Love (1929); Timoshenko & Goodier, Theory of Elasticity, ch. 13: the surface
    # deflection under a uniform pressure p on the rectangle 2a x 2b, at the centre
    # w = (4 (1 - nu^2) p / (pi E)) [a ln((b + d) / a) + b ln((a + d) / b)], d = sqrt(a^2 + b^2),
    # and at a corner half of it (the corner of 2a x 2b is a quarter of the centre of 4a x 4b).
    E, nu, p = 690e3, 0.45, 2e3
    G = E / (2 * (1 + nu))
    d = np.hypot(a, b)
    centre = 4 * (1 - nu**2) * p / (np.pi * E) * (a * np.log((b + d) / a) + b * np.log((a + d) / b))
    pts = np.array([[0.0, 0.0, 0.0]] + [[sx * a, sy * b, 0.0] for sx in (1, -1) for sy in (1, -1)])
    u = hs.elastic_displacement(pts, a, b, G, nu, p=p)
    # Both closed forms, round-off only.
    np.testing.assert_allclose(u[:, 2], [centre] + [centre / 2] * 4, rtol=1e-12)
    # Symmetry: no in-plane displacement at the centre; at the corners it points to the centre.
    np.testing.assert_allclose(u[0, :2], 0.0, atol=1e-15 * centre)
    np.testing.assert_array_less(0.0, -u[1:, :2] * np.sign(pts[1:, :2]))


@pytest.mark.parametrize("load", LOADS)
def test_displacement_finite_and_continuous_at_the_surface(load):
    # Surface points on edges, corners, inside and outside the patch: finite, and the limit of
    # the interior values (u(z) - u(0) = O(z ln z) next to an edge, 3e-11 b at z = 1e-12 b).
    on = [(sx * A, sy * B) for sx in (1, -1) for sy in (1, -1)]
    on += [(A, 0.0), (-A, 0.4 * B), (0.2 * A, B), (0.0, -B), (0.0, 0.0), (2 * A, 3 * B), (0.3 * A, -7 * B)]
    surf = np.array([(x, y, 0.0) for x, y in on])
    near = surf + np.array([0.0, 0.0, 1e-12 * B])
    u0 = np.concatenate(hs.displacement_parts(surf, A, B, load), axis=-1)
    uz = np.concatenate(hs.displacement_parts(near, A, B, load), axis=-1)
    assert np.all(np.isfinite(u0))
    np.testing.assert_allclose(u0, uz, rtol=0, atol=1e-9 * B)


def test_displacement_far_field_is_point_force():
    # Boussinesq and Cerruti point-force displacements (Johnson 1985, eqs 3.22 and 3.32):
    # 4 pi G u / F; the patch field tends to them as (size / distance)^2.
    pt = 20 * A * np.array([0.6, 0.3, 0.74]) / np.linalg.norm([0.6, 0.3, 0.74])
    X, Y, z = pt
    rho = np.linalg.norm(pt)
    k = 0.1  # 1 - 2 nu for nu = 0.45
    normal = np.array([X * z / rho**3 - k * X / (rho * (rho + z)),
                       Y * z / rho**3 - k * Y / (rho * (rho + z)),
                       z**2 / rho**3 + (1 + k) / rho])
    tangential = np.array([1 / rho + X**2 / rho**3 + k * (1 / (rho + z) - X**2 / (rho * (rho + z) ** 2)),
                           X * Y / rho**3 - k * X * Y / (rho * (rho + z) ** 2),
                           X * z / rho**3 + k * X / (rho * (rho + z))])
    force = 4 * A * B
    for load, ref in (("normal", normal), ("tangential", tangential)):
        u1, u2 = hs.displacement_parts(pt, A, B, load)
        got = 4 * np.pi * (u1 + k * u2) / force
        assert np.max(np.abs(got - ref)) / np.max(np.abs(ref)) < 2 * (1 / 20) ** 2


def test_viscoelastic_displacement_step_load_creeps_to_the_relaxed_field():
    mat = DEFAULT_TISSUE
    pts = np.concatenate([_random_points(3, seed=9), [[0.0, 0.0, 0.0], [A, B, 0.0]]])
    t = np.array([0.0, 1.0, 10.0, 100.0, 1e3, 1e6])
    P0, alpha = 2e3, np.radians(30)
    u = hs.viscoelastic_displacement(pts, A, B, mat, t, np.full_like(t, P0), alpha)
    assert u.shape == (len(t), len(pts), 3)
    p, q = P0 * np.cos(alpha), P0 * np.sin(alpha)
    # t = 0+: the instantaneous elastic field (G0, nu0); t >> lambda_max (~ 400 s): the relaxed
    # one, with nu_inf = (3K - 2G_inf) / (2 (3K + G_inf)). Elastic closed form vs exact creep
    # functions: round-off (e^(-1e6/400) = 0).
    k = mat.bulk_modulus
    nu_inf = (3 * k - 2 * mat.G_inf) / (2 * (3 * k + mat.G_inf))
    first = hs.elastic_displacement(pts, A, B, mat.G0, mat.nu0, p, q)
    relaxed = hs.elastic_displacement(pts, A, B, mat.G_inf, nu_inf, p, q)
    np.testing.assert_allclose(u[0], first, rtol=1e-12, atol=1e-14 * np.abs(first).max())
    np.testing.assert_allclose(u[-1], relaxed, rtol=1e-12, atol=1e-14 * np.abs(relaxed).max())
    # The dent creeps: u_z at the centre grows monotonically, by G0 / G_inf roughly.
    dent = u[:, 3, 2]
    assert np.all(np.diff(dent) > 0)
    assert 1.3 < dent[-1] / dent[0] < mat.G0 / mat.G_inf


def test_viscoelastic_displacement_obeys_the_constitutive_law():
    # Independent of the creep functions: the strain history eps(t) of the computed u(t), fed to
    # the relaxation form sigma = 2 int G(t - s) de(s) + K tr eps I (G(t) the shear Prony series),
    # must give viscoelastic_stress. The strain is smooth in t but enters piecewise linearly:
    # error <~ (dt / tau_min)^2 / 8 ~ 1e-6 for dt = 0.05 s against tauG_1 ~ 16.8 s (measured 4.5e-9;
    # a quasi-elastic J(t) = 1 / G(t) in place of the creep compliance misses by 3e-2).
    mat = DEFAULT_TISSUE
    pts = _random_points(3, seed=10)
    t = np.linspace(0.0, 300.0, 6001)
    P = 1e3 * np.minimum(1.0, t / 20.0)  # ramp over 20 s, then hold
    alpha = np.radians(40)
    g = _gradient(lambda p: np.moveaxis(hs.viscoelastic_displacement(p, A, B, mat, t, P, alpha), 0, -1)
                  .reshape(p.shape[:-1] + (3 * len(t),)), pts)
    g = np.moveaxis(g.reshape(len(pts), 3, len(t), 3), 2, 0)  # (n_t, n_pts, 3, 3)
    eps = 0.5 * (g + np.swapaxes(g, -1, -2))
    tr = np.trace(eps, axis1=-2, axis2=-1)
    dev = eps - tr[..., None, None] * np.eye(3) / 3
    g_inf, g_j, tau_g = mat.shear_prony()
    flat = dev.reshape(len(t), -1)
    s_dev = 2 * hered.prony_hereditary_integral(t, flat, g_inf, g_j, tau_g).reshape(dev.shape)
    sigma = _voigt(s_dev + mat.bulk_modulus * tr[..., None, None] * np.eye(3))
    ref = hs.viscoelastic_stress(pts, A, B, mat, t, P, alpha)
    scale = np.abs(ref).max()
    err = np.max(np.abs(sigma - ref)) / scale
    assert err < 1e-6, err


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: hs.displacement_parts([[0.0, 0.0, -1e-9]], A, B, "normal"), "z must be >= 0"),
        (lambda: hs.displacement_parts([[0.0, 0.0, 0.0]], A, B, "shear"), "load must be one of"),
        (lambda: hs.elastic_displacement([[0.0, 0.0, 0.0]], A, B, 0.0, 0.3), "G must lie in"),
        (lambda: hs.elastic_displacement([[0.0, 0.0, 0.0]], A, B, 1e5, 0.5), "nu must lie in"),
        (lambda: hs.viscoelastic_displacement([[0.0, 0.0, 0.0]], A, B, DEFAULT_TISSUE, [0.0, 1.0],
                                              [1.0], 0.0), "P must have the shape of t"),
    ],
)
def test_displacement_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
