# Hyperparameters for training jerkadm's tuning envs with rl-zoo3:
#   python -m rl_zoo3.train --algo ppo --env jerkadm/PoleContact-v0 \
#       --gym-packages jerkadm_env -conf configs/rl_zoo3_ppo.yml
# The info keys below are logged by the Monitor at the end of each episode.
jerkadm/PoleContact-v0: &jerkadm_ppo
  n_envs: 2
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 64
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  normalize: true
  monitor_kwargs: "dict(info_keywords=('reward_vibration', 'reward_responsiveness', 'termination_reason'))"

jerkadm/HandGuide-v0:
  <<: *jerkadm_ppo

jerkadm/Circle6D-v0:
  <<: *jerkadm_ppo

jerkadm/Mixed-v0:
  <<: *jerkadm_ppo
