# SAC tuner for the randomised mixture of Experiments I-III.
algo: sac
env_id: jerkadm/Mixed-v0
n_envs: 2
total_timesteps: 50000
seed: 0
policy: MlpPolicy
policy_kwargs: {net_arch: [128, 128]}
algo_kwargs:
  learning_starts: 1000
  batch_size: 256
  gamma: 0.98
  train_freq: 1
normalize: true
eval_freq: 5000
n_eval_episodes: 10
checkpoint_freq: 25000
