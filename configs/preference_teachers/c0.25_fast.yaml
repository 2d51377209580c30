# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 13): the shipped pole recipe at the one trade-off w = 0.25 (w observed). It keeps
# its deployed tuner's mean vibration cost at most 0.95 x BestFixed(0.25)'s, both measured on the same
# 16 training episodes (every fourth rollout), while it lowers responsiveness: the reward's weights move to
# keep it. The goal: both costs at or below BestFixed(0.25)'s.
# Fast: five times c0.25.yaml's rate, whose weight on vibration rose only from 0.25 to 0.30 in 400,000 env steps.
# Its policy's mean action starts at BestFixed(0.25) (results/preference_bf/).
#   jerkadm train --config configs/preference_teachers/c0.25_fast.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  preference: 0.25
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
init_action: results/preference_bf/best_fixed_w0.25.json
constraint: {cost: vibration, reference: results/preference_bf/best_fixed_w0.25.json, ratio: 0.95, rate: 0.1, measure: deterministic, every: 4, episodes: 16}
