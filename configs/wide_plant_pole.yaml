# The shipped pole recipe (configs/shipped_pole.yaml) told the identified plant (observe_plant: the
# log servo bandwidth / 25 Hz and log Coulomb friction scale, each with an identification's error, as
# `jerkadm identify` estimates them on a robot). docs/studies.md round 14: the shipped tuner is below
# the per-episode hindsight oracle mostly on the EVAL episodes with the slowest servos (15-17 Hz),
# where the oracle's constant settings are loose (J 800-2000 rad/s^3). This asks whether a tuner told
# the servo meets the oracle there. Evaluate it with --env-kwargs '{"observe_plant": true}'.
#   jerkadm train --config configs/wide_plant_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs:
  randomization: {servo_bandwidth: [10.0, 40.0], coulomb_scale: [0.5, 3.0]}
  observe_plant: true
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
