"""Training of PPO / SAC braking policies on the native vector environment (``abs-env train``).

Hyperparameters come from the RL Zoo style YAML shipped in ``agents/hyperparams/<algo>.yml``
(the section of the environment id trained on, ``abs_env/ABS-v1`` by default, or
``abs_env/ABS-v0``; the same file drives ``python -m rl_zoo3.train``). A run folder holds:

- ``model.zip`` and ``vecnormalize.pkl``: the final policy and its observation statistics;
- ``best_model.zip`` and ``best_vecnormalize.pkl``: the best one by the evaluation score;
- ``checkpoints/``: model and VecNormalize every ``checkpoint_freq`` steps (``--resume`` goes on from the last);
- ``tb/``: TensorBoard logs (training statistics and the evaluation metrics);
- ``evaluations.csv``: per evaluation and scenario the mean efficiency and worst lock time;
- ``config.yml``: the hyperparameters, environment keyword arguments and the command.

The training scenario is a name or a mix of names with weights (``ScenarioMix``): in the YAML
``scenario: {random: 0.7, split_mu: 0.3}``, on the command line ``--scenario random:0.7,split_mu:0.3``.
``init`` starts from a trained model (its weights and the VecNormalize statistics saved beside
it) instead of a fresh policy: a fine-tune, under this run's hyperparameters and reward.
"""

from __future__ import annotations

import ast
import csv
import math
import numbers
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback

import abs_env
from abs_env.scenarios import REGISTRY, RandomScenario, get_scenario
from agents.rl import ALGOS, RLAgent, _algo_class, vecnormalize_beside
from agents.rollout import evaluate, score, stable_efficiency, threads_limited

HYPERPARAMS_DIR = Path(__file__).with_name("hyperparams")
ZOO_KEYS = ("n_envs", "n_timesteps", "normalize", "env_kwargs", "wheel_shared")  # handled here, not passed on
SCHEDULED = ("learning_rate", "clip_range")
ENV_IDS = (abs_env.ENV_ID_V1, abs_env.ENV_ID)
INTERFACE_OF = {abs_env.ENV_ID: "v0", abs_env.ENV_ID_V1: "v1"}
EVAL_SCENARIOS = ("straight_dry", "straight_wet", "straight_snow", "straight_ice", "braking_in_turn", "split_mu",
                  "mu_jump_high_low", "mu_jump_low_high", "random")


@dataclass(frozen=True)
class ScenarioMix(RandomScenario):
    """Each episode draws one of several named scenarios (``names``) with probabilities ``weights``,
    then that scenario's own draw (``random`` randomises further; fixed ones differ in sensor noise).
    As for ``random``, the environment draws again where a curved start cannot be held.
    """

    name: str = "mix"
    description: str = "a weighted mix of named scenarios"
    names: tuple[str, ...] = ("random",)
    weights: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        if not self.names or len(self.names) != len(self.weights):
            raise ValueError("ScenarioMix: one weight per scenario name, at least one")
        for n in self.names:
            if n not in REGISTRY or n in ("paper", "mix"):
                raise ValueError(f"scenario mix: unknown scenario {n!r}; valid: "
                                 f"{', '.join(k for k in REGISTRY if k != 'paper')}")
        w = np.asarray(self.weights, dtype=float)
        if not (np.isfinite(w).all() and (w >= 0).all() and w.sum() > 0):
            raise ValueError(f"scenario mix: weights must be >= 0 with a positive sum, got {self.weights}")

    def sample(self, rng: np.random.Generator):
        w = np.asarray(self.weights, dtype=float)
        return get_scenario(self.names[int(rng.choice(len(w), p=w / w.sum()))]).sample(rng)


def training_scenario(value):
    """A scenario name as it is; a mix, ``{name: weight}`` or ``"name:weight,name:weight"``, as a ScenarioMix."""
    if isinstance(value, str) and ":" not in value:
        return value
    if isinstance(value, str):
        pairs = {}
        for part in value.split(","):
            name, _, weight = part.partition(":")
            try:
                pairs[name.strip()] = float(weight)
            except ValueError:
                raise ValueError(f"scenario mix {value!r}: expected name:weight,name:weight") from None
        value = pairs
    if isinstance(value, dict):
        return ScenarioMix(names=tuple(value), weights=tuple(float(w) for w in value.values()))
    return value


def _env_kwargs(env_kwargs: dict) -> dict:
    """The environment keyword arguments with a scenario mix built."""
    if "scenario" not in env_kwargs:
        return dict(env_kwargs)
    return {**env_kwargs, "scenario": training_scenario(env_kwargs["scenario"])}


def hyperparams_path(algo: str) -> Path:
    """The shipped YAML file of an algorithm (ppo or sac)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    return HYPERPARAMS_DIR / f"{algo}.yml"


def check_env_id(env_id: str) -> str:
    """env_id if it is one of ENV_IDS, else a ValueError naming them."""
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id: unknown {env_id!r}; valid: {', '.join(ENV_IDS)}")
    return env_id


def load_hyperparams(algo: str, path: str | Path | None = None, env_id: str = abs_env.ENV_ID_V1) -> dict[str, Any]:
    """The ``env_id`` section (or ``default``) of an RL Zoo hyperparameter YAML file."""
    check_env_id(env_id)
    path = Path(path) if path else hyperparams_path(algo)
    try:
        with path.open() as f:
            sections = yaml.safe_load(f)
    except OSError as err:
        raise ValueError(f"hyperparams {path}: cannot be read ({err.strerror or err})") from None
    except yaml.YAMLError as err:
        raise ValueError(f"hyperparams {path}: not valid YAML ({str(err).splitlines()[0]})") from None
    if not isinstance(sections, dict):
        raise ValueError(f"{path}: expected a mapping of env ids to hyperparameters")
    section = sections.get(env_id, sections.get("default"))
    if not isinstance(section, dict):
        raise ValueError(f"{path}: no {env_id!r} (or 'default') section")
    return dict(section)


def _schedule(value):
    """RL Zoo schedules: ``lin_<x>`` decays linearly from x to 0; numbers stay constant."""
    if isinstance(value, str):
        match = re.fullmatch(r"lin_([0-9.eE+-]+)", value)
        if not match:
            raise ValueError(f"schedule {value!r}: expected a number or 'lin_<number>'")
        start = float(match.group(1))
        return lambda progress_remaining: progress_remaining * start
    return value


def parse_kwargs(text: str, what: str = "policy_kwargs") -> dict[str, Any]:
    """``"dict(net_arch=[64, 64], log_std_init=-2.5)"`` or ``"{'net_arch': [64, 64]}"`` as a dict, without eval.

    Allowed: ``dict(key=value, ...)`` and dict literals, whose values are literals (numbers, strings, True,
    False, None, lists, tuples, nested dicts) or ``nn.<Module class>`` (an activation such as ``nn.ReLU``).
    Anything else (names, other calls, attributes, operators) is a ValueError naming ``what``.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"{what} {text!r}: not a dict(...) or {{...}} expression ({err.msg})") from None

    def bad(node, why: str) -> ValueError:
        return ValueError(f"{what} {text!r}: {why} ({ast.unparse(node)!r}); allowed: dict(key=literal, ...), "
                          "dict literals, numbers, strings, True/False/None, lists, tuples, nn.<Module>")

    def value(node):
        if isinstance(node, ast.Constant) and not isinstance(node.value, (bytes, complex, type(...))):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
                and isinstance(node.operand, ast.Constant) and isinstance(node.operand.value, (int, float)) \
                and not isinstance(node.operand.value, bool):
            return -node.operand.value if isinstance(node.op, ast.USub) else node.operand.value
        if isinstance(node, ast.List):
            return [value(e) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(value(e) for e in node.elts)
        if isinstance(node, (ast.Dict, ast.Call)):
            return mapping(node)
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
            import torch

            cls = getattr(torch.nn, node.attr, None)
            if isinstance(cls, type) and issubclass(cls, torch.nn.Module):
                return cls
            raise bad(node, "not a torch.nn module class")
        raise bad(node, "not a literal")

    def mapping(node) -> dict:
        if isinstance(node, ast.Dict):
            if any(k is None for k in node.keys):
                raise bad(node, "** unpacking is not allowed")
            keys = [value(k) for k in node.keys]
            if not all(isinstance(k, str) for k in keys):
                raise bad(node, "keys must be strings")
            return dict(zip(keys, (value(v) for v in node.values)))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" \
                and not node.args and all(k.arg is not None for k in node.keywords):
            return {k.arg: value(k.value) for k in node.keywords}
        raise bad(node, "only dict(key=value, ...) calls are allowed")

    if not isinstance(tree.body, (ast.Dict, ast.Call)):
        raise bad(tree.body, "expected dict(...) or {...}")
    return mapping(tree.body)


def algorithm_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The YAML section as keyword arguments of the SB3 algorithm (RL Zoo conventions; ``policy_kwargs``
    strings through :func:`parse_kwargs`, not eval)."""
    kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    for key in SCHEDULED:
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = parse_kwargs(kwargs["policy_kwargs"])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs


def _normalize_kwargs(hp: dict[str, Any]) -> dict[str, Any] | None:
    value = hp.get("normalize", False)
    if value is False:
        return None
    if value is True:
        kwargs = {}
    elif isinstance(value, str):
        kwargs = parse_kwargs(value, "normalize")
    elif isinstance(value, dict):
        kwargs = dict(value)
    else:
        raise ValueError(f"normalize: expected true, false, a mapping or a dict(...) string, got {value!r}")
    kwargs.setdefault("gamma", hp.get("gamma", 0.99))
    return kwargs


def _real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(float(value))


def _count(name: str, value, low: int) -> int:
    """value as an int >= low (an integral float such as YAML's 5e6 is fine); else a ValueError naming it."""
    if not _real(value) or float(value) != int(value) or int(value) < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_hyperparams(hp: dict[str, Any]) -> None:
    """The YAML section's values that SB3 would take silently or reject only when training: gamma in (0, 1],
    learning_rate >= 0 (0: weights that cannot move) and clip_range > 0, each a number or lin_<number>;
    n_envs >= 1, n_timesteps >= 1; policy_kwargs and normalize parse. A ValueError naming the key."""
    if "gamma" in hp and not (_real(hp["gamma"]) and 0 < hp["gamma"] <= 1):
        raise ValueError(f"gamma must be a number in (0, 1], got {hp['gamma']!r}")
    for key in SCHEDULED:
        if key in hp:
            value = hp[key]
            try:
                start = _schedule(value)(1.0) if isinstance(value, str) else value
            except ValueError:
                start = None
            # learning_rate 0 is allowed: a run that cannot move the weights (a fine-tune's statistics only)
            if not (_real(start) and (start > 0 or (key == "learning_rate" and start == 0))):
                low = ">= 0" if key == "learning_rate" else "> 0"
                raise ValueError(f"{key} must be {low} (a number or 'lin_<number>'), got {value!r}")
    for key in ("n_envs", "n_timesteps"):
        if key in hp:
            _count(key, hp[key], 1)
    if not isinstance(hp.get("env_kwargs") or {}, dict):
        raise ValueError(f"env_kwargs must be a mapping, got {hp['env_kwargs']!r}")
    kwargs = algorithm_kwargs(hp)
    if not isinstance(kwargs.get("policy_kwargs", {}), dict):
        raise ValueError(f"policy_kwargs must be a mapping or a dict(...) string, got {hp['policy_kwargs']!r}")
    _normalize_kwargs(hp)


class BrakingEval(BaseCallback):
    """Evaluation callback: every ``freq`` steps, deterministic episodes of the current policy on
    named scenarios; logs per scenario the mean efficiency, worst lock time, share of unstable runs
    and mean stable efficiency (an unstable run counted as 0) (TensorBoard ``eval/<scenario>/...``
    and ``evaluations.csv``) and keeps the best model by ``rollout.score``."""

    def __init__(self, out: Path, freq: int, scenarios: Sequence[str], seeds: Sequence[int], env_kwargs: dict,
                 at_start: bool = False, samples_per_step: int = 1) -> None:
        super().__init__()
        self.at_start = at_start
        self.samples = int(samples_per_step)  # SB3 samples per environment step: 4 for a wheel-shared policy
        self.out, self.freq, self.scenarios, self.seeds = out, int(freq) * self.samples, tuple(scenarios), tuple(seeds)
        self.env_kwargs = {k: v for k, v in env_kwargs.items() if k in ("tire", "estimator", "obs_mode", "action_scale")}
        self.best = self._best_so_far()
        self.next_at = 0

    def _best_so_far(self) -> float:
        """The best score in the run folder's evaluations.csv (a resumed run keeps its best model unless it
        beats it), -inf without one."""
        path = self.out / "evaluations.csv"
        if not path.is_file():
            return -np.inf
        with path.open(newline="") as f:
            scores = [float(r["score"]) for r in csv.DictReader(f)]
        return max(scores, default=-np.inf)

    def _on_training_start(self) -> None:
        self.next_at = self.num_timesteps + self.freq
        if self.at_start:
            self.run()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            self.next_at += self.freq
            self.run()
        return True

    def run(self) -> float:
        """Evaluate now; returns the score."""
        vn = self.model.get_vec_normalize_env()
        agent = RLAgent.normalised(self.model, vn)
        rows = evaluate(agent, self.scenarios, self.seeds, **self.env_kwargs)
        value = score(rows)
        path = self.out / "evaluations.csv"
        new = not path.exists()
        with path.open("a", newline="") as f:
            writer = csv.writer(f)
            if new:
                writer.writerow(["timesteps", "scenario", "efficiency", "lock_time", "unstable", "stable_efficiency",
                                 "score"])
            for sc in self.scenarios:
                g = [r for r in rows if r["scenario"] == sc]
                stats = {"efficiency": float(np.mean([r["efficiency"] for r in g])),
                         "lock_time": float(max(r["lock_time"] for r in g)),
                         "unstable": float(np.mean([r["unstable"] for r in g])),
                         "stable_efficiency": float(np.mean([stable_efficiency(r) for r in g]))}
                for key, v in stats.items():
                    self.logger.record(f"eval/{sc}/{key}", v)
                writer.writerow([self.num_timesteps // self.samples, sc, *(f"{v:.4f}" for v in stats.values()),
                                 f"{value:.4f}"])
        self.logger.record("eval/score", value)
        print(f"[eval] {self.num_timesteps // self.samples} steps: score {value:.4f}", flush=True)
        if value > self.best:
            self.best = value
            self.model.save(self.out / "best_model.zip")
            if vn is not None:
                vn.save(str(self.out / "best_vecnormalize.pkl"))
        return value


def _last_checkpoint(folder: Path) -> tuple[Path, Path | None, int] | None:
    found = []
    for p in folder.glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    if not found:
        return None
    steps, model = max(found)
    vn = folder / f"rl_model_vecnormalize_{steps}_steps.pkl"
    return model, (vn if vn.exists() else None), steps


def run_env_kwargs(hp: dict[str, Any], scenario: str | None = None) -> dict[str, Any]:
    """The YAML section's ``env_kwargs``, with ``scenario`` (if given) in place of its own; ``interface``
    there is a ValueError: the environment id chooses it."""
    env_kwargs = dict(hp.get("env_kwargs") or {})
    if "interface" in env_kwargs:
        raise ValueError("env_kwargs: 'interface' is chosen by env_id (abs_env/ABS-v0 or abs_env/ABS-v1), not a keyword")
    if scenario is not None:
        env_kwargs["scenario"] = scenario
    return env_kwargs


def check_evaluation(eval_seeds: int, eval_scenarios: str | Sequence[str]) -> tuple[range, tuple[str, ...]]:
    """The evaluation seeds, range(1000, 1000 + eval_seeds) with eval_seeds >= 1 (never the comparison's
    seeds 0-4 nor the held-out ones), and the evaluation scenarios (a name or names, at least one), checked."""
    eval_seeds = _count("eval_seeds", eval_seeds, 1)
    scenarios = (eval_scenarios,) if isinstance(eval_scenarios, str) else tuple(eval_scenarios)
    bad = [s for s in scenarios if s not in REGISTRY]
    if bad or not scenarios:
        raise ValueError(f"eval_scenarios: unknown or empty {bad}; valid: {', '.join(REGISTRY)}")
    return range(1000, 1000 + eval_seeds), scenarios


def train(algo: str = "ppo", scenario: str | None = None, timesteps: int | None = None, seed: int = 0,
          num_envs: int | None = None, out: str | Path | None = None, resume: bool = False,
          hyperparams: str | Path | None = None, eval_freq: int = 500_000, eval_seeds: int = 2,
          eval_scenarios: Sequence[str] = EVAL_SCENARIOS, checkpoint_freq: int = 1_000_000,
          progress: bool = True, command: str | None = None, threads: int = 1, imitate: str | None = None,
          imitate_steps: int = 200_000, init: str | Path | None = None, imitate_scenario: str | None = None,
          retain_steps: int = 0, env_id: str = abs_env.ENV_ID_V1) -> Path:
    """Train a policy; returns the run folder (default ``runs/train-<algo>-<scenario>-seed<seed>``).

    scenario, timesteps, num_envs: override the YAML's ``env_kwargs.scenario``, ``n_timesteps``
    and ``n_envs``; resume: continue from the last checkpoint in the run folder up to the
    same total; eval_freq, checkpoint_freq: in environment steps (0 disables); threads: torch
    and numba threads (1 suits small batches on a shared machine); imitate: a classical
    controller whose actions the new policy is first fitted to (``agents.imitation``, PPO only)
    over imitate_steps environment steps; init: a model file (``model.zip``, ``best_model.zip``
    or a checkpoint) to start from, with its VecNormalize statistics (``agents.rl.vecnormalize_beside``),
    which go on updating; the algorithm's hyperparameters are this run's. imitate_scenario: the
    scenario (or mix) of the imitation data (default: the training scenario); retain_steps (with
    init and imitate): steps of the initial policy's own actions on the training scenario added
    to the imitation data, so that the fit keeps its behaviour outside the teacher's data.
    env_id: the environment trained on (``ENV_IDS``; its section of the YAML). A section with
    ``wheel_shared: true`` (ABS-v1 only) trains one law for the four wheels on ``abs_env.wheels``
    (``n_envs`` vehicles, four samples per step); timesteps and frequencies still count vehicle steps.
    """
    cls = _algo_class(algo)
    hp = load_hyperparams(algo, hyperparams, env_id)
    check_hyperparams(hp)
    env_kwargs = run_env_kwargs(hp, scenario)
    total = _count("timesteps", timesteps if timesteps is not None else hp.get("n_timesteps", 0), 1)
    n_envs = _count("num_envs", num_envs if num_envs is not None else hp.get("n_envs", 1), 1)
    threads = _count("threads", threads, 1)
    seed = _count("seed", seed, 0)
    eval_freq, checkpoint_freq = _count("eval_freq", eval_freq, 0), _count("checkpoint_freq", checkpoint_freq, 0)
    eval_seeds, eval_scenarios = check_evaluation(eval_seeds, eval_scenarios) if eval_freq else (range(0), ())
    _env_kwargs(env_kwargs)  # a bad scenario mix fails here, before anything is built
    if init is not None:
        init = Path(init)
        if not init.is_file():
            raise ValueError(f"init: no such file {init}")
        if resume:
            raise ValueError("init and resume exclude each other (resume goes on from the run's own checkpoint)")
    retain_steps = _count("retain_steps", retain_steps, 0)
    if retain_steps and not (init is not None and imitate):
        raise ValueError("retain_steps: >= 0, and only with init and imitate (the initial policy's own actions)")
    if imitate:
        from agents.controllers import CONTROLLERS, make_controller
        from agents.imitation import controller_spec

        if algo != "ppo":
            raise ValueError("imitate: only PPO policies can be fitted to a controller's actions")
        name, params = controller_spec(imitate)
        if name not in CONTROLLERS or name == RLAgent.name:
            raise ValueError(f"imitate: unknown controller {name!r}; valid: "
                             f"{', '.join(c for c in CONTROLLERS if c != RLAgent.name)}")
        make_controller(name, **params)  # unknown parameters fail here
        imitate_steps = _count("imitate_steps", imitate_steps, 1)
    wheel = hp.get("wheel_shared", False)
    if not isinstance(wheel, bool) or (wheel and env_id != abs_env.ENV_ID_V1):
        raise ValueError(f"wheel_shared: true (only for {abs_env.ENV_ID_V1}) or false, got {wheel!r} for {env_id}")
    if wheel and imitate:
        raise ValueError("imitate: a wheel-shared policy learns from scratch (the imitation data are whole vehicles')")
    if imitate_scenario is not None:
        _env_kwargs({"scenario": imitate_scenario})
    if out is not None:
        from agents.harness import check_writable

        check_writable(Path(out))
    imitation = {"imitate": imitate, "imitate_steps": imitate_steps, "imitate_scenario": imitate_scenario,
                 "retain_steps": retain_steps}
    with threads_limited(threads):
        return _run(cls, hp, algo, env_kwargs, total, n_envs, seed, Path(out) if out else None, resume, eval_freq,
                    eval_seeds, eval_scenarios, checkpoint_freq, progress, command,
                    imitation, init, env_id)


def training_env(hp: dict[str, Any], env_id: str, n_envs: int, seed: int | None, **env_kwargs: Any):
    """The SB3 vector env a YAML section trains on, and its SB3 samples per vehicle step: the wheels
    of ``n_envs`` vehicles (``abs_env.wheels``, 4) with ``wheel_shared: true``, else ``n_envs``
    vehicles of ``env_id`` (1)."""
    from abs_env.sb3 import make_vec_env
    from abs_env.wheels import make_wheel_vec_env

    if hp.get("wheel_shared", False):
        return make_wheel_vec_env(num_vehicles=n_envs, seed=seed, **env_kwargs), 4
    return make_vec_env(num_envs=n_envs, seed=seed, interface=INTERFACE_OF[env_id], **env_kwargs), 1


def _run(cls, hp, algo, env_kwargs, total, n_envs, seed, out, resume, eval_freq, eval_seeds, eval_scenarios,
         checkpoint_freq, progress, command, imitation, init=None, env_id: str = abs_env.ENV_ID_V1) -> Path:
    """The body of :func:`train`, with validated arguments."""
    imitate, imitate_steps = imitation["imitate"], imitation["imitate_steps"]
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize

    built = _env_kwargs(env_kwargs)  # a scenario mix as a ScenarioMix
    label = built.get("scenario", "straight_dry")
    out = out if out else Path("runs") / f"train-{algo}-{label if isinstance(label, str) else 'mix'}-seed{seed}"
    from agents.harness import check_writable

    check_writable(out)
    interface = INTERFACE_OF[env_id]
    try:  # the environment's keyword arguments are checked by the core: a bad one is a ValueError here
        venv, samples = training_env(hp, env_id, n_envs, seed, **built)
    except TypeError as err:
        raise ValueError(f"env_kwargs: {err}") from None
    norm = _normalize_kwargs(hp)
    last = _last_checkpoint(out / "checkpoints") if resume else None
    if resume and last is None:
        raise ValueError(f"resume: no checkpoint in {out / 'checkpoints'}")
    if last is not None:
        model_path, vn_path, done = last
        if norm is not None:
            venv = VecNormalize.load(str(vn_path), venv) if vn_path else VecNormalize(venv, **norm)
        model = cls.load(model_path, env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        print(f"resuming from {model_path} ({done} steps)", flush=True)
    else:
        if norm is not None:
            vn_path = vecnormalize_beside(init) if init is not None else None
            if vn_path is not None and vn_path.is_file():
                venv = VecNormalize.load(str(vn_path), venv)
                venv.training = True
                print(f"observation statistics from {vn_path}", flush=True)
            else:
                venv = VecNormalize(venv, **norm)
        try:
            model = cls(env=venv, seed=seed, device="cpu", verbose=0, tensorboard_log=str(out / "tb"),
                        **algorithm_kwargs(hp))
        except (TypeError, AssertionError) as err:  # an unknown hyperparameter, or one SB3 asserts on
            raise ValueError(f"hyperparameters of {algo}: {err}") from None
        done = 0
        if init is not None:
            model.set_parameters(str(init), exact_match=True, device="cpu")
            print(f"initialised from {init}", flush=True)
        if imitate:
            from agents.imitation import clone, collect

            scen = imitation["imitate_scenario"]
            teacher_kwargs = _env_kwargs({**env_kwargs, "scenario": scen}) if scen is not None else built
            obs, actions = collect(imitate, imitate_steps, n_envs, seed, interface=interface, **teacher_kwargs)
            if imitation["retain_steps"]:
                own = RLAgent.normalised(model, model.get_vec_normalize_env())
                o2, a2 = collect(own, imitation["retain_steps"], n_envs, seed + 1, interface=interface, **built)
                obs, actions = np.concatenate([obs, o2]), np.concatenate([actions, a2])
            # from a trained policy: a gentler fit that keeps its observation statistics
            fit = dict(epochs=15, learning_rate=3e-4, update_stats=False) if init is not None else {}
            mse = clone(model, obs, actions, seed=seed, **fit)
            print(f"imitation of {imitate}: {len(obs)} samples, mse {mse:.4g}", flush=True)
    out.mkdir(parents=True, exist_ok=True)  # only now: a configuration refused above leaves no folder
    (out / "config.yml").write_text(yaml.safe_dump({
        "algo": algo, "env_id": env_id, "hyperparams": hp, "env_kwargs": env_kwargs, "timesteps": total,
        "num_envs": n_envs,
        "seed": seed, "imitate": imitate, "imitate_steps": imitate_steps if imitate else None,
        "init": str(init) if init is not None else None,
        "imitate_scenario": imitation["imitate_scenario"] if imitate else None,
        "retain_steps": imitation["retain_steps"] or None,
        "command": command or " ".join(sys.argv)}, sort_keys=False))
    callbacks = []
    if checkpoint_freq:
        callbacks.append(CheckpointCallback(max(1, checkpoint_freq // n_envs), str(out / "checkpoints"),
                                            save_vecnormalize=norm is not None))
    if eval_freq:
        callbacks.append(BrakingEval(out, eval_freq, eval_scenarios, eval_seeds, env_kwargs,
                                     at_start=bool(imitate or init), samples_per_step=samples))
    model.learn(max(0, samples * total - done), callback=CallbackList(callbacks), progress_bar=progress,
                reset_num_timesteps=last is None, tb_log_name=algo)
    model.save(out / "model.zip")
    if norm is not None:
        model.get_vec_normalize_env().save(str(out / "vecnormalize.pkl"))
    venv.close()
    return out
