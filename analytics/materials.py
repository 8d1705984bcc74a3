"""Linear viscoelastic tissue described by a tensile Prony series with a constant bulk modulus.

Conventions: SI units (Pa for moduli and stresses, s for times); tension-positive stress.

The tensile (Young's) relaxation modulus is the Prony series

    E(t) = E_inf + sum_i E_i exp(-t / tau_i),        E(0) = E_inf + sum_i E_i,

as fitted in the source dissertation (Chapter V, §5.1, Table 6.1, chicken wing ligament). The
bulk modulus K is taken time-independent (purely elastic volumetric response), K = E(0) / (3 (1 -
2 nu0)) by default, so nu0 is the instantaneous Poisson ratio.

With constant K every other material function follows exactly from E(t) through the elastic
relations written in the Laplace-Carson domain (correspondence principle; Tschoegl 1989, ch. 2
and 3; Lakes 1998, ch. 3): f~(s) = s * L[f](s), and a relation between elastic moduli holds
between the transformed viscoelastic ones.

* V(t) = E(t) / (3K) is the counterpart of 1 - 2 nu: V~ = E~ / (3K) is linear in E~, so its
  inverse transform is E(t) / (3K) with no approximation.
* nu(t) = (3K - E(t)) / (6K): nu~ = (3K - E~) / (6K) is again linear in E~ when K is constant.
  nu(t) is the relaxation-test Poisson ratio, -eps_lateral(t) / eps_axial under a step axial
  strain in uniaxial stress (Lakes & Wineman 2006); it grows from nu0 towards
  (3K - E_inf) / (6K).
* G~ = 3K E~ / (9K - E~) is not linear in E~, but it is rational: G(t) is again a Prony series
  with as many terms as E(t) (after merging equal times and dropping zero moduli). Its times
  are the roots of 9K D(s) - N(s) = 0 with E~ = N / D and D = prod_i (1 + s tau_i); see
  :meth:`PronyMaterial.shear_prony` and docs/materials.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from analytics.validation import finite_array, in_range, positive

__all__ = [
    "PronyMaterial",
    "CHICKEN_LIGAMENT_N1",
    "CHICKEN_LIGAMENT_N2",
    "CHICKEN_LIGAMENT_N3",
    "DEFAULT_TISSUE",
    "PRESETS",
    "preset",
]

ShearSeries = tuple[float, NDArray[np.float64], NDArray[np.float64]]


def _times(t: ArrayLike) -> NDArray[np.float64]:
    """Return ``t`` (s, any shape) as a finite float array, raising unless every entry is >= 0."""
    arr = finite_array("t", t)
    if np.any(arr < 0.0):
        raise ValueError(f"t must lie in [0, inf) s, got minimum {float(arr.min())!r}")
    return arr


def _prony(t: NDArray[np.float64], e_inf: float, moduli: NDArray[np.float64],
           times: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate ``e_inf + sum_i moduli_i exp(-t / times_i)`` elementwise; same shape as ``t``."""
    decay = np.exp(-t[..., np.newaxis] / times)
    return e_inf + decay @ moduli


def _secular_roots(
    head: float, weights: NDArray[np.float64], times: NDArray[np.float64],
    lows: NDArray[np.float64], highs: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Roots of f(x) = head + sum_i weights_i / (x - times_i), one in each (lows_j, highs_j).

    Every bracket must be a gap between consecutive poles (or a pole and a finite bound) in
    which f decreases from + to - (weights > 0). Returns the roots (M,) and
    sum_i weights_i / (root - times_i)^2 at each, -f' there, which sets the residues of the
    interconverted series. Brent's method on the bracket rather than polynomial roots: the
    coefficients are ill-conditioned when times cluster (the N=3 preset has two times 0.017%
    apart).
    """

    def secular(x: float) -> float:
        return head + float(np.sum(weights / (x - times)))

    roots = np.empty(lows.size)
    for j, (low, high) in enumerate(zip(np.nextafter(lows, np.inf), np.nextafter(highs, 0.0))):
        if not (secular(low) > 0.0 > secular(high)):
            raise ValueError(
                f"tau_i {times.tolist()!r}: cannot bracket the interconverted time between "
                f"{low!r} and {high!r} s (relaxation times too close to resolve)"
            )
        roots[j] = brentq(secular, low, high, xtol=np.finfo(float).tiny,
                          rtol=4.0 * np.finfo(float).eps)
    slope = np.sum(weights / (roots[:, np.newaxis] - times) ** 2, axis=1)
    return roots, slope


@dataclass(frozen=True)
class PronyMaterial:
    """Tensile Prony series E(t) (Pa) with a constant bulk modulus K (Pa).

    Parameters
    ----------
    E_inf : long-time (equilibrium) tensile modulus, Pa, > 0.
    E_i : Prony tensile moduli, Pa, each >= 0.
    tau_i : relaxation times, s, each > 0, same length as ``E_i``.
    nu0 : instantaneous Poisson ratio in (-1, 0.5). It sets K when ``K`` is None. When ``K`` is
        given, the value passed is only range-checked and then replaced by the ratio implied by
        K, (3K - E(0)) / (6K), so that ``nu0``, ``K`` and ``E0`` are always consistent.
    K : constant bulk modulus, Pa, > 0 with E(0) < 9K (the implied nu0 is then in (-1, 0.5));
        None means E(0) / (3 (1 - 2 nu0)). The field keeps what was passed; use
        :attr:`bulk_modulus` for the value in force.
    name : label for plots and reports.
    """

    E_inf: float
    E_i: tuple[float, ...] = ()
    tau_i: tuple[float, ...] = ()
    nu0: float = 0.45
    K: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        e_inf = positive("E_inf", self.E_inf)
        moduli = finite_array("E_i", self.E_i)
        times = finite_array("tau_i", self.tau_i)
        if moduli.ndim != 1 or times.ndim != 1:
            raise ValueError("E_i and tau_i must be one-dimensional sequences")
        if moduli.size != times.size:
            raise ValueError(
                f"E_i and tau_i must have the same length, got {moduli.size} and {times.size}"
            )
        if np.any(moduli < 0.0):
            raise ValueError(f"E_i must lie in [0, inf) Pa, got {moduli.tolist()!r}")
        if np.any(times <= 0.0):
            raise ValueError(f"tau_i must lie in (0, inf) s, got {times.tolist()!r}")
        nu0 = in_range("nu0", self.nu0, -1.0, 0.5)
        e0 = e_inf + float(moduli.sum())
        if self.K is not None:
            k = positive("K", self.K)
            if not e0 < 9.0 * k:
                raise ValueError(
                    f"K must lie in (E0/9, inf) = ({e0 / 9.0!r}, inf) Pa so that the implied "
                    f"instantaneous Poisson ratio lies in (-1, 0.5), got {k!r}"
                )
            object.__setattr__(self, "K", k)
            nu0 = (3.0 * k - e0) / (6.0 * k)
        object.__setattr__(self, "E_inf", e_inf)
        object.__setattr__(self, "E_i", tuple(float(v) for v in moduli))
        object.__setattr__(self, "tau_i", tuple(float(v) for v in times))
        object.__setattr__(self, "nu0", float(nu0))
        object.__setattr__(self, "name", str(self.name))

    # ----------------------------------------------------------------- scalar properties
    @property
    def n_terms(self) -> int:
        """Number of Prony terms of E(t), as given (zero moduli included)."""
        return len(self.E_i)

    @property
    def is_elastic(self) -> bool:
        """True when E(t) is constant: no Prony terms, or every E_i is zero."""
        return all(v == 0.0 for v in self.E_i)

    @property
    def E0(self) -> float:
        """Instantaneous tensile modulus E(0) = E_inf + sum E_i, Pa."""
        return self.E_inf + float(sum(self.E_i))

    @property
    def bulk_modulus(self) -> float:
        """Constant bulk modulus K, Pa: the ``K`` field, or E(0) / (3 (1 - 2 nu0)) when None."""
        if self.K is not None:
            return self.K
        return self.E0 / (3.0 * (1.0 - 2.0 * self.nu0))

    @property
    def G0(self) -> float:
        """Instantaneous shear modulus G(0) = 3K E0 / (9K - E0) = E0 / (2 (1 + nu0)), Pa."""
        k = self.bulk_modulus
        return 3.0 * k * self.E0 / (9.0 * k - self.E0)

    @property
    def G_inf(self) -> float:
        """Long-time shear modulus 3K E_inf / (9K - E_inf), Pa (final value theorem)."""
        k = self.bulk_modulus
        return 3.0 * k * self.E_inf / (9.0 * k - self.E_inf)

    # ----------------------------------------------------------------- tensile functions
    def relaxation_modulus(self, t: ArrayLike) -> NDArray[np.float64]:
        """Tensile relaxation modulus E(t), Pa, same shape as ``t`` (s, every entry >= 0)."""
        return _prony(_times(t), self.E_inf, np.asarray(self.E_i), np.asarray(self.tau_i))

    def V(self, t: ArrayLike) -> NDArray[np.float64]:
        """V(t) = E(t) / (3K), dimensionless, same shape as ``t`` (s, >= 0).

        The viscoelastic counterpart of 1 - 2 nu. Exact under constant K: the Laplace-Carson
        transform is linear, so V~ = E~ / (3K) inverts term by term.
        """
        return self.relaxation_modulus(t) / (3.0 * self.bulk_modulus)

    def poisson_ratio(self, t: ArrayLike) -> NDArray[np.float64]:
        """Relaxation Poisson ratio nu(t) = (3K - E(t)) / (6K), same shape as ``t`` (s, >= 0).

        The elastic identity nu = (3K - E) / (6K) carries over to nu~ = (3K - E~) / (6K) in the
        Laplace-Carson domain. With K constant the right-hand side is an affine function of E~,
        and the inverse transform of a constant c is the constant c (the Carson transform of a
        step is its height), so nu(t) = (3K - E(t)) / (6K) holds exactly, not as a quasi-elastic
        approximation. It equals -eps_lateral(t) / eps_axial in a uniaxial-stress test under a
        step axial strain, and rises from nu0 at t = 0.
        """
        k = self.bulk_modulus
        return (3.0 * k - self.relaxation_modulus(t)) / (6.0 * k)

    # ----------------------------------------------------------------- shear functions
    def _distinct_terms(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(E_j, tau_j) with zero moduli dropped and equal times merged, ascending in tau.

        Equal times are one exponential: merging them makes every pole of E~ simple.
        """
        keep = np.asarray(self.E_i) > 0.0
        times, inverse = np.unique(np.asarray(self.tau_i)[keep], return_inverse=True)
        moduli = np.bincount(inverse, weights=np.asarray(self.E_i)[keep], minlength=times.size)
        return moduli, times

    @cached_property
    def _shear_series(self) -> ShearSeries:
        """(G_inf, G_j, tauG_j) of the exact shear series; arrays read-only, sorted by time."""
        k = self.bulk_modulus
        moduli, times = self._distinct_terms()
        # 9K - E~(-1/tau) = (9K - E_inf) + sum_i E_i tau_i / (tau - tau_i) runs from +inf (or
        # 9K - E0 > 0 at tau = 0) to -inf across each gap (tau_{j-1}, tau_j): exactly one shear
        # time lies in each gap and none above tau_n.
        lows = np.concatenate(([0.0], times))[:-1]
        shear_times, slope = _secular_roots(9.0 * k - self.E_inf, moduli * times, times, lows, times)
        # Residue of G~ at s_j = -1/tauG_j is G_j s_j; with dE~/ds = tau^2 sum E_i tau_i /
        # (tau - tau_i)^2 there, G_j = 27 K^2 / (tauG_j sum_i E_i tau_i / (tauG_j - tau_i)^2).
        shear_moduli = 27.0 * k * k / (shear_times * slope)
        shear_moduli.setflags(write=False)
        shear_times.setflags(write=False)
        return self.G_inf, shear_moduli, shear_times

    @cached_property
    def _creep_series(self) -> ShearSeries:
        """(D_inf, D_j, lambda_j) of the tensile creep compliance; arrays read-only, ascending."""
        moduli, times = self._distinct_terms()
        weights = moduli * times
        # 1/E~ has its poles at the zeros of E~(-1/lam) = E_inf - sum_i E_i tau_i / (lam - tau_i):
        # one in each gap (tau_j, tau_{j+1}) and one above tau_n, below tau_n + 2 sum(w) / E_inf
        # where the sum is under E_inf / 2 (each term w_i / (lam - tau_i) <= w_i / (lam - tau_n)).
        highs = np.concatenate((times[1:], times[-1:] + 2.0 * weights.sum() / self.E_inf))
        lam, slope = _secular_roots(-self.E_inf, weights, times, times, highs)
        # Residue of 1/E~ at s_j = -1/lam_j is 1 / E~'(s_j) = 1 / (lam_j^2 slope_j), and that of
        # -D_j s lam_j / (1 + s lam_j) is D_j / lam_j: D_j = 1 / (lam_j slope_j).
        creep_moduli = 1.0 / (lam * slope)
        creep_moduli.setflags(write=False)
        lam.setflags(write=False)
        return 1.0 / self.E_inf, creep_moduli, lam

    def creep_prony(self) -> ShearSeries:
        """Exact tensile creep compliance D(t) = D_inf - sum_j D_j exp(-t / lambda_j) of E(t).

        D is the compliance of a uniaxial stress test, int_0^t E(t - s) dD(s) = 1, i.e. the
        inverse of E~ in the Laplace-Carson domain (Tschoegl 1989, ch. 4). Returns
        ``(D_inf, D_j, lambda_j)``: D_inf = 1 / E_inf in 1/Pa, and read-only arrays of shape (M,)
        with D_j (1/Pa, > 0) and the retardation times lambda_j (s), ascending, M as in
        :meth:`shear_prony`. The retardation times interlace above the relaxation times,
        tau_1 < lambda_1 < tau_2 < ... < tau_M < lambda_M, and D_inf - sum D_j = 1 / E0. They
        are found like the shear times (bracketed roots of the secular equation E~(-1/lambda)
        = 0). Computed once per instance.
        """
        return self._creep_series

    def creep_compliance(self, t: ArrayLike) -> NDArray[np.float64]:
        """Tensile creep compliance D(t), 1/Pa, same shape as ``t`` (s, every entry >= 0)."""
        d_inf, d_j, lam = self._creep_series
        return _prony(_times(t), d_inf, -d_j, lam)

    def shear_creep_prony(self) -> ShearSeries:
        """Exact shear creep compliance J(t) = J_inf - sum_j J_j exp(-t / lambda_j) under constant K.

        From 1/G~ = (9K - E~) / (3K E~) = 3 / E~ - 1 / (3K): J(t) = 3 D(t) - 1 / (3K), with the
        retardation times of :meth:`creep_prony` (the zeros of G~ are those of E~). Returns
        ``(J_inf, J_j, lambda_j)`` in 1/Pa, 1/Pa and s; J_inf - sum J_j = 1 / G0 and
        J_inf = 1 / G_inf.
        """
        d_inf, d_j, lam = self._creep_series
        return 3.0 * d_inf - 1.0 / (3.0 * self.bulk_modulus), 3.0 * d_j, lam

    def shear_creep_compliance(self, t: ArrayLike) -> NDArray[np.float64]:
        """Shear creep compliance J(t), 1/Pa, same shape as ``t`` (s, every entry >= 0)."""
        j_inf, j_j, lam = self.shear_creep_prony()
        return _prony(_times(t), j_inf, -j_j, lam)

    def shear_prony(self) -> ShearSeries:
        """Exact shear Prony series of E(t) under constant K.

        Returns ``(G_inf, G_j, tauG_j)``: G_inf in Pa, and read-only arrays of shape (M,) with
        the shear moduli (Pa, > 0) and times (s), ascending, where M is the number of distinct
        times with E_i > 0 (M = 0 for an elastic material). The times interlace with the tensile
        ones, tauG_1 < tau_1 < tauG_2 < tau_2 < ... < tauG_M < tau_M, and G_inf + sum G_j = G0.

        The times are found by bracketed root finding (Brent) of the secular equation
        9K - E~(-1/tau) = 0 in each interlacing gap rather than from polynomial coefficients,
        which are ill-conditioned when tensile times cluster (the N=3 preset has two times 0.017%
        apart). Computed once per instance.
        """
        return self._shear_series

    def shear_relaxation_modulus(self, t: ArrayLike) -> NDArray[np.float64]:
        """Shear relaxation modulus G(t), Pa, same shape as ``t`` (s, every entry >= 0)."""
        g_inf, moduli, times = self._shear_series
        return _prony(_times(t), g_inf, moduli, times)


def _kpa(*values: float) -> tuple[float, ...]:
    """Convert kPa to Pa."""
    return tuple(1.0e3 * v for v in values)


_LIGAMENT_E_INF = 446.54e3  # Pa, Table 6.1 (same for every order)

CHICKEN_LIGAMENT_N1 = PronyMaterial(
    E_inf=_LIGAMENT_E_INF, E_i=_kpa(158.3635), tau_i=(272.5819,), nu0=0.45,
    name="chicken_ligament_n1",
)
CHICKEN_LIGAMENT_N2 = PronyMaterial(
    E_inf=_LIGAMENT_E_INF, E_i=_kpa(109.0560, 134.7136), tau_i=(16.9315, 320.1569), nu0=0.45,
    name="chicken_ligament_n2",
)
CHICKEN_LIGAMENT_N3 = PronyMaterial(
    E_inf=_LIGAMENT_E_INF, E_i=_kpa(109.0545, 67.3559, 67.3570),
    tau_i=(16.9324, 320.1318, 320.1849), nu0=0.45, name="chicken_ligament_n3",
)
DEFAULT_TISSUE = CHICKEN_LIGAMENT_N2

PRESETS: dict[str, PronyMaterial] = {
    m.name: m for m in (CHICKEN_LIGAMENT_N1, CHICKEN_LIGAMENT_N2, CHICKEN_LIGAMENT_N3)
}


def preset(name: str) -> PronyMaterial:
    """Return the preset called ``name`` (a key of :data:`PRESETS`), else raise ValueError."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"name must be one of {sorted(PRESETS)!r}, got {name!r}"
        ) from None
