"""Ray Tune over the PPO hyperparameters of the shipped YAML, on the evaluation score (``python -m agents.rllib_tune``).

Each trial trains PPO with RLlib (``agents.rllib_train``: the YAML section of ``--env``, ``abs_env/ABS-v1`` by default,
with the trial's values of :data:`SEARCH_SPACE` in place of the YAML's) for ``--iterations`` RLlib iterations and,
every ``--eval-every`` iterations and after the last, evaluates the policy as ``abs-env train`` does
(``agents.train.BrakingEval``: deterministic episodes on the evaluation scenarios, evaluation seeds 1000+) and
reports its ``score`` (``agents.rollout.score``: mean stable efficiency over the scenarios), the metric Tune
maximises, with the policy as the trial's checkpoint (``model.zip`` + ``vecnormalize.pkl``, which
``abs-env evaluate --model`` takes). The search is random (Tune's basic variant generator over the space);
``--scheduler asha`` (the default) stops the trials that trail at each rung of evaluations, ``fifo`` runs every
trial to the end. Each trial runs in one CPU's slot with the driver's env runner (no remote env runners).

The experiment folder (``--out``, default ``runs/tune-<time>``) holds Tune's trial folders (each with its
``evaluations.csv``, ``best_model.zip`` and checkpoints), ``results.csv`` (a row per trial: its values, last score,
iterations, steps, checkpoint) and ``best.yml`` (the best trial's values and the YAML section they make).
"""

from __future__ import annotations

import argparse
import csv
import math
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

import yaml

import abs_env
from agents.train import EVAL_SCENARIOS, ENV_IDS, _count, check_evaluation, load_hyperparams

#: The search space, in the YAML's (SB3's) names: (kind, arguments) of ray.tune's sampling functions.
SEARCH_SPACE: dict[str, tuple[str, tuple]] = {
    "learning_rate": ("loguniform", (1e-5, 1e-3)),
    "clip_range": ("uniform", (0.1, 0.3)),
    "gamma": ("choice", ([0.98, 0.99, 0.995],)),
    "ent_coef": ("choice", ([0.0, 1e-4, 1e-3],)),
}
SCHEDULERS = ("asha", "fifo")


def search_space() -> dict[str, Any]:
    """:data:`SEARCH_SPACE` as ray.tune sampling domains."""
    from ray import tune

    return {key: getattr(tune, kind)(*args) for key, (kind, args) in SEARCH_SPACE.items()}


def trial_hyperparams(config: dict[str, Any]) -> dict[str, Any]:
    """The YAML section a trial trains under: the experiment's, with the trial's sampled values in place."""
    return {**config["hp"], **{k: config[k] for k in SEARCH_SPACE if k in config}}


def trial(config: dict[str, Any]) -> None:
    """One Tune trial (a function trainable): train, evaluate every ``eval_every`` iterations and after the last,
    report ``score`` with the policy as checkpoint."""
    from ray import tune
    from stable_baselines3.common.logger import Logger

    from agents.rllib_train import build_algo, copy_to_sb3, rllib_settings, sb3_twin, steps_sampled
    from agents.rollout import threads_limited
    from agents.train import BrakingEval

    hp = trial_hyperparams(config)
    batch = rllib_settings(hp, config["num_envs"])["training"]["train_batch_size_per_learner"]
    settings = rllib_settings(hp, config["num_envs"], config["iterations"] * batch)  # a lin_ rate ends at the last
    env_id, env_kwargs, seed = config["env_id"], dict(hp.get("env_kwargs") or {}), config["seed"]
    trial_dir = Path(tune.get_context().get_trial_dir())
    with threads_limited(1):
        model = sb3_twin(hp, env_id, env_kwargs, settings["num_envs"], seed)
        model.set_logger(Logger(folder=None, output_formats=[]))
        evaluation = BrakingEval(trial_dir, 1, config["eval_scenarios"], config["eval_seeds"], env_kwargs)
        evaluation.init_callback(model)
        algo = build_algo(settings, env_id, env_kwargs, 0, seed)
        try:
            for it in range(1, config["iterations"] + 1):
                steps = steps_sampled(algo.train())
                if it % config["eval_every"] and it != config["iterations"]:
                    continue
                copy_to_sb3(algo, model)
                model.num_timesteps = evaluation.num_timesteps = steps
                value = evaluation.run()
                with tempfile.TemporaryDirectory() as folder:
                    model.save(Path(folder) / "model.zip")
                    if model.get_vec_normalize_env() is not None:
                        model.get_vec_normalize_env().save(str(Path(folder) / "vecnormalize.pkl"))
                    tune.report({"score": value, "iterations": it, "env_steps": steps},
                                checkpoint=tune.Checkpoint.from_directory(folder))
        finally:
            algo.stop()
            model.get_env().close()


def experiment(hp: dict[str, Any], trials: int, iterations: int, eval_every: int, scheduler: str = "asha",
               env_id: str = abs_env.ENV_ID_V1, num_envs: int | None = None,
               eval_scenarios: Sequence[str] = EVAL_SCENARIOS, eval_seeds: int = 2, seed: int = 0) -> dict[str, Any]:
    """The checked settings of an experiment over the YAML section ``hp`` (ValueError naming a bad one; the
    section is mapped to RLlib with each corner of the search space): ``trials``, ``scheduler`` and the trials'
    fixed ``config``. Needs neither Ray nor RLlib."""
    from agents.rllib_train import rllib_settings

    trials, iterations = _count("trials", trials, 1), _count("iterations", iterations, 1)
    eval_every = _count("eval_every", eval_every, 1)
    seeds, eval_scenarios = check_evaluation(eval_seeds, eval_scenarios)
    if scheduler not in SCHEDULERS:
        raise ValueError(f"scheduler: unknown {scheduler!r}; valid: {', '.join(SCHEDULERS)}")
    for key, (kind, args) in SEARCH_SPACE.items():
        for value in (args[0] if kind == "choice" else args):
            rllib_settings({**hp, key: value}, num_envs)
    config = {"hp": hp, "env_id": env_id, "num_envs": rllib_settings(hp, num_envs)["num_envs"],
              "iterations": iterations, "eval_every": eval_every, "eval_scenarios": eval_scenarios,
              "eval_seeds": list(seeds), "seed": _count("seed", seed, 0)}
    return {"trials": trials, "scheduler": scheduler, "evaluations": math.ceil(iterations / eval_every),
            "config": config}


def build(settings: dict[str, Any], out: Path, progress: bool = True):
    """The Tuner of an :func:`experiment` (nothing runs until its ``fit()``): ``trials`` samples of
    :func:`search_space`, one CPU each, ASHA over the rungs of evaluations or FIFO, the experiment in ``out``."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler, FIFOScheduler

    chosen = (ASHAScheduler(time_attr="training_iteration", max_t=settings["evaluations"], grace_period=1,
                            reduction_factor=2) if settings["scheduler"] == "asha" else FIFOScheduler())
    return tune.Tuner(
        tune.with_resources(trial, {"cpu": 1}), param_space={**settings["config"], **search_space()},
        tune_config=tune.TuneConfig(metric="score", mode="max", num_samples=settings["trials"], scheduler=chosen),
        run_config=tune.RunConfig(name=out.name, storage_path=str(out.resolve().parent), verbose=1 if progress else 0,
                                  checkpoint_config=tune.CheckpointConfig(num_to_keep=1)))


def write_results(results, out: Path, hp: dict[str, Any]) -> dict[str, Any] | None:
    """``results.csv`` (a row per trial) and ``best.yml`` of a ResultGrid; returns the best row (None if no
    trial reported a score)."""
    rows = []
    for r in results:
        if r.metrics is None or "score" not in r.metrics:
            continue
        rows.append({**{k: r.config[k] for k in SEARCH_SPACE}, "score": r.metrics["score"],
                     "iterations": r.metrics["iterations"], "env_steps": r.metrics["env_steps"],
                     "checkpoint": r.checkpoint.path if r.checkpoint else ""})
    rows.sort(key=lambda row: -row["score"])
    with (out / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, [*SEARCH_SPACE, "score", "iterations", "env_steps", "checkpoint"])
        writer.writeheader()
        writer.writerows(rows)
    if not rows:
        return None
    best = rows[0]
    values = {k: float(best[k]) for k in SEARCH_SPACE}
    (out / "best.yml").write_text(yaml.safe_dump({"score": float(best["score"]), "values": values,
                                                  "checkpoint": best["checkpoint"], "hyperparams": {**hp, **values}},
                                                 sort_keys=False))
    return best


def main(argv: list[str] | None = None) -> None:
    """``python -m agents.rllib_tune [--trials N] [--iterations N] [--eval-every N] [--scheduler asha|fifo] ...``"""
    from agents.ray_backend import RayUnavailable, connect
    from agents.rllib_train import RLlibUnavailable, require_rllib, vehicle_section

    p = argparse.ArgumentParser(prog="python -m agents.rllib_tune", allow_abbrev=False,
                                description="Ray Tune over the PPO hyperparameters (RLlib), on the evaluation score.")
    p.add_argument("--trials", type=int, default=8, help="sampled configurations (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=20, help="RLlib iterations per trial (default: %(default)s)")
    p.add_argument("--eval-every", type=int, default=5, help="iterations between evaluations (default: %(default)s)")
    p.add_argument("--scheduler", choices=SCHEDULERS, default="asha")
    p.add_argument("--env", choices=ENV_IDS, default=ENV_IDS[0], help="environment id and YAML section")
    p.add_argument("--hyperparams", type=Path, help="RL Zoo YAML file (default: agents/hyperparams/ppo.yml)")
    p.add_argument("--scenario", help="training scenario (default: the YAML's)")
    p.add_argument("--num-envs", type=int, help="environments of the env runner (default: the YAML's n_envs)")
    p.add_argument("--n-steps", type=int, help="steps per environment and iteration (default: the YAML's)")
    p.add_argument("--batch-size", type=int, help="minibatch size (default: the YAML's)")
    p.add_argument("--eval-scenarios", default=",".join(EVAL_SCENARIOS), help="comma-separated scenario names")
    p.add_argument("--eval-seeds", type=int, default=2, help="seeds per evaluation scenario (1000, 1001, ...)")
    p.add_argument("--seed", type=int, default=0, help="the seed of every trial")
    p.add_argument("--num-cpus", type=int, help="the embedded Ray's CPUs, one trial on each (default: all)")
    p.add_argument("--address", help="join the Ray cluster at this address instead (HOST:6379, or auto)")
    p.add_argument("--out", type=Path, help="experiment folder (default runs/tune-<time>)")
    args = p.parse_args(argv)
    try:
        require_rllib()
        from agents.harness import check_backend, check_writable

        check_backend("ray", args.address, args.num_cpus)
        hp = vehicle_section(load_hyperparams("ppo", args.hyperparams, args.env))
        overrides = {"n_steps": args.n_steps, "batch_size": args.batch_size}
        hp.update({k: v for k, v in overrides.items() if v is not None})
        if args.scenario is not None:
            hp["env_kwargs"] = {**(hp.get("env_kwargs") or {}), "scenario": args.scenario}
        out = args.out or Path("runs") / time.strftime("tune-%Y%m%d-%H%M%S")
        check_writable(out)
        settings = experiment(hp, args.trials, args.iterations, args.eval_every, args.scheduler, args.env,
                              args.num_envs, [s for s in args.eval_scenarios.split(",") if s], args.eval_seeds,
                              args.seed)
        with connect(args.address, args.num_cpus) as cluster:
            print(cluster.line(), flush=True)
            results = build(settings, out).fit()
    except (ValueError, RLlibUnavailable, RayUnavailable) as err:
        p.error(str(err))
    best = write_results(results, out, hp)
    if best is None:
        raise SystemExit(f"no trial reported a score; see the trials' errors under {out}")
    print(f"best score {best['score']:.4f}: " + ", ".join(f"{k}={best[k]:.4g}" for k in SEARCH_SPACE))
    print(f"Results in {out}/ (results.csv, best.yml); the best policy: abs-env evaluate --model "
          f"{best['checkpoint']}/model.zip")


if __name__ == "__main__":
    main()
