# The slower-servo study (docs/studies.md, results/slow_servo_pole.json): configs/shipped_pole.yaml with
# the servo bandwidth drawn from 6-40 Hz instead of 10-40 Hz (log-uniform: 27 % of the episodes below
# 10 Hz). The shipped pole tuner, trained on 10-40 Hz, loses to BestFixed only in the OOD suite's
# 10 Hz servo case (-8.91), at the edge of its draws, as the tuner trained on 15-40 Hz lost there
# by more (-16.16); this one trains past it. Everything else the same (evaluated on the standard draws).
#   jerkadm train --config configs/slow_servo_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  randomization: {servo_bandwidth: [6.0, 40.0], coulomb_scale: [0.5, 3.0]}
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
