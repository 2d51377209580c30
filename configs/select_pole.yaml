# The model-selection study (results/selection_pole.json, docs/studies.md): configs/scratch_pole.yaml
# with an evaluation every 20,000 env steps on the 20 VALIDATION_SEEDS episodes (never the EVAL seeds);
# the best so far is kept in runs/NAME/best/ (model, VecNormalize statistics, selection.json).
# It did not beat the last model on the EVAL seeds (mean over 3 seeds +3.44 against BestFixed, the
# last 400,000-step models +4.43), so the shipped recipe keeps eval_freq 0.
#   jerkadm train --config configs/select_pole.yaml --seed S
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
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
normalize: true
eval_freq: 20000
n_eval_episodes: 20
checkpoint_freq: 50000
progress_bar: false
