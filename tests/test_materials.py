"""Tests of analytics.materials: validation, presets and the exact constant-K shear series."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from analytics.materials import (
    CHICKEN_LIGAMENT_N1,
    CHICKEN_LIGAMENT_N2,
    CHICKEN_LIGAMENT_N3,
    DEFAULT_TISSUE,
    PRESETS,
    PronyMaterial,
    preset,
)

N2 = CHICKEN_LIGAMENT_N2


def carson(e_inf: float, moduli: np.ndarray, times: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Laplace-Carson transform s L[f](s) of a Prony series, written out independently."""
    st = s[:, None] * np.asarray(times)
    return e_inf + (st / (1.0 + st)) @ np.asarray(moduli)


def tensile_from_shear(G, K: float, dt: float, n: int) -> tuple[np.ndarray, ...]:
    """Uniaxial stress under a unit step axial strain, from G(t) and constant K.

    With x = eps_axial - eps_lateral (eps_axial = 1), sigma_lateral = 0 gives the Volterra
    equation (2/3) int G(t - t') dx(t') + 2K x(t) = 3K, and then sigma = 3K (3 - 2x) (the
    mean stress is K times the volumetric strain). The Stieltjes integral is discretized with
    x piecewise linear and G at interval midpoints (second order in dt); G is used only as a
    black-box function of time, so the check does not depend on how the series was found.
    Returns t (s), E(t) = sigma (Pa) and the lateral strain eps_lateral(t).
    """
    t = dt * np.arange(n + 1)
    g_t = G(t)
    g_mid = G(t[1:] - dt / 2.0)  # G(t_m - t_{k-1/2}) = g_mid[m - k]
    x = np.empty(n + 1)
    dx = np.zeros(n + 1)
    x[0] = 3.0 * K / (2.0 * K + 2.0 * g_t[0] / 3.0)
    for m in range(1, n + 1):
        history = g_t[m] * x[0] + g_mid[m - 1:0:-1] @ dx[1:m]
        x[m] = (3.0 * K - (2.0 / 3.0) * (history - g_mid[0] * x[m - 1])) / (
            2.0 * K + (2.0 / 3.0) * g_mid[0]
        )
        dx[m] = x[m] - x[m - 1]
    return t, 3.0 * K * (3.0 - 2.0 * x), 1.0 - x


# ------------------------------------------------------------------ presets and numbers
def test_presets_match_table_6_1() -> None:
    # Exact transcription of Table 6.1 (kPa -> Pa): equality up to float rounding of *1e3.
    assert PRESETS == {m.name: m for m in (CHICKEN_LIGAMENT_N1, N2, CHICKEN_LIGAMENT_N3)}
    assert DEFAULT_TISSUE is N2
    assert N2.E_inf == pytest.approx(446.54e3, rel=1e-15)
    assert N2.E_i == pytest.approx((109.0560e3, 134.7136e3), rel=1e-15)
    assert N2.tau_i == (16.9315, 320.1569)
    assert CHICKEN_LIGAMENT_N1.E_i == pytest.approx((158.3635e3,), rel=1e-15)
    assert CHICKEN_LIGAMENT_N3.tau_i == (16.9324, 320.1318, 320.1849)
    assert all(m.nu0 == 0.45 for m in PRESETS.values())
    assert preset("chicken_ligament_n3") is CHICKEN_LIGAMENT_N3


def test_preset_unknown_name_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="name must be one of.*chicken_ligament_n2"):
        preset("chicken")


def test_n2_interconversion_numbers() -> None:
    # Reference values from the notes, quoted to 4 significant figures: rel 2e-4 is half a unit
    # in the last quoted digit (K 2.301 MPa is quoted to 4 figures as well).
    g_inf, g_j, tau_g = N2.shear_prony()
    assert N2.E0 == pytest.approx(690.3096e3, rel=1e-12)  # exact sum of Table 6.1 values
    assert N2.bulk_modulus == pytest.approx(2.301e6, rel=2e-4)
    assert N2.G0 == pytest.approx(238.0e3, rel=2e-4)
    assert g_inf == pytest.approx(152.1e3, rel=4e-4)  # 152.1: half a unit is 3.3e-4
    assert tau_g == pytest.approx([16.84, 318.0], rel=2e-4)
    # Closed forms: K = E0/(3(1-2nu0)), G0 = E0/(2(1+nu0)); only float rounding (1e-13).
    assert N2.bulk_modulus == pytest.approx(N2.E0 / 0.3, rel=1e-13)
    assert N2.G0 == pytest.approx(N2.E0 / 2.9, rel=1e-13)
    assert g_inf + g_j.sum() == pytest.approx(N2.G0, rel=1e-13)
    assert N2.shear_relaxation_modulus(0.0) == pytest.approx(N2.G0, rel=1e-13)


@pytest.mark.parametrize("material", list(PRESETS.values()), ids=list(PRESETS))
def test_shear_series_matches_carson_transform(material: PronyMaterial) -> None:
    # G~ = 3K E~/(9K - E~) at s spanning 1e-6..1e2 1/s (times 0.01 s..1e6 s), compared with
    # the Carson transform of the computed series. Both sides are evaluated in a few flops,
    # so the agreement is at rounding level; 1e-12 leaves room for cancellation in 9K - E~.
    s = np.geomspace(1e-6, 1e2, 41)
    k = material.bulk_modulus
    e_t = carson(material.E_inf, material.E_i, material.tau_i, s)
    g_inf, g_j, tau_g = material.shear_prony()
    np.testing.assert_allclose(carson(g_inf, g_j, tau_g, s), 3 * k * e_t / (9 * k - e_t),
                               rtol=1e-12)


@pytest.mark.parametrize("material", list(PRESETS.values()), ids=list(PRESETS))
def test_shear_times_interlace_and_agree_with_polynomial_roots(material: PronyMaterial) -> None:
    tau = np.asarray(material.tau_i)
    g_inf, g_j, tau_g = material.shear_prony()
    assert tau_g.size == tau.size
    assert np.all(g_j > 0.0)
    assert np.all(tau_g < tau) and np.all(tau_g[1:] > tau[:-1])
    # Independent algorithm: roots of 9K D(s) - N(s) from polynomial coefficients.
    k = material.bulk_modulus
    factors = [np.array([1.0, ti]) for ti in tau]
    d = _polyprod(factors)
    n = material.E_inf * d
    for i, (ei, ti) in enumerate(zip(material.E_i, tau)):
        others = _polyprod([f for j, f in enumerate(factors) if j != i])
        n = P.polyadd(n, ei * ti * P.polymulx(others))
    roots = np.sort(-1.0 / P.polyroots(P.polysub(9 * k * d, n)).real)
    # Polynomial roots lose accuracy where tensile times cluster (N=3: 320.13 and 320.18 s);
    # measured agreement is 3e-13 there, so 1e-10 allows for platform differences in the
    # eigenvalue solver while still catching any wrong root.
    np.testing.assert_allclose(roots, tau_g, rtol=1e-10)


def _polyprod(factors: list[np.ndarray]) -> np.ndarray:
    """Product of polynomials (coefficients in ascending order)."""
    out = np.array([1.0])
    for f in factors:
        out = P.polymul(out, f)
    return out


def test_step_strain_volterra_reproduces_tensile_modulus() -> None:
    # Solving the uniaxial-stress Volterra equation with the shear series must give back E(t)
    # and the lateral strain -nu(t). The scheme is second order: at dt = 0.5 s the error is
    # ~(dt/tauG_1)^2/24 * (relative size of the fast term) ~ 1e-5 at most; measured 1.4e-8,
    # and halving dt divides it by 4 (checked below), so 1e-6 is a safe bound that still fails
    # for any wrong modulus or time at the 1e-6 level.
    k = N2.bulk_modulus
    t, e_coarse, lat = tensile_from_shear(N2.shear_relaxation_modulus, k, 0.5, 3000)
    np.testing.assert_allclose(e_coarse, N2.relaxation_modulus(t), rtol=1e-6)
    np.testing.assert_allclose(-lat, N2.poisson_ratio(t), atol=1e-7)
    err_coarse = np.max(np.abs(e_coarse / N2.relaxation_modulus(t) - 1.0))
    t_f, e_fine, _ = tensile_from_shear(N2.shear_relaxation_modulus, k, 0.25, 6000)
    err_fine = np.max(np.abs(e_fine / N2.relaxation_modulus(t_f) - 1.0))
    assert 3.5 < err_coarse / err_fine < 4.5  # second-order convergence: ratio 4


def test_shortcut_with_tensile_times_errs_by_about_one_percent() -> None:
    # The shortcut G(t) ~ G0 E(t)/E0 (g_i = E_i/E0, tensile times) reproduces E(t) through the
    # same Volterra solve only to ~1.2% (too stiff at long times); the exact limit is
    # dE/E = (G0 E_inf/E0 / G_inf - 1) * 3K/(3K + G_inf). The solver's own error (< 1e-6,
    # previous test) is negligible, so 1e-4 on the 1.19% value is the tolerance.
    k = N2.bulk_modulus
    g_short_inf = N2.G0 * N2.E_inf / N2.E0
    limit = (g_short_inf / N2.G_inf - 1.0) * 3 * k / (3 * k + g_short_inf)
    t, e_short, _ = tensile_from_shear(lambda s: N2.G0 * N2.relaxation_modulus(s) / N2.E0,
                                       k, 0.5, 3000)
    rel = e_short / N2.relaxation_modulus(t) - 1.0
    assert limit == pytest.approx(0.0119, abs=1e-4)
    assert rel[0] == pytest.approx(0.0, abs=1e-12)  # exact at t = 0 by construction
    assert np.max(np.abs(rel)) == pytest.approx(limit, abs=1e-4)


# ------------------------------------------------------------------ other functions
def test_relaxation_modulus_values_and_shape() -> None:
    # Direct evaluation of the series; 1e-13 is float rounding.
    t = np.array([[0.0, 2.0], [320.1569, 1e6]])
    expected = 446.54e3 + 109.0560e3 * np.exp(-t / 16.9315) + 134.7136e3 * np.exp(-t / 320.1569)
    out = N2.relaxation_modulus(t)
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out, expected, rtol=1e-13)
    assert N2.relaxation_modulus(2.0) == pytest.approx(677.3e3, rel=1e-4)  # notes: 677 kPa


def test_poisson_ratio_and_V_constant_K_identities() -> None:
    t = np.array([0.0, 10.0, 100.0, 1e5])
    k = N2.bulk_modulus
    # Float rounding only (1e-13): nu(0) = nu0, 1 - 2 nu(t) = V(t) = E(t)/(3K).
    assert N2.poisson_ratio(0.0) == pytest.approx(0.45, rel=1e-13)
    np.testing.assert_allclose(1.0 - 2.0 * N2.poisson_ratio(t), N2.V(t), rtol=1e-13)
    np.testing.assert_allclose(N2.V(t), N2.relaxation_modulus(t) / (3 * k), rtol=1e-13)
    assert np.all(np.diff(N2.poisson_ratio(t)) > 0.0)  # relaxes towards incompressibility
    assert N2.poisson_ratio(1e5) == pytest.approx((3 * k - N2.E_inf) / (6 * k), rel=1e-13)


def test_explicit_bulk_modulus_sets_nu0() -> None:
    m = PronyMaterial(E_inf=1e5, E_i=(5e4,), tau_i=(2.0,), K=1e6)
    # (3K - E0)/(6K) with E0 = 1.5e5: 0.475 exactly up to rounding.
    assert m.bulk_modulus == 1e6
    assert m.nu0 == pytest.approx(0.475, rel=1e-13)
    assert m.poisson_ratio(0.0) == pytest.approx(m.nu0, rel=1e-13)


@pytest.mark.parametrize("moduli, times", [((), ()), ((0.0, 0.0), (3.0, 7.0))])
def test_elastic_limit(moduli: tuple, times: tuple) -> None:
    m = PronyMaterial(E_inf=690e3, E_i=moduli, tau_i=times, nu0=0.3)
    assert m.is_elastic
    g_inf, g_j, tau_g = m.shear_prony()
    assert g_j.shape == (0,) and tau_g.shape == (0,)
    t = np.array([0.0, 1.0, 1e4])
    # Elastic relations, float rounding only.
    np.testing.assert_allclose(m.relaxation_modulus(t), 690e3, rtol=1e-15)
    np.testing.assert_allclose(m.shear_relaxation_modulus(t), 690e3 / 2.6, rtol=1e-13)
    assert m.bulk_modulus == pytest.approx(690e3 / 1.2, rel=1e-13)
    np.testing.assert_allclose(m.poisson_ratio(t), 0.3, rtol=1e-13)
    assert m.G0 == pytest.approx(g_inf, rel=1e-13)


def test_zero_and_repeated_terms_merge_in_shear_series() -> None:
    # A zero modulus is no term and equal times are one exponential: same shear series as the
    # merged single-term material, to rounding.
    split = PronyMaterial(E_inf=4e5, E_i=(1e5, 0.0, 1e5), tau_i=(10.0, 3.0, 10.0))
    merged = PronyMaterial(E_inf=4e5, E_i=(2e5,), tau_i=(10.0,))
    assert not split.is_elastic and split.n_terms == 3
    for a, b in zip(split.shear_prony(), merged.shear_prony()):
        np.testing.assert_allclose(a, b, rtol=1e-13)


def test_shear_series_is_read_only_and_cached() -> None:
    _, g_j, _ = N2.shear_prony()
    assert N2.shear_prony()[1] is g_j
    with pytest.raises(ValueError):
        g_j[0] = 1.0


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "kwargs, param",
    [
        ({"E_inf": 0.0}, "E_inf"),
        ({"E_inf": np.nan}, "E_inf"),
        ({"E_inf": 1e5, "E_i": (-1.0,), "tau_i": (1.0,)}, "E_i"),
        ({"E_inf": 1e5, "E_i": (np.inf,), "tau_i": (1.0,)}, "E_i"),
        ({"E_inf": 1e5, "E_i": (1.0,), "tau_i": (0.0,)}, "tau_i"),
        ({"E_inf": 1e5, "E_i": (1.0, 2.0), "tau_i": (1.0,)}, "same length"),
        ({"E_inf": 1e5, "nu0": 0.5}, "nu0"),
        ({"E_inf": 1e5, "nu0": -1.0}, "nu0"),
        ({"E_inf": 1e5, "K": -1.0}, "K"),
        ({"E_inf": 9e5, "K": 1e5}, "K must lie in"),
    ],
)
def test_invalid_parameters_raise(kwargs: dict, param: str) -> None:
    with pytest.raises(ValueError, match=param):
        PronyMaterial(**kwargs)


@pytest.mark.parametrize("method", ["relaxation_modulus", "shear_relaxation_modulus", "V",
                                    "poisson_ratio"])
def test_negative_or_nan_time_raises(method: str) -> None:
    with pytest.raises(ValueError, match=r"t must lie in \[0, inf\)"):
        getattr(N2, method)([0.0, -1.0])
    with pytest.raises(ValueError, match="t must be finite"):
        getattr(N2, method)(np.nan)


@pytest.mark.parametrize("material", list(PRESETS.values()), ids=list(PRESETS))
def test_creep_compliances_invert_the_moduli(material: PronyMaterial) -> None:
    # Creep compliance and relaxation modulus are inverse in the Laplace-Carson domain:
    # D~ E~ = 1 and J~ G~ = 1 at every s. G~ comes from the shear series (its own root finding),
    # so the second product also checks J = 3D - 1/(3K). Rounding level, as above.
    s = np.geomspace(1e-6, 1e2, 41)
    e_t = carson(material.E_inf, material.E_i, material.tau_i, s)
    d_inf, d_j, lam = material.creep_prony()
    np.testing.assert_allclose(carson(d_inf, -d_j, lam, s) * e_t, 1.0, rtol=1e-12)
    g_t = carson(*material.shear_prony(), s)
    j_inf, j_j, lam_j = material.shear_creep_prony()
    np.testing.assert_allclose(carson(j_inf, -j_j, lam_j, s) * g_t, 1.0, rtol=1e-12)
    # Retardation times interlace above the relaxation times; D and J start at 1/E0, 1/G0.
    tau = np.unique(material.tau_i)
    assert np.all(d_j > 0.0) and np.all(lam > tau) and np.all(lam[:-1] < tau[1:])
    assert material.creep_compliance(0.0) == pytest.approx(1.0 / material.E0, rel=1e-13)
    assert material.shear_creep_compliance(0.0) == pytest.approx(1.0 / material.G0, rel=1e-13)
    assert j_inf == pytest.approx(1.0 / material.G_inf, rel=1e-13)


def test_creep_compliance_of_an_elastic_material() -> None:
    mat = PronyMaterial(E_inf=600e3, nu0=0.4)
    np.testing.assert_allclose(mat.creep_compliance([0.0, 5.0]), 1.0 / 600e3, rtol=1e-15)
    np.testing.assert_allclose(mat.shear_creep_compliance([0.0, 5.0]), 1.0 / mat.G0, rtol=1e-14)
