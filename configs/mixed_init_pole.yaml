# A study of the general tuner started at the pole's BestFixed (init_action), else configs/shipped_mixed.yaml: PPO on the mixture of
# Experiments I-III, 16 robots in
# the native vector env, 400,000 env steps, with the robot's unknowns drawn (servo, friction,
# armature, gravity error, payload) and decisions applied 20 ms into each window (the defaults).
# Run: jerkadm train --config configs/mixed_init_pole.yaml --seed S (results/mixed_init_pole.json)
algo: ppo
env_id: jerkadm/Mixed-v0
n_envs: 16
vec_env: native
total_timesteps: 400000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
algo_kwargs:
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_action: models/pole/best_fixed_PoleContact-v0.json
