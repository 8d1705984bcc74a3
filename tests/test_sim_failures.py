"""Stress runs of randomized episodes: zero simulation failures (benchmarks/stress_sim_failures.py,
whose full run is 1000 episodes per fidelity and action stream; docs/environment.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from stress_sim_failures import run  # noqa: E402

from envs.bladecut_v0 import RANDOMIZATION_BOUNDS  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("fidelity", ["fast", "train"])
@pytest.mark.parametrize("stream", ["press", "uniform", "withdraw"])
def test_randomized_episodes_end_without_a_simulation_failure(fidelity, stream):
    """40 episodes per case, mu over its whole allowed range (0 included); every failure is
    printed with its seed, so that it can be replayed with the benchmark script."""
    r = run(fidelity, stream, episodes=40, mu_max=RANDOMIZATION_BOUNDS["mu"][2], seed=10_000)
    print(f"{fidelity} {stream}: {len(r['failures'])} failures in {r['episodes']} episodes, "
          f"{r['steps']} steps")
    assert r["failures"] == []


@pytest.mark.parametrize("seed", [608, 1136])
def test_the_withdraw_streams_contact_failures_are_resolved_by_step_cutting(seed):
    """Two episodes of the withdraw stream at `train` whose contact iteration failed with the
    step cut 6 times (seed 608 at period 141, mu 0.50, the first withdrawal period 4.2 mm
    deep; seed 1136 at period 337, mu 0.21, the edge 2.4 um below the surface over a released
    cut-plane node at the symmetry wall): with ``CONVERGENCE_CUTS`` = 10 both converge (from
    8 cuts on). The episodes are the benchmark's own, so the failure would come back with the
    cut depth."""
    r = run("train", "withdraw", episodes=1, mu_max=RANDOMIZATION_BOUNDS["mu"][2], seed=seed)
    assert r["failures"] == []
    assert r["steps"] > {608: 141, 1136: 337}[seed]  # it went past the period that failed
