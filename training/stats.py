"""Summary statistics of evaluation scores: mean, spread, percentile-bootstrap confidence
intervals, the interquartile mean (IQM) and its stratified bootstrap over training seeds.

The IQM and the stratified bootstrap follow rliable (Agarwal et al. 2021, "Deep RL at the edge
of the statistical precipice"): scores form a (runs, tasks) matrix, here (training seeds,
test scenarios); a bootstrap replicate resamples the runs with replacement independently for
each task (scenario), and the IQM is the mean of the middle 50 % of all runs x tasks scores.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import trim_mean

__all__ = ["bootstrap_ci", "iqm", "stratified_bootstrap_ci", "summarize"]

#: bootstrap replicates and confidence level used throughout
N_BOOT = 2000
CONFIDENCE = 0.95


def _sample(x: ArrayLike, ndim: int) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != ndim or a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"scores must be a non-empty finite array with {ndim} dimension(s), "
                         f"got shape {a.shape}")
    return a


def iqm(scores: ArrayLike) -> float:
    """Interquartile mean of all entries: the mean of the middle 50 % (25 % cut each side)."""
    return float(trim_mean(np.asarray(scores, dtype=np.float64), 0.25, axis=None))


def bootstrap_ci(values: ArrayLike, statistic=np.mean, n_boot: int = N_BOOT,
                 confidence: float = CONFIDENCE, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of ``statistic`` of the (n,) ``values``
    (resampled with replacement ``n_boot`` times from a generator seeded with ``seed``).
    ``statistic(samples, axis=1)`` reduces a (n_boot, n) array."""
    x = _sample(values, 1)
    idx = np.random.default_rng(seed).integers(0, x.size, (n_boot, x.size))
    reps = statistic(x[idx], axis=1)
    a = 0.5 * (1.0 - confidence)
    lo, hi = np.quantile(reps, [a, 1.0 - a])
    return float(lo), float(hi)


def stratified_bootstrap_ci(scores: ArrayLike, aggregate: str = "iqm", n_boot: int = N_BOOT,
                            confidence: float = CONFIDENCE,
                            seed: int = 0) -> tuple[float, float]:
    """Confidence interval of the IQM (``aggregate="iqm"``) or mean (``"mean"``) of the
    (runs, tasks) ``scores``, runs resampled with replacement within each task (rliable's
    stratified bootstrap)."""
    s = _sample(scores, 2)
    if aggregate not in ("iqm", "mean"):
        raise ValueError(f"aggregate must be 'iqm' or 'mean', got {aggregate!r}")
    runs, tasks = s.shape
    idx = np.random.default_rng(seed).integers(0, runs, (n_boot, runs, tasks))
    reps = s[idx, np.arange(tasks)].reshape(n_boot, -1)  # (n_boot, runs * tasks)
    if aggregate == "iqm":
        stats = trim_mean(reps, 0.25, axis=1)
    else:
        stats = reps.mean(axis=1)
    a = 0.5 * (1.0 - confidence)
    lo, hi = np.quantile(stats, [a, 1.0 - a])
    return float(lo), float(hi)


def summarize(values: ArrayLike) -> dict[str, float | list[float] | int]:
    """Mean, standard deviation (ddof 1; 0 for one value), the bootstrap confidence interval of
    the mean (``ci``, [low, high]), min, max and count of the (n,) ``values``."""
    x = _sample(values, 1)
    return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
            "ci": list(bootstrap_ci(x)), "min": float(x.min()), "max": float(x.max()),
            "n": int(x.size)}
