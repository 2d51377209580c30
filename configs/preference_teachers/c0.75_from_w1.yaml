# A constrained teacher of the preference-conditioned pole tuner (agents/training/constraint.py,
# docs/studies.md round 14): the trade-off w = 0.75 (w observed), fine-tuned from the teacher at 1
# (w1.yaml, results/preference_runs/pt_w1), whose vibration (0.399 on the VALIDATION seeds) is far
# below BestFixed(0.75)'s (0.703) and whose responsiveness (0.380) is far above (0.187). This run keeps
# responsiveness at most BestFixed(0.75)'s on 32 training episodes while the reward at 0.75 lowers
# vibration: the bound pulls the policy from the vibration end towards BestFixed(0.75). Five times
# c0.75.yaml's rate, a third of its step size, twice its measurement's episodes.
#   jerkadm train --config configs/preference_teachers/c0.75_from_w1.yaml --seed S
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
init_from: results/preference_runs/pt_w1
constraint: {cost: responsiveness, reference: results/preference_bf/best_fixed_w0.75.json, ratio: 1.0, rate: 0.1, measure: deterministic, every: 4, episodes: 32}
