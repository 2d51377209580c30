# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 13): the shipped pole recipe at the one trade-off w = 0.75 (w observed). It keeps
# its deployed tuner's mean responsiveness cost at most 0.95 x BestFixed(0.75)'s, both measured on the same
# 16 training episodes (every fourth rollout), while it lowers vibration: the reward's weights move to
# keep it. The goal: both costs at or below BestFixed(0.75)'s.
# Local: a fifth of c0.75.yaml's step size (learning_rate) and of its exploration (log_std_init -2.6), half
# its env steps, so that it improves BestFixed(0.75) where it stands instead of leaving it for an end.
# Its policy's mean action starts at BestFixed(0.75) (results/preference_bf/).
#   jerkadm train --config configs/preference_teachers/c0.75_local.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  preference: 0.75
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
n_envs: 16
vec_env: native
total_timesteps: 200000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [64, 64], log_std_init: -2.6}
algo_kwargs:
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.00006
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_action: results/preference_bf/best_fixed_w0.75.json
constraint: {cost: responsiveness, reference: results/preference_bf/best_fixed_w0.75.json, ratio: 0.95, rate: 0.02, measure: deterministic, every: 4, episodes: 16}
