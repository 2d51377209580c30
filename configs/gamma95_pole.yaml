# The discount study (docs/studies.md, results/gamma95_pole.json): configs/narrow_robot_pole.yaml with
# gamma 0.95 (a horizon of about 2 s of 0.1 s env steps) instead of 0.98 (about 5 s); everything else the same.
#   jerkadm train --config configs/gamma95_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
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
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_action: models/pole/best_fixed_PoleContact-v0.json
