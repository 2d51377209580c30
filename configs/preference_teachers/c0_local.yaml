# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 14): the shipped pole recipe at the one trade-off w = 0 (w observed), local.
# It keeps its deployed tuner's mean vibration cost at most BestFixed(0)'s (ratio 1), both measured on
# the same 16 training episodes (every fourth rollout), while it lowers responsiveness.
# Local, as c0.75_local.yaml: a fifth of c0.yaml's step size (learning_rate) and of its exploration
# (log_std_init -2.6), half its env steps. c0.yaml's exploration (std 0.37 of the action range's half)
# made the mean action's responsiveness worse through training (0.052 to 0.058 on its 16 episodes):
# PPO improves the noisy policy, not the deployed one.
# Its policy's mean action starts at BestFixed(0) (results/preference_bf/).
#   jerkadm train --config configs/preference_teachers/c0_local.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  preference: 0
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
init_action: results/preference_bf/best_fixed_w0.json
constraint: {cost: vibration, reference: results/preference_bf/best_fixed_w0.json, ratio: 1.0, rate: 0.02, measure: deterministic, every: 4, episodes: 16}
