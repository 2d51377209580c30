# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 14): the trade-off w = 0.75 (w observed), fine-tuned from the teacher at 0.5
# (c0.5.yaml, results/preference_runs/pc_w0.5), which beat BestFixed(0.5) on both costs. On its 16
# training episodes that teacher's responsiveness (0.140) is below BestFixed(0.75)'s (0.225): this run
# keeps it at most 0.85 x BestFixed(0.75)'s, measured on 32 training episodes, while the reward at 0.75
# lowers vibration. c0.75_from_c0.5.yaml with a tighter bound and twice the measurement's episodes:
# that run met 0.95 x on its 16 episodes (0.201) but not on the VALIDATION seeds (0.264 against 0.187).
#   jerkadm train --config configs/preference_teachers/c0.75_from_c0.5_tight.yaml --seed S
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
policy_kwargs: {net_arch: [64, 64]}
algo_kwargs:
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0001
  ent_coef: 0.0
normalize: true
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_from: results/preference_runs/pc_w0.5
constraint: {cost: responsiveness, reference: results/preference_bf/best_fixed_w0.75.json, ratio: 0.85, rate: 0.1, measure: deterministic, every: 4, episodes: 32}
