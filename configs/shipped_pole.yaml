# The shipped pole tuner's first stage (models/pole_base/; the shipped tuner, models/pole/, is this
# model fine-tuned by configs/shipped_pole_finetune.yaml): PPO on Experiment II's randomised family
# (the pole), 16 robots in the native vector env, 400,000 env steps, with the robot's unknowns drawn
# (servo, friction, armature, gravity error, payload) and decisions applied 20 ms into each window
# (the defaults), its policy's mean action starting at the shipped BestFixed's (init_action). It
# trains on a wider robot than the env's standard draws: servo bandwidth 10-40 Hz (standard 15-40),
# Coulomb friction 0.5-3x (standard 0.5-2x), because the tuners trained on the standard draws lost to
# BestFixed on slow servos and on 3x friction (docs/studies.md: the wider-robot study,
# results/wide_robot_pole.json, where this recipe is configs/wide_robot_pole.yaml). It is evaluated on
# the standard draws. Its budget is BestFixed's search (400,000 env steps) plus its own 400,000.
# Retrain one: jerkadm train --config configs/shipped_pole.yaml --seed S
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
