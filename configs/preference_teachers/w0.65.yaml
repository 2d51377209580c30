# A teacher of the preference-conditioned pole tuner (docs/studies.md, results/preference_distill_pole.json):
# the shipped pole recipe (configs/shipped_pole.yaml) at the one trade-off w = 0.65 (reward w * vibration +
# (1 - w) * responsiveness, w observed), its policy's mean action starting at the BestFixed searched at w = 0.75: a
# teacher between the front's ends, for w = 0.75 (docs/studies.md).
#   jerkadm train --config configs/preference_teachers/w0.65.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  preference: 0.65
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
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
init_action: results/preference_bf/best_fixed_w0.75.json
