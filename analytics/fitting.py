"""Least-squares fit of a tensile Prony series to relaxation-test data.

Conventions: SI units (t in s, moduli and stresses in Pa); tension-positive stress.

Model (source dissertation, Chapter V §5.1, fitted there with MATLAB ``nlinfit``):

    E(t) = E_inf + sum_{i=1}^{N} E_i exp(-t / tau_i).

Method, unweighted (ordinary) least squares on E:

1. Starting times: N log-spaced times inside [dt_min, t_span] (the interval over which a
   relaxation time is identifiable from the samples), plus the same grid shifted by a factor
   of 1/4 and 4 (three deterministic starts).
2. For fixed times the model is linear in (E_inf, E_i): the moduli of each start come from
   non-negative linear least squares (``scipy.optimize.nnls``), so every start is feasible.
3. Bounded nonlinear least squares (``scipy.optimize.least_squares``, trust-region reflective)
   over (E_inf, E_i, log tau_i) with E_inf > 0, E_i >= 0 and tau_i in
   [dt_min / 10, 10 t_span]; moduli are scaled by max|E| so all unknowns are O(1). The start
   with the lowest cost wins and its terms are sorted by tau.
4. Standard errors from the Jacobian in the natural parameters (Pa, s):
   cov = s^2 (J^T J)^-1 with s^2 = RSS / (m - p); a rank-deficient J (a term with E_i = 0, or
   two terms with the same time) gives infinite standard errors.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares, nnls

from analytics.materials import PronyMaterial
from analytics.validation import finite_array, finite_scalar, in_range, positive, strictly_increasing

__all__ = ["PronyFit", "fit_prony", "read_relaxation_csv", "MAX_TERMS"]

MAX_TERMS = 6
_START_SHIFTS = (1.0, 0.25, 4.0)


@dataclass(frozen=True)
class PronyFit:
    """Result of :func:`fit_prony`.

    Attributes
    ----------
    material : fitted series (terms sorted by ascending tau) with the requested nu0.
    params : ``{"E_inf": Pa, "E_1": Pa, "tau_1": s, ...}``, terms numbered by ascending tau.
    stderr : standard errors with the same keys and units; 0 for a fixed E_inf, inf where the
        Jacobian is rank-deficient.
    residuals : model minus data at the samples, Pa, shape (m,).
    rmse : root-mean-square residual, Pa.
    r_squared : coefficient of determination 1 - RSS / TSS (NaN for constant data).
    n_terms : number of Prony terms N.
    n_params : number of free parameters p (2N, plus 1 when E_inf is fitted).
    aic : Akaike information criterion for Gaussian errors, m ln(RSS / m) + 2p.
    """

    material: PronyMaterial
    params: dict[str, float]
    stderr: dict[str, float]
    residuals: NDArray[np.float64]
    rmse: float
    r_squared: float
    n_terms: int
    n_params: int
    aic: float


def _decay(t: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """exp(-t / tau) of shape (m, N) for samples t (m,) and times tau (N,)."""
    return np.exp(-t[:, np.newaxis] / tau)


def _linear_moduli(
    t: NDArray[np.float64], target: NDArray[np.float64], tau: NDArray[np.float64], fit_inf: bool
) -> NDArray[np.float64]:
    """Non-negative least-squares moduli ([E_inf,] E_1..E_N), Pa, for fixed times tau (s)."""
    basis = _decay(t, tau)
    if fit_inf:
        basis = np.column_stack((np.ones_like(t), basis))
    norms = np.linalg.norm(basis, axis=0)
    coef, _ = nnls(basis / norms, target)
    return coef / norms


def _natural_jacobian(
    t: NDArray[np.float64], moduli: NDArray[np.float64], tau: NDArray[np.float64], fit_inf: bool
) -> NDArray[np.float64]:
    """dE/d(params) of shape (m, p) for the free parameters ([E_inf,] E_i..., tau_i...)."""
    decay = _decay(t, tau)
    columns = [decay, decay * moduli * t[:, np.newaxis] / tau**2]
    if fit_inf:
        columns.insert(0, np.ones((t.size, 1)))
    return np.hstack(columns)


def _standard_errors(jac: NDArray[np.float64], rss: float) -> NDArray[np.float64]:
    """sqrt(diag(s^2 (J^T J)^-1)) with s^2 = rss / (m - p); inf when J is rank-deficient."""
    m, p = jac.shape
    norms = np.linalg.norm(jac, axis=0)
    if np.any(norms == 0.0):
        return np.full(p, np.inf)
    _, sv, vt = np.linalg.svd(jac / norms, full_matrices=False)
    if sv[-1] <= max(m, p) * np.finfo(float).eps * sv[0]:
        return np.full(p, np.inf)
    cov_scaled = (vt.T / sv**2) @ vt
    return np.sqrt(rss / (m - p) * np.diag(cov_scaled)) / norms


def _check_positive(name: str, t: NDArray[np.float64], E: NDArray[np.float64]) -> None:
    """ValueError naming ``name`` unless every relaxation modulus ``E`` (Pa, at times ``t``, s)
    is positive: data of the wrong sign (a compression test's negative stress without its
    negative strain, a sign slip) would otherwise fit to all-zero moduli."""
    bad = np.flatnonzero(E <= 0.0)
    if bad.size:
        raise ValueError(
            f"{name} must be a positive relaxation modulus (Pa): {bad.size} of {E.size} samples "
            f"are <= 0, the first {float(E[bad[0]]):.6g} Pa at t = {float(t[bad[0]]):.6g} s"
        )


def fit_prony(
    t: ArrayLike,
    E: ArrayLike,
    n_terms: int,
    *,
    nu0: float = 0.45,
    E_inf: float | None = None,
) -> PronyFit:
    """Fit E(t) = E_inf + sum_i E_i exp(-t / tau_i) to relaxation data by least squares.

    Parameters
    ----------
    t : sample times, s, shape (m,), strictly increasing, >= 0.
    E : relaxation modulus at ``t``, Pa, shape (m,), finite and positive (every term of the
        series is >= 0 and E_inf > 0, so a sample <= 0 cannot be fitted: it raises).
    n_terms : number of Prony terms N, 1 <= N <= 6.
    nu0 : instantaneous Poisson ratio given to the fitted material, (-1, 0.5).
    E_inf : fix the long-time modulus (Pa, > 0) instead of fitting it.

    Needs m > p samples, p = 2N free parameters plus one when E_inf is fitted. See the module
    docstring for the method.
    """
    times = strictly_increasing("t", t)
    if times.size == 0 or times[0] < 0.0:
        raise ValueError("t must be a non-empty sequence of times in [0, inf) s")
    data = finite_array("E", E)
    if data.shape != times.shape:
        raise ValueError(f"E must have the same shape as t {times.shape}, got {data.shape}")
    _check_positive("E", times, data)
    if isinstance(n_terms, bool) or not isinstance(n_terms, (int, np.integer)):
        raise ValueError(f"n_terms must be an integer in [1, {MAX_TERMS}], got {n_terms!r}")
    n = int(in_range("n_terms", n_terms, 1, MAX_TERMS, low_open=False, high_open=False))
    in_range("nu0", nu0, -1.0, 0.5)
    fit_inf = E_inf is None
    fixed_inf = 0.0 if fit_inf else positive("E_inf", E_inf)
    n_params = 2 * n + int(fit_inf)
    if times.size <= n_params:
        raise ValueError(
            f"t must hold more than {n_params} samples to fit n_terms={n} "
            f"({n_params} parameters), got {times.size}"
        )

    span = times[-1] - times[0]
    dt_min = float(np.diff(times).min())
    log_lo, log_hi = np.log(dt_min / 10.0), np.log(10.0 * span)
    scale = float(np.max(data))
    target = data - fixed_inf
    n_mod = n + int(fit_inf)

    def split(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Free moduli (Pa) and times (s) from the scaled unknowns x."""
        return x[:n_mod] * scale, np.exp(x[n_mod:])

    def model(moduli: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fitted part of E at the samples, Pa (excludes a fixed E_inf)."""
        offset = moduli[0] if fit_inf else 0.0
        return offset + _decay(times, tau) @ moduli[int(fit_inf):]

    def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return (model(*split(x)) - target) / scale

    def jacobian(x: NDArray[np.float64]) -> NDArray[np.float64]:
        moduli, tau = split(x)
        jac = _natural_jacobian(times, moduli[int(fit_inf):], tau, fit_inf)
        # Moduli: d/d(E/scale) = scale d/dE cancels the 1/scale of the residual;
        # times: d/d(log tau) = tau d/dtau.
        jac[:, n_mod:] *= tau / scale
        return jac

    lower = np.concatenate((np.full(n_mod, 0.0), np.full(n, log_lo)))
    if fit_inf:
        lower[0] = np.finfo(float).tiny
    upper = np.concatenate((np.full(n_mod, np.inf), np.full(n, log_hi)))
    grid = np.geomspace(dt_min, span, n + 2)[1:-1]
    best = None
    for shift in _START_SHIFTS:
        tau0 = np.clip(grid * shift, np.exp(log_lo), np.exp(log_hi))
        x0 = np.concatenate((_linear_moduli(times, target, tau0, fit_inf) / scale, np.log(tau0)))
        x0 = np.clip(x0, lower, upper)
        result = least_squares(residual, x0, jac=jacobian, bounds=(lower, upper), method="trf",
                               x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if best is None or result.cost < best.cost:
            best = result

    moduli, tau = split(best.x)
    order = np.argsort(tau)
    tau = tau[order]
    e_inf = float(moduli[0]) if fit_inf else fixed_inf
    e_terms = moduli[int(fit_inf):][order]
    fitted = model(np.concatenate((moduli[:int(fit_inf)], e_terms)), tau)
    residuals = fitted - target
    rss = float(residuals @ residuals)
    tss = float(np.sum((data - data.mean()) ** 2))
    m = times.size
    errors = _standard_errors(_natural_jacobian(times, e_terms, tau, fit_inf), rss)

    names = [f"E_{i + 1}" for i in range(n)] + [f"tau_{i + 1}" for i in range(n)]
    values = np.concatenate((e_terms, tau))
    params = {"E_inf": e_inf} | dict(zip(names, map(float, values)))
    stderr = {"E_inf": float(errors[0]) if fit_inf else 0.0} | dict(
        zip(names, map(float, errors[int(fit_inf):]))
    )
    material = PronyMaterial(E_inf=e_inf, E_i=tuple(e_terms), tau_i=tuple(tau), nu0=nu0,
                             name=f"prony_fit_n{n}")
    return PronyFit(
        material=material,
        params=params,
        stderr=stderr,
        residuals=residuals,
        rmse=float(np.sqrt(rss / m)),
        r_squared=1.0 - rss / tss if tss > 0.0 else float("nan"),
        n_terms=n,
        n_params=n_params,
        aic=float(m * np.log(rss / m) + 2 * n_params) if rss > 0.0 else float("-inf"),
    )


def read_relaxation_csv(
    path: str | Path, *, strain: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read a relaxation test from a CSV file: time (s) in column 1, modulus or stress in column 2.

    Columns are comma-separated (whitespace-separated when a line has no comma); extra columns,
    blank lines and lines starting with ``#`` are ignored, and a first line that is not numeric
    is taken as a header. With ``strain`` (the held engineering strain, finite and nonzero) the
    second column is a stress in Pa and is divided by it; otherwise it is the modulus in Pa.

    Returns ``(t, E)``, each of shape (m,), in s and Pa. Raises FileNotFoundError for a missing
    file and ValueError for malformed content, naming the file, the line or the column (E must
    be positive: a relaxation modulus).
    """
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"relaxation data file not found: {file}")
    rows: list[tuple[float, float]] = []
    with file.open(newline="") as handle:
        lines = [ln for ln in handle if ln.strip() and not ln.lstrip().startswith("#")]
    for number, fields in enumerate(
        csv.reader(ln if "," in ln else ",".join(ln.split()) for ln in lines)
    ):
        try:
            if len(fields) < 2:
                raise ValueError
            rows.append((float(fields[0]), float(fields[1])))
        except ValueError:
            if number == 0:
                continue
            raise ValueError(
                f"path {file}: data line {number + 1} needs two numeric columns, got {fields!r}"
            ) from None
    if not rows:
        raise ValueError(f"path {file}: no numeric data rows")
    t, value = (finite_array(name, col) for name, col in zip(("t", "E"), np.array(rows).T))
    if strain is not None:
        eps = finite_scalar("strain", strain)
        if eps == 0.0:
            raise ValueError("strain must be finite and nonzero, got 0.0")
        value = value / eps
    column = "column 2 (modulus)" if strain is None else f"column 2 (stress) / strain {eps!r}"
    _check_positive(f"path {file}: {column}", t, value)
    return t, value
