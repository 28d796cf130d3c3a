"""Behaviour-cloning initialisation of a policy from a classical controller (``abs-env train --imitate NAME``).

The controller brakes on the training environment while its executed action is perturbed by
Gaussian noise (so the data cover the states a slightly wrong policy visits, not only the
controller's own trajectory); the labels are the controller's unperturbed actions. The
policy's deterministic action is then fitted to them by mean-squared error, and the
``VecNormalize`` observation statistics are set from the same data. Reinforcement learning
goes on from there.
"""

from __future__ import annotations

import numpy as np

from abs_env.sb3 import make_vec_env
from agents.controllers import make_controller


def collect(controller: str, steps: int, num_envs: int, seed: int, noise: float = 0.1,
            **env_kwargs) -> tuple[np.ndarray, np.ndarray]:
    """(observations (steps, 30), controller actions (steps, 4)) from noisy closed-loop braking.

    steps: environment steps in all (rounded up to whole vector steps); noise: standard
    deviation of the perturbation of the executed action (action units, the range is [-1, 1]).
    """
    if steps < 1 or num_envs < 1:
        raise ValueError(f"steps and num_envs must be >= 1, got {steps}, {num_envs}")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise must be in [0, 1], got {noise}")
    venv = make_vec_env(num_envs=num_envs, seed=seed, monitor=False, **env_kwargs)
    agents = [make_controller(controller) for _ in range(num_envs)]
    rng = np.random.default_rng(seed)
    obs = venv.reset()
    observations, labels = [], []
    for _ in range(-(-steps // num_envs)):
        actions = np.stack([a.predict(o)[0] for a, o in zip(agents, obs)])
        observations.append(obs)
        labels.append(actions)
        executed = np.clip(actions + rng.normal(0.0, noise, actions.shape), -1.0, 1.0).astype(np.float32)
        obs, _, dones, _ = venv.step(executed)
        for i in np.flatnonzero(dones):
            agents[i].reset()
    venv.close()
    return np.concatenate(observations), np.concatenate(labels)


def clone(model, observations: np.ndarray, actions: np.ndarray, epochs: int = 20, batch_size: int = 1024,
          learning_rate: float = 1e-3, seed: int = 0) -> float:
    """Fit the policy's deterministic action to ``actions``; returns the final mean-squared error.

    The model's VecNormalize (if any) first takes its observation statistics from the data.
    """
    import torch

    vn = model.get_vec_normalize_env()
    if vn is not None and vn.norm_obs:
        vn.obs_rms.update(observations)
        observations = vn.normalize_obs(observations)
    policy = model.policy
    if not hasattr(policy, "get_distribution"):
        raise ValueError("imitation: only PPO policies (a Gaussian action mean) are supported")
    x = torch.as_tensor(observations, dtype=torch.float32)
    y = torch.as_tensor(actions, dtype=torch.float32)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    policy.set_training_mode(True)
    loss = torch.tensor(np.nan)
    for _ in range(epochs):
        for batch in torch.randperm(len(x), generator=generator).split(batch_size):
            predicted = policy.get_distribution(x[batch]).distribution.mean
            loss = torch.mean((predicted - y[batch]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    policy.set_training_mode(False)
    return float(loss.detach())
