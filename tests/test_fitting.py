"""Tests of analytics.fitting and the ``fit`` command (analytics.fit_cli)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from analytics import fit_cli
from analytics.fitting import PronyFit, fit_prony, read_relaxation_csv
from analytics.materials import CHICKEN_LIGAMENT_N2 as N2

# A relaxation test logged at 10 Hz while the fast (17 s) term decays, then at 1 Hz to 1500 s.
T = np.concatenate((np.arange(0.0, 200.0, 0.1), np.arange(200.0, 1500.5, 1.0)))
TRUE = {"E_inf": N2.E_inf, "E_1": N2.E_i[0], "E_2": N2.E_i[1],
        "tau_1": N2.tau_i[0], "tau_2": N2.tau_i[1]}
E_EXACT = N2.relaxation_modulus(T)
NOISE = 0.01 * E_EXACT * np.random.default_rng(20240601).standard_normal(T.size)
E_NOISY = E_EXACT + NOISE  # 1% multiplicative Gaussian noise


@pytest.fixture(scope="module")
def fits() -> dict[int, PronyFit]:
    return {n: fit_prony(T, E_NOISY, n) for n in (1, 2)}


def test_n2_refit_recovers_every_parameter_within_5_percent(fits: dict[int, PronyFit]) -> None:
    fit = fits[2]
    for name, true in TRUE.items():
        rel = abs(fit.params[name] / true - 1.0)
        # The linearized standard errors on this grid are at most 1.5% (tau_1), so 5% is more
        # than 3 sigma for every parameter.
        assert rel < 0.05, name
        assert fit.stderr[name] / true < 0.016, name
        # The reported errors must be honest: the actual error is within 3.5 of them.
        assert abs(fit.params[name] - true) < 3.5 * fit.stderr[name], name
    assert fit.material.tau_i[0] < fit.material.tau_i[1]
    assert fit.material.nu0 == 0.45 and fit.n_params == 5


def test_n2_beats_n1_and_reaches_the_noise_floor(fits: dict[int, PronyFit]) -> None:
    noise_rms = float(np.sqrt(np.mean(NOISE**2)))
    # A correct N=2 model leaves only the noise: rmse within 1% of its rms (the fit absorbs
    # p/m = 5/3301 of the variance, a 0.08% change in rms, plus sampling scatter).
    assert fits[2].rmse == pytest.approx(noise_rms, rel=0.01)
    # N=1 cannot follow the fast term: measured rmse ratio 2.37; 2 is a clear margin.
    assert fits[1].rmse / fits[2].rmse > 2.0
    assert fits[1].aic - fits[2].aic > 100.0  # an overwhelming AIC preference
    assert fits[2].r_squared > fits[1].r_squared
    # Residuals are model minus data and define the rmse (rounding only).
    np.testing.assert_allclose(fits[2].residuals,
                               fits[2].material.relaxation_modulus(T) - E_NOISY, atol=1e-6)
    assert fits[2].rmse == pytest.approx(np.sqrt(np.mean(fits[2].residuals**2)), rel=1e-12)


def test_noise_free_data_is_fitted_exactly() -> None:
    fit = fit_prony(T, E_EXACT, 2)
    # Exact data: the least-squares optimum is the generating series. Measured agreement is
    # ~1e-16; 1e-9 leaves room for the solver's 1e-12 stopping tolerances on other platforms.
    for name, true in TRUE.items():
        assert fit.params[name] == pytest.approx(true, rel=1e-9), name
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)


def test_fixed_e_inf_is_kept_and_has_zero_stderr() -> None:
    fit = fit_prony(T, E_NOISY, 2, E_inf=N2.E_inf, nu0=0.3)
    assert fit.params["E_inf"] == N2.E_inf and fit.stderr["E_inf"] == 0.0
    assert fit.n_params == 4 and fit.material.nu0 == 0.3
    assert abs(fit.params["tau_2"] / N2.tau_i[1] - 1.0) < 0.05  # as in the free fit


def test_unidentifiable_third_term_gives_infinite_or_large_stderr() -> None:
    # Two-term data fitted with three terms: the extra term is redundant, so its standard
    # errors must exceed the value itself (or be infinite) instead of looking precise.
    fit = fit_prony(T, E_NOISY, 3)
    ratio = max(fit.stderr[f"E_{i}"] / max(fit.params[f"E_{i}"], 1e-300) for i in (1, 2, 3))
    assert ratio > 1.0
    assert fit.rmse <= fit_prony(T, E_NOISY, 2).rmse * (1.0 + 1e-9)  # nested model


@pytest.mark.parametrize(
    "t, E, n, kwargs, param",
    [
        (T[::-1], E_NOISY, 2, {}, "t must be strictly increasing"),
        (T - 1.0, E_NOISY, 2, {}, r"t must .*\[0, inf\)"),
        (T, E_NOISY[:-1], 2, {}, "E must have the same shape"),
        (T, np.where(T == 1.0, np.nan, E_NOISY), 2, {}, "E must be finite"),
        (T, E_NOISY, 0, {}, "n_terms"),
        (T, E_NOISY, 7, {}, "n_terms"),
        (T, E_NOISY, 2.0, {}, "n_terms"),
        (T[:5], E_NOISY[:5], 2, {}, "t must hold more than 5 samples"),
        (T, E_NOISY, 2, {"E_inf": -1.0}, "E_inf"),
        (T, E_NOISY, 2, {"nu0": 0.5}, "nu0"),
        # all negative: was an all-zero fit (R^2 = -2.1 through the CLI)
        (T, -E_NOISY, 2, {}, r"E must be a positive .* 3301 of 3301 samples"),
        (T, np.where(T == T[7], 0.0, E_NOISY), 2, {}, "1 of 3301 samples are <= 0, the first 0 Pa"),
    ],
)
def test_invalid_input_raises(t, E, n, kwargs, param) -> None:
    with pytest.raises(ValueError, match=param):
        fit_prony(t, E, n, **kwargs)


# ------------------------------------------------------------------ CSV and CLI
def test_read_csv_with_header_and_strain(tmp_path: Path) -> None:
    path = tmp_path / "stress.csv"
    path.write_text("# relaxation test\ntime_s,stress_Pa\n0,1000\n\n1.5,800\n")
    t, E = read_relaxation_csv(path, strain=0.05)
    np.testing.assert_array_equal(t, [0.0, 1.5])
    np.testing.assert_allclose(E, [20000.0, 16000.0], rtol=1e-15)  # stress / strain
    path.write_text("0 5\n1 4\n")  # whitespace-separated, no header
    np.testing.assert_array_equal(read_relaxation_csv(path)[1], [5.0, 4.0])


def test_read_csv_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not found"):
        read_relaxation_csv(tmp_path / "missing.csv")
    path = tmp_path / "bad.csv"
    path.write_text("t,E\n0,1\n1,x\n")
    with pytest.raises(ValueError, match="data line 3"):
        read_relaxation_csv(path)
    path.write_text("0,1\n1,2\n")
    with pytest.raises(ValueError, match="strain"):
        read_relaxation_csv(path, strain=0.0)


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    fit_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_cli_end_to_end(tmp_path: Path) -> None:
    strain = 0.05
    csv_path = tmp_path / "test.csv"
    rows = "\n".join(f"{t:.6g},{s:.9g}" for t, s in zip(T[::4], E_NOISY[::4] * strain))
    csv_path.write_text("t,stress\n" + rows + "\n")
    out = tmp_path / "out"
    assert _cli(["fit", str(csv_path), "--terms", "1", "2", "--strain", str(strain),
                 "--out", str(out)]) == 0
    report = json.loads((out / "prony_fit.json").read_text())
    assert [f["n_terms"] for f in report["fits"]] == [1, 2]
    assert report["n_points"] == T[::4].size and report["strain"] == strain
    n2 = report["fits"][1]
    # Same data thinned 4x: the 5% bound still exceeds 3 sigma except for tau_1 (stderr
    # ~3%), so tau_1 gets 10%.
    for name, true in TRUE.items():
        assert abs(n2["params"][name] / true - 1.0) < (0.10 if name == "tau_1" else 0.05), name
        assert n2["stderr"][name] > 0.0
    assert report["fits"][0]["rmse"] / n2["rmse"] > 2.0
    assert 0.99 < n2["r_squared"] < 1.0
    assert len(n2["shear"]["tau_j"]) == 2
    png = (out / "prony_fit.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_cli_refuses_negative_data_and_an_out_that_is_a_file(tmp_path: Path, capsys) -> None:
    csv_path = tmp_path / "neg.csv"
    rows = "\n".join(f"{t:.6g},{-e:.9g}" for t, e in zip(T[::4], E_NOISY[::4]))
    csv_path.write_text("t,E\n" + rows + "\n")
    assert _cli(["fit", str(csv_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "neg.csv: column 2 (modulus) must be a positive" in err
    assert _cli(["fit", str(csv_path), "--strain", "-0.05", "--out", str(tmp_path / "o")]) == 0
    capsys.readouterr()  # negative stress at a negative (compressive) strain: fine
    taken = tmp_path / "taken"
    taken.write_text("not a folder")
    assert _cli(["fit", str(csv_path), "--strain", "-0.05", "--out", str(taken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out ") and "taken is an existing file" in err
    assert taken.read_text() == "not a folder"


def test_cli_missing_file_is_a_clear_error(tmp_path: Path, capsys) -> None:
    assert _cli(["fit", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
