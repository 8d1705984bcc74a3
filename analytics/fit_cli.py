"""``python -m analytics fit``: fit Prony series of several orders to a relaxation test.

Conventions: SI units (t in s, moduli and stresses in Pa; plots in kPa); tension-positive stress.

Usage::

    python -m analytics fit data.csv --terms 1 2 3 [--strain 0.05] [--e-inf PA] --out DIR

reads ``data.csv`` (see :func:`analytics.fitting.read_relaxation_csv`), fits each order with
:func:`analytics.fitting.fit_prony` and writes

* ``DIR/prony_fit.json``: per order the parameters and standard errors (Pa, s), rmse (Pa), R^2,
  AIC, the bulk modulus and exact shear series (Pa, s) at the given nu0; non-finite numbers
  (a standard error of an unidentifiable parameter) are written as null;
* ``DIR/prony_fit.png``: data with each fitted curve (as the source's Figure 6.4) above a panel
  of residuals.

Exit code 0 on success, 2 for a missing file, bad input (relaxation data must be positive) or
an ``--out`` that is an existing file (message on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from analytics.fitting import MAX_TERMS, PronyFit, fit_prony, read_relaxation_csv

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``fit`` subcommand to ``subparsers``; it sets ``func`` to :func:`run`."""
    parser = subparsers.add_parser(
        "fit", help="fit tensile Prony series to relaxation data",
        description="Fit E(t) = E_inf + sum E_i exp(-t/tau_i) to a relaxation test (CSV).",
    )
    parser.add_argument("csv", type=Path, help="CSV with time (s) and modulus or stress (Pa)")
    parser.add_argument("--terms", type=int, nargs="+", default=[1, 2, 3], metavar="N",
                        help=f"Prony orders to fit, each in 1..{MAX_TERMS} (default 1 2 3)")
    parser.add_argument("--strain", type=float, default=None,
                        help="held strain: the second column is stress (Pa), divided by it")
    parser.add_argument("--e-inf", type=float, default=None, dest="e_inf",
                        help="fix the long-time modulus E_inf (Pa) instead of fitting it")
    parser.add_argument("--nu0", type=float, default=0.45,
                        help="instantaneous Poisson ratio for the shear series (default 0.45)")
    parser.add_argument("--out", type=Path, default=Path("out/fit"),
                        help="output folder (default out/fit)")
    parser.set_defaults(func=run)


def _finite_or_none(value: float) -> float | None:
    """JSON-safe number: None for NaN or infinity."""
    return value if math.isfinite(value) else None


def _fit_record(fit: PronyFit) -> dict[str, Any]:
    """JSON record of one fit."""
    g_inf, g_j, tau_g = fit.material.shear_prony()
    return {
        "n_terms": fit.n_terms,
        "params": fit.params,
        "stderr": {k: _finite_or_none(v) for k, v in fit.stderr.items()},
        "rmse": fit.rmse,
        "r_squared": _finite_or_none(fit.r_squared),
        "aic": _finite_or_none(fit.aic),
        "E0": fit.material.E0,
        "bulk_modulus": fit.material.bulk_modulus,
        "shear": {"G_inf": g_inf, "G_j": g_j.tolist(), "tau_j": tau_g.tolist()},
    }


def _plot(path: Path, t: np.ndarray, E: np.ndarray, fits: list[PronyFit], title: str) -> None:
    """Data and fitted curves (kPa against s) above the residuals (kPa)."""
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 6.0),
                                      gridspec_kw={"height_ratios": [3, 1]})
    top.plot(t, E / 1e3, ".", color="0.6", markersize=2, label="data")
    dense = np.linspace(t[0], t[-1], 1000)
    for fit in fits:
        label = f"N = {fit.n_terms} (rmse {fit.rmse / 1e3:.3g} kPa)"
        (line,) = top.plot(dense, fit.material.relaxation_modulus(dense) / 1e3, label=label)
        bottom.plot(t, fit.residuals / 1e3, ".", markersize=2, color=line.get_color())
    bottom.axhline(0.0, color="k", linewidth=0.8)
    top.set_ylabel("E(t) (kPa)")
    top.set_title(title)
    top.legend()
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel("fit - data (kPa)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Fit every requested order and write the JSON and PNG; returns the exit code."""
    try:
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {args.out} is an existing file, not a folder: choose "
                             f"another output folder")
        t, E = read_relaxation_csv(args.csv, strain=args.strain)
        fits = [fit_prony(t, E, n, nu0=args.nu0, E_inf=args.e_inf) for n in args.terms]
        args.out.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:  # OSError: a missing file, an unwritable --out
        print(f"error: {exc}", file=sys.stderr)
        return 2
    report = {
        "source": str(args.csv),
        "units": {"t": "s", "moduli": "Pa", "tau": "s"},
        "strain": args.strain,
        "nu0": args.nu0,
        "E_inf_fixed": args.e_inf,
        "n_points": int(t.size),
        "fits": [_fit_record(fit) for fit in fits],
    }
    (args.out / "prony_fit.json").write_text(json.dumps(report, indent=2, allow_nan=False))
    _plot(args.out / "prony_fit.png", t, E, fits, f"Prony fits of {args.csv.name}")
    print(f"wrote {args.out / 'prony_fit.json'} and {args.out / 'prony_fit.png'}")
    return 0
