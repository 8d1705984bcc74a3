"""Training and evaluation (training/): configuration checks, scenario sets, statistics, the
baselines on a few test scenarios, and tiny end-to-end runs (a few hundred PPO or RecurrentPPO
steps, then the evaluation report on a handful of episodes at two fidelities), resume, and the
errors for bad input.

The default run takes about a minute serial; the longer baseline evaluation is marked ``slow``.
"""

from __future__ import annotations

import json
import pickle
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from training.config import (PPO_DEFAULTS, RECURRENT_PPO_DEFAULTS, load_config, parse_config,
                             save_config)
from training.evaluate import (GOAL, controller_metrics, goal_check, main as evaluate_main,
                               run_controllers)
from training.rollout import algo_class, load_policy, make_env
from training.scenarios import (TEST_SEED, VALIDATION_SEED, ScenarioCycle, parameter_ranges,
                                scenario_set)
from training.stats import (bootstrap_ci, iqm, stratified_bootstrap_ci, summarize,
                            summarize_rate, wilson_ci)
from training import train as train_module
from training.history import RUN_STEPS, best_history_paths, cut_back, monitor_episodes
from training.report import learning_curves
from training.train import main as train_main, resume_point, saved_steps, train

CONFIGS = Path(__file__).resolve().parents[1] / "training" / "configs"

#: a configuration small enough for a test: 256 steps, 2 validation and 3 test scenarios
TINY = {"BladeCut-v0": {
    "env_kwargs": {"fidelity": "fast"}, "max_episode_steps": 60, "n_envs": 1,
    "vec_env": "dummy", "policy_kwargs": {"net_arch": [16, 16]}, "n_timesteps": 256,
    "n_steps": 64, "batch_size": 32, "n_epochs": 2, "validation": {"freq": 128, "scenarios": 2},
    "checkpoint_freq": 128, "test": {"scenarios": 3, "workers": 1}}}


def _tiny(**changes) -> dict:
    body = {**TINY["BladeCut-v0"], **changes}
    return {"BladeCut-v0": body}


#: the recurrent twin of TINY: a 16-unit LSTM
TINY_RECURRENT = _tiny(algo="recurrent_ppo",
                       policy_kwargs={"net_arch": [16, 16], "lstm_hidden_size": 16})


# ---------------------------------------------------------------------------- configuration
#: every shipped config (a new one is checked without being listed)
SHIPPED = sorted(p.stem for p in CONFIGS.glob("*.yaml"))


def test_the_shipped_configs_are_found():
    assert {"quick", "full", "full_residual", "full_residual_factor"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configs_load_and_round_trip(name, tmp_path):
    c = load_config(CONFIGS / f"{name}.yaml")
    assert c.env_kwargs["fidelity"] in ("fast", "train", "default", "accurate")
    assert c.test_scenarios >= 100
    save_config(c, tmp_path / "config.yaml")
    again = load_config(tmp_path / "config.yaml")
    assert again.to_yaml_dict() == c.to_yaml_dict()


def test_full_config_has_three_seeds():
    assert len(load_config(CONFIGS / "full.yaml").seeds) >= 3


def test_shipped_configs_evaluate_at_their_preset_and_default():
    for name in SHIPPED:
        c = load_config(CONFIGS / f"{name}.yaml")
        assert c.test_fidelities == (c.env_kwargs["fidelity"], "default"), name
    assert load_config(CONFIGS / "quick.yaml").algo == "ppo"  # make run stays PPO
    assert load_config(CONFIGS / "quick_recurrent.yaml").algo == "recurrent_ppo"


def test_algo_defaults_are_the_libraries():
    """The hyperparameter defaults the resolved config writes out are those of the classes."""
    import inspect

    for defaults, algo in ((PPO_DEFAULTS, "ppo"), (RECURRENT_PPO_DEFAULTS, "recurrent_ppo")):
        params = inspect.signature(algo_class(algo).__init__).parameters
        assert {k: params[k].default for k in defaults} == defaults, algo


def test_recurrent_config_resolves():
    c = parse_config(TINY_RECURRENT)
    assert c.algo == "recurrent_ppo" and c.policy == "MlpLstmPolicy"
    assert c.policy_kwargs["lstm_hidden_size"] == 16
    assert c.test_fidelities == ("fast", "default")
    assert parse_config(c.to_yaml_dict()).to_yaml_dict() == c.to_yaml_dict()
    # an unset hyperparameter takes RecurrentPPO's default, not PPO's
    body = {k: v for k, v in TINY_RECURRENT["BladeCut-v0"].items()
            if k not in ("n_steps", "batch_size")}
    assert parse_config({"BladeCut-v0": body}).ppo["n_steps"] == 128


@pytest.mark.parametrize("data, message", [
    ({"BladeCut-v0": {**TINY["BladeCut-v0"], "learnin_rate": 1e-3}}, "learnin_rate"),
    (_tiny(env_kwargs={"fidelty": "fast"}), "fidelty"),
    (_tiny(env_kwargs={"fidelity": "fast", "render_mode": "human"}), "render_mode"),
    (_tiny(env_kwargs={"thickness_range": [8e-3, 3e-3]}), "thickness_range"),
    (_tiny(normalize={"norm_obs": True, "clip": 5}), "clip"),
    (_tiny(policy_kwargs={"net_arch": [16], "activation": "tanh"}), "activation"),
    (_tiny(policy_kwargs={"activation_fn": "sigmoid"}), "activation_fn"),
    (_tiny(policy_kwargs={"net_arch": {"pi": [8]}}), "vf"),
    (_tiny(validation={"freq": 100, "episodes": 3}), "episodes"),
    (_tiny(n_envs=0), "n_envs"),
    (_tiny(gamma=1.5), "gamma"),
    (_tiny(learning_rate="fast"), "learning_rate"),
    (_tiny(learning_rate="lin_x"), "learning_rate"),
    (_tiny(batch_size=48), "batch_size"),
    (_tiny(vec_env="async"), "vec_env"),
    (_tiny(seeds=[0, 0]), "seeds"),
    (_tiny(policy="CnnPolicy"), "policy"),
    (_tiny(algo="sac"), "algo"),
    (_tiny(policy="MlpLstmPolicy"), "MlpPolicy"),
    (_tiny(algo="recurrent_ppo", policy="MlpPolicy"), "MlpLstmPolicy"),
    (_tiny(policy_kwargs={"lstm_hidden_size": 16}), "lstm_hidden_size"),
    (_tiny(algo="recurrent_ppo", policy_kwargs={"lstm_hidden_size": 0}), "lstm_hidden_size"),
    (_tiny(algo="recurrent_ppo", policy_kwargs={"shared_lstm": True}), "enable_critic_lstm"),
    (_tiny(test={"scenarios": 3, "fidelities": ["default"]}), r"fidelities\[0\]"),
    (_tiny(test={"scenarios": 3, "fidelities": ["fast", "exact"]}), r"fidelities\[1\]"),
    (_tiny(test={"scenarios": 3, "fidelities": ["fast", "fast"]}), "distinct"),
    ({"BladeCut-v0": {k: v for k, v in TINY["BladeCut-v0"].items() if k != "n_timesteps"}},
     "n_timesteps"),
    ({"HalfCheetah-v5": TINY["BladeCut-v0"]}, "BladeCut-v0"),
    ([1, 2], "mapping"),
    (_tiny(pretrain={"baseline": "oracle"}), r"pretrain\.baseline"),  # privileged
    (_tiny(pretrain={"baseline": "slope", "stepz": 10}), "stepz"),
    (_tiny(pretrain={"rounds": 0}), r"pretrain\.rounds"),
    (_tiny(pretrain={"learning_rate": 0.0}), r"pretrain\.learning_rate"),
    (_tiny(algo="recurrent_ppo", policy_kwargs={"net_arch": [16, 16], "lstm_hidden_size": 16},
           pretrain={"baseline": "slope"}), "pretrain"),
])
def test_bad_configs_name_the_problem(data, message):
    with pytest.raises(ValueError, match=message):
        parse_config(data, "tiny")


def test_pretrain_section_resolves_and_round_trips():
    """Absent or false: no warm start; given, every key filled in, and the resolved file
    form parses to the same configuration."""
    assert parse_config(TINY).pretrain is None
    assert parse_config(_tiny(pretrain=False)).pretrain is None
    c = parse_config(_tiny(pretrain={"baseline": "two_phase", "steps": 500}))
    assert c.pretrain == {"baseline": "two_phase", "steps": 500, "rounds": 3, "epochs": 30,
                          "batch_size": 256, "learning_rate": 1e-3}
    assert parse_config(c.to_yaml_dict()) == c


def test_warm_start_clones_the_baseline_into_the_policy():
    """The warm start's fit: the policy's deterministic action on the labelled states is much
    closer to the slope baseline's than the fresh policy's (RMS error below half of it), the
    VecNormalize statistics counted the demonstrations, the value fit explains more than
    nothing (relative RMS error < 1), and each DAgger round labelled more states. On `fast`,
    a few episodes: the fit's quality on the real task is measured in docs/training.md."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from training.pretrain import collect, warm_start
    from training.rollout import make_env

    config = parse_config(_tiny(max_episode_steps=150, pretrain={
        "baseline": "slope", "steps": 400, "rounds": 2, "epochs": 30, "batch_size": 64}))
    venv = VecNormalize(DummyVecEnv([lambda: make_env(config)]), gamma=config.ppo["gamma"])
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=64, batch_size=32,
                policy_kwargs={"net_arch": [32, 32]})
    demo = collect(config, "slope", 400, 0)
    count0 = venv.obs_rms.count

    def rms(m):
        acts = m.predict(venv.normalize_obs(demo.obs), deterministic=True)[0]
        return float(np.sqrt(np.mean((np.clip(acts, -1, 1) - demo.actions) ** 2)))

    before = rms(model)
    fit = warm_start(model, venv, config, 0)
    assert venv.obs_rms.count == pytest.approx(count0 + demo.obs.shape[0])
    assert rms(model) < 0.5 * before, (rms(model), before)
    assert fit["action_rms"] < 0.5 * before and fit["value_rms_rel"] < 1.0
    assert fit["labelled_states"] > demo.obs.shape[0]  # the DAgger round's states joined


def test_training_with_a_warm_start_records_it(tmp_path):
    """A run with a ``pretrain`` section writes the warm start's fit and the warm-started
    policy's validation return (over the validation set, before PPO's first step) into
    ``pretrain.json``, and trains on."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(max_episode_steps=150, pretrain={
        "baseline": "slope", "steps": 300, "rounds": 1, "epochs": 5})))
    assert train_main(["--config", str(cfg), "--out", str(tmp_path / "run"),
                       "--no-progress-bar"]) == 0
    rec = json.loads((tmp_path / "run" / "seed_0" / "pretrain.json").read_text())
    assert rec["baseline"] == "slope" and rec["labelled_states"] > 0
    assert np.isfinite(rec["validation_return"])
    assert (tmp_path / "run" / "seed_0" / "model.zip").is_file()
    # the normalization stays the warm start's: counted the demonstrations (one round: all
    # the labelled states) and nothing of PPO's 256 steps
    with open(tmp_path / "run" / "seed_0" / "vecnormalize.pkl", "rb") as f:
        vn = pickle.load(f)
    assert vn.obs_rms.count == pytest.approx(1e-4 + rec["labelled_states"])
    # the report says where the policy started from
    assert evaluate_main(["--run", str(tmp_path / "run"), "--scenarios", "2"]) == 0
    text = (tmp_path / "run" / "report" / "summary.txt").read_text()
    assert "warm-started from the slope baseline" in text


def test_config_reads_yaml_numbers_written_as_text():
    c = parse_config(_tiny(n_timesteps="1e3", learning_rate="3e-4", clip_range="lin_0.2"))
    assert c.n_timesteps == 1000 and c.ppo["learning_rate"] == 3e-4
    assert c.sb3_ppo_kwargs()["clip_range"](0.5) == pytest.approx(0.1)


def test_config_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.yaml"):
        load_config(tmp_path / "nothere.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("BladeCut-v0: {n_envs: [1,\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_config(bad)


# ---------------------------------------------------------------------------- scenarios, stats
def test_scenario_sets_are_fixed_cover_the_range_and_are_disjoint():
    kw = {"thickness_range": [3e-3, 8e-3]}
    test = scenario_set("test", 100, kw)
    val = scenario_set("validation", 20, kw)
    assert [s.options for s in test] == [s.options for s in scenario_set("test", 100, kw)]
    th = np.array([s.thickness for s in test])
    assert th[0] == 3e-3 and th[-1] == 8e-3 and np.all(np.diff(th) > 0)
    ranges = parameter_ranges(kw)
    for name, (lo, hi) in ranges.items():
        v = np.array([s.options[name] for s in test])
        assert lo <= v.min() and v.max() <= hi
        assert v.max() - v.min() > 0.9 * (hi - lo)  # stratified: spans the range
    assert {s.seed for s in test}.isdisjoint({s.seed for s in val})
    assert test[0].seed == TEST_SEED and val[0].seed == VALIDATION_SEED
    assert not {s.thickness for s in val} & set(th)
    with pytest.raises(ValueError, match="kind"):
        scenario_set("train", 3, kw)
    with pytest.raises(ValueError, match="n "):
        scenario_set("test", 0, kw)


def test_scenario_cycle_runs_the_set_in_order_and_restarts():
    config = parse_config(TINY)
    scen = scenario_set("validation", 2, config.env_kwargs)
    env = ScenarioCycle(make_env(config), scen)
    got = [env.reset(seed=123)[1]["tissue_thickness"] for _ in range(3)]
    assert got == [scen[0].thickness, scen[1].thickness, scen[0].thickness]
    env.restart()
    assert env.reset()[1]["tissue_thickness"] == scen[0].thickness
    env.close()


def test_statistics():
    x = np.arange(1.0, 9.0)  # IQM of 1..8: mean of 3..6
    assert iqm(x) == pytest.approx(4.5)
    lo, hi = bootstrap_ci(x)
    assert lo < x.mean() < hi
    assert bootstrap_ci(np.full(10, 2.0)) == (2.0, 2.0)
    s = summarize([1.0, 3.0])
    assert s["mean"] == 2.0 and s["std"] == pytest.approx(math.sqrt(2)) and s["n"] == 2
    scores = np.array([[0.0, 1.0, 1.0, 1.0], [1.0, 1.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]])
    lo, hi = stratified_bootstrap_ci(scores, "mean")
    assert lo <= scores.mean() <= hi
    assert stratified_bootstrap_ci(np.ones((3, 5))) == (1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        summarize([1.0, np.nan])
    with pytest.raises(ValueError, match="aggregate"):
        stratified_bootstrap_ci(scores, "median")


def test_report_numbers_keep_small_values_visible():
    from training.report import _number

    assert [_number(x, 2) for x in (0.004, -0.003, 0.0, 0.006, 1.234)] == [
        "0.004", "-0.003", "0.00", "0.01", "1.23"]
    assert _number(4.2e-5, 3) == "4.2e-05" and _number(0.5, 0) == "0"


def test_bootstrap_agrees_with_scipy():
    """The percentile bootstrap of the mean against scipy.stats.bootstrap (method
    "percentile"), an independent implementation with its own resampling stream: the bounds
    agree within Monte Carlo error. For the mean of 50 standard normal values (standard error
    0.14) a 2.5 % quantile of 2000 resamples has a standard deviation of about 0.008; two
    independent estimates differ by 0.012 (one sd), so 0.05 is 4 sd."""
    from scipy.stats import bootstrap

    x = np.random.default_rng(7).standard_normal(50)
    ref = bootstrap((x,), np.mean, n_resamples=2000, method="percentile",
                    rng=np.random.default_rng(1)).confidence_interval
    lo, hi = bootstrap_ci(x)
    assert lo == pytest.approx(ref.low, abs=0.05) and hi == pytest.approx(ref.high, abs=0.05)
    # and both near the normal-theory interval mean -+ 1.96 s / sqrt(n) (0.28 wide each side)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert (lo, hi) == pytest.approx((x.mean() - half, x.mean() + half), abs=0.05)


def test_wilson_interval():
    """The Wilson bounds are the two rates p with |k/n - p| = z sqrt(p (1 - p) / n)."""
    z = 1.959963984540054  # the 97.5 % normal quantile
    for k, n in ((5, 100), (1, 2), (37, 40)):
        lo, hi = wilson_ci(k, n)
        assert lo < k / n < hi
        for p in (lo, hi):
            assert (k / n - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, rel=1e-12)
    # no event: [0, z^2 / (n + z^2)], 3.7 % for 100 episodes; all events: the mirror image
    assert wilson_ci(0, 100) == (0.0, pytest.approx(z * z / (100 + z * z), rel=1e-12))
    assert wilson_ci(100, 100) == (pytest.approx(100 / (100 + z * z), rel=1e-12), 1.0)
    s = summarize_rate([0, 1, 0, 0])
    assert s["mean"] == 0.25 and s["n"] == 4 and s["ci"] == list(wilson_ci(1, 4))
    for bad, message in (((3, 2), "successes"), ((0, 0), "n must")):
        with pytest.raises(ValueError, match=message):
            wilson_ci(*bad)
    with pytest.raises(ValueError, match="0 or 1"):
        summarize_rate([0.5])


def _summary(mean: float, lo: float, hi: float) -> dict:
    return {"mean": mean, "ci": [lo, hi]}


def test_goal_check_needs_the_return_ci_above_the_best_scripted_baseline():
    baselines = {  # oracle: privileged, never the bar; slope: the best by mean return
        "oracle": {"return": _summary(9.0, 8.0, 10.0), "cut_yield": _summary(1.0, 1, 1),
                   "bone_chipped": _summary(0.0, 0, 0)},
        "slope": {"return": _summary(3.5, 3.0, 4.0), "cut_yield": _summary(0.7, 0.6, 0.8),
                  "bone_chipped": _summary(0.01, 0, 0.05)},
        "plunge": {"return": _summary(-2.0, -3.0, -1.0), "cut_yield": _summary(0.8, 0.7, 0.9),
                   "bone_chipped": _summary(0.3, 0.2, 0.4)}}
    g = goal_check(0.96, 0.02, (4.1, 5.0), baselines)
    assert g["best_baseline"] == "slope" and g["met"]
    assert g["best_baseline_return_ci"] == [3.0, 4.0]
    # CIs that overlap do not count, nor does a chip rate or yield just past the goal
    assert not goal_check(0.96, 0.02, (3.9, 5.0), baselines)["beats_best_baseline"]
    assert not goal_check(0.96, GOAL["max_chip_rate"] + 1e-9, (4.1, 5.0), baselines)["met"]
    assert not goal_check(GOAL["min_yield"] - 1e-9, 0.0, (4.1, 5.0), baselines)["met"]


# ---------------------------------------------------------------------------- baselines
def test_baselines_on_a_thin_and_a_thick_scenario():
    config = parse_config(TINY).with_changes(max_episode_steps=300)
    scen = scenario_set("test", 2, config.env_kwargs)  # 3 mm and 8 mm
    rec = run_controllers(config, {"oracle": "oracle", "plunge": "plunge"}, scen)
    oracle, plunge = rec["oracle"], rec["plunge"]
    assert [r.scenario for r in oracle] == [0, 1]
    assert all(not r.bone_touched and r.cut_yield > 0.95 and r.end == "withdrawn" for r in oracle)
    # the 5 mm nominal plunge hits the 3 mm tissue's bone at full speed, which chips it (the
    # episode's end), and leaves the 8 mm one uncut
    assert plunge[0].bone_touched and plunge[0].peak_bone_force > 0
    assert plunge[0].bone_chipped and plunge[0].end == "bone_chip_end"
    assert plunge[0].edge_pressure_peak > plunge[0].chip_pressure
    assert not plunge[1].bone_touched and plunge[1].cut_yield < 0.7
    # the chip threshold is the episode's bone strength, in the environment's 100-200 MPa
    assert all(100e6 <= r.chip_pressure <= 200e6 for r in oracle + plunge)
    assert all(not r.bone_chipped and r.edge_pressure_peak == 0.0 for r in oracle)
    for r in oracle + plunge:
        assert r.blade_work > 0 and r.duration == pytest.approx(r.steps * 0.01)
        assert r.depth.shape == r.force_z.shape == r.bone_force.shape == (r.steps + 1,)
    m = controller_metrics(oracle)
    assert m["bone_touched"]["mean"] == 0.0 and m["severity_given_contact"] is None
    assert m["bone_chipped"]["ci"] == list(wilson_ci(0, 2))  # rates: the Wilson interval


@pytest.mark.slow
def test_baselines_on_the_test_set():
    config = load_config(CONFIGS / "quick.yaml")
    scen = scenario_set("test", 20, config.env_kwargs)
    rec = run_controllers(config, {"oracle": "oracle", "threshold": "threshold"}, scen, 2)
    oracle, threshold = controller_metrics(rec["oracle"]), controller_metrics(rec["threshold"])
    assert oracle["bone_chipped"]["mean"] == 0.0 and oracle["cut_yield"]["mean"] > 0.95
    assert threshold["cut_yield"]["mean"] > 0.95  # it finds the bone by touching it


# ---------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny trained run folder and its evaluation report (module-wide: it takes ~20 s)."""
    base = tmp_path_factory.mktemp("tiny")
    cfg = base / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    run = base / "run"
    assert train_main(["--config", str(cfg), "--out", str(run), "--no-progress-bar"]) == 0
    assert evaluate_main(["--run", str(run), "--out", str(run / "report")]) == 0
    return run


def test_tiny_run_writes_the_run_folder(tiny_run):
    seed = tiny_run / "seed_0"
    for f in ("model.zip", "vecnormalize.pkl", "best/best_model.zip", "best/vecnormalize.pkl",
              "eval/evaluations.npz", "checkpoints/ppo_256_steps.zip",
              "checkpoints/ppo_vecnormalize_256_steps.pkl", "monitor/0.monitor.csv"):
        assert (seed / f).is_file(), f
    assert any((seed / "tb").rglob("events.out.tfevents*"))
    saved = load_config(tiny_run / "config.yaml")
    assert saved.n_timesteps == 256 and saved.env_kwargs["force_history"] == 4
    versions = json.loads((tiny_run / "versions.json").read_text())
    assert {"python", "torch", "stable-baselines3", "gymnasium", "mujoco"} <= set(versions)
    with np.load(seed / "eval" / "evaluations.npz") as e:
        assert e["results"].shape == (2, 2)  # 2 evaluations x 2 validation scenarios


def test_tiny_run_report(tiny_run):
    rep = tiny_run / "report"
    for f in ("report.html", "metrics.json", "summary.txt", "figures/tradeoff.png",
              "figures/returns.png", "figures/learning_curve.png", "figures/thickness.png",
              "figures/traces.png", "figures/frame.png"):
        assert (rep / f).is_file() and (rep / f).stat().st_size > 0, f
    data = json.loads((rep / "metrics.json").read_text())
    ev = data["evaluation"]
    assert ev["deterministic"] and ev["test_scenarios"] == 3
    assert ev["training_fidelity"] == "fast" and ev["fidelities"] == ["fast", "default"]
    assert list(data["fidelities"]) == ["fast", "default"]
    assert data["fidelities"]["fast"]["role"] == "training preset"
    assert data["fidelities"]["default"]["role"] == "sim-to-sim check"
    for fid, sec in data["fidelities"].items():
        assert set(sec["controllers"]) == {"ppo", "plunge", "threshold", "two_phase", "slope",
                                           "oracle"}
        assert sec["goal"]["best_baseline"] != "oracle"
        assert data["goal"]["met_at"][fid] == sec["goal"]["met"]
        for m in sec["controllers"].values():
            for key, (lo, hi) in {"cut_yield": (0, 1), "bone_chipped": (0, 1),
                                  "bone_touched": (0, 1), "peak_bone_force": (0, 1e4),
                                  "edge_pressure_peak": (0, 1e10), "duration": (0.01, 0.6),
                                  "blade_work": (-1, 10)}.items():
                s = m[key]
                assert s["n"] == 3
                for v in (s["mean"], s["std"], *s["ci"]):
                    assert math.isfinite(v)
                # a bootstrap mean of equal values equals them only to rounding: 1e-12 relative
                eps = 1e-12 * max(abs(s["min"]), abs(s["max"]), 1e-300)
                assert lo <= s["min"] <= s["max"] <= hi
                assert s["ci"][0] <= s["mean"] + eps and s["mean"] - eps <= s["ci"][1]
                if key not in ("bone_chipped", "bone_touched"):  # Wilson reaches beyond
                    assert s["min"] - eps <= s["ci"][0] and s["ci"][1] <= s["max"] + eps
    # 6 controllers x 3 scenarios at each fidelity, each episode labelled with its fidelity
    eps_by = {f: [e for e in data["episodes"] if e["fidelity"] == f] for f in ev["fidelities"]}
    assert len(data["episodes"]) == 36 and all(len(v) == 18 for v in eps_by.values())
    # the check ran another model: the same scenarios, other blade work (other meshes)
    work = {f: [e["blade_work"] for e in v if e["controller"] == "plunge"]
            for f, v in eps_by.items()}
    assert [e["scenario"] for e in eps_by["fast"]] == [e["scenario"] for e in eps_by["default"]]
    assert not np.allclose(work["fast"], work["default"], rtol=1e-3)
    html = (rep / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6
    # the page opens with the chart, before any text of the results; the results are prose,
    # the only monospace blocks the configuration and versions, folded
    assert html.index("alt='tradeoff'") < html.index("alt='returns'") < html.index("Results")
    assert html.count("<details>") == 2 and html.count("<pre>") == 2
    assert "<pre>" not in re.sub(r"<details>.*?</details>", "", html, flags=re.S)
    assert "<h3>fidelity fast (training preset)</h3>" in html
    text = (rep / "summary.txt").read_text()
    assert "== fidelity fast (training preset) ==" in text
    assert "== fidelity default (sim-to-sim check) ==" in text
    assert "Goal at fast:" in text and "Goal at default:" in text and "Where ppo fails" in text


def test_resume_continues_from_the_final_model(tiny_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("report"))
    config = load_config(run / "config.yaml")
    with pytest.raises(ValueError, match="already holds a run"):
        train(config, run, progress_bar=False)
    with pytest.raises(ValueError, match="n_envs"):
        train(config.with_changes(n_envs=2), run, resume=True, progress_bar=False)
    assert resume_point(run / "seed_0")[0] == run / "seed_0" / "model.zip"
    assert resume_point(run / "seed_0")[2] == 256
    (model,) = train(config.with_changes(n_timesteps=320), run, resume=True,
                     progress_bar=False)
    from stable_baselines3 import PPO

    assert PPO.load(model, device="cpu").num_timesteps == 320  # one more rollout of 64
    assert load_config(run / "config.yaml").n_timesteps == 320


# ---------------------------------------------------------------------------- interrupt, resume
class _SignalAt(gym.Wrapper):
    """A training env that sends ``signum`` to its own process at its ``at``-th step: the
    real handler then stops the run (a DummyVecEnv steps in the main thread)."""

    def __init__(self, env, at: int, signum: int):
        super().__init__(env)
        self.at, self.signum, self.steps = at, signum, 0

    def step(self, action):
        out = self.env.step(action)
        self.steps += 1
        if self.steps == self.at:
            signal.raise_signal(self.signum)
        return out


def _history(seed_dir: Path) -> dict:
    """The records of a seed folder: evaluations (timesteps, mean returns) and the Monitor
    episodes (return, length, run_steps) of each environment."""
    with np.load(seed_dir / "eval" / "evaluations.npz") as e:
        ev = (e["timesteps"].tolist(), e["results"].mean(axis=1).tolist())
    mon = {m.name: monitor_episodes(m, 1)[1][["r", "l", RUN_STEPS]].to_numpy()
           for m in sorted((seed_dir / "monitor").glob("*.monitor.csv"))}
    return {"evaluations": ev, "monitor": mon}


def _check_one_history(seed_dir: Path, reference: Path, upto: int, final: int) -> None:
    """``seed_dir`` (interrupted at ``upto``, then resumed) against the uninterrupted run
    ``reference`` of the same seed and config: the same final step count and validation
    schedule, a best model that is the best of the record, the Monitor episodes in step order
    and, up to ``upto`` (before the interrupt, deterministic), equal to the reference's."""
    got, ref = _history(seed_dir), _history(reference)
    assert saved_steps(seed_dir / "model.zip") == saved_steps(reference / "model.zip") == final
    assert got["evaluations"][0] == ref["evaluations"][0]  # no repeated or shifted timestep
    ts, means = got["evaluations"]
    assert saved_steps(seed_dir / "best" / "best_model.zip") == ts[int(np.argmax(means))]
    assert (seed_dir / "best" / "vecnormalize.pkl").is_file()
    assert all(t > upto or m == mr for t, m, mr in zip(ts, means, ref["evaluations"][1]))
    for name, rows in got["monitor"].items():
        steps = rows[:, 2]
        assert np.all(np.diff(steps) > 0) and steps[-1] <= final, name
        before = ref["monitor"][name]
        np.testing.assert_array_equal(rows[steps <= upto], before[before[:, 2] <= upto])
        t = monitor_episodes(seed_dir / "monitor" / name, 1)[1]["t"].to_numpy()
        assert np.all(np.diff(t) >= 0), name  # the resumed Monitor continues the time
    curves = learning_curves(seed_dir.parent, load_config(seed_dir.parent / "config.yaml"))
    assert np.all(np.diff(curves[0]["train_steps"]) >= 0)
    assert curves[0]["train_steps"][-1] <= final


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_saves_a_checkpoint_and_resume_continues_one_history(
        tiny_run, tmp_path, monkeypatch, capsys, request, signum):
    """A signal at a random step of a tiny run (the real handler, in-process): exit status
    128 + signum, one line naming the interrupted checkpoint and the resume command, the
    folder cut back to the checkpoint; the resumed run matches the uninterrupted one."""
    # a random moment; SIGNAL_AT=<step> repeats one (it is printed on failure)
    at = int(os.environ.get("SIGNAL_AT") or np.random.default_rng().integers(1, 256))
    print(f"signal at step {at}")
    # the handlers a foreground run has: pytest started in the background (``cmd &``) inherits
    # SIGINT ignored, and the trainer rightly leaves an ignored signal ignored
    for s, h in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
        previous = signal.signal(s, h)
        request.addfinalizer(lambda s=s, h=previous: signal.signal(s, h))
    monitored = train_module._monitored_env
    monkeypatch.setattr(train_module, "_monitored_env",
                        lambda *a: _SignalAt(monitored(*a), at, signum))
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    run = tmp_path / "run"
    args = ["--config", str(cfg), "--out", str(run), "--no-progress-bar"]
    assert train_main(args) == 128 + signum
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    err = capsys.readouterr().err.strip().splitlines()
    name = signal.Signals(signum).name
    assert len(err) == 1 and err[0].startswith(f"interrupted by {name}: "), err
    assert err[0].endswith("--resume"), err
    # the rollout of 64 steps under way is not learned from: the interrupted checkpoint is its
    # start, unless the periodic checkpoint (every 128) of the same step is later
    rollout, periodic = 64 * ((at - 1) // 64), 128 * (at // 128)
    upto = max(rollout, periodic)
    seed = run / "seed_0"
    point = resume_point(seed)
    assert (0 if point is None else saved_steps(point[0])) == upto
    if rollout >= periodic and rollout > 0:
        assert point[0].name == f"ppo_interrupted_{upto}_steps.zip"
        assert str(point[0]) in err[0] and str(point[1]) in err[0]
    else:
        assert "nothing new to save" in err[0]
    assert not (seed / "model.zip").exists()
    monkeypatch.setattr(train_module, "_monitored_env", monitored)
    assert train_main(args + ["--resume"]) == 0
    _check_one_history(seed, tiny_run / "seed_0", upto, 256)


def test_resume_from_an_older_checkpoint_cuts_the_records_back(tiny_run, tmp_path):
    """The issue's case: killed (no interrupted checkpoint) after a validation that is newer
    than the latest checkpoint. The resumed run's record has each timestep once, and the
    Monitor episodes of the discarded branch are gone."""
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("report"))
    seed = run / "seed_0"
    for f in ("model.zip", "vecnormalize.pkl", "checkpoints/ppo_256_steps.zip",
              "checkpoints/ppo_vecnormalize_256_steps.pkl"):
        (seed / f).unlink()
    assert resume_point(seed)[2] == 128
    assert train_main(["--config", str(run / "config.yaml"), "--out", str(run), "--resume",
                       "--no-progress-bar"]) == 0
    _check_one_history(seed, tiny_run / "seed_0", 128, 256)


def test_cut_back_restores_the_best_model_of_the_kept_record(tiny_run, tmp_path):
    """A best model found after the cut (here at 256) gives way to the best of the evaluations
    kept (at 128), from best/history; the copies after the cut are removed."""
    seed = tmp_path / "seed_0"
    shutil.copytree(tiny_run / "seed_0", seed)
    best = seed / "best"
    np.savez(seed / "eval" / "evaluations.npz", timesteps=np.array([128, 256]),
             results=np.array([[1.0, 2.0], [3.0, 4.0]]), ep_lengths=np.full((2, 2), 60))
    for f in best_history_paths(best, 128):
        assert f.is_file(), f
    # the tiny run keeps a copy at 256 only if its second validation was its best, which the
    # test must not depend on: the final model stands in for it (it differs from 128's)
    for f, final in zip(best_history_paths(best, 256), ("model.zip", "vecnormalize.pkl")):
        if not f.is_file():
            shutil.copyfile(seed / final, f)
    assert saved_steps(best_history_paths(best, 256)[0]) == 256
    shutil.copyfile(best_history_paths(best, 256)[0], best / "best_model.zip")
    cut_back(seed, 192, 1)
    assert (best / "best_model.zip").read_bytes() == best_history_paths(best, 128)[0].read_bytes()
    assert saved_steps(best / "best_model.zip") == 128
    assert not any(f.exists() for f in best_history_paths(best, 256))
    with np.load(seed / "eval" / "evaluations.npz") as e:
        assert e["timesteps"].tolist() == [128] and e["results"].shape == (1, 2)
    cut_back(seed, 64, 1)  # before any evaluation: no best model
    assert not (best / "best_model.zip").exists() and not (best / "vecnormalize.pkl").exists()


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_of_a_subprocess_run_with_worker_processes(tmp_path, signum):
    """As a user stops it: the signal (Ctrl-C: SIGINT) to the whole process group of a run
    with two SubprocVecEnv workers at a random moment of training; exit 130 / 143, one line
    and no traceback on stderr, then resume and compare with the uninterrupted run (~2 min)."""
    # 2048 steps: training lasts well beyond the latest signal (3 s after the workers start;
    # with 1024 steps a run on a fast moment of the machine finished first, ~5 s)
    config = _tiny(n_envs=2, vec_env="subproc", n_timesteps=2048, checkpoint_freq=384)
    cfg = tmp_path / "sub.yaml"
    cfg.write_text(yaml.safe_dump(config))
    reference = tmp_path / "reference"
    assert train_main(["--config", str(cfg), "--out", str(reference), "--no-progress-bar"]) == 0
    run = tmp_path / "run"
    args = ["--config", str(cfg), "--out", str(run), "--no-progress-bar"]
    proc = subprocess.Popen([sys.executable, "-m", "training.train", *args],
                            cwd=Path(__file__).resolve().parents[1], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    monitor = run / "seed_0" / "monitor" / "1.monitor.csv"
    while not monitor.exists() and proc.poll() is None:  # the workers are up
        time.sleep(0.1)
    delay = float(np.random.default_rng().uniform(0.5, 3.0))
    print(f"signal {delay:.2f} s after the workers started")
    time.sleep(delay)
    os.killpg(proc.pid, signum)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, (proc.returncode, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"interrupted by {signal.Signals(signum).name}: "), err
    latest = resume_point(run / "seed_0")
    upto = 0 if latest is None else latest[2]
    assert upto < 2048
    assert train_main(args + ["--resume"]) == 0
    _check_one_history(run / "seed_0", reference / "seed_0", upto, 2048)


@pytest.mark.parametrize("keep", [0.5, 0.99])
def test_damaged_files_are_named_errors(tiny_run, tmp_path, capsys, keep):
    """A model truncated to a fraction ``keep`` of its size (it may still open as a zip: the
    policy's archive inside ends with a directory of its own; was an AssertionError "No data
    found in the saved file"), and truncated VecNormalize statistics (was an UnpicklingError):
    exit status 2 and one error line naming the file, for evaluate and for train --resume."""
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("report"))
    seed = run / "seed_0"
    resume = ["--config", str(run / "config.yaml"), "--out", str(run), "--resume",
              "--timesteps", "320", "--no-progress-bar"]
    for damaged in (seed / "model.zip", seed / "vecnormalize.pkl"):
        intact = damaged.read_bytes()
        damaged.write_bytes(intact[:int(keep * len(intact))])
        for main, argv in ((evaluate_main, ["--model", str(seed / "model.zip"),
                                            "--scenarios", "1"]), (train_main, resume)):
            rc = main(argv)
            err = capsys.readouterr().err
            assert rc == 2 and err.startswith(f"error: {damaged} is damaged"), err
            assert len(err.strip().splitlines()) == 1, err
        damaged.write_bytes(intact)
    assert not list(seed.glob("**/*.tmp*"))


def test_incompatible_and_missing_models(tiny_run, tmp_path):
    config = parse_config(TINY)
    seed = tiny_run / "seed_0"
    other = make_env(config.with_changes(env_kwargs={**config.env_kwargs, "force_history": 2}))
    with pytest.raises(ValueError, match="observation space"):
        load_policy(seed / "model.zip", seed / "vecnormalize.pkl", other)
    env = make_env(config)
    with pytest.raises(FileNotFoundError, match="missing.zip"):
        load_policy(tmp_path / "missing.zip", None, env)
    junk = tmp_path / "junk.zip"
    junk.write_text("not a model")
    with pytest.raises(ValueError, match="not a stable-baselines3 PPO model"):
        load_policy(junk, None, env)
    act = load_policy(seed / "model.zip", seed / "vecnormalize.pkl", env)
    obs, _ = env.reset(seed=0)
    a = act(obs)
    assert a.shape == (2,) and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, act(obs))  # deterministic


def test_cli_errors_name_the_problem(tmp_path, capsys):
    assert evaluate_main(["--run", str(tmp_path / "nope")]) == 2
    assert "config file not found" in capsys.readouterr().err
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump(_tiny(n_stepz=5)))
    assert train_main(["--config", str(cfg), "--out", str(tmp_path / "r")]) == 2
    assert "n_stepz" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    save_config(parse_config(TINY), tmp_path / "empty" / "config.yaml")
    assert evaluate_main(["--run", str(tmp_path / "empty")]) == 2
    assert "no trained model for seed 0" in capsys.readouterr().err


def test_evaluate_a_single_model(tiny_run, tmp_path, capsys):
    model = tiny_run / "seed_0" / "model.zip"
    out = tmp_path / "rep"
    assert evaluate_main(["--model", str(model), "--scenarios", "1", "--out", str(out)]) == 0
    assert f"report: {out / 'report.html'}" in capsys.readouterr().out
    data = json.loads((out / "metrics.json").read_text())
    assert data["policies"]["ppo"] == [str(model), str(model.with_name("vecnormalize.pkl"))]
    assert data["run"] is None and "learning_curves" in data
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(model, lone / "model.zip")
    assert evaluate_main(["--model", str(lone / "model.zip")]) == 2
    assert "no config.yaml" in capsys.readouterr().err
    assert evaluate_main(["--model", str(lone / "model.zip"),
                          "--config", str(tiny_run / "config.yaml")]) == 2
    assert "VecNormalize statistics not found" in capsys.readouterr().err


def test_recurrent_train_resume_evaluate(tmp_path):
    """RecurrentPPO through the same pipeline: run folder, resume, two-fidelity evaluation, and
    a deterministic controller that carries its LSTM state and clears it at every episode."""
    from sb3_contrib import RecurrentPPO

    cfg = tmp_path / "tiny_recurrent.yaml"
    cfg.write_text(yaml.safe_dump(TINY_RECURRENT))
    run = tmp_path / "run"
    assert train_main(["--config", str(cfg), "--out", str(run), "--no-progress-bar"]) == 0
    seed = run / "seed_0"
    for f in ("model.zip", "vecnormalize.pkl", "best/best_model.zip", "best/vecnormalize.pkl",
              "checkpoints/ppo_256_steps.zip", "checkpoints/ppo_vecnormalize_256_steps.pkl"):
        assert (seed / f).is_file(), f
    with np.load(seed / "eval" / "evaluations.npz") as e:
        assert e["results"].shape == (2, 2)  # EvalCallback ran the recurrent policy
    assert train_main(["--config", str(cfg), "--out", str(run), "--resume", "--timesteps",
                       "320", "--no-progress-bar"]) == 0
    model = RecurrentPPO.load(seed / "model.zip", device="cpu")
    assert model.num_timesteps == 320 and model.policy.lstm_actor.hidden_size == 16
    assert evaluate_main(["--run", str(run), "--scenarios", "2"]) == 0
    data = json.loads((run / "report" / "metrics.json").read_text())
    assert data["algo"] == "recurrent_ppo"
    for sec in data["fidelities"].values():
        assert sec["controllers"]["recurrent_ppo"]["cut_yield"]["n"] == 2
    # the controller: the same observation twice gives two actions (the state moved on), and
    # after reset the first again, bit for bit (the zero state, deterministic)
    env = make_env(parse_config(TINY_RECURRENT))
    act = load_policy(seed / "model.zip", seed / "vecnormalize.pkl", env, "recurrent_ppo")
    obs, _ = env.reset(seed=0)
    act.reset()
    first, second = act(obs), act(obs)
    assert first.shape == (2,) and not np.array_equal(first, second)
    act.reset()
    np.testing.assert_array_equal(act(obs), first)
    with pytest.raises(ValueError, match="not a stable-baselines3 PPO model"):
        load_policy(seed / "model.zip", seed / "vecnormalize.pkl", env, "ppo")


def _record(seed: int, i: int, chipped: bool, ret: float, cut_yield: float):
    from training.rollout import EpisodeRecord

    z = np.zeros(2)
    return EpisodeRecord(
        controller=f"ppo seed {seed}", scenario=i, thickness=5e-3, cut_yield=cut_yield,
        bone_touched=chipped, bone_chipped=chipped, peak_bone_force=8.0 * chipped,
        edge_pressure_peak=3e8 * chipped, chip_pressure=1.5e8, duration=1.0, blade_work=0.04,
        steps=1, episode_return=ret, success=not chipped, end="withdrawn", depth=z,
        force_z=z, bone_force=z)


def test_seed_aggregate_and_its_charts():
    """Over seeds: the chip rate by its mean, yield and return by the IQM; the charts take the
    aggregate as one more point."""
    from training import report
    from training.evaluate import seed_aggregate

    rets = [[1.0, 2.0, 3.0, 10.0], [2.0, 2.0, 4.0, -6.0]]  # IQM: mean of the middle 4 of 8
    recs = [[_record(s, i, chipped=(s, i) == (1, 3), ret=r, cut_yield=0.9)
             for i, r in enumerate(rets[s])] for s in range(2)]
    agg = seed_aggregate(recs)
    assert agg["seeds"] == 2
    assert agg["bone_chipped"]["aggregate"] == "mean" and agg["bone_chipped"]["value"] == 1 / 8
    assert agg["return"]["aggregate"] == "iqm" and agg["return"]["value"] == pytest.approx(2.25)
    assert agg["return"]["per_seed"] == [4.0, 0.5]
    assert agg["cut_yield"]["value"] == pytest.approx(0.9)
    metrics = {f"ppo seed {s}": controller_metrics(r) for s, r in enumerate(recs)}
    section = {"role": "training preset", "controllers": metrics, "policy_over_seeds": agg}
    for png in (report._fig_tradeoff({"fast": section}, "ppo", GOAL),
                report._fig_returns({"fast": section, "default": section}, "ppo")):
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert "ppo, 2 seeds" in report._table(metrics, agg, "ppo")
