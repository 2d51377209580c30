# The preference-conditioned pole tuner (docs/studies.md, results/preference_front_pole.json):
# configs/narrow_robot_pole.yaml over a random trade-off w per episode (reward w * vibration +
# (1 - w) * responsiveness, w observed), started at the shipped BestFixed; compared at
# w = 0, 0.25, 0.5, 0.75, 1 with a BestFixed searched at each w (scripts/preference_study.py).
#   jerkadm train --config configs/preference_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs: {preference: random}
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
