"""RL braking agents: hyperparameter files, training, save/load, the shipped policy, RL Zoo, CLI, bench."""

import os
import subprocess
import sys

import numpy as np
import pytest

import abs_env
from abs_env.interface import action_to_fraction, torque_to_action
from abs_env.observation import OBS_SIZE_V1
from abs_env.scenarios import REGISTRY
from agents.rl import ALGOS, BRAKE_MAX, PRETRAINED_DIR, RLAgent, load_pretrained
from agents.rollout import run_episodes, threads_limited
from agents.train import ENV_IDS, INTERFACE_OF, algorithm_kwargs, hyperparams_path, load_hyperparams, train



@pytest.fixture(autouse=True)
def _one_thread():
    """Small batches: one numba and one torch thread (threads only add synchronisation here)."""
    with threads_limited(1):
        yield


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """A tiny PPO run on ABS-v0: 2 x 1024 steps, one evaluation, checkpoints, on straight_dry."""
    out = tmp_path_factory.mktemp("train")
    train("ppo", scenario="straight_dry", timesteps=1024, num_envs=8, out=out, eval_freq=512, eval_seeds=1,
          eval_scenarios=("straight_dry",), checkpoint_freq=512, progress=False, env_id=abs_env.ENV_ID)
    return out


def test_training_on_abs_v1_by_default_gives_a_v1_agent(tmp_path):
    """The default environment of abs-env train is ABS-v1: the agent acts there (38 observations,
    fractions of the demand), in its own evaluation, in run_episodes and through act()."""
    out = train("ppo", scenario="straight_dry", timesteps=512, num_envs=8, out=tmp_path / "v1", eval_freq=256,
                eval_seeds=1, eval_scenarios=("straight_wet",), checkpoint_freq=0, progress=False)
    assert (out / "evaluations.csv").read_text().count("straight_wet") >= 1
    agent = RLAgent.load(out / "model.zip")
    assert agent.interface == "v1" and agent.env_id == abs_env.ENV_ID_V1
    row = run_episodes(agent, "straight_dry", [0])[0]
    assert np.isfinite(row["stopping_distance"]) and 0.0 <= row["efficiency"] <= 1.01
    obs = np.random.default_rng(3).uniform(-1.0, 1.0, OBS_SIZE_V1).astype(np.float32)
    decoded = abs_env.decode_obs(obs)
    expected = action_to_fraction(agent.predict(obs)[0]) * decoded["demand"]
    np.testing.assert_allclose(agent.act(decoded), expected, rtol=1e-5)
    with pytest.raises(ValueError, match="mu_used"):
        agent.act(abs_env.decode_obs(obs[:30]))


def test_imitation_on_abs_v1_labels_the_teachers_torque_as_a_fraction_of_the_demand():
    from agents.controllers import make_controller
    from agents.imitation import collect

    obs, actions = collect("pi_slip", 256, 4, seed=0, noise=0.0, scenario="straight_wet", interface="v1")
    assert obs.shape == (256, OBS_SIZE_V1) and np.abs(actions).max() <= 1.0
    # the first step of each environment: the teacher's torque, on the fresh state, as the v1 action
    teacher = make_controller("pi_slip")
    torque = teacher.act(abs_env.decode_obs(obs[0]))
    np.testing.assert_allclose(actions[0], torque_to_action(torque, abs_env.decode_obs(obs[0])["demand"]), atol=1e-6)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("algo", ALGOS)
def test_hyperparams_parse_and_build_a_model(algo, env_id):
    from agents.rl import _algo_class
    from abs_env.sb3 import make_vec_env

    hp = load_hyperparams(algo, env_id=env_id)
    assert hp["env_kwargs"]["scenario"] == "random" and hp["n_timesteps"] > 0 and hp["normalize"] is True
    kwargs = algorithm_kwargs(hp)
    assert kwargs["policy_kwargs"]["net_arch"] == [64, 64]
    # the shipped number of environments: PPO's mini-batches divide its rollout
    env = make_vec_env(num_envs=hp.get("n_envs", 1), interface=INTERFACE_OF[env_id], **hp["env_kwargs"])
    model = _algo_class(algo)(env=env, device="cpu", **kwargs)
    assert model.gamma == hp["gamma"]


def test_bad_algo_and_bad_file_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="valid: ppo, sac"):
        hyperparams_path("dqn")
    bad = tmp_path / "bad.yml"
    bad.write_text("CartPole-v1: {n_envs: 1}\n")
    with pytest.raises(ValueError, match="abs_env/ABS-v1"):
        load_hyperparams("ppo", bad)
    with pytest.raises(ValueError, match="abs_env/ABS-v0"):
        load_hyperparams("ppo", bad, env_id="abs_env/ABS-v0")
    with pytest.raises(ValueError, match="env_id: unknown"):
        load_hyperparams("ppo", env_id="abs_env/ABS-v9")
    with pytest.raises(ValueError, match="model_path"):
        RLAgent.load(tmp_path / "missing.zip")


def test_smoke_training_gives_a_loadable_model(smoke_run):
    for name in ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl", "config.yml",
                 "evaluations.csv"):
        assert (smoke_run / name).is_file(), name
    assert list((smoke_run / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((smoke_run / "tb").rglob("events.out.tfevents.*"))
    agent = RLAgent.load(smoke_run / "model.zip")
    assert agent.obs_rms is not None
    rows = run_episodes(agent, "straight_dry", [0])
    assert np.isfinite(rows[0]["stopping_distance"]) and rows[0]["efficiency"] >= 0.0


def test_resume_continues_to_the_total(smoke_run):
    out = train("ppo", scenario="straight_dry", timesteps=1536, num_envs=8, out=smoke_run, resume=True,
                eval_freq=0, checkpoint_freq=0, progress=False, env_id=abs_env.ENV_ID)
    assert RLAgent.load(out / "model.zip").model.num_timesteps >= 1536


def test_a_resumed_run_keeps_its_best_score(tmp_path):
    from agents.train import BrakingEval

    assert BrakingEval(tmp_path, 10, ["straight_dry"], [1000], {}).best == -np.inf
    (tmp_path / "evaluations.csv").write_text("timesteps,scenario,efficiency,lock_time,unstable,stable_efficiency,"
                                              "score\n10,straight_dry,0.9,0,0,0.9,0.9\n20,straight_dry,0.5,0,0,0.5,0.5\n")
    assert BrakingEval(tmp_path, 10, ["straight_dry"], [1000], {}).best == 0.9


def test_save_then_load_gives_identical_actions(smoke_run, tmp_path):
    agent = RLAgent.load(smoke_run / "model.zip")
    agent.model.save(tmp_path / "model.zip")
    (tmp_path / "vecnormalize.pkl").write_bytes((smoke_run / "vecnormalize.pkl").read_bytes())
    again = RLAgent.load(tmp_path / "model.zip")
    obs = np.random.default_rng(0).normal(0.0, 1.0, (64, 30)).astype(np.float32)
    np.testing.assert_array_equal(agent.predict(obs)[0], again.predict(obs)[0])


def test_act_is_predict_in_newton_metres(smoke_run):
    agent = RLAgent.load(smoke_run / "model.zip")
    obs = np.random.default_rng(1).uniform(-1.0, 1.0, 30).astype(np.float32)
    torque = agent.act(abs_env.decode_obs(obs))
    np.testing.assert_allclose(torque, (agent.predict(obs)[0] + 1.0) / 2.0 * BRAKE_MAX, rtol=1e-5)


class _Checked:
    """Wraps a policy and asserts that its inputs and outputs are finite and in range."""

    def __init__(self, policy):
        self.policy = policy

    def predict(self, obs, deterministic=True):
        assert np.isfinite(obs).all()
        action, state = self.policy.predict(obs, deterministic=deterministic)
        assert np.isfinite(action).all() and np.abs(action).max() <= 1.0
        return action, state


def test_pretrained_policy_is_small_and_drives_every_scenario():
    size = sum(p.stat().st_size for p in PRETRAINED_DIR.iterdir() if p.is_file())
    assert size <= 2 * 1024 * 1024
    agent = load_pretrained()
    assert agent.name == "rl" and agent.obs_rms is not None
    agent.reset()
    for name in REGISTRY:
        row = run_episodes(_Checked(agent), name, [0])[0]
        assert all(np.isfinite(v) for k, v in row.items() if isinstance(v, float)), name


def test_rl_zoo_trains_with_the_shipped_yaml(tmp_path):
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", abs_env.ENV_ID, "--gym-packages", "abs_env",
           "--conf-file", str(hyperparams_path("ppo")), "-n", "128", "--hyperparams", "n_envs:2", "n_steps:64",
           "batch_size:64", "--env-kwargs", "scenario:'straight_dry'", "--eval-freq", "-1", "--seed", "0",
           "-f", str(tmp_path)]
    subprocess.run(cmd, check=True, capture_output=True, cwd=tmp_path, env={**os.environ, "NUMBA_NUM_THREADS": "1"},
                   timeout=300)
    run = tmp_path / "ppo" / "abs_env-ABS-v0_1"
    agent = RLAgent.load(run / "abs_env-ABS-v0.zip", run / "abs_env-ABS-v0" / "vecnormalize.pkl")
    assert agent.predict(np.zeros(30, dtype=np.float32))[0].shape == (4,)


def test_cli_train_and_evaluate(tmp_path, capsys):
    from abs_env.cli import main

    main(["train", "--algo", "sac", "--scenario", "straight_dry", "--timesteps", "256", "--num-envs", "4",
          "--out", str(tmp_path / "sac"), "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress"])
    assert (tmp_path / "sac" / "model.zip").is_file()
    main(["evaluate", "--model", str(tmp_path / "sac" / "model.zip"), "--controllers", "no_abs",
          "--scenarios", "straight_dry", "--seeds", "1", "--out", str(tmp_path / "eval")])
    out = capsys.readouterr().out
    assert "| rl | srekf | estimated |" in out and "| no_abs |" in out
    with pytest.raises(SystemExit):
        main(["train", "--algo", "dqn"])
    with pytest.raises(SystemExit):
        main(["evaluate", "--controllers", "nonsense"])


def test_bench_rl_reports_fps_and_env_share():
    from agents.bench_rl import bench_rl, format_rl

    rows = bench_rl(("sac",), {"sac": 256})
    assert rows[0]["fps"] > 0 and 0.0 < rows[0]["env_share"] < 1.0
    assert "frames / s" in format_rl(rows)


def test_imitation_fits_a_classical_controller():
    from stable_baselines3 import PPO

    from abs_env.sb3 import make_vec_env
    from agents.imitation import clone, collect

    obs, actions = collect("sliding_mode", 4000, 8, seed=0, scenario="straight_wet")
    assert obs.shape == (4000, 30) and actions.shape == (4000, 4) and np.abs(actions).max() <= 1.0
    model = PPO("MlpPolicy", make_vec_env(num_envs=2, scenario="straight_wet"), device="cpu", seed=0)
    before = float(np.mean((model.predict(obs, deterministic=True)[0] - actions) ** 2))
    after = clone(model, obs, actions, epochs=30)
    assert after < 0.2 * before
    with pytest.raises(ValueError, match="noise"):
        collect("sliding_mode", 10, 1, seed=0, noise=2.0)


def test_vecnormalize_beside_pairs_each_model_file_with_its_statistics(tmp_path):
    from agents.rl import vecnormalize_beside

    assert vecnormalize_beside(tmp_path / "model.zip") == tmp_path / "vecnormalize.pkl"
    assert vecnormalize_beside(tmp_path / "best_model.zip") == tmp_path / "best_vecnormalize.pkl"
    assert vecnormalize_beside(tmp_path / "rl_model_512_steps.zip") == tmp_path / "rl_model_vecnormalize_512_steps.pkl"


def test_init_starts_from_a_trained_model_and_its_statistics(smoke_run, tmp_path):
    import pickle

    start = RLAgent.load(smoke_run / "best_model.zip")
    with (smoke_run / "best_vecnormalize.pkl").open("rb") as f:
        stats = pickle.load(f)
    np.testing.assert_array_equal(start.obs_rms.mean, stats.obs_rms.mean)
    # no learning step (timesteps below one rollout): the weights and statistics come through unchanged
    out = train("ppo", scenario="straight_dry", timesteps=1, num_envs=8, out=tmp_path / "ft", eval_freq=0,
                checkpoint_freq=0, progress=False, init=smoke_run / "best_model.zip",
                hyperparams=_one_rollout_yaml(tmp_path), env_id=abs_env.ENV_ID)
    tuned = RLAgent.load(out / "model.zip")
    assert tuned.obs_rms.count > stats.obs_rms.count  # the statistics go on from the initial model's
    obs = np.random.default_rng(2).normal(0.0, 1.0, (16, 30)).astype(np.float32)
    a = start.model.predict(obs, deterministic=True)[0]
    b = tuned.model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="init"):
        train("ppo", scenario="straight_dry", timesteps=8, out=tmp_path / "x", init=tmp_path / "missing.zip")


def _one_rollout_yaml(tmp_path):
    """The shipped PPO YAML with a learning rate of 0: a fine-tune that cannot move the weights."""
    import yaml

    hp = load_hyperparams("ppo", env_id=abs_env.ENV_ID)
    hp["learning_rate"] = 0.0
    path = tmp_path / "ppo-lr0.yml"
    path.write_text(yaml.safe_dump({abs_env.ENV_ID: hp}))
    return path


def test_scenario_mix_draws_each_named_scenario():
    from agents.train import ScenarioMix, training_scenario

    mix = training_scenario("random:0.5,split_mu:0.5")
    assert isinstance(mix, ScenarioMix) and mix.names == ("random", "split_mu")
    assert training_scenario({"straight_ice": 1.0}).names == ("straight_ice",)
    assert training_scenario("random") == "random"
    rng = np.random.default_rng(0)
    names = {mix.sample(rng).name for _ in range(50)}
    assert names == {"random", "split_mu"}
    venv = abs_env.sb3.make_vec_env(num_envs=4, seed=0, scenario=mix)
    assert venv.reset().shape == (4, 30)
    for bad in ("random:x", "nowhere:1", "random:-1"):
        with pytest.raises(ValueError, match="scenario mix"):
            training_scenario(bad)


def test_imitation_from_a_trained_policy_keeps_its_own_actions_beside_the_teacher(smoke_run, tmp_path):
    import yaml

    from agents.imitation import collect, controller_spec

    assert controller_spec("pi_slip:cutoff_speed=0.5,kp=25") == ("pi_slip", {"cutoff_speed": 0.5, "kp": 25.0})
    with pytest.raises(ValueError, match="imitate"):
        controller_spec("pi_slip:cutoff_speed")
    agent = RLAgent.load(smoke_run / "best_model.zip")
    obs, actions = collect(agent, 64, 8, 0, scenario="straight_dry")
    assert obs.shape == (64, 30) and actions.shape == (64, 4)
    np.testing.assert_allclose(actions, agent.predict(obs)[0], atol=1e-6)  # labels: the policy's own actions
    out = train("ppo", scenario="straight_dry", timesteps=1, num_envs=8, out=tmp_path / "ft", eval_freq=0,
                checkpoint_freq=0, progress=False, init=smoke_run / "best_model.zip",
                imitate="sliding_mode:target_slip=0.1", imitate_scenario="straight_wet", imitate_steps=256,
                retain_steps=256, env_id=abs_env.ENV_ID)
    config = yaml.safe_load((out / "config.yml").read_text())
    assert config["imitate_scenario"] == "straight_wet" and config["retain_steps"] == 256
    assert RLAgent.load(out / "model.zip").predict(obs)[0].shape == (64, 4)
    with pytest.raises(ValueError, match="retain_steps"):
        train("ppo", scenario="straight_dry", timesteps=8, out=tmp_path / "x", imitate="pi_slip", retain_steps=8)
