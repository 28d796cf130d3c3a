# The shipped braking policy (agents.rl.load_pretrained()): model.zip + vecnormalize.pkl.
algo: ppo
policy: MlpPolicy, net_arch [64, 64], tanh
observation: estimator-fed (obs_mode estimated, estimator srekf), VecNormalize statistics in vecnormalize.pkl
training_scenario: random
command: >-
  abs-env train --algo ppo --scenario random --timesteps 5000000 --seed 0
  --imitate sliding_mode --imitate-steps 300000 --out runs/ppo-random-s0-b --no-progress
hyperparams: agents/hyperparams/ppo.yml
initialisation: behaviour cloning of sliding_mode on 300,000 noisy closed-loop steps (mse 0.0033)
selected: best_model.zip of that run, the evaluation callback's best score, at 1,500,000 PPO steps
stopped: by hand at 4,500,000 steps, the evaluation score having fallen since 1,500,000
curve: python -m agents.curve runs/ppo-random-s0-b --mark 1500000 --out docs/rl_training_curve.png
