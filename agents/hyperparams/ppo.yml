# PPO on abs_env/ABS-v0, RL Zoo format (python -m rl_zoo3.train --algo ppo --conf-file this file).
# Reward: the lock weight is 1.5 per wheel-second (the environment's default is 0.5), the other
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
