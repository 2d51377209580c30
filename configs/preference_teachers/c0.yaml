# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 13): the shipped pole recipe at the one trade-off w = 0 (w observed), trained to
# keep its deployed tuner's (its mean action's) mean vibration cost at most 0.98 while it lowers responsiveness; the reward's weights move after
# every fourth rollout, as measured on 16 training episodes, to keep it. BestFixed(0) has (1.026, 0.052) on the VALIDATION seeds (results/preference_calibration.json).
# Its policy's mean action starts at BestFixed(0) (results/preference_bf/).
#   jerkadm train --config configs/preference_teachers/c0.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  preference: 0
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
init_action: results/preference_bf/best_fixed_w0.json
constraint: {cost: vibration, limit: 0.98, rate: 0.02, measure: deterministic, every: 4, episodes: 16}
