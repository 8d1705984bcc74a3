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
@pytest.mark.parametrize("stream", ["press", "uniform"])
def test_randomized_episodes_end_without_a_simulation_failure(fidelity, stream):
    """40 episodes per case, mu over its whole allowed range (0 included); every failure is
    printed with its seed, so that it can be replayed with the benchmark script."""
    r = run(fidelity, stream, episodes=40, mu_max=RANDOMIZATION_BOUNDS["mu"][2], seed=10_000)
    print(f"{fidelity} {stream}: {len(r['failures'])} failures in {r['episodes']} episodes, "
          f"{r['steps']} steps")
    assert r["failures"] == []
