# The network-size study (docs/studies.md, results/net256_pole.json): configs/scratch_pole.yaml with
# 256x256 policy and value networks instead of 64x64; everything else the same.
#   jerkadm train --config configs/net256_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
n_envs: 16
vec_env: native
total_timesteps: 400000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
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
