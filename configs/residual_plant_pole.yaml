# The residual plant-aware study (docs/studies.md): configs/narrow_robot_pole.yaml (the policy starts at
# the shipped BestFixed) with the observation extended by what `jerkadm identify` estimates of the
# robot (observe_plant, as configs/plant_pole.yaml). The shipped tuner still loses to BestFixed on
# slow servos: this asks whether a tuner that starts as BestFixed and is told the servo wins there.
#   jerkadm train --config configs/residual_plant_pole.yaml --seed S
algo: ppo
env_id: jerkadm/PoleContact-v0
env_kwargs: {observe_plant: true}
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
