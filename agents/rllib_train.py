"""PPO on the braking environments with RLlib's new API stack (``abs-env train --backend rllib``, docs/cluster.md).

The same YAML section as the Stable-Baselines3 route (``agents/hyperparams/ppo.yml``, ``abs_env/ABS-v1`` by default)
is mapped to RLlib's names (:data:`MAPPING`, :func:`rllib_settings`). Each env runner builds the native vector env with
``gymnasium.make_vec(ENV_ID, num_envs=n_envs, vectorization_mode="vector_entry_point")`` (one batched core, as
``abs_env.sb3.make_vec_env`` is for SB3; :func:`make_vector_env`, with empty infos: :class:`NoInfos`); with no
remote env runner (the default) the driver's local one samples.
The reward is the environment's, the observation goes through a ``MeanStdFilter`` connector where the YAML says
``normalize``, and the evaluation is the SB3 route's own (``agents.train.BrakingEval``: deterministic episodes on
named scenarios, evaluation seeds 1000+, ``agents.rollout.score``).

The policy is exported as an SB3 run folder: ``model.zip`` is an SB3 PPO ``MlpPolicy`` of the same architecture
holding the RLlib module's weights (actor and critic), ``vecnormalize.pkl`` a ``VecNormalize`` holding the filter's
statistics (:func:`copy_to_sb3`), so that ``agents.rl.RLAgent.load`` and ``abs-env evaluate --model`` take it and
act as the RLlib module's deterministic (mean) action does (:func:`rllib_actions`). A run folder holds what an SB3
run's does (``model.zip``, ``vecnormalize.pkl``, ``best_model.zip``, ``best_vecnormalize.pkl``, ``checkpoints/``,
``tb/``, ``evaluations.csv``, ``config.yml``) and ``rllib_checkpoint/``, the algorithm's own final checkpoint.

Ray and RLlib are the optional extra ``rllib`` (``pip install "abs-env[rllib]"``), imported only when used.
"""

from __future__ import annotations

import inspect
import math
import re
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
import yaml

import abs_env
from agents.train import (EVAL_SCENARIOS, INTERFACE_OF, _count, _env_kwargs, _normalize_kwargs, algorithm_kwargs,
                          check_env_id, check_evaluation, check_hyperparams, load_hyperparams, parse_kwargs,
                          run_env_kwargs)

INSTALL_HINT = 'pip install "abs-env[rllib]"'
ENV_CREATOR = "abs_env-native-vector"  # the name of make_vector_env in Ray Tune's registry of env creators
ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu", "SiLU": "silu", "Identity": "linear"}  # nn class -> fcnet_activation
#: The YAML's keys (SB3 / RL Zoo names) and what they become in RLlib's PPOConfig (docs/cluster.md).
MAPPING = {
    "n_envs": "env_runners(num_envs_per_env_runner)",
    "n_steps": "training(train_batch_size_per_learner = n_steps × n_envs); rollout_fragment_length n_steps",
    "batch_size": "training(minibatch_size)",
    "n_epochs": "training(num_epochs)",
    "gamma": "training(gamma)",
    "gae_lambda": "training(lambda_)",
    "clip_range": "training(clip_param)",
    "learning_rate": "training(lr); lin_<x> as the schedule [[0, x], [n_timesteps, 0]]",
    "ent_coef": "training(entropy_coeff)",
    "vf_coef": "training(vf_loss_coeff)",
    "max_grad_norm": "training(grad_clip, grad_clip_by='global_norm')",
    "clip_range_vf": "training(vf_clip_param); None (SB3's default) as inf",
    "normalize_advantage": "true only: RLlib standardises the advantages of each train batch",
    "policy": "MlpPolicy only: DefaultPPOTorchRLModule, vf_share_layers=False",
    "policy_kwargs.net_arch": "rl_module(model_config.fcnet_hiddens); actor and critic of one size",
    "policy_kwargs.activation_fn": "rl_module(model_config.fcnet_activation)",
    "policy_kwargs.log_std_init": "the free (state-independent) log std's initial value (free_log_std=True)",
    "policy_kwargs.ortho_init": "fcnet_kernel_initializer orthogonal_, gain √2, zero biases (the heads keep RLlib's)",
    "normalize": "env_runners(env_to_module_connector=MeanStdFilter(clip_by_value=clip_obs)); reward not scaled",
    "n_timesteps": "training stops once num_env_steps_sampled_lifetime reaches it",
    "env_kwargs": "environment(env_config): keyword arguments of gymnasium.make_vec",
}
SB3_ONLY_EXPLAINED = {
    "target_kl": "SB3 stops an update's epochs early; RLlib's PPO has no such stop (use_kl_loss is off here)",
    "use_sde": "state-dependent exploration has no RLlib counterpart",
    "wheel_shared": "the wheel-shared set-up (abs_env.wheels) trains on the SB3 route only; the RLlib route "
                    "trains one policy per vehicle (wheel_shared: false)",
}


class RLlibUnavailable(RuntimeError):
    """Ray's RLlib is not installed, or Ray could not be started."""


def require_rllib():
    """The ``ray.rllib`` module, or RLlibUnavailable naming the extra to install."""
    try:
        import ray.rllib
        import ray.rllib.algorithms.ppo  # noqa: F401  (its optional dependencies: dm_tree, lz4, ...)
    except ImportError as err:
        raise RLlibUnavailable(f"--backend rllib needs Ray's RLlib, an optional extra: {INSTALL_HINT} ({err})") from None
    return ray.rllib


def _sb3_defaults() -> dict[str, Any]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    out = {}
    for fn in (PPO.__init__, ActorCriticPolicy.__init__):
        out.update({k: p.default for k, p in inspect.signature(fn).parameters.items() if p.default is not p.empty})
    return out


def _policy_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    value = hp.get("policy_kwargs") or {}
    return parse_kwargs(value) if isinstance(value, str) else dict(value)


def vehicle_section(hp: dict[str, Any]) -> dict[str, Any]:
    """The YAML section for the RLlib route, which trains one policy per vehicle: a section with
    ``wheel_shared: true`` (the SB3 route's wheel-shared set-up) is used without it, and a line says so."""
    if hp.get("wheel_shared") is True:
        print("note: wheel_shared is a set-up of the SB3 route (abs_env.wheels); the RLlib route trains one policy "
              "per vehicle under the section's other settings", flush=True)
        return {**hp, "wheel_shared": False}
    return hp


def rllib_settings(hp: dict[str, Any], n_envs: int | None = None, total: int | None = None) -> dict[str, Any]:
    """The YAML section ``hp`` as RLlib PPO settings (:data:`MAPPING`): keys ``training`` (PPOConfig.training's
    arguments), ``model`` (DefaultModelConfig's), ``log_std_init``, ``normalize`` (None, or the MeanStdFilter's
    arguments), ``num_envs``, ``total``. A key absent from the YAML takes SB3's default, so that both routes train
    under the same values; one without an RLlib counterpart is a ValueError naming it. n_envs, total: override
    ``n_envs`` and ``n_timesteps``. Needs neither Ray nor RLlib."""
    check_hyperparams(hp)
    known = {k.split(".")[0] for k in MAPPING}
    for key in hp:
        if key not in known and not (key == "wheel_shared" and hp[key] is False):
            why = SB3_ONLY_EXPLAINED.get(key, "no RLlib counterpart here")
            raise ValueError(f"hyperparameter {key!r} of the SB3 route: {why}; the RLlib route maps "
                             f"{', '.join(sorted(known))}")
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ValueError(f"policy: the RLlib route builds an MlpPolicy's network, got {hp['policy']!r}")
    d = {**_sb3_defaults(), **algorithm_kwargs(hp)}
    if not d["normalize_advantage"]:
        raise ValueError("normalize_advantage: false has no RLlib counterpart (RLlib standardises the advantages)")
    num_envs = _count("num_envs", n_envs if n_envs is not None else hp.get("n_envs", 1), 1)
    total = _count("timesteps", total if total is not None else hp.get("n_timesteps", 1), 1)
    batch = _count("n_steps", d["n_steps"], 1) * num_envs
    minibatch = _count("batch_size", d["batch_size"], 1)
    if minibatch > batch:
        raise ValueError(f"batch_size {minibatch} is more than a rollout's n_steps × n_envs = {batch}")
    lr = hp.get("learning_rate", d["learning_rate"])
    if isinstance(lr, str):  # lin_<x>: x at the start, 0 at n_timesteps (SB3's progress_remaining)
        lr = [[0, float(re.fullmatch(r"lin_(.*)", lr).group(1))], [total, 0.0]]
    if isinstance(hp.get("clip_range"), str):
        raise ValueError(f"clip_range: RLlib's clip_param takes no schedule, got {hp['clip_range']!r}")
    training = dict(train_batch_size_per_learner=batch, minibatch_size=minibatch, num_epochs=int(d["n_epochs"]),
                    gamma=float(d["gamma"]), lambda_=float(d["gae_lambda"]), clip_param=float(d["clip_range"]),
                    lr=lr, entropy_coeff=float(d["ent_coef"]), vf_loss_coeff=float(d["vf_coef"]),
                    grad_clip=float(d["max_grad_norm"]), grad_clip_by="global_norm",
                    vf_clip_param=math.inf if d["clip_range_vf"] is None else float(d["clip_range_vf"]),
                    use_kl_loss=False)
    return {"training": training, "model": _model_config(_policy_kwargs(hp)), "num_envs": num_envs, "total": total,
            "log_std_init": float(_policy_kwargs(hp).get("log_std_init", 0.0)), "normalize": _filter_kwargs(hp)}


def _model_config(pk: dict[str, Any]) -> dict[str, Any]:
    unknown = set(pk) - {"net_arch", "activation_fn", "log_std_init", "ortho_init"}
    if unknown:
        raise ValueError(f"policy_kwargs: {sorted(unknown)} have no RLlib counterpart here; the RLlib route maps "
                         "net_arch, activation_fn, log_std_init, ortho_init")
    arch = pk.get("net_arch", [64, 64])
    if isinstance(arch, dict):
        if list(arch.get("pi", [])) != list(arch.get("vf", [])) or set(arch) - {"pi", "vf"}:
            raise ValueError(f"policy_kwargs.net_arch {arch!r}: RLlib's default module gives actor and critic one "
                             "size (a list, or pi equal to vf)")
        arch = arch["pi"]
    if not arch or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in arch):
        raise ValueError(f"policy_kwargs.net_arch must be a non-empty list of layer sizes, got {arch!r}")
    activation = pk.get("activation_fn")
    name = "Tanh" if activation is None else getattr(activation, "__name__", str(activation))
    if name not in ACTIVATIONS:
        raise ValueError(f"policy_kwargs.activation_fn: {name} has no RLlib counterpart; valid: "
                         f"{', '.join('nn.' + k for k in ACTIVATIONS)}")
    model = dict(fcnet_hiddens=list(arch), fcnet_activation=ACTIVATIONS[name], head_fcnet_hiddens=[],
                 vf_share_layers=False, free_log_std=True)
    if pk.get("ortho_init", True):
        model.update(fcnet_kernel_initializer="orthogonal_", fcnet_kernel_initializer_kwargs={"gain": math.sqrt(2)},
                     fcnet_bias_initializer="zeros_")
    return model


def _filter_kwargs(hp: dict[str, Any]) -> dict[str, Any] | None:
    norm = _normalize_kwargs(hp)
    if norm is None or not norm.get("norm_obs", True):
        return None
    return {"clip_by_value": float(norm.get("clip_obs", 10.0))}


def env_name(env_id: str) -> str:
    """The id as an env runner gives it to ``gymnasium.make_vec``: ``abs_env:<id>`` imports the package (and so
    registers the id) in a Ray worker that has not imported it."""
    return f"abs_env:{env_id}"


class NoInfos(gym.vector.VectorWrapper):
    """The vector env with empty infos. RLlib's env runner only keeps them, a list of per-environment dicts at
    every step, in the episodes it ships to the learner; the native env's (truth, estimate, scenario and episode
    metrics: docs/environment_details.md) cost more than the step itself there. Observations, rewards and the
    ends of episodes are the env's."""

    def reset(self, **kwargs):
        obs, _ = self.env.reset(**kwargs)
        return obs, {}

    def step(self, actions):
        obs, rewards, terminated, truncated, _ = self.env.step(actions)
        return obs, rewards, terminated, truncated, {}


def make_vector_env(config: dict) -> NoInfos:
    """RLlib's env creator: ``gymnasium.make_vec(config["env_id"], num_envs=config["num_envs"],
    vectorization_mode="vector_entry_point", **the other keys)``, the native vector env, with empty infos
    (:class:`NoInfos`). RLlib's env runner calls it with the env config and ``num_envs``."""
    kwargs = dict(config)
    env_id, num_envs = kwargs.pop("env_id"), kwargs.pop("num_envs", 1)
    return NoInfos(gym.make_vec(env_name(env_id), num_envs=num_envs, vectorization_mode="vector_entry_point",
                                **kwargs))


def _mean_std_filter(clip_by_value: float):
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    def build(env=None, spaces=None, device=None):
        return MeanStdFilter(clip_by_value=clip_by_value)

    return build


def ppo_config(settings: dict[str, Any], env_id: str = abs_env.ENV_ID_V1, env_kwargs: dict | None = None,
               num_env_runners: int = 0, seed: int = 0):
    """RLlib's PPOConfig (new API stack) of :func:`rllib_settings`' ``settings``: the native vector env of env_id
    through ``gymnasium.make_vec`` on each of num_env_runners env runners (0: the local one), with env_kwargs."""
    require_rllib()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    register_env(ENV_CREATOR, make_vector_env)  # in Ray's registry: every env runner finds it
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    runners: dict[str, Any] = dict(num_env_runners=num_env_runners, num_envs_per_env_runner=settings["num_envs"],
                                   gym_env_vectorize_mode="vector_entry_point")
    if settings["normalize"] is not None:
        runners["env_to_module_connector"] = _mean_std_filter(**settings["normalize"])
    return (PPOConfig()
            .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
            .framework("torch")
            .environment(ENV_CREATOR, env_config={"env_id": env_id, **_env_kwargs(dict(env_kwargs or {}))})
            .env_runners(**runners)
            .learners(num_learners=0)
            .training(**settings["training"])
            .rl_module(model_config=DefaultModelConfig(**settings["model"]))
            .reporting(metrics_num_episodes_for_smoothing=20)
            .debugging(seed=seed, log_level="WARN"))


def build_algo(settings: dict[str, Any], env_id: str = abs_env.ENV_ID_V1, env_kwargs: dict | None = None,
               num_env_runners: int = 0, seed: int = 0):
    """The PPO algorithm of :func:`ppo_config`, its free log std set to ``settings["log_std_init"]`` (RLlib starts
    it at 0) and the weights sent to the env runners. Ray must be running (``agents.ray_backend.connect``)."""
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID

    algo = ppo_config(settings, env_id, env_kwargs, num_env_runners, seed).build_algo()

    def set_log_std(learner):
        with torch.no_grad():
            learner.module[DEFAULT_MODULE_ID].pi.log_std.fill_(settings["log_std_init"])

    algo.learner_group.foreach_learner(set_log_std)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True)
    return algo


def module_state(algo) -> dict[str, np.ndarray]:
    """The learner's RLModule weights (actor and critic), by their torch names, as numpy arrays."""
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID

    path = f"{COMPONENT_LEARNER}/{COMPONENT_RL_MODULE}/{DEFAULT_MODULE_ID}"
    state = algo.learner_group.get_state(components=path)
    return {k: np.asarray(v) for k, v in state[COMPONENT_LEARNER][COMPONENT_RL_MODULE][DEFAULT_MODULE_ID].items()}


def observation_filter(algo):
    """The MeanStdFilter of the driver's env runner (merged over every env runner after each iteration) as
    ``ray.rllib.utils.filter.MeanStdFilter`` (call it with ``update=False``), or None if there is none."""
    from ray.rllib.utils.filter import MeanStdFilter, RunningStat

    state = algo.env_runner.get_state(components="env_to_module_connector").get("env_to_module_connector", {})
    if "MeanStdFilter" not in state:
        return None
    (agent,) = state["MeanStdFilter"].values()
    f = MeanStdFilter(np.asarray(agent["shape"]), demean=agent["de_mean_to_zero"],
                      destd=agent["de_std_to_one"], clip=agent["clip_by_value"])
    (stat,) = agent["running_stats"]
    f.running_stats = RunningStat.from_state(stat)
    return f


def rllib_actions(algo, obs: np.ndarray) -> np.ndarray:
    """The actions RLlib's env runner sends the environment without exploration, for raw observations (N, obs):
    the filter's normalised observation, the driver's env-runner module's deterministic (mean) action, unsquashed
    and clipped to the action space as RLlib's module-to-env connector does."""
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.utils.spaces.space_utils import unsquash_action

    f, module = observation_filter(algo), algo.get_module()
    z = np.asarray(obs, dtype=np.float32) if f is None else f(np.asarray(obs, dtype=np.float32), update=False)
    with torch.no_grad():
        out = module.forward_inference({Columns.OBS: torch.as_tensor(z)})
        dist = module.get_inference_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
        mean = dist.to_deterministic().sample().numpy()
    return unsquash_action(mean, module.action_space)


def sb3_twin(hp: dict[str, Any], env_id: str, env_kwargs: dict, num_envs: int, seed: int = 0):
    """An SB3 PPO MlpPolicy (the YAML's hyperparameters, on ``abs_env.sb3.make_vec_env``; under a VecNormalize with
    epsilon 0 if the YAML normalises) to receive an RLlib module's weights. A bad environment keyword is a
    ValueError here, before Ray starts."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from abs_env.sb3 import make_vec_env

    try:
        venv = make_vec_env(num_envs=num_envs, seed=seed, interface=INTERFACE_OF[env_id], **_env_kwargs(env_kwargs))
    except TypeError as err:
        raise ValueError(f"env_kwargs: {err}") from None
    norm = _normalize_kwargs(hp)
    if norm is not None:  # epsilon 0: the exported var carries the filter's (std + 1e-8)² itself
        venv = VecNormalize(venv, **{**norm, "epsilon": 0.0, "training": False})
    return PPO(env=venv, seed=seed, device="cpu", verbose=0, **algorithm_kwargs(hp))


def copy_to_sb3(algo, model) -> None:
    """Copy the learner's RLModule weights into the SB3 PPO ``model`` (:func:`sb3_twin`), layer for layer: actor
    encoder -> ``mlp_extractor.policy_net``, critic encoder -> ``value_net`` of the extractor, pi head ->
    ``action_net``, vf head -> ``value_net``, the free log std -> ``log_std``; and the driver's observation filter
    into the model's VecNormalize: mean, var = (std + 1e-8)² with epsilon 0 (so that VecNormalize's
    (x - mean) / sqrt(var + epsilon) is the filter's (x - mean) / (std + 1e-8)), clip_obs, count."""
    import torch
    from ray.rllib.utils.filter import SMALL_NUMBER

    state = module_state(algo)

    def linears(prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
        names = sorted({k[: -len(".weight")] for k in state if k.startswith(prefix) and k.endswith(".weight")},
                       key=lambda k: [int(p) if p.isdigit() else p for p in k.split(".")])
        return [(state[n + ".weight"], state[n + ".bias"]) for n in names]

    policy = model.policy
    pairs = [(linears("encoder.actor_encoder."), [m for m in policy.mlp_extractor.policy_net if hasattr(m, "weight")]),
             (linears("encoder.critic_encoder."), [m for m in policy.mlp_extractor.value_net if hasattr(m, "weight")]),
             (linears("pi."), [policy.action_net]), (linears("vf."), [policy.value_net])]
    with torch.no_grad():
        for source, target in pairs:
            if len(source) != len(target):
                raise ValueError(f"export: {len(source)} RLlib layers against {len(target)} SB3 layers")
            for (w, b), layer in zip(source, target):
                if tuple(w.shape) != tuple(layer.weight.shape):
                    raise ValueError(f"export: RLlib layer {w.shape} against SB3 layer {tuple(layer.weight.shape)}")
                layer.weight.copy_(torch.as_tensor(w))
                layer.bias.copy_(torch.as_tensor(b))
        policy.log_std.copy_(torch.as_tensor(state["pi.log_std"]))
    vn, f = model.get_vec_normalize_env(), observation_filter(algo)
    if (vn is None) != (f is None):
        raise ValueError("export: the YAML's normalize and the algorithm's observation filter disagree")
    if vn is not None:
        stat = f.running_stats
        vn.obs_rms.mean = np.asarray(stat.mean, dtype=np.float64).copy()
        vn.obs_rms.var = (np.asarray(stat.std, dtype=np.float64) + SMALL_NUMBER) ** 2
        vn.obs_rms.count = float(stat.n)
        vn.clip_obs, vn.epsilon = float(f.clip), 0.0


def export(algo, model, folder: str | Path, name: str = "model") -> Path:
    """:func:`copy_to_sb3`, then ``<folder>/<name>.zip`` and its VecNormalize file beside it (``vecnormalize.pkl``
    for ``model``, ``rl_model_vecnormalize_<N>_steps.pkl`` for ``rl_model_<N>_steps``: agents.rl.vecnormalize_beside).
    Returns the model file."""
    from agents.rl import vecnormalize_beside

    copy_to_sb3(algo, model)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.zip"
    model.save(path)
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(vecnormalize_beside(path)))
    return path


def steps_sampled(result: dict) -> int:
    """Environment steps sampled so far, from an ``algo.train()`` result."""
    return int(result.get("num_env_steps_sampled_lifetime") or result["env_runners"]["num_env_steps_sampled_lifetime"])


def _last_checkpoint(folder: Path) -> tuple[Path, int] | None:
    found = [(int(m.group(1)), p) for p in folder.glob("rllib_*_steps")
             if (m := re.fullmatch(r"rllib_(\d+)_steps", p.name)) and (p / "rllib_checkpoint.json").is_file()]
    return (max(found)[1], max(found)[0]) if found else None


def train(scenario: str | None = None, timesteps: int | None = None, seed: int = 0, num_envs: int | None = None,
          out: str | Path | None = None, resume: bool = False, hyperparams: str | Path | None = None,
          eval_freq: int = 500_000, eval_seeds: int = 2, eval_scenarios: Sequence[str] = EVAL_SCENARIOS,
          checkpoint_freq: int = 1_000_000, progress: bool = True, command: str | None = None, threads: int = 1,
          env_id: str = abs_env.ENV_ID_V1, num_env_runners: int = 0, num_cpus: int | None = None,
          address: str | None = None) -> Path:
    """Train PPO with RLlib; returns the run folder (default ``runs/train-rllib-<scenario>-seed<seed>``).

    Arguments as :func:`agents.train.train` (PPO only; no imitation or init), and num_env_runners: remote env
    runners, each with its own vector env of num_envs (0: the driver's local env runner samples); num_cpus: the
    embedded Ray's CPUs (default all); address: join the Ray cluster there instead (agents.ray_backend.connect).
    Everything is checked, and the SB3 twin built, before Ray starts or the run folder is made."""
    from agents.harness import check_backend, check_writable
    from agents.rollout import threads_limited

    require_rllib()
    check_backend("ray", address, num_cpus)
    hp = vehicle_section(load_hyperparams("ppo", hyperparams, check_env_id(env_id)))
    env_kwargs = run_env_kwargs(hp, scenario)
    settings = rllib_settings(hp, num_envs, timesteps)
    seed, threads = _count("seed", seed, 0), _count("threads", threads, 1)
    num_env_runners = _count("num_env_runners", num_env_runners, 0)
    eval_freq, checkpoint_freq = _count("eval_freq", eval_freq, 0), _count("checkpoint_freq", checkpoint_freq, 0)
    eval_seeds, eval_scenarios = check_evaluation(eval_seeds, eval_scenarios) if eval_freq else (range(0), ())
    label = env_kwargs.get("scenario", "straight_dry")
    out = Path(out) if out else Path("runs") / f"train-rllib-{label if isinstance(label, str) else 'mix'}-seed{seed}"
    check_writable(out)
    last = _last_checkpoint(out / "checkpoints") if resume else None
    if resume and last is None:
        raise ValueError(f"resume: no RLlib checkpoint (rllib_<N>_steps/) in {out / 'checkpoints'}")
    from agents.ray_backend import RayUnavailable, connect

    with threads_limited(threads):
        model = sb3_twin(hp, env_id, env_kwargs, settings["num_envs"], seed)
        try:
            with connect(address, num_cpus) as cluster:
                if progress:
                    print(cluster.line(), flush=True)
                return _run(model, hp, settings, env_id, env_kwargs, num_env_runners, seed, out, last, eval_freq,
                            eval_seeds, eval_scenarios, checkpoint_freq, progress,
                            command or " ".join(sys.argv))
        except RayUnavailable as err:
            raise RLlibUnavailable(str(err).replace("--backend ray", "--backend rllib")) from None


def _run(model, hp, settings, env_id, env_kwargs, num_env_runners, seed, out, last, eval_freq, eval_seeds,
         eval_scenarios, checkpoint_freq, progress, command) -> Path:
    """The body of :func:`train` on a running Ray, with validated arguments."""
    from stable_baselines3.common.logger import configure

    from agents.train import BrakingEval

    algo = build_algo(settings, env_id, env_kwargs, num_env_runners, seed)
    done = 0
    if last is not None:
        algo.restore_from_path(str(last[0].resolve()))
        done = last[1]
        print(f"resuming from {last[0]} ({done} steps)", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yml").write_text(yaml.safe_dump({
        "algo": "ppo", "backend": "rllib", "env_id": env_id, "hyperparams": hp, "env_kwargs": env_kwargs,
        "timesteps": settings["total"], "num_envs": settings["num_envs"], "num_env_runners": num_env_runners,
        "seed": seed, "rllib": {k: v for k, v in settings.items() if k not in ("num_envs", "total")},
        "command": command}, sort_keys=False))
    model.set_logger(configure(str(out / "tb" / "rllib_ppo"), ["tensorboard", "csv"]))
    model.num_timesteps = done
    evaluation = None
    if eval_freq:
        evaluation = BrakingEval(out, eval_freq, eval_scenarios, eval_seeds, env_kwargs)
        evaluation.init_callback(model)
        evaluation.on_training_start({}, {})
    next_checkpoint = (done // checkpoint_freq + 1) * checkpoint_freq if checkpoint_freq else None
    start, start_steps = time.perf_counter(), done
    try:
        while done < settings["total"]:
            result = algo.train()
            done = steps_sampled(result)
            model.num_timesteps = done
            runners = result.get("env_runners", {})
            rate = (done - start_steps) / max(time.perf_counter() - start, 1e-9)
            for key in ("episode_return_mean", "episode_len_mean"):
                if key in runners:
                    model.logger.record(f"rllib/{key}", float(runners[key]))
            model.logger.record("time/fps", rate)
            if progress:
                ret = runners.get("episode_return_mean", float("nan"))
                print(f"[rllib] iteration {result['training_iteration']}: {done} steps, {rate:.0f} steps/s, "
                      f"episode return {ret:.3f}", flush=True)
            if evaluation is not None and done >= evaluation.next_at:
                copy_to_sb3(algo, model)
                evaluation.on_step()
            if next_checkpoint is not None and done >= next_checkpoint:
                algo.save_to_path(str((out / "checkpoints" / f"rllib_{done}_steps").resolve()))
                export(algo, model, out / "checkpoints", f"rl_model_{done}_steps")
                next_checkpoint = (done // checkpoint_freq + 1) * checkpoint_freq
            model.logger.dump(done)
        export(algo, model, out)
        algo.save_to_path(str((out / "rllib_checkpoint").resolve()))
    finally:
        algo.stop()
        model.get_env().close()
    return out


SB3_FLAGS = ("--imitate", "--imitate-steps", "--imitate-scenario", "--retain-steps", "--init")


def train_from_args(parser, args, argv: Sequence[str]) -> None:
    """``abs-env train --backend rllib``: the parsed arguments of ``agents.rl_cli.train`` on :func:`train`; a flag
    that does not apply (``--algo sac``, the SB3 route's imitation and init flags) or a bad value is the parser's
    error (exit status 2), before anything starts or is made."""
    import shlex

    from agents.ray_backend import RayUnavailable

    if args.algo != "ppo":
        parser.error(f"--backend rllib trains PPO only, got --algo {args.algo}")
    given = [f for f in SB3_FLAGS if any(a == f or a.startswith(f + "=") for a in argv)]
    if given:
        parser.error(f"{given[0]} goes with --backend sb3: the RLlib route trains from scratch")
    try:
        out = train(args.scenario, args.timesteps, args.seed, args.num_envs, args.out, args.resume, args.hyperparams,
                    args.eval_freq, args.eval_seeds, [s for s in args.eval_scenarios.split(",") if s],
                    args.checkpoint_freq, not args.no_progress, "abs-env train " + shlex.join(argv), args.threads,
                    args.env, args.num_env_runners or 0, args.num_cpus, args.address)
    except (ValueError, RLlibUnavailable, RayUnavailable) as err:
        parser.error(str(err))
    print(f"Model written to {out}/model.zip (vecnormalize.pkl: the RLlib policy as an SB3 PPO; rllib_checkpoint/, "
          "best_model.zip, checkpoints/, tb/, evaluations.csv)")
