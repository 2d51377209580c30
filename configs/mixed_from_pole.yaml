# A study of the general tuner fine-tuned from the first-stage pole tuner (models/pole_base; init_from: its weights and its
# VecNormalize statistics), else configs/shipped_mixed.yaml: PPO on the mixture of Experiments I-III,
# 16 robots in the native vector env, 400,000 env steps, with the robot's unknowns drawn (servo,
# friction, armature, gravity error, payload) and decisions applied 20 ms into each window (the
# defaults). The shipped general tuner loses to the pole's BestFixed on every training seed, while
# the pole's own tuner beats it: this asks whether a general tuner that starts from the pole's
# keeps that and learns the hand and the circle.
# Run: jerkadm train --config configs/mixed_from_pole.yaml --seed S (results/mixed_from_pole.json)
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
init_from: models/pole_base
