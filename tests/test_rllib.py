"""RLlib PPO on ABS-v1 (issue 27): the YAML mapped to RLlib's names, 2 RLlib iterations on a tiny batch, the policy
exported as an SB3 run folder that ``agents.rl.RLAgent`` loads and that acts as the RLlib module's deterministic
action does, one evaluation episode, ``abs-env train --backend rllib`` and ``abs-env evaluate`` of its folder, the
CLI's refusals, and the Tune experiment's configuration.

Ray's RLlib is the extra ``rllib`` that ``make test`` installs: without it, or if Ray cannot start, these tests fail
with the reason (they do not skip). The tests that need Ray share one embedded Ray of 2 CPUs for the module.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import abs_env
from abs_env.cli import main
from agents import ray_backend, rllib_train as R, rllib_tune
from agents.rl import RLAgent
from agents.rollout import run_episodes
from agents.train import load_hyperparams

ROOT = Path(__file__).resolve().parents[1]
# Two iterations of 2 environments x 64 steps; the rest as the shipped ABS-v1 section.
TINY = {"n_envs": 2, "n_timesteps": 256, "n_steps": 64, "batch_size": 64, "n_epochs": 2, "wheel_shared": False}


def vehicle_hp() -> dict:
    """The shipped ABS-v1 section as one policy per vehicle (the RLlib route has no wheel-shared set-up)."""
    return {**load_hyperparams("ppo"), "wheel_shared": False}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The shipped YAML's ABS-v1 section at the size of TINY, as a file."""
    path = tmp_path_factory.mktemp("hp") / "ppo.yml"
    path.write_text(yaml.safe_dump({abs_env.ENV_ID_V1: {**load_hyperparams("ppo"), **TINY}}))
    return path


@pytest.fixture(scope="module")
def embedded_ray():
    """One embedded Ray of 2 CPUs for the module (``abs-env train --backend rllib`` then uses it as it is)."""
    try:
        R.require_rllib()
        with ray_backend.connect(num_cpus=2) as cluster:
            yield cluster
    except (R.RLlibUnavailable, ray_backend.RayUnavailable) as err:  # not installed, or Ray could not start
        pytest.fail(f"{err} (make test installs the rllib extra)")


def _observations(n: int = 8, steps: int = 25) -> np.ndarray:
    """Raw ABS-v1 observations of a few random-action steps on `random` (n x (steps + 1) rows)."""
    venv = gym.make_vec(abs_env.ENV_ID_V1, num_envs=n, scenario="random")
    obs, _ = venv.reset(seed=7)
    rng = np.random.default_rng(0)
    seen = [obs]
    for _ in range(steps):
        obs, *_ = venv.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))
        seen.append(obs)
    venv.close()
    return np.concatenate(seen)


def test_the_shipped_yaml_maps_to_rllib_s_names():
    hp = vehicle_hp()
    s = R.rllib_settings(hp)
    t = s["training"]
    assert t["train_batch_size_per_learner"] == hp["n_steps"] * hp["n_envs"] and s["num_envs"] == hp["n_envs"]
    assert (t["minibatch_size"], t["num_epochs"], t["gamma"], t["lambda_"], t["clip_param"], t["lr"]) == \
        (hp["batch_size"], hp["n_epochs"], hp["gamma"], hp["gae_lambda"], hp["clip_range"], hp["learning_rate"])
    assert (t["entropy_coeff"], t["grad_clip"], t["grad_clip_by"]) == (hp["ent_coef"], hp["max_grad_norm"],
                                                                       "global_norm")
    assert t["vf_loss_coeff"] == 0.5 and t["vf_clip_param"] == math.inf and t["use_kl_loss"] is False  # SB3's
    m = s["model"]
    assert (m["fcnet_hiddens"], m["fcnet_activation"], m["vf_share_layers"], m["free_log_std"]) == \
        ([64, 64], "tanh", False, True)
    assert s["log_std_init"] == -1.0 and s["normalize"] == {"clip_by_value": 10.0}
    assert s["total"] == hp["n_timesteps"] and R.rllib_settings(hp, 8, 1000)["num_envs"] == 8
    assert R.rllib_settings({**hp, "learning_rate": "lin_1e-3"}, total=1000)["training"]["lr"] == [[0, 1e-3],
                                                                                                 [1000, 0.0]]
    assert R.rllib_settings({**hp, "normalize": False})["normalize"] is None
    text = (ROOT / "docs" / "cluster.md").read_text()
    for key in R.MAPPING:  # each mapped key is in the page's table
        assert f"| `{key}` |" in text, key


@pytest.mark.parametrize("change,word", [
    ({"target_kl": 0.02}, "target_kl"),
    ({"use_sde": True}, "use_sde"),
    ({"clip_range": "lin_0.2"}, "clip_range"),
    ({"policy": "CnnPolicy"}, "MlpPolicy"),
    ({"normalize_advantage": False}, "normalize_advantage"),
    ({"batch_size": 8192}, "batch_size"),
    ({"policy_kwargs": "dict(net_arch=dict(pi=[64], vf=[32]))"}, "net_arch"),
    ({"policy_kwargs": "dict(activation_fn=nn.ELU)"}, "activation_fn"),
    ({"policy_kwargs": "dict(squash_output=True)"}, "squash_output"),
    ({"gamma": 1.5}, "gamma"),
    ({"wheel_shared": True}, "wheel-shared"),
])
def test_a_setting_without_an_rllib_counterpart_is_refused(change, word):
    with pytest.raises(ValueError, match=word):
        R.rllib_settings({**vehicle_hp(), **change})


def test_two_iterations_then_an_sb3_folder_that_acts_as_the_rllib_module(embedded_ray, tiny, tmp_path):
    hp = load_hyperparams("ppo", tiny)
    settings = R.rllib_settings(hp)
    algo = R.build_algo(settings, env_kwargs=hp["env_kwargs"], seed=0)
    try:
        steps = [R.steps_sampled(algo.train()) for _ in range(2)]
        assert steps == [128, 256]
        model = R.sb3_twin(hp, abs_env.ENV_ID_V1, hp["env_kwargs"], settings["num_envs"])
        path = R.export(algo, model, tmp_path / "run")
        assert sorted(p.name for p in path.parent.iterdir()) == ["model.zip", "vecnormalize.pkl"]
        agent = RLAgent.load(path)  # finds vecnormalize.pkl beside it
        assert agent.env_id == abs_env.ENV_ID_V1 and agent.obs_rms.count >= 256
        obs = _observations()
        actions = agent.predict(obs)[0]
        assert actions.shape == (len(obs), 4) and actions.std() > 0.01  # not one action for all
        np.testing.assert_allclose(actions, R.rllib_actions(algo, obs), rtol=0, atol=1e-5)
        state = R.module_state(algo)  # the critic and the log std went across as well
        policy = agent.model.policy
        np.testing.assert_array_equal(policy.mlp_extractor.value_net[0].weight.detach().numpy(),
                                      state["encoder.critic_encoder.net.mlp.0.weight"])
        np.testing.assert_array_equal(policy.value_net.bias.detach().numpy(), state["vf.net.mlp.0.bias"])
        np.testing.assert_array_equal(policy.log_std.detach().numpy(), state["pi.log_std"])
        assert abs(float(np.mean(state["pi.log_std"])) + 1.0) < 0.1  # started at the YAML's log_std_init
    finally:
        algo.stop()
    (row,) = run_episodes(agent, "straight_dry", [1000])  # one evaluation episode
    assert row["seed"] == 1000 and math.isfinite(row["efficiency"]) and row["stopping_distance"] > 0


def test_abs_env_train_backend_rllib_writes_a_run_folder_that_evaluate_takes(embedded_ray, tiny, tmp_path, capsys):
    out = tmp_path / "run"
    main(["train", "--backend", "rllib", "--hyperparams", str(tiny), "--timesteps", "128", "--eval-freq", "128",
          "--eval-seeds", "1", "--eval-scenarios", "straight_dry", "--checkpoint-freq", "128", "--no-progress",
          "--out", str(out)])
    assert f"Model written to {out}/model.zip" in capsys.readouterr().out
    for name in ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl", "config.yml",
                 "evaluations.csv", "rllib_checkpoint/rllib_checkpoint.json", "checkpoints/rl_model_128_steps.zip",
                 "checkpoints/rl_model_vecnormalize_128_steps.pkl", "checkpoints/rllib_128_steps"):
        assert (out / name).exists(), name
    config = yaml.safe_load((out / "config.yml").read_text())
    assert config["backend"] == "rllib" and config["env_id"] == abs_env.ENV_ID_V1 and config["timesteps"] == 128
    with (out / "evaluations.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["timesteps"] == "128" and row["scenario"] == "straight_dry" and 0 <= float(row["score"]) <= 1
    assert RLAgent.load(out / "checkpoints" / "rl_model_128_steps.zip").obs_rms is not None
    main(["evaluate", "--model", str(out / "model.zip"), "--controllers", "", "--scenarios", "straight_dry",
          "--seeds", "1000-1000", "--out", str(tmp_path / "evaluate")])
    with (tmp_path / "evaluate" / "results.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert (row["controller"], row["scenario"], row["seed"]) == ("rl", "straight_dry", "1000")


@pytest.mark.parametrize("args,word", [
    (["--backend", "rllib", "--algo", "sac"], "PPO only"),
    (["--backend", "rllib", "--imitate", "pi_slip"], "--imitate goes with --backend sb3"),
    (["--backend", "rllib", "--imitate-steps=10"], "--imitate-steps goes with --backend sb3"),
    (["--backend", "rllib", "--init", "{tmp}/model.zip"], "--init goes with --backend sb3"),
    (["--backend", "rllib", "--retain-steps", "5"], "--retain-steps goes with --backend sb3"),
    (["--num-env-runners", "2"], "--num-env-runners goes with --backend rllib"),
    (["--num-cpus", "2"], "--num-cpus goes with --backend rllib"),
    (["--address", "auto"], "--address goes with --backend rllib"),
    (["--backend", "rllib", "--num-cpus", "0"], "--num-cpus"),
    (["--backend", "rllib", "--num-cpus", "2", "--address", "auto"], "--num-cpus"),
    (["--backend", "rllib", "--num-env-runners", "-1"], "num_env_runners"),
    (["--backend", "rllib", "--timesteps", "0"], "timesteps"),
    (["--backend", "rllib", "--eval-scenarios", "moon"], "eval_scenarios"),
    (["--backend", "rllib", "--scenario", "moon"], "scenario"),
    (["--backend", "rllib", "--resume"], "resume"),
    (["--backend", "rllib", "--hyperparams", "{tmp}/kl.yml"], "target_kl"),
    (["--backend", "spark"], "invalid choice"),
])
def test_train_refuses_what_does_not_apply_with_status_2_and_makes_nothing(args, word, tmp_path, capsys):
    (tmp_path / "kl.yml").write_text(yaml.safe_dump({abs_env.ENV_ID_V1: {**vehicle_hp(),
                                                                         "target_kl": 0.02}}))
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        main(["train", *[a.format(tmp=tmp_path) for a in args], "--out", str(out)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err
    assert not out.exists()


def test_without_rllib_the_backend_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray.rllib", None)  # `import ray.rllib` fails as where the extra is missing
    with pytest.raises(SystemExit) as stop:
        main(["train", "--backend", "rllib", "--out", str(tmp_path / "out")])
    assert stop.value.code == 2
    assert 'needs Ray\'s RLlib, an optional extra: pip install "abs-env[rllib]"' in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_tune_experiment_searches_the_yaml_s_names_on_the_score(embedded_ray, tiny, tmp_path):
    hp = load_hyperparams("ppo", tiny)
    settings = rllib_tune.experiment(hp, trials=2, iterations=3, eval_every=2, eval_scenarios=["straight_dry"],
                                     eval_seeds=1)
    assert settings["evaluations"] == 2 and settings["config"]["eval_seeds"] == [1000]
    assert set(rllib_tune.SEARCH_SPACE) <= set(hp)  # every searched name is a key of the YAML section
    space = rllib_tune.search_space()
    sample = {k: d.sample() for k, d in space.items()}
    assert 1e-5 <= sample["learning_rate"] <= 1e-3 and 0.1 <= sample["clip_range"] <= 0.3
    merged = rllib_tune.trial_hyperparams({**settings["config"], **sample})
    assert merged["learning_rate"] == sample["learning_rate"] and merged["n_steps"] == TINY["n_steps"]
    R.rllib_settings(merged)  # a sample maps
    tuner = rllib_tune.build(settings, tmp_path / "tune")
    assert type(tuner).__name__ == "Tuner"
    for bad, word in (({"scheduler": "hyperband"}, "scheduler"), ({"trials": 0}, "trials"),
                      ({"eval_scenarios": ["moon"]}, "eval_scenarios")):
        with pytest.raises(ValueError, match=word):
            rllib_tune.experiment(hp, **{"trials": 2, "iterations": 1, "eval_every": 1, **bad})
    with pytest.raises(ValueError, match="target_kl"):
        rllib_tune.experiment({**hp, "target_kl": 0.01}, 2, 1, 1)


def test_a_tune_experiment_of_2_trials_x_1_iteration_reports_scores_and_policies(embedded_ray, tiny, tmp_path,
                                                                                 capsys):
    out = tmp_path / "tune"
    rllib_tune.main(["--hyperparams", str(tiny), "--trials", "2", "--iterations", "1", "--eval-scenarios",
                     "straight_dry", "--eval-seeds", "1", "--out", str(out)])
    assert "best score" in capsys.readouterr().out
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and all(0 <= float(r["score"]) <= 1 and r["env_steps"] == "128" for r in rows)
    assert rows[0]["learning_rate"] != rows[1]["learning_rate"]  # two samples of the space
    best = yaml.safe_load((out / "best.yml").read_text())
    assert best["checkpoint"] == rows[0]["checkpoint"] and best["hyperparams"]["n_steps"] == TINY["n_steps"]
    agent = RLAgent.load(Path(best["checkpoint"]) / "model.zip")  # the trial's policy, as evaluate takes it
    assert agent.env_id == abs_env.ENV_ID_V1 and agent.obs_rms is not None
