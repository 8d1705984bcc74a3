"""Evaluation of trained policies against the scripted baselines on the held-out test set, at
the training preset and at a second fidelity: ``python -m training.evaluate --run
out/runs/quick`` (or ``--model path/to/model.zip``).

Every controller - the trained policy (PPO or RecurrentPPO, the run's ``algo``) of each seed of
the run and every scripted baseline of ``envs.baselines.BASELINES`` (plunge, force threshold,
two-phase, slope, privileged oracle) - runs one episode on each scenario of the same test set
(:func:`training.scenarios.scenario_set`, "test") at each fidelity preset of the config's
``test.fidelities``: the training preset (``env_kwargs["fidelity"]``) first, then by default
``default``, the same scenarios in the same environment otherwise. The second is the sim-to-sim
check: a policy must not exploit the coarse model it was trained on. Policies act
deterministically (the mean action; a recurrent policy's LSTM state carried through the episode
and reset at its start), with their VecNormalize statistics loaded in evaluation mode (frozen;
rewards not normalized).

Metrics per episode (:class:`training.rollout.EpisodeRecord`): yield (final cut depth / tissue
thickness), bone chip (the episode's failure), bone touch, severity (peak FE bone force, N),
peak edge pressure (Pa), time to finish (episode time, s) and blade work (J). Per controller and
fidelity: mean, spread and a 95 % confidence interval of the mean over the scenarios (bootstrap;
Wilson for the chip and touch rates); with several training seeds the policy is also summarised
by the IQM over seeds x scenarios (the rates by their mean) with stratified-bootstrap intervals
(:mod:`training.stats`). The goal (:data:`GOAL`, :func:`goal_check`) is checked at every
fidelity. The report (:mod:`training.report`): ``report.html`` (self-contained),
``metrics.json``, ``summary.txt`` and ``figures/*.png``.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from analytics.argtypes import integer, progress
from envs.baselines import BASELINES
from training.config import RunConfig, load_config
from training.rollout import (Controller, EpisodeRecord, PolicySpec, controller_for, make_env,
                              run_episode)
from training.scenarios import TEST_SEED, Scenario, scenario_set
from training.train import library_versions
from training.stats import iqm, stratified_bootstrap_ci, summarize, summarize_rate

__all__ = ["METRICS", "RATES", "GOAL", "PRIVILEGED", "run_controllers", "controller_metrics",
           "seed_aggregate", "goal_check", "policy_specs", "evaluate", "main"]

#: per-episode metrics: field of EpisodeRecord -> (name, unit)
METRICS: dict[str, tuple[str, str]] = {
    "cut_yield": ("yield", ""), "bone_chipped": ("chip rate", ""),
    "bone_touched": ("bone-touch rate", ""),
    "peak_bone_force": ("severity (peak bone force)", "N"),
    "edge_pressure_peak": ("peak edge pressure", "Pa"),
    "duration": ("time to finish", "s"), "blade_work": ("blade work", "J")}

#: the metrics that are 0/1 outcomes: their rate gets the Wilson interval, over seeds the mean
RATES = ("bone_chipped", "bone_touched")

#: baselines that read privileged state (the true remaining thickness): not the bar to beat
PRIVILEGED = ("oracle",)

#: the goal of issue 16 for the full budget, on the test set at every evaluated fidelity; and
#: the policy's return CI must lie above that of the best non-privileged baseline
GOAL = {"max_chip_rate": 0.02, "min_yield": 0.95}

_CACHE: dict[Any, Any] = {}  # per worker process: the environment and the controllers


def _controller(config: RunConfig, label: str, spec: PolicySpec | str, env) -> Controller:
    key = (label, str(spec))
    if key not in _CACHE:
        _CACHE[key] = controller_for(spec, env, config.algo, config.residual)
    return _CACHE[key]


def _run_chunk(config: RunConfig, fidelity: str | None, label: str, spec: PolicySpec | str,
               scenarios: list[Scenario]) -> list[EpisodeRecord]:
    # one environment per worker, rebuilt (with its controllers) when the fidelity changes
    if _CACHE.get("env_config") != (config, fidelity):
        _CACHE.clear()
        _CACHE["env"], _CACHE["env_config"] = make_env(config, fidelity=fidelity), (config,
                                                                                     fidelity)
    env = _CACHE["env"]
    ctrl = _controller(config, label, spec, env)
    return [run_episode(env, ctrl, s, label) for s in scenarios]


def _init_worker(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def run_controllers(config: RunConfig, controllers: dict[str, PolicySpec | str],
                    scenarios: list[Scenario], workers: int = 1,
                    fidelity: str | None = None,
                    progress_bar: bool = False) -> dict[str, list[EpisodeRecord]]:
    """One episode per scenario for each controller (label -> a baseline's name or a policy's
    :data:`PolicySpec`), in ``workers`` processes (1: in this process, which then runs torch
    with the config's ``torch_threads``), in the config's environment at the preset
    ``fidelity`` (None: the config's), with a progress bar of the episodes on a terminal if
    ``progress_bar``. Returns label -> the records in scenario order."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    chunk = max(1, math.ceil(len(scenarios) / (2 * workers)))
    tasks = [(label, spec, scenarios[i:i + chunk]) for label, spec in controllers.items()
             for i in range(0, len(scenarios), chunk)]
    bar = progress(total=len(scenarios) * len(controllers), unit="episode",
                   desc=f"test episodes at {fidelity or config.env_kwargs['fidelity']}",
                   enabled=progress_bar)
    with bar:
        if workers == 1:
            _init_worker(config.torch_threads)  # as in the workers (more threads only contend)
            results = []
            for t in tasks:
                results.append(_run_chunk(config, fidelity, *t))
                bar.update(len(results[-1]))
        else:
            ctx = multiprocessing.get_context("forkserver")
            with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                     initargs=(config.torch_threads,)) as pool:
                futures = [pool.submit(_run_chunk, config, fidelity, *t) for t in tasks]
                for f in as_completed(futures):
                    bar.update(len(f.result()))
                results = [f.result() for f in futures]
    out: dict[str, list[EpisodeRecord]] = {label: [] for label in controllers}
    for (label, _, _), recs in zip(tasks, results):
        out[label].extend(recs)
    return out


def controller_metrics(records: list[EpisodeRecord]) -> dict[str, Any]:
    """Every metric of :data:`METRICS` summarised over the episodes (:func:`summarize`; the
    :data:`RATES` by :func:`summarize_rate`, Wilson interval), the severity among the episodes
    that touched the bone (None if none did), the return, the success rate, and the count of
    each way the episodes ended."""
    out: dict[str, Any] = {
        m: (summarize_rate if m in RATES else summarize)([float(getattr(r, m)) for r in records])
        for m in METRICS}
    touched = [r.peak_bone_force for r in records if r.bone_touched]
    out["severity_given_contact"] = summarize(touched) if touched else None
    out["return"] = summarize([r.episode_return for r in records])
    out["success_rate"] = float(np.mean([r.success for r in records]))
    out["ends"] = dict(Counter(r.end for r in records))
    return out


def seed_aggregate(records_by_seed: list[list[EpisodeRecord]]) -> dict[str, Any]:
    """The policy over its training seeds: per metric of :data:`METRICS` and the return
    (``"return"``) the IQM over seeds x scenarios (the :data:`RATES`: the mean) with its
    stratified-bootstrap interval, and the per-seed means. ``records_by_seed``: one list per
    seed, each over the same scenarios."""
    out: dict[str, Any] = {"seeds": len(records_by_seed)}
    fields = {**{m: m for m in METRICS}, "return": "episode_return"}
    for m, f in fields.items():
        s = np.array([[float(getattr(r, f)) for r in recs] for recs in records_by_seed])
        agg = "mean" if m in RATES else "iqm"
        out[m] = {"aggregate": agg, "value": float(s.mean()) if agg == "mean" else iqm(s),
                  "ci": list(stratified_bootstrap_ci(s, agg)),
                  "per_seed": s.mean(axis=1).tolist()}
    return out


def goal_check(policy_yield: float, policy_chip_rate: float,
               policy_return_ci: tuple[float, float] | list[float],
               baselines: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The goal at one fidelity (:data:`GOAL`): chip rate <= 2 %, yield >= 0.95, and a return
    whose 95 % CI lies above that of the best non-privileged baseline (the one of ``baselines``
    outside :data:`PRIVILEGED` with the highest mean return): the policy's lower bound above
    the baseline's upper bound. ``baselines``: name -> :func:`controller_metrics`."""
    scripted = {k: v for k, v in baselines.items() if k not in PRIVILEGED}
    best = max(scripted, key=lambda k: scripted[k]["return"]["mean"])
    b_ret = scripted[best]["return"]
    out = {"policy_yield": policy_yield, "policy_chip_rate": policy_chip_rate,
           "policy_return_ci": list(policy_return_ci),
           "chip_ok": policy_chip_rate <= GOAL["max_chip_rate"],
           "yield_ok": policy_yield >= GOAL["min_yield"], "best_baseline": best,
           "best_baseline_return": b_ret["mean"], "best_baseline_return_ci": list(b_ret["ci"]),
           "best_baseline_yield": scripted[best]["cut_yield"]["mean"],
           "best_baseline_chip_rate": scripted[best]["bone_chipped"]["mean"],
           "beats_best_baseline": policy_return_ci[0] > b_ret["ci"][1]}
    out["met"] = out["chip_ok"] and out["yield_ok"] and out["beats_best_baseline"]
    return out


def policy_specs(run_dir: Path, config: RunConfig, which: str = "best") -> dict[int, PolicySpec]:
    """Seed -> the (model, VecNormalize statistics) of each seed of the run folder: ``which``
    "best" (the validation set's best, falling back to the final model if there is none) or
    "final". FileNotFoundError names a seed folder without a model."""
    if which not in ("best", "final"):
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    specs = {}
    for seed in config.seeds:
        d = run_dir / f"seed_{seed}"
        folder, name = (d / "best", "best_model.zip") if which == "best" else (d, "model.zip")
        if which == "best" and not (folder / name).is_file():
            folder, name = d, "model.zip"
        if not (folder / name).is_file():
            raise FileNotFoundError(f"no trained model for seed {seed} in {d} (train it first: "
                                    f"python -m training.train --config ... --out {run_dir})")
        vn = folder / "vecnormalize.pkl"
        specs[seed] = (folder / name, vn if config.normalize is not None else None)
    return specs


def _label(algo: str, seed: int, n_seeds: int) -> str:
    return algo if n_seeds == 1 else f"{algo} seed {seed}"


def _at_fidelity(config: RunConfig, fidelity: str, labels: dict[str, PolicySpec],
                 scenarios: list[Scenario], workers: int, progress_bar: bool = False
                 ) -> tuple[dict[str, list[EpisodeRecord]], dict[str, Any]]:
    """Every controller on the scenarios at one preset: the records (label -> list) and the
    report's section (metrics per controller, the policy over seeds, the goal, wall time)."""
    t0 = time.perf_counter()
    records = run_controllers(config, {**labels, **{b: b for b in BASELINES}}, scenarios,
                              workers, fidelity, progress_bar)
    wall = time.perf_counter() - t0
    metrics = {label: controller_metrics(recs) for label, recs in records.items()}
    agg = seed_aggregate([records[k] for k in labels]) if len(labels) > 1 else None
    baselines = {b: metrics[b] for b in BASELINES}
    if agg is None:
        p = metrics[next(iter(labels))]
        goal = goal_check(p["cut_yield"]["mean"], p["bone_chipped"]["mean"], p["return"]["ci"],
                          baselines)
    else:
        goal = goal_check(agg["cut_yield"]["value"], agg["bone_chipped"]["value"],
                          agg["return"]["ci"], baselines)
    role = ("training preset" if fidelity == config.env_kwargs["fidelity"]
            else "sim-to-sim check")
    return records, {"fidelity": fidelity, "role": role, "wall_time_s": wall,
                     "controllers": metrics, "policy_over_seeds": agg, "goal": goal}


def evaluate(config: RunConfig, policies: dict[int, PolicySpec], out_dir: str | Path, *,
             n_scenarios: int | None = None, workers: int | None = None,
             run_dir: Path | None = None, progress_bar: bool = False) -> dict[str, Path]:
    """Evaluate the policies (seed -> spec) and every baseline on the test set (size
    ``n_scenarios``, default the config's) at every preset of ``config.test_fidelities`` and
    write the report into ``out_dir`` (learning curves from ``run_dir`` if given; a progress
    bar of the episodes on a terminal if ``progress_bar``). Returns name -> path of the
    report's files."""
    from training import report

    n = config.test_scenarios if n_scenarios is None else n_scenarios
    workers = config.test_workers if workers is None else workers
    scenarios = scenario_set("test", n, config.env_kwargs)
    labels = {_label(config.algo, s, len(policies)): spec for s, spec in policies.items()}
    records, sections = {}, {}
    for fidelity in config.test_fidelities:
        records[fidelity], sections[fidelity] = _at_fidelity(config, fidelity, labels,
                                                             scenarios, workers, progress_bar)
    met = {f: sec["goal"]["met"] for f, sec in sections.items()}
    result = {
        "config": config.to_yaml_dict(), "run": str(run_dir) if run_dir else None,
        "versions": library_versions(), "algo": config.algo,
        "policies": {k: [str(v[0]), str(v[1]) if v[1] else None] for k, v in labels.items()},
        "evaluation": {"test_scenarios": n, "test_seed": TEST_SEED, "deterministic": True,
                       "vecnormalize": "loaded in evaluation mode (frozen statistics)",
                       "training_fidelity": config.env_kwargs["fidelity"],
                       "fidelities": list(config.test_fidelities),
                       "wall_time_s": sum(sec["wall_time_s"] for sec in sections.values()),
                       "workers": workers,
                       "warm_start": None if config.pretrain is None
                       else config.pretrain["baseline"],
                       "residual_on": None if config.residual is None
                       else config.residual["baseline"]},
        "fidelities": sections, "goal": {"met": all(met.values()), "met_at": met,
                                               "limits": dict(GOAL)},
        "scenarios": [{"index": s.index, "seed": s.seed, **s.options} for s in scenarios],
        "episodes": [{**r.summary(), "fidelity": f} for f, by_label in records.items()
                     for recs in by_label.values() for r in recs]}
    # the frame and the traces show the training preset
    train_records = records[config.test_fidelities[0]]
    first = next(iter(labels))
    metrics = sections[config.test_fidelities[0]]["controllers"]
    frame_label = first if metrics[first]["cut_yield"]["mean"] > 0.1 else "oracle"
    frame = report.cut_frame(config, labels.get(frame_label, frame_label), scenarios,
                             train_records[frame_label], frame_label)
    curves = report.learning_curves(run_dir, config) if run_dir else {}
    return report.write_report(Path(out_dir), result, records, curves, frame)


def _find_config(model: Path) -> Path:
    for d in list(model.resolve().parents)[:3]:
        if (d / "config.yaml").is_file():
            return d / "config.yaml"
    raise FileNotFoundError(f"no config.yaml of the run found above {model}; pass --config")


def main(argv: list[str] | None = None) -> int:
    """Command line (``python -m training.evaluate --help``)."""
    ap = argparse.ArgumentParser(prog="python -m training.evaluate", description="Evaluate trained policies and the scripted "
                                             "baselines on the BladeCut-v0 test set, at the "
                                             "training preset and at the config's other "
                                             "test.fidelities")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", help="run folder of python -m training.train")
    src.add_argument("--model", help="a saved model (.zip) of the config's algo")
    ap.add_argument("--vecnormalize", help="with --model: its VecNormalize statistics (.pkl; "
                                           "default: vecnormalize.pkl beside the model)")
    ap.add_argument("--config", help="with --model: the training config (default: the run "
                                     "folder's config.yaml above the model)")
    ap.add_argument("--which", choices=("best", "final"), default="best",
                    help="with --run: the validation set's best model (default) or the final")
    ap.add_argument("--scenarios", type=integer(1),
                    help="test scenarios, >= 1 (default: the config's test.scenarios)")
    ap.add_argument("--workers", type=integer(1),
                    help="processes, >= 1 (default: the config's test.workers)")
    ap.add_argument("--out", help="report folder (default: <run>/report, <model dir>/report)")
    ap.add_argument("--no-progress-bar", action="store_true",
                    help="no progress bar of the episodes (none either when stderr is not a "
                         "terminal)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        if a.run:
            run_dir = Path(a.run)
            config = load_config(run_dir / "config.yaml")
            policies = policy_specs(run_dir, config, a.which)
            out = Path(a.out) if a.out else run_dir / "report"
        else:
            model, run_dir = Path(a.model), None
            if not model.is_file():
                raise FileNotFoundError(f"model file not found: {model}")
            config = load_config(Path(a.config) if a.config else _find_config(model))
            vn = Path(a.vecnormalize) if a.vecnormalize else model.with_name("vecnormalize.pkl")
            if not vn.is_file() and (a.vecnormalize or config.normalize is not None):
                raise FileNotFoundError(f"VecNormalize statistics not found: {vn} (the "
                                        f"config trains with VecNormalize; pass --vecnormalize)")
            if config.normalize is None:
                vn = None
            policies = {config.seeds[0]: (model, vn)}
            out = Path(a.out) if a.out else model.parent / "report"
        paths = evaluate(config, policies, out, n_scenarios=a.scenarios, workers=a.workers,
                         run_dir=run_dir, progress_bar=not a.no_progress_bar)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print((out / "summary.txt").read_text())
    print(f"evaluation done in {time.perf_counter() - t0:.0f} s")
    print(f"report: {paths['html']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
