"""Every command line: a bad value prints ``error: ...`` naming the argument and exits with
status 2 (no traceback), ``--help`` names the module and has a help text for every option, and
the long runs show a tqdm progress bar on a terminal only."""

from __future__ import annotations

import argparse
import io

import pytest

from analytics import __main__ as analytics_main
from envs import baselines, record_episode, stage2
from training import evaluate, train, zoo

#: module -> its main(argv)
MAINS = {"envs.record_episode": record_episode.main, "envs.stage2": stage2.main,
         "envs.baselines": baselines.main, "training.train": train.main,
         "training.evaluate": evaluate.main, "training.zoo": zoo.main,
         "analytics": analytics_main.main}


def _run(main, argv, capsys) -> tuple[int, str]:
    """(exit status, stderr) of ``main(argv)``, whether it returns or argparse exits."""
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("module, argv, names", [
    ("envs.record_episode", ["--fidelity", "ultra"], "--fidelity"),
    ("envs.record_episode", ["--thickness=-1e-3"], "--thickness"),
    ("envs.record_episode", ["--every", "0"], "--every"),
    ("envs.record_episode", ["--width", "10"], "--width"),
    ("envs.stage2", ["--past-bone", "-1"], "--past-bone"),
    ("envs.stage2", ["--past-bone", "nan"], "--past-bone"),
    ("envs.stage2", ["--angles", "0", "90"], "--angles"),
    ("envs.stage2", ["--fidelity", "ultra"], "--fidelity"),
    ("envs.baselines", ["--fidelity", "ultra"], "--fidelity"),
    ("envs.baselines", ["--episodes", "-1"], "--episodes"),
    ("envs.baselines", ["--episodes", "0"], "--episodes"),
    ("envs.baselines", ["--seed", "-1"], "--seed"),
    ("envs.baselines", ["--terminate-on", "never"], "--terminate-on"),
    ("training.train", ["--config", "training/configs/quick.yaml", "--timesteps", "0"],
     "--timesteps"),
    ("training.train", ["--config", "no/such.yaml"], "no/such.yaml"),
    ("training.evaluate", ["--run", "out", "--workers", "0"], "--workers"),
    ("training.evaluate", ["--run", "out", "--scenarios", "-3"], "--scenarios"),
    ("training.evaluate", ["--run", "out", "--which", "worst"], "--which"),
    ("training.evaluate", ["--run", "no/such/run"], "no/such/run"),
    ("analytics", ["stage1", "--out", "out/x", "--nx", "1"], "nx"),
    ("analytics", ["stage1", "--out", "out/x", "--material", "steel"], "--material"),
    ("analytics", ["fit", "no/such.csv"], "no/such.csv"),
    ("analytics", ["nonsense"], "COMMAND"),
])
def test_bad_values_exit_2_naming_the_argument(module, argv, names, capsys):
    code, err = _run(MAINS[module], argv, capsys)
    assert code == 2, err
    assert "error: " in err and names in err and "Traceback" not in err, err


def test_record_episode_reports_the_environment_check(tmp_path, capsys):
    """A thickness beyond the blade passes the command line's check and fails the env's."""
    code, err = _run(record_episode.main, ["--thickness", "0.05", "--out",
                                           str(tmp_path / "a.gif"), "--max-frames", "1"], capsys)
    assert code == 2 and err.startswith("error: tissue_thickness must lie in"), err


@pytest.mark.parametrize("module", sorted(MAINS))
def test_help_names_the_module_and_every_option(module, capsys, monkeypatch):
    missing = []
    add = argparse._ActionsContainer.add_argument

    def recording(self, *args, **kwargs):
        action = add(self, *args, **kwargs)
        if not action.help and not isinstance(action, argparse._SubParsersAction):
            missing.append(action.dest)
        return action

    monkeypatch.setattr(argparse._ActionsContainer, "add_argument", recording)
    with pytest.raises(SystemExit) as e:
        MAINS[module](["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: python -m {module} "), out.splitlines()[0]
    assert "register(" not in out  # no developer text
    assert not missing, f"options without help: {missing}"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("tty, flag, shown", [(True, [], True), (True, ["--no-progress-bar"],
                                               False), (False, [], False)])
def test_stage1_progress_bar_on_a_terminal_only(tmp_path, monkeypatch, tty, flag, shown):
    stream = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    argv = ["stage1", "--out", str(tmp_path), "--angles", "0", "--nx", "5", "--nz", "3",
            "--nt", "5", *flag]
    assert analytics_main.main(argv) == 0
    text = stream.getvalue()
    # planes x (parts + angles + 2 x times: stress and displacement figures) + the surface
    # figures = 2 x 4 + 1 steps
    assert ("Stage I" in text and "9/9" in text) == shown, text


@pytest.mark.parametrize("tty", [True, False])
def test_evaluation_progress_bar_counts_episodes(monkeypatch, tty):
    from training.config import parse_config
    from training.scenarios import scenario_set

    config = parse_config({"BladeCut-v0": {"env_kwargs": {"fidelity": "fast"},
                                           "max_episode_steps": 5, "n_timesteps": 64,
                                           "n_steps": 64, "batch_size": 32}})
    stream = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    scenarios = scenario_set("test", 2, config.env_kwargs)
    out = evaluate.run_controllers(config, {"plunge": "plunge", "oracle": "oracle"}, scenarios,
                                   progress_bar=True)
    assert [len(v) for v in out.values()] == [2, 2]
    text = stream.getvalue()
    assert ("test episodes at fast" in text and "4/4" in text) == tty, text
