"""Loading a policy with its observation normalisation: every run-folder layout, the explicit
file, an explicit "none", and a clear error (and a nonzero exit) when the statistics are missing."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from agents.rl import RLAgent

ZOO_RUN = Path("ppo/abs_env-ABS-v0_1")  # RL Zoo: logs/<algo>/<env>_<N>/


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A tiny PPO model (64 steps) trained under VecNormalize: model.zip and vecnormalize.pkl."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from abs_env.sb3 import make_vec_env

    out = tmp_path_factory.mktemp("tiny")
    env = VecNormalize(make_vec_env(num_envs=1, seed=0, scenario="straight_dry"))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    model.save(out / "model.zip")
    env.save(str(out / "vecnormalize.pkl"))
    return out


def _place(trained: Path, root: Path, model: str | Path, stats: str | Path | None) -> Path:
    """The tiny model copied to root/model, its statistics to root/stats (None: none)."""
    (root / model).parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(trained / "model.zip", root / model)
    if stats is not None:
        (root / stats).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(trained / "vecnormalize.pkl", root / stats)
    return root / model


def _stats_mean(trained: Path) -> np.ndarray:
    import pickle

    with (trained / "vecnormalize.pkl").open("rb") as f:
        return pickle.load(f).obs_rms.mean


@pytest.mark.parametrize("model, stats", [
    ("model.zip", "vecnormalize.pkl"),  # abs-env train's final model
    ("best_model.zip", "best_vecnormalize.pkl"),  # abs-env train's best model
    ("checkpoints/rl_model_64_steps.zip", "checkpoints/rl_model_vecnormalize_64_steps.pkl"),  # SB3 checkpoint
    (ZOO_RUN / "abs_env-ABS-v0.zip", ZOO_RUN / "abs_env-ABS-v0" / "vecnormalize.pkl"),  # RL Zoo's final model
    (ZOO_RUN / "best_model.zip", ZOO_RUN / "abs_env-ABS-v0" / "vecnormalize.pkl"),  # RL Zoo's best model
], ids=["train-final", "train-best", "checkpoint", "zoo-final", "zoo-best"])
def test_statistics_are_found_beside_the_model_in_every_layout(trained, tmp_path, model, stats):
    agent = RLAgent.load(_place(trained, tmp_path, model, stats))
    np.testing.assert_array_equal(agent.obs_rms.mean, _stats_mean(trained))


def test_explicit_statistics_and_explicitly_none(trained, tmp_path):
    path = _place(trained, tmp_path, "run/model.zip", "elsewhere/stats.pkl")
    agent = RLAgent.load(path, vecnormalize=tmp_path / "elsewhere/stats.pkl")
    np.testing.assert_array_equal(agent.obs_rms.mean, _stats_mean(trained))
    assert RLAgent.load(path, vecnormalize=False).obs_rms is None
    with pytest.raises(ValueError, match="vecnormalize: no such file"):
        RLAgent.load(path, vecnormalize=tmp_path / "missing.pkl")
    with pytest.raises(ValueError, match="not a VecNormalize file"):
        RLAgent.load(path, vecnormalize=path)


def test_missing_statistics_are_an_error_naming_the_paths_searched(trained, tmp_path):
    path = _place(trained, tmp_path, ZOO_RUN / "abs_env-ABS-v0.zip", None)
    with pytest.raises(ValueError) as err:
        RLAgent.load(path)
    message = str(err.value)
    for searched in ("vecnormalize.pkl", "abs_env-ABS-v0/vecnormalize.pkl"):
        assert str(path.parent / searched) in message
    assert "vecnormalize=PATH" in message and "vecnormalize=False" in message


def test_evaluate_stops_without_statistics_and_takes_them_explicitly(trained, tmp_path, capsys):
    from abs_env.cli import main

    path = _place(trained, tmp_path, ZOO_RUN / "abs_env-ABS-v0.zip", None)
    run = ["evaluate", "--model", str(path), "--controllers", "", "--scenarios", "straight_dry", "--seeds", "1"]
    with pytest.raises(SystemExit) as stop:
        main(run + ["--out", str(tmp_path / "none")])
    assert stop.value.code != 0
    err = capsys.readouterr().err
    assert "no VecNormalize statistics found" in err and "--vecnormalize PATH" in err and "--no-vecnormalize" in err
    assert not (tmp_path / "none").exists()
    for flags, out in (["--vecnormalize", str(trained / "vecnormalize.pkl")], "explicit"), (["--no-vecnormalize"], "raw"):
        main(run + flags + ["--out", str(tmp_path / out)])
        assert "| rl |" in (tmp_path / out / "results.md").read_text()
    for bad in (["--vecnormalize", "x.pkl"], ["--no-vecnormalize"]):  # without --model
        with pytest.raises(SystemExit):
            main(["evaluate"] + bad)
        assert "go with --model" in capsys.readouterr().err
