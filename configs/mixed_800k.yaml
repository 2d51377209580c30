# The general tuner's budget study (docs/studies.md, results/mixed_800k.json): each training seed of the
# shipped general tuner (configs/shipped_mixed.yaml, 400,000 env steps) trained 400,000 env steps more
# from its weights and VecNormalize statistics (with a fresh optimizer), 800,000 in all. The shipped one loses to the
# pole's BestFixed on every seed and to Circle6D's on two of three; each task gets a third of the
# episodes, so a third of the pole tuner's experience. The seeds start from the shipped runs:
#   jerkadm train --config configs/mixed_800k.yaml --seed 0 --init-from models/mixed
#   jerkadm train --config configs/mixed_800k.yaml --seed 1 --init-from results/ship_runs/mixed_s1
#   jerkadm train --config configs/mixed_800k.yaml --seed 2 --init-from results/ship_runs/mixed_s2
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
