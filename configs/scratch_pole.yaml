# The pole tuner from scratch: the shipped recipe until round 6, named configs/shipped_pole.yaml then
# (the base of the round-5 studies, docs/studies.md): PPO on Experiment II's randomised family (the pole), 16 robots in
# the native vector env, 400,000 env steps, with the robot's unknowns drawn (servo, friction,
# armature, gravity error, payload) and decisions applied 20 ms into each window (the defaults).
# configs/narrow_robot_pole.yaml is this recipe started at the shipped BestFixed (init_action).
#   jerkadm train --config configs/scratch_pole.yaml --seed S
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
