"""Stage I as a check of the Stage II FE model (issue 18, point 3): a uniform pressure strip on a
thick layer against the half-space field of a long rectangle (benchmarks/study_stage1_fe.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import study_stage1_fe as study  # noqa: E402


@pytest.fixture(scope="module")
def coarse() -> dict:
    # h = b/5, the study's coarsest mesh. The relaxed state in steps of 100 s: the FE recursion
    # under a held load converges to the relaxed elastic solution for any dt (the history
    # variables decay by exp(-dt/tau) a step), so the coarse path changes only how it gets there.
    return study.compare(5.0, dt=100.0)


@pytest.mark.parametrize("response", ("instantaneous", "relaxed"))
def test_fe_strip_matches_stage1(coarse: dict, response: str) -> None:
    r = coarse[response]
    # Measured at b/5 (docs/stage1.md): sigma_zz within 0.0018 p on the axis at z = 1, 2, 4 b
    # (second order in h: 0.0004 p at b/10); sigma_yy within 0.0061 p, which does not converge
    # with h (0.0048 p at b/20): the layer's rigid base and sides, of order F / (pi H) =
    # 2 b p / (pi 80 b) = 0.008 p; the relative dent u_z(0) - u_z(3.9 b) within 4e-4 (9e-4 at
    # b/10 and b/20, the layer's share).
    assert np.max(np.abs(r["szz"])) < 0.004
    assert np.max(np.abs(r["syy"])) < 0.01
    assert abs(r["dent"][0]) < 3e-3


def test_fe_creep_of_the_dent_matches_stage1(coarse: dict) -> None:
    # The creep ratio relaxed / instantaneous dent, Stage I's 2.6193 / 1.7295 = 1.515, is
    # reproduced much better than either dent (the mesh error is the same in both): measured
    # 3e-5 at b/5, asserted 2e-4.
    inst, rel = coarse["instantaneous"], coarse["relaxed"]
    ratio_fe = (rel["ref_dent"][0] * (1 + rel["dent"][0])) / (inst["ref_dent"][0] * (1 + inst["dent"][0]))
    ratio_stage1 = rel["ref_dent"][0] / inst["ref_dent"][0]
    assert 1.4 < ratio_stage1 < 1.6
    assert ratio_fe == pytest.approx(ratio_stage1, rel=2e-4)
