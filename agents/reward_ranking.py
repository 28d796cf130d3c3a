"""Does the ABS-v1 return rank stops as the score does? (``python -m agents.reward_ranking``)

Runs a fixed set of braking laws on the named scenarios through ABS-v1 (classical controllers via
``abs_env.interface.torque_to_action``), and counts, within each scenario and seed, the pairs of
runs whose scores (efficiency, 0 when unstable: ``agents.rollout.stable_efficiency``) differ by
more than ``MARGIN`` and that the return orders the same way. docs/env_card.md quotes the result.
"""

from __future__ import annotations

import argparse
import itertools
import json
from typing import Callable, Sequence

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import abs_env
from abs_env.interface import fraction_to_action, torque_to_action
from agents.controllers import make_controller

SCENARIOS = ("straight_dry", "straight_wet", "straight_snow", "straight_ice", "braking_in_turn", "split_mu",
             "mu_jump_high_low", "mu_jump_low_high")
CLASSICAL = ("no_abs", "pi_slip", "rule_based", "sliding_mode", "feedback_linearisation", "extremum_seeking")
LAWS = CLASSICAL + ("pi_slip_x0.7", "const_0.3", "const_0.6")
"""The classical controllers, pi_slip with its torque scaled by 0.7, and constant fractions of the demand."""
MARGIN = 0.005


def _law(name: str) -> Callable[[dict], np.ndarray]:
    """The v1 action of a law (one of LAWS) from the decoded observation."""
    if name.startswith("const_"):
        action = fraction_to_action(np.full(4, float(name.split("_")[1]))).astype(np.float32)
        return lambda obs: action
    base, _, scale = name.partition("_x")
    controller = make_controller(base)
    factor = float(scale) if scale else 1.0
    return lambda obs: torque_to_action(factor * controller.act(obs), obs["demand"])


def run(scenario: str, seed: int, law: str, reward_weights: dict | None = None) -> dict:
    """One episode: its return, score and metrics."""
    env = gym.make(abs_env.ENV_ID_V1, scenario=scenario, reward_weights=reward_weights)
    act = _law(law)
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(abs_env.decode_obs(obs)))
        total += float(reward)
        done = terminated or truncated
    m = info["episode_metrics"]
    score = 0.0 if m["unstable"] else float(m["efficiency"])
    return {"scenario": scenario, "seed": seed, "law": law, "return": total, "score": score,
            "efficiency": float(m["efficiency"]), "unstable": bool(m["unstable"])}


def agreement(rows: Sequence[dict], margin: float = MARGIN) -> tuple[int, int, list[tuple]]:
    """(pairs ordered alike, pairs compared, the misordered ones) within each (scenario, seed)."""
    agree = total = 0
    wrong = []
    key = lambda r: (r["scenario"], r["seed"])  # noqa: E731
    for _, group in itertools.groupby(sorted(rows, key=key), key=key):
        for a, b in itertools.combinations(list(group), 2):
            if abs(a["score"] - b["score"]) <= margin:
                continue
            total += 1
            if (a["return"] - b["return"]) * (a["score"] - b["score"]) > 0:
                agree += 1
            else:
                wrong.append((a["scenario"], a["seed"], a["law"], b["law"], round(a["score"], 3), round(b["score"], 3),
                              round(a["return"], 2), round(b["return"], 2)))
    return agree, total, wrong


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.reward_ranking", description=__doc__.split("\n")[0],
                                     allow_abbrev=False)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="episode seeds (default 0 1)")
    parser.add_argument("--reward-weights", type=json.loads, default=None,
                        help='ABS-v1 reward weights as JSON, e.g. \'{"lock": 20}\' (default: the environment\'s)')
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    cells = list(itertools.product(SCENARIOS, args.seeds, LAWS))
    rows = [run(s, seed, law, args.reward_weights) for s, seed, law in tqdm(cells, disable=args.no_progress)]
    agree, total, wrong = agreement(rows)
    print(f"pairs ordered as by score: {agree}/{total} = {100.0 * agree / max(total, 1):.1f} %")
    for w in wrong:
        print("  misordered:", *w)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
