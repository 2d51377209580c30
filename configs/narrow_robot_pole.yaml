# The shipped pole tuner of rounds 6-7 (docs/studies.md, results/residual_pole.json): the recipe of
# configs/shipped_pole.yaml on the env's standard draws of the robot (servo bandwidth 15-40 Hz,
# Coulomb friction 0.5-2x). Four of its five training seeds beat BestFixed; it loses on slow servos
# and 3x friction, which configs/shipped_pole.yaml trains on.
#   jerkadm train --config configs/narrow_robot_pole.yaml --seed S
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
