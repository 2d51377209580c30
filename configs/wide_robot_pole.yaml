# The wider-robot study (docs/studies.md, results/wide_robot_pole.json): configs/narrow_robot_pole.yaml with
# the servo bandwidth drawn from 10-40 Hz instead of 15-40 Hz (log-uniform: half the episodes below
# 20 Hz instead of 29 %) and the Coulomb friction from 0.5-3x instead of 0.5-2x. The shipped tuners
# lose to BestFixed on the slow servos and on the OOD suite's 10 Hz servo and 3x friction; this one
# trains on them (so for it those two OOD cases are inside its draws). Everything else the same.
# Since round 8 this recipe is the shipped one, configs/shipped_pole.yaml.
#   jerkadm train --config configs/wide_robot_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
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
init_action: models/pole/best_fixed_PoleContact-v0.json
