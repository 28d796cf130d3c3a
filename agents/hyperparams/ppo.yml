# PPO, RL Zoo format (python -m rl_zoo3.train --algo ppo --env ENV_ID --conf-file this file); one
# section per environment id. abs_env/ABS-v1: training from scratch, wheel-shared (docs/rl.md). abs_env/ABS-v0:
# the fine-tune of the shipped behaviour-cloned policy (abs-env train --env abs_env/ABS-v0 --imitate ...).
abs_env/ABS-v1:
  wheel_shared: true  # abs-env train only: one law for the four wheels (abs_env.wheels); RL Zoo lacks it
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  env_kwargs:
    scenario: random
    reward_weights: {lock: 5.0, slip: 5.0}
  n_steps: 256
  batch_size: 2048
  gamma: 0.99
  gae_lambda: 0.95
  n_epochs: 10
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
# ABS-v0 reward: the lock weight is 1.5 per wheel-second (the environment's default is 0.5), the other
# weights are the defaults. gamma 0.995: a 2 s horizon, most of a stop on dry asphalt.
abs_env/ABS-v0:
  n_envs: 32
  n_timesteps: !!float 5e6
  policy: 'MlpPolicy'
  normalize: true
  env_kwargs:
    scenario: random
    reward_weights: {distance: 1.0, lock: 1.5, yaw: 1.0, jerk: 0.01}
  n_steps: 256
  batch_size: 2048
  gamma: 0.995
  gae_lambda: 0.95
  n_epochs: 5
  learning_rate: !!float 5e-5
  ent_coef: 0.0
  clip_range: 0.1
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.5)"
