# A Circle6D tuner (Experiment III, the 6-joint circle against the surface), the circle's
# specialist: the shipped pole recipe on jerkadm/Circle6D-v0 with the env's standard draws, its
# policy's mean action starting at Circle6D's shipped BestFixed (models/mixed, 400,000 env steps
# of search). A teacher for the general tuner's distillation (jerkadm distill), where the
# general tuner trained on the mixture stays within the noise of Circle6D's BestFixed.
# Train one: jerkadm train --config configs/shipped_circle.yaml --seed S
algo: ppo
env_id: jerkadm/Circle6D-v0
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
init_action: models/mixed/best_fixed_Circle6D-v0.json
