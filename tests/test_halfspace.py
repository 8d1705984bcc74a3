"""Verification of the Stage I half-space stresses (analytics.halfspace).

Every check is independent of the closed forms' derivation: numerical integration of the
textbook point-force solutions, equilibrium by finite differences, boundary tractions, the
point-force far field, and Love's closed form on the axis.
"""

import numpy as np
import pytest

from analytics import halfspace as hs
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
