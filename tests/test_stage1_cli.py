"""End-to-end run of ``python -m analytics stage1`` on a small grid (analytics.stage1_cli)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from analytics.__main__ import main
from analytics.materials import DEFAULT_TISSUE

A, B, P0, F, TAU_C = 0.1, 0.001, 1000.0, 0.5, 1000.0
ANGLES = [0.0, 30.0, 85.0]
XZ_DEPTH = 0.005  # 5 b: resolves the surface layer (z ~ b) where the maxima sit


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], str]:
    out = tmp_path_factory.mktemp("stage1")
    argv = ["stage1", "--out", str(out), "--angles", *map(str, ANGLES), "--a", str(A),
            "--b", str(B), "--P0", str(P0), "--f", str(F), "--tau-c", str(TAU_C),
            "--nx", "31", "--nz", "12", "--nt", "21", "--xz-depth", str(XZ_DEPTH)]
    assert main(argv) == 0
    return out, json.loads((out / "summary.json").read_text()), (out / "summary.md").read_text()


def _rows(summary: dict[str, Any], plane: str) -> list[dict[str, Any]]:
    return [r for r in summary["max_tresca"] if r["plane"] == plane]


def test_files_written(run: tuple[Path, dict[str, Any], str]) -> None:
    out, summary, markdown = run
    for name in ("tresca_xz_t1.000s.png", "tresca_yz_t1.000s.png",
                 "stress_components_xz_t1.000s.png", "stress_components_yz_t1.000s.png",
                 "displacement_xz_t1.000s.png", "displacement_yz_t1.000s.png",
                 "surface_profile.png", "dent_history.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert len(summary["max_tresca"]) == 2 * len(ANGLES)  # planes x angles x one time
    assert markdown.count("| O-xz |") == 2 * len(ANGLES)  # max-Tresca and damage tables


def test_summary_numbers_finite_and_on_the_grid(run: tuple[Path, dict[str, Any], str]) -> None:
    _, summary, _ = run
    for r in summary["max_tresca"]:
        assert r["time_s"] == pytest.approx(1.0 / (2 * F), rel=1e-12)  # default: the load peak
        assert r["P_Pa"] == pytest.approx(2 * P0, rel=1e-12)  # P(peak) = 2 P0
        assert math.isfinite(r["max_tresca_Pa"]) and r["max_tresca_Pa"] > 0
        half, depth = (1.5 * A, XZ_DEPTH) if r["plane"] == "xz" else (3 * B, 3 * B)
        assert abs(r["h_m"]) <= half * (1 + 1e-12) and 0 < r["z_m"] <= depth * (1 + 1e-12)


def test_normal_load_matches_long_strip_maximum(run: tuple[Path, dict[str, Any], str]) -> None:
    # At alpha = 0 the blade is a long strip (a/b = 100): the maximum shear below its centre is
    # p/pi at depth b whatever nu (plane strain), reached on the grid point (y, z) = (0, b).
    # The finite length changes it by O(b/a) (0.1 % for nu = 0.45), hence rtol 5e-3.
    _, summary, _ = run
    r0 = next(r for r in _rows(summary, "yz") if r["angle_deg"] == 0.0)
    assert r0["max_tresca_Pa"] == pytest.approx(2 * P0 / np.pi, rel=5e-3)
    assert r0["h_m"] == pytest.approx(0.0, abs=1e-12)
    assert r0["z_m"] == pytest.approx(B, rel=1e-12)


def test_max_dent_of_the_normal_load_is_loves_centre_dent_with_creep(
    run: tuple[Path, dict[str, Any], str],
) -> None:
    # At alpha = 0 the deepest surface point is the centre, where Love's (1929) dent is
    # w = 4 p (1 - nu^2) / (pi E) [a ln((b + d)/a) + b ln((a + d)/b)] = p (J + C) L / (4 pi)
    # with J + C = 2 (1 - nu) / G the creep function of the centre dent. Under a rising load the
    # hereditary integral lies between D(0) P(t) and D(t) P(t) for a nondecreasing creep function
    # D = J + C: between the instantaneous-elastic dent and that times D(1 s) / D(0) (1.009).
    _, summary, markdown = run
    mat = DEFAULT_TISSUE  # the CLI's default material
    d = np.hypot(A, B)
    love = 4 * (1 - mat.nu0**2) / (np.pi * mat.E0) * (A * np.log((B + d) / A) + B * np.log((A + d) / B))
    k = mat.bulk_modulus

    def creep(t: float) -> float:
        return float(mat.shear_creep_compliance(t)) + 1 / k - float(mat.relaxation_modulus(t)) / (9 * k * k)

    growth = creep(1.0) / creep(0.0)
    assert 1.001 < growth < 1.05  # the bound is informative: some creep in 1 s, not much
    for r in summary["max_tresca"]:
        assert math.isfinite(r["max_dent_m"]) and r["max_dent_m"] > 0
        if r["angle_deg"] == 0.0:
            assert r["dent_h_m"] == pytest.approx(0.0, abs=1e-12)
            assert love * r["P_Pa"] < r["max_dent_m"] < love * r["P_Pa"] * growth
    assert "max dent (um)" in markdown


def test_max_tresca_grows_with_slicing_angle(run: tuple[Path, dict[str, Any], str]) -> None:
    # The source reports it, and the corrected closed forms agree once the grid resolves the
    # surface layer: the shear traction P sin(alpha) acts on the surface (sigma_xz = -q under the
    # patch, plus edge concentrations), while the normal part peaks at only P cos(alpha)/pi.
    _, summary, _ = run
    for plane in ("xz", "yz"):
        values = [r["max_tresca_Pa"] for r in _rows(summary, plane)]
        assert np.all(np.diff(values) > 0), (plane, values)
        assert values[-1] > 1.5 * values[0]  # a clear effect, not rounding


def test_damage_initiation(run: tuple[Path, dict[str, Any], str]) -> None:
    _, summary, _ = run
    by_key = {(d["plane"], d["angle_deg"]): d for d in summary["damage_initiation"]}
    assert len(by_key) == 2 * len(ANGLES)
    # alpha = 0: max tau = 2 P0 / pi = 637 Pa < tau_c everywhere, so no damage.
    assert by_key[("yz", 0.0)]["initiation_time_s"] is None
    d = by_key[("yz", 85.0)]
    assert d["initiation_time_s"] is not None and 0.0 < d["initiation_time_s"] < 1.0
    # It starts at the point of the final maximum, and tau there follows the load shape
    # (1 - cos(pi t)) / 2 up to the relaxation of V over 1 s (< 1 %, and only in the S2 part)
    # and the O(dt^2) interpolation between 21 samples: crossing time within 0.5 %.
    peak = next(r for r in _rows(summary, "yz") if r["angle_deg"] == 85.0)
    assert (d["h_m"], d["z_m"]) == (peak["h_m"], peak["z_m"])
    predicted = np.arccos(1 - 2 * TAU_C / peak["max_tresca_Pa"]) / np.pi
    assert d["initiation_time_s"] == pytest.approx(predicted, rel=5e-3)


@pytest.mark.parametrize("bad", [["--nx", "1"], ["--times", "-1"], ["--a", "0"], ["--tau-c", "0"],
                                 ["--angles", "95"]])
def test_bad_input_exit_code(tmp_path: Path, bad: list[str], capsys: pytest.CaptureFixture) -> None:
    assert main(["stage1", "--out", str(tmp_path), *bad]) == 2
    assert "error:" in capsys.readouterr().err
