# SAC on abs_env/ABS-v0, RL Zoo format (python -m rl_zoo3.train --algo sac --conf-file this file).
# Reward weights and gamma as in ppo.yml.
abs_env/ABS-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  env_kwargs:
    scenario: random
    reward_weights: {distance: 1.0, lock: 1.5, yaw: 1.0, jerk: 0.01}
  buffer_size: 300000
  learning_starts: 10000
  batch_size: 256
  gamma: 0.995
  tau: 0.01
  train_freq: 4
  gradient_steps: 4
  learning_rate: !!float 3e-4
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
