# The residual study (docs/studies.md): configs/shipped_pole.yaml with the policy's mean action
# starting at the shipped BestFixed's (init_action), so training explores schedules around the best
# constant setting instead of the middle of the ranges. The shipped tuner loses to BestFixed on slow
# servos by raising J during the approach: this asks whether a tuner that starts as BestFixed wins.
# Its budget is BestFixed's search (400,000 env steps) plus its own 400,000.
#   jerkadm train --config configs/residual_pole.yaml --seed S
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
eval_freq: 0
n_eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
init_action: models/pole/best_fixed_PoleContact-v0.json
